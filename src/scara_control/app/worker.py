"""A debounced background worker: the page's re-simulation off the server's event loop.

:class:`DebouncedWorker` takes jobs with :meth:`~DebouncedWorker.submit`; a job runs on the
worker's own thread once no newer job has arrived for ``delay`` seconds, and only the newest
job runs (a burst of widget changes costs one simulation). While a job runs, newer ones wait and
the newest then runs. ``on_start`` and ``on_done`` are called on the worker thread: the caller
hands their effects to its event loop.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

__all__ = ["DebouncedWorker"]


class DebouncedWorker:
    """Run ``fn(job)`` for the newest submitted job, ``delay`` s after the last submission.

    Parameters
    ----------
    fn : callable
        The work; its return value (or the exception it raised) goes to ``on_done(job, value,
        error)``.
    on_done : callable
        Called with ``(job, value, None)`` or ``(job, None, exception)`` after each run.
    delay : float
        Debounce time, s (>= 0).
    on_start : callable, optional
        Called with ``(job,)`` when a run starts (e.g. to show a busy indicator).
    """

    def __init__(self, fn: Callable[[Any], Any], on_done: Callable[[Any, Any, BaseException | None], None], *,
                 delay: float = 0.15, on_start: Callable[[Any], None] | None = None, name: str = "scara-app") -> None:
        if not delay >= 0:
            raise ValueError(f"delay must be >= 0 s, got {delay!r}")
        self._fn, self._on_done, self._on_start, self.delay = fn, on_done, on_start, float(delay)
        self._cond = threading.Condition()
        self._job: Any = None
        self._has_job = False
        self._due = 0.0
        self._closed = False
        self._busy = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Any) -> None:
        """Replace any waiting job by ``job``; it runs ``delay`` s from now unless replaced."""
        with self._cond:
            if self._closed:
                raise RuntimeError("the worker is closed")
            self._job, self._has_job = job, True
            self._due = time.monotonic() + self.delay
            self._cond.notify_all()

    @property
    def busy(self) -> bool:
        """True while a job waits or runs."""
        with self._cond:
            return self._busy or self._has_job

    @property
    def pending(self) -> bool:
        """True while a job waits (submitted, not started)."""
        with self._cond:
            return self._has_job

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until no job waits or runs (True), or ``timeout`` s pass (False)."""
        end = time.monotonic() + timeout
        with self._cond:
            while self._busy or self._has_job:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def close(self, *, wait: bool = True) -> None:
        """Stop the thread after the running job (a waiting job is dropped); with ``wait``, until
        it has stopped (at most 10 s)."""
        with self._cond:
            self._closed = True
            self._has_job = False
            self._cond.notify_all()
        if wait and threading.current_thread() is not self._thread:
            self._thread.join(timeout=10.0)

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._closed:
                    if self._has_job:
                        left = self._due - time.monotonic()
                        if left <= 0:
                            break
                        self._cond.wait(left)
                    else:
                        self._cond.wait()
                if self._closed:
                    return
                job, self._job, self._has_job = self._job, None, False
                self._busy = True
            try:
                if self._on_start is not None:
                    self._on_start(job)
                try:
                    value, error = self._fn(job), None
                except Exception as exc:  # handed to on_done: the page shows it
                    value, error = None, exc
                self._on_done(job, value, error)
            except Exception:  # a failing callback must not stop the worker: report it and go on
                traceback.print_exc(file=sys.stderr)
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()
