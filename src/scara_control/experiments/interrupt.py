"""Long computations that Ctrl-C can stop at once.

The compiled simulation loop does not look at signals: a run started from the main thread
ignores Ctrl-C (SIGINT) until it ends, which for a long run is hours. :func:`call_interruptibly`
runs the computation in a daemon thread (the compiled kernels release the GIL) while the main
thread waits in short, interruptible steps, so ``KeyboardInterrupt`` is raised in the caller
within :data:`POLL_S` of the signal. The abandoned thread is left to the process exit (the
``scara`` command then ends with ``os._exit``; see :mod:`scara_control.cli`).

:class:`DeferredInterrupt` is for a main thread that waits on other machinery (a Dask client):
there, a ``KeyboardInterrupt`` raised at an arbitrary point can be swallowed by that machinery's
own code, so SIGINT only sets a flag, and the waiting loop raises it at a point of its choosing.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["call_interruptibly", "DeferredInterrupt", "POLL_S"]

T = TypeVar("T")
POLL_S = 0.05
"""How often the waiting main thread wakes up, s."""


def call_interruptibly(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)``, computed in a daemon thread; its exception is re-raised here.

    From a thread other than the main one (where no signal arrives), ``fn`` is simply called.
    """
    if threading.current_thread() is not threading.main_thread():
        return fn(*args, **kwargs)
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            box["error"] = exc

    worker = threading.Thread(target=target, name=f"scara-{getattr(fn, '__name__', 'call')}", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(POLL_S)
    if "error" in box:
        raise box["error"]
    return box["value"]


class DeferredInterrupt:
    """A context in which SIGINT sets :attr:`requested` instead of raising; :meth:`check` raises
    ``KeyboardInterrupt`` if it was requested. Outside the main thread it does nothing."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None

    def _handler(self, signum: int, frame: Any) -> None:
        self.requested = True

    def __enter__(self) -> DeferredInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def check(self) -> None:
        if self.requested:
            raise KeyboardInterrupt
