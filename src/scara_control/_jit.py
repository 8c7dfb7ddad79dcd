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

Set the environment variable ``SCARA_DISABLE_JIT=1`` (or numba's ``NUMBA_DISABLE_JIT=1``) to run
every kernel as plain Python, e.g. to debug or to measure the interpreted cost.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

import numba
from numba.core.registry import CPUDispatcher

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
        if inlined:
            # what numba.njit(**opts) builds, with the dispatcher class below
            target_options = {"nopython": True, **{k: v for k, v in opts.items() if k != "cache"}}
            disp = _InlinedDispatcher(py_func=f, locals={}, targetoptions=target_options)
            disp.enable_caching()
            return _plain_argument_types(disp)  # type: ignore[no-any-return]
        return _plain_argument_types(numba.njit(**opts)(f))  # type: ignore[no-any-return]

    return wrap(fn) if fn is not None else wrap


class _InlinedDispatcher(CPUDispatcher):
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
