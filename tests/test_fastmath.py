"""The polynomial exp, sin, cos and tanh of the kernels against NumPy (libm), in ulps of NumPy's
value: dense grids over the ranges the simulator uses and beyond, the range edges, exp's
underflow (``exp(-alpha/|s|)`` for tiny ``|s|``), and NaN/inf propagation. Also: compiled and
interpreted (JIT off) evaluations are the same numbers, and the compiled loop vectorises."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from scara_control import _fastmath as fm
from scara_control._jit import JIT_ENABLED, njit

TINY = np.finfo(float).smallest_subnormal


@njit
def _map_exp(x, out):
    for i in range(x.shape[0]):
        out[i] = fm.exp(x[i])


@njit
def _map_sincos(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = fm.sincos(x[i])


@njit
def _map_sin_cos(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = fm.sin(x[i]), fm.cos(x[i])


@njit
def _map_tanh(x, out):
    for i in range(x.shape[0]):
        out[i] = fm.tanh(x[i])


def ulps(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|got - ref| in units of the spacing of doubles at ref (subnormal spacing below DBL_MIN)."""
    with np.errstate(invalid="ignore"):
        return np.abs(got - ref) / np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))


def exp_of(x):
    out = np.empty_like(x)
    _map_exp(x, out)
    return out


def sincos_of(x):
    s, c = np.empty_like(x), np.empty_like(x)
    _map_sincos(x, s, c)
    return s, c


def tanh_of(x):
    out = np.empty_like(x)
    _map_tanh(x, out)
    return out


def test_exp_within_one_ulp_over_the_whole_range():
    # -746 .. 710 spans every finite, subnormal and overflowing result; 3e6 points (step 5e-4)
    x = np.linspace(-746.0, 710.0, 3_000_001)
    with np.errstate(over="ignore"):
        ref = np.exp(x)
    got = exp_of(x)
    finite = np.isfinite(ref)
    assert ulps(got[finite], ref[finite]).max() <= 1.0
    np.testing.assert_array_equal(got[~finite], ref[~finite])  # inf above ln(DBL_MAX)
    # the small arguments of the exponential reaching law and the fuzzy memberships, densely
    x = np.concatenate([np.linspace(-60.0, 0.0, 1_000_001), -np.geomspace(1e-300, 1.0, 10_000),
                        np.geomspace(1e-300, 1.0, 10_000)])
    assert ulps(exp_of(x), np.exp(x)).max() <= 1.0


def test_exp_edges_underflow_and_special_values():
    edges = np.array([709.782712893384, 709.7827128933841, 709.79, -708.3964185322641, -708.4, -745.1332191019411,
                      -745.1332191019412, -745.14, -1e300, -np.inf, np.inf, 0.0, -0.0, 1e-300, -1e-300])
    with np.errstate(over="ignore"):
        ref = np.exp(edges)
    got = exp_of(edges)
    ok = np.isfinite(ref) & (ref > 0)
    assert ulps(got[ok], ref[ok]).max() <= 1.0
    np.testing.assert_array_equal(got[~ok], ref[~ok])
    assert math.isnan(exp_of(np.array([np.nan]))[0])
    # exp(-alpha/|s|) of the exponentially smoothed reaching law for |s| -> 0 (alpha = 0.8):
    # underflows through the subnormals to exactly 0, never to NaN
    s = np.geomspace(1e-320, 1e-2, 4000)
    with np.errstate(over="ignore"):
        x = -0.8 / s  # -inf for the smallest s
    got = exp_of(x)
    ref = np.exp(x)
    assert np.all(np.isfinite(got)) and np.all(got >= 0)
    assert ulps(got, ref).max() <= 1.0
    assert got[0] == 0.0 and exp_of(np.array([-np.inf]))[0] == 0.0


@pytest.mark.parametrize("bound", [4.0, 100.0, 1e4, fm.TRIG_RANGE])
def test_sin_cos_within_two_ulp(bound):
    # joint angles (|q| < 4 rad), then disturbance phases 2 pi f t up to the documented range
    x = np.linspace(-bound, bound, 2_000_001)
    s, c = sincos_of(x)
    assert ulps(s, np.sin(x)).max() <= 2.0
    assert ulps(c, np.cos(x)).max() <= 2.0


