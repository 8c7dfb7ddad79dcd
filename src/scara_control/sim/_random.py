"""Per-run Gaussian noise for the compiled simulator: one Mersenne Twister (MT19937) per run, with
explicit state, so that a run draws the same stream whether it runs alone or in a batch.

The stream is that of NumPy's legacy ``np.random.RandomState(seed).standard_normal()`` (and of
numba's ``np.random.seed(seed); np.random.normal()``, which the simulator used before): MT19937
seeded by Knuth's initialisation, doubles from two 32-bit words (53 bits), and Marsaglia's polar
method returning the second value of each pair first and caching the other. The tests check the
stream bit for bit against NumPy and its distribution against scipy.stats.

State of lane ``r`` (``L`` lanes): ``mt[r]`` (624,) uint32 and ``aux[r]`` = (position in ``mt``,
has a cached value, the cached value), float64. The draws are scalar code (a rejection loop);
the simulator calls them in a loop over lanes before the vectorised loops that use the numbers.
"""

from __future__ import annotations

import math

import numpy as np

from scara_control._jit import njit

__all__ = ["N_MT", "N_AUX", "new_state", "seed", "normal"]

N_MT = 624
N_AUX = 3
_M = 397
_MATRIX_A = 0x9908B0DF
_UPPER = 0x80000000
_LOWER = 0x7FFFFFFF
_MASK32 = 0xFFFFFFFF


def new_state(lanes: int) -> tuple[np.ndarray, np.ndarray]:
    """Unseeded state arrays ``(mt, aux)`` for ``lanes`` generators."""
    return np.zeros((lanes, N_MT), dtype=np.uint32), np.zeros((lanes, N_AUX))


@njit
def seed(mt, aux, r, s):
    """Seed generator ``r`` with the 32-bit integer ``s`` (MT19937's ``init_genrand``)."""
    x = np.int64(s) & _MASK32
    for pos in range(N_MT):
        mt[r, pos] = x
        x = (1812433253 * (x ^ (x >> 30)) + pos + 1) & _MASK32
    aux[r, 0] = N_MT
    aux[r, 1] = 0.0
    aux[r, 2] = 0.0


@njit(forceinline=True)
def _twist(mt, r):
    for i in range(N_MT):
        y = (np.int64(mt[r, i]) & _UPPER) | (np.int64(mt[r, (i + 1) % N_MT]) & _LOWER)
        v = np.int64(mt[r, (i + _M) % N_MT]) ^ (y >> 1)
        if y & 1:
            v ^= _MATRIX_A
        mt[r, i] = v


@njit(forceinline=True)
def _next32(mt, aux, r):
    i = int(aux[r, 0])
    if i >= N_MT:
        _twist(mt, r)
        i = 0
    y = np.int64(mt[r, i])
    aux[r, 0] = i + 1
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y ^= y >> 18
    return y & _MASK32


@njit(forceinline=True)
def _next_double(mt, aux, r):
    a = _next32(mt, aux, r) >> 5
    b = _next32(mt, aux, r) >> 6
    return (a * 67108864.0 + b) / 9007199254740992.0


@njit
def normal(mt, aux, r):
    """The next standard normal number of generator ``r``."""
    if aux[r, 1] != 0.0:
        aux[r, 1] = 0.0
        return aux[r, 2]
    while True:
        x1 = 2.0 * _next_double(mt, aux, r) - 1.0
        x2 = 2.0 * _next_double(mt, aux, r) - 1.0
        r2 = x1 * x1 + x2 * x2
        if r2 < 1.0 and r2 != 0.0:
            break
    f = math.sqrt(-2.0 * math.log(r2) / r2)
    aux[r, 1] = 1.0
    aux[r, 2] = f * x1
    return f * x2
