"""Vectorisable elementary functions for the compiled kernels: ``exp``, ``sin``, ``cos``,
``sincos`` and ``tanh`` as inline polynomial kernels (no calls, no branches), so that LLVM can
vectorise a loop over runs that evaluates them.

numba's ``math.exp`` and ``math.sin`` become calls into libm, which LLVM cannot vectorise (and
numba's SVML route needs an SVML-patched llvmlite, which we do not have). These functions are
written with arithmetic, comparisons and selects only; they are the one implementation used by
the single-run kernel, the batch kernel and the Python paths (so every path computes the same
numbers), and they run as plain Python when the JIT is off.

Accuracy (tested against NumPy on dense grids, at the range edges and for NaN/inf in
``tests/test_fastmath.py``): ``exp`` <= 1 ulp over the whole double range, subnormal results
included; ``sin``/``cos`` <= 2 ulp for ``|x| <= TRIG_RANGE``; ``tanh`` <= 2 ulp.

Methods:

* ``exp(x)``: ``x = k ln2 + r``, ``|r| <= ln2/2`` (Cody-Waite, ``ln2`` split in two so that
  ``k ln2_hi`` is exact), ``e^r`` by its Taylor polynomial of degree 13 (truncation error
  ``< 4e-18`` relative), ``2^k`` built from its exponent bits (in two factors, for overflow);
  a subnormal result is rounded once, from an integer, so that no floating-point operation
  underflows (an underflow costs a ~150-cycle microcode assist on x86, and ``exp(-alpha/|s|)``
  of the reaching law underflows at almost every step once ``|s|`` is small). ``x > 709.78``
  gives inf, ``x < -745.13`` gives 0, NaN propagates.
* ``sincos(x)``: ``x = n pi/2 + r``, ``|r| <= pi/4``, with ``pi/2`` split in three 33-bit parts
  (every product ``n p_i`` exact for ``|n| <= 2^20``, fdlibm's "medium" reduction) and a fourth,
  rounded tail, so that ``r`` keeps its relative accuracy next to the multiples of pi/2; then fdlibm's
  ``__kernel_sin``/``__kernel_cos`` polynomials on ``r`` and a quadrant select. Arguments beyond
  ``TRIG_RANGE`` (about 1.6e6 rad) give NaN rather than an inaccurate value: no joint angle or
  disturbance phase of a simulation gets there (the simulator refuses a sine disturbance whose
  phase would).
* ``tanh(x)``: Cephes' rational approximation for ``|x| < 0.625``, ``1 - 2/(e^{2|x|} + 1)``
  above (``|x|`` capped at 22, where ``tanh = 1`` to double precision).

The rounding of ``k`` and ``n`` adds and subtracts ``1.5 * 2^52`` (round to nearest even without
a call); the integer is read from the low bits of that sum (:func:`as_int`), which vectorises
with 64-bit integer lanes on AVX2 as well as AVX-512.
"""

from __future__ import annotations

import math
import struct

from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

from scara_control._jit import njit

__all__ = ["as_float", "as_int", "cos", "exp", "sin", "sincos", "tanh", "TRIG_RANGE"]


# ----------------------------------------------------------------------------- bit casts
def as_float(i):
    """The float64 whose bits are the int64 ``i`` (a bit cast; ``i`` is taken modulo 2^64)."""
    return struct.unpack("<d", struct.pack("<Q", int(i) & 0xFFFFFFFFFFFFFFFF))[0]


def as_int(x):
    """The int64 with the bits of the float64 ``x`` (a bit cast)."""
    return struct.unpack("<q", struct.pack("<d", float(x)))[0]


@intrinsic
def _bitcast_to_float(typingctx, i):
    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def _bitcast_to_int(typingctx, x):
    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@overload(as_float, inline="always")
def _as_float_compiled(i):
    return lambda i: _bitcast_to_float(i)


@overload(as_int, inline="always")
def _as_int_compiled(x):
    return lambda x: _bitcast_to_int(x)


# ----------------------------------------------------------------------------- exp
_SHIFT = 6755399441055744.0  # 1.5 * 2^52: x + _SHIFT - _SHIFT rounds x to an integer (|x| < 2^51)
_SHIFT_BITS = as_int(_SHIFT)
_LOG2E = 1.4426950408889634  # 1 / ln 2
_LN2_HI = 6.93147180369123816490e-01  # 0x3FE62E42FEE00000: ln 2 with 11 trailing zero bits
_LN2_LO = 1.90821492927058770002e-10  # ln 2 - _LN2_HI
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13 = (1.0 / math.factorial(n) for n in range(2, 14))
_TWO52 = 4503599627370496.0  # 2^52: v + 2^52 rounds 0 <= v < 2^52 to an integer
_TWO52_BITS = as_int(_TWO52)
_EXP_ZERO = -745.2  # below ln(2^-1075) = -745.1332: e^x rounds to 0
_EXP_HI = 710.0  # above ln(DBL_MAX) = 709.78: the result is inf
_EXP_LO = -746.0  # below ln(smallest subnormal / 2) = -745.13: the result is 0