def test_sin_cos_edges_and_special_values():
    k = np.arange(-2000, 2001)
    # multiples of pi/4 (quadrant and reduction boundaries) and their neighbours
    x = np.concatenate([k * (np.pi / 4), np.nextafter(k * (np.pi / 4), np.inf), np.nextafter(k * (np.pi / 4), -np.inf),
                        np.array([fm.TRIG_RANGE, -fm.TRIG_RANGE, 1e-300, -1e-300, TINY, 1e-9, -1e-9])])
    s, c = sincos_of(x)
    assert ulps(s, np.sin(x)).max() <= 2.0 and ulps(c, np.cos(x)).max() <= 2.0
    s, c = sincos_of(np.array([0.0, -0.0]))
    assert np.signbit(s).tolist() == [False, True] and c.tolist() == [1.0, 1.0]
    s, c = sincos_of(np.array([np.nan, np.inf, -np.inf, 2.0 * fm.TRIG_RANGE]))
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))
    x = np.linspace(-3.0, 3.0, 101)
    s, c = np.empty_like(x), np.empty_like(x)
    _map_sin_cos(x, s, c)  # the scalar sin and cos are the two halves of sincos
    np.testing.assert_array_equal(s, sincos_of(x)[0])
    np.testing.assert_array_equal(c, sincos_of(x)[1])


def test_tanh_within_two_ulp():
    x = np.concatenate([np.linspace(-25.0, 25.0, 2_000_001), np.geomspace(1e-300, 1.0, 20_000),
                        -np.geomspace(1e-300, 1.0, 20_000), np.array([0.625, -0.625, np.nextafter(0.625, 0), 22.0])])
    assert ulps(tanh_of(x), np.tanh(x)).max() <= 2.0
    got = tanh_of(np.array([np.inf, -np.inf, np.nan, 0.0, -0.0, 1e300]))
    assert got[0] == 1.0 and got[1] == -1.0 and math.isnan(got[2]) and got[5] == 1.0
    assert np.signbit(got[3:5]).tolist() == [False, True]


@pytest.mark.skipif(not JIT_ENABLED, reason="compares the compiled kernels with the interpreted source")
def test_interpreted_equals_compiled(tmp_path):
    """The Python source, run with the JIT off (``SCARA_DISABLE_JIT=1``, in a fresh interpreter:
    the inlined kernels cannot be called from Python when compiled), computes the same bits as
    the compiled kernels."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-50, 5, 300), rng.uniform(-1e4, 1e4, 300), [0.0, -0.0, -800.0, 800.0]])
    np.save(tmp_path / "x.npy", x)
    code = (
        "import sys, numpy as np; from scara_control import _fastmath as fm; x = np.load(sys.argv[1]); "
        "np.save(sys.argv[2], np.array([[fm.exp(v), *fm.sincos(v), fm.tanh(v)] for v in x]))"
    )
    env = {**os.environ, "SCARA_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", code, str(tmp_path / "x.npy"), str(tmp_path / "y.npy")], env=env, check=True)
    interpreted = np.load(tmp_path / "y.npy")
    s, c = sincos_of(x)
    np.testing.assert_array_equal(interpreted, np.column_stack([exp_of(x), s, c, tanh_of(x)]))


@pytest.mark.skipif(not JIT_ENABLED, reason="needs the compiled kernels")
def test_loops_over_the_kernels_vectorise():
    """No call is left in the loop body: LLVM emits packed (ymm/zmm) arithmetic for it. Compiled
    afresh (``cache=False``): a kernel loaded from numba's disk cache carries no assembly."""
    import numba

    for fn in (_map_exp, _map_sincos, _map_tanh):
        kernel = numba.njit(cache=False, error_model="numpy", _nrt=False)(fn.py_func)
        x = np.linspace(-1.0, 1.0, 64)
        kernel(x, *(np.empty_like(x) for _ in range(fn.py_func.__code__.co_argcount - 1)))
        asm = kernel.inspect_asm(kernel.signatures[0])
        packed = re.findall(r"\bv(?:mul|add|sub)pd\s+%[yz]mm", asm)
        assert len(packed) > 20, kernel
