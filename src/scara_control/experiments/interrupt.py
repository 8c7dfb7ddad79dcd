"""Long computations that Ctrl-C can stop at once.

The compiled simulation loop does not look at signals: a run started from the main thread
ignores Ctrl-C (SIGINT) until it ends, which for a long run is hours. :func:`call_interruptibly`
runs the computation in a daemon thread (the compiled kernels release the GIL) while the main
thread waits in short, interruptible steps, so ``KeyboardInterrupt`` is raised in the caller
within :data:`POLL_S` of the signal. The abandoned thread is left to the process exit (the
``scara`` command then ends with ``os._exit``; see :mod:`scara_control.cli`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["call_interruptibly", "POLL_S"]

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