@njit(forceinline=True)
def exp(x):
    """``e^x`` to <= 1 ulp, inf above 709.78, 0 below -745.13, NaN for NaN (see the module)."""
    if x < _EXP_ZERO:  # a branch in scalar code (the reaching law's common case); a select when vectorised
        return 0.0
    xc = min(max(x, _EXP_LO), _EXP_HI)
    y = xc * _LOG2E + _SHIFT
    kf = y - _SHIFT
    k = as_int(y) - _SHIFT_BITS
    r = (xc - kf * _LN2_HI) - kf * _LN2_LO
    # e^r = 1 + r + r^2 (c2 + c3 r + ... + c13 r^11), the bracket by Estrin's scheme (a shorter
    # dependency chain than Horner's: the latency matters in the single-run kernel)
    r2 = r * r
    r4 = r2 * r2
    b0 = (_E2 + _E3 * r) + (_E4 + _E5 * r) * r2
    b1 = (_E6 + _E7 * r) + (_E8 + _E9 * r) * r2
    b2 = (_E10 + _E11 * r) + (_E12 + _E13 * r) * r2
    p = 1.0 + (r + r2 * ((b0 + b1 * r4) + b2 * (r4 * r4)))
    # Normal results: p 2^k in two factors (2^k1 2^k2, each normal, for -1022 <= k <= 1024).
    kn = max(k, -1022)
    k1 = kn >> 1
    normal = p * as_float((k1 + 1023) << 52) * as_float((kn - k1 + 1023) << 52)
    # Subnormal results and 0 (k <= -1022, p 2^k < 2^-1022): the integer p 2^(k + 1074), rounded to
    # nearest even by one addition, is the bit pattern. No floating-point operation underflows, so
    # the common case exp(-alpha/|s|) = 0 costs no microcode assist for denormals.
    m = min(max(k + 1074, -3), 52)
    v = p * as_float((m + 1023) << 52) + _TWO52
    tiny = as_float(as_int(v) - _TWO52_BITS)
    res = tiny if ((k < -1022) | ((k == -1022) & (p < 1.0))) else normal
    return x if x != x else res


# ----------------------------------------------------------------------------- sin, cos
TRIG_RANGE = 1647099.3291652855
"""Largest ``|x|`` (2^20 pi/2, rad) for which :func:`sincos` is accurate; beyond it, NaN."""
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_3 = 2.02226624871116645580e-21  # next 33 bits
_PIO2_3T = 8.47842766036889956997e-32  # pi/2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)
# fdlibm __kernel_sin / __kernel_cos coefficients (|r| <= pi/4)
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_TINY_SIN = 1.4901161193847656e-08  # 2^-26: sin x = x and tanh x = x to double precision below it


@njit(forceinline=True)
def sincos(x):
    """``(sin x, cos x)`` to <= 2 ulp for ``|x| <= TRIG_RANGE``; NaN beyond it and for NaN/inf."""
    y = x * _TWO_OVER_PI + _SHIFT
    nf = y - _SHIFT
    n = as_int(y) - _SHIFT_BITS
    r = (((x - nf * _PIO2_1) - nf * _PIO2_2) - nf * _PIO2_3) - nf * _PIO2_3T
    z = r * r
    sr = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cr = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    swap = (n & 1) != 0
    s = cr if swap else sr
    c = sr if swap else cr
    s = -s if (n & 2) != 0 else s
    c = -c if ((n + 1) & 2) != 0 else c
    s = x if abs(x) < _TINY_SIN else s  # keeps the sign of a zero
    bad = not (abs(x) <= TRIG_RANGE)
    return (math.nan if bad else s), (math.nan if bad else c)


@njit(forceinline=True)
def sin(x):
    """``sin x``, see :func:`sincos`."""
    return sincos(x)[0]


@njit(forceinline=True)
def cos(x):
    """``cos x``, see :func:`sincos`."""
    return sincos(x)[1]


# ----------------------------------------------------------------------------- tanh
# Cephes tanh.c, |x| < 0.625: tanh x = x + x^3 P(x^2) / Q(x^2)
_TP0, _TP1, _TP2 = -9.64399179425052238628e-1, -9.92877231001918586564e1, -1.61468768441708447952e3
_TQ0, _TQ1, _TQ2 = 1.12811678491632931402e2, 2.23548839060100448583e3, 4.84406305325125486048e3


@njit(forceinline=True)
def tanh(x):
    """``tanh x`` to <= 2 ulp; +-1 for +-inf, NaN for NaN."""
    a = abs(x)
    z = x * x
    small = x + x * z * (((_TP0 * z + _TP1) * z + _TP2) / (((z + _TQ0) * z + _TQ1) * z + _TQ2))
    e = exp(2.0 * min(a, 22.0))
    big = 1.0 - 2.0 / (e + 1.0)
    t = small if a < 0.625 else (-big if x < 0.0 else big)
    t = x if a < _TINY_SIN else t
    return x if x != x else t
