"""The one place compiled kernels are configured.

Every kernel in the package is decorated with :func:`njit` from here: numba's ``njit`` with an
on-disk cache (compiled once per machine, reused across processes), the GIL released, and numpy's
floating-point error model (a division by zero gives inf/nan, which the simulator detects and
reports, instead of raising inside compiled code). No ``fastmath``: results stay bit-identical
between the compiled core and the Python paths that call the same kernels.

Caching caveat (numba): a cached kernel is invalidated when *its own* source file changes, not
when a kernel it calls (in another file) or these options change. An installed release is
consistent (every file is new); when developing kernels, delete the caches
(``find src -name '*.nb[ic]' -delete``) after changing one.

Loading: a cached kernel is loaded as machine code without importing numba's compiler
registries first (:class:`_MachineCodeCache`), which is most of a warm command's start-up that
is not numba's own import; ``SCARA_NUMBA_FAST_LOAD=0`` loads the way numba does.

Set the environment variable ``SCARA_DISABLE_JIT=1`` (or numba's ``NUMBA_DISABLE_JIT=1``) to run
every kernel as plain Python, e.g. to debug or to measure the interpreted cost.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

import numba
from numba.core.caching import FunctionCache
from numba.core.registry import CPUDispatcher
from numba.core.runtime import rtsys

__all__ = ["njit", "JIT_ENABLED"]

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = os.environ.get("SCARA_DISABLE_JIT", "0") not in ("1", "true", "yes") and not numba.config.DISABLE_JIT


def njit(fn: F | None = None, *, allocates: bool = False, **options: Any) -> Any:
    """Compile ``fn`` with the package's numba options (usable as ``@njit`` or ``@njit(...)``).

    Kernels are compiled **without** numba's reference-counting runtime (NRT) unless
    ``allocates=True``: the small kernels of the hot loop only read and write arrays they are
    given, and without NRT every array argument and view costs nothing, where NRT would emit
    atomic increments and decrements (measured: about 70 % of an RK4 step). A kernel that creates
    arrays (``np.empty``, ``.copy()``) must say ``allocates=True``; numba refuses to compile it
    otherwise.

    A kernel that is inlined into its callers (``forceinline=True`` or ``inline="always"``) gets
    no CPython or C wrapper (2.8 s less of the single-run kernel's cold compile, measured); called
    from Python, it runs its interpreted source (:class:`_InlinedDispatcher`), since a compiled
    function without a wrapper cannot be entered from Python.
    """
    opts = {"cache": True, "nogil": True, "error_model": "numpy", "_nrt": allocates}
    inlined = bool(options.get("forceinline") or options.get("inline") == "always")
    if inlined:
        opts.update(no_cpython_wrapper=True, no_cfunc_wrapper=True)
    opts.update(options)

    def wrap(f: F) -> F:
        if not JIT_ENABLED:
            return f
        # what numba.njit(**opts) builds, with the dispatcher classes below
        target_options = {"nopython": True, **{k: v for k, v in opts.items() if k != "cache"}}
        cls = _InlinedDispatcher if inlined else _Dispatcher
        disp = cls(py_func=f, locals={}, targetoptions=target_options)
        disp.enable_caching()
        return _plain_argument_types(disp)  # type: ignore[no-any-return]

    return wrap(fn) if fn is not None else wrap


# numba's private pieces that _MachineCodeCache uses; if a numba release drops them, kernels load
# the way numba loads them (slower start-up, same results)
_FAST_LOAD = (os.environ.get("SCARA_NUMBA_FAST_LOAD", "1") not in ("0", "false", "no")
              and hasattr(FunctionCache, "_load_overload")
              and hasattr(FunctionCache, "_guard_against_spurious_io_errors"))


class _MachineCodeCache(FunctionCache):
    """numba's on-disk cache of a kernel, loading machine code without importing the compiler's
    lowering registries first.

    Before it loads a cached kernel, numba refreshes the target context: it imports every
    lowering registry (``numba.np.arraymath``, which imports ``scipy.linalg``, ``numba.typed``,
    ``numba.np.random``, ...), 0.36 s of a warm ``scara simulate`` that takes 0.9 s (measured).
    Those registries are needed to *compile*, and every compile refreshes the contexts itself
    (numba's ``CompilerBase.__init__``); loading machine code only needs the runtime (NRT)
    symbols, which :func:`load_overload` still initialises. Set ``SCARA_NUMBA_FAST_LOAD=0`` to
    load the way numba does.
    """

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        if not _FAST_LOAD:
            return super().load_overload(sig, target_context)
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        return None  # the guard swallowed an I/O error: numba compiles instead


class _Dispatcher(CPUDispatcher):
    """numba's CPU dispatcher, its cache a :class:`_MachineCodeCache`."""

    def enable_caching(self) -> None:
        self._cache = _MachineCodeCache(self.py_func)


class _InlinedDispatcher(_Dispatcher):
    """The dispatcher of a kernel that is only ever inlined into compiled callers: compiled
    without a CPython entry point, so a call from Python runs the interpreted source instead
    (the compiled callee cannot be entered from Python). Tests that call a small kernel directly
    therefore check the same equations, interpreted."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.py_func(*args, **kwargs)


def _plain_argument_types(dispatcher: Any) -> Any:
    """Compile ``dispatcher`` for plain argument types only: an int constant at a call site from
    compiled code is typed int64, not ``Literal[int](value)``.

    numba compiles one specialisation of a function for every distinct constant it is called
    with from compiled code (literal typing). The lane kernels pass constants that only the
    optimiser needs - joint indices, law and model codes, flags - to small functions that LLVM
    inlines (``forceinline``), where it folds them anyway; with literal typing each of those
    functions was compiled up to 117 times, and the simulator's compile took 38 s instead of a
    few. No kernel of the package relies on a literal argument.
    """
    from numba.core import types

    resolve = dispatcher.get_call_template

    def get_call_template(args: Any, kws: Any) -> Any:
        return resolve(tuple(types.unliteral(a) for a in args), {k: types.unliteral(v) for k, v in kws.items()})

    dispatcher.get_call_template = get_call_template
    return dispatcher
