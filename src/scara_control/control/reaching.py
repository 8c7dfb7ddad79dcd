"""Reaching laws ``s dot = -r(s)`` (thesis sec. 3.2.3, eqs. 3.12-3.17, 4.4, 4.6) and their
analytic reaching times.

==========================  ==============================================  ==============
law                         ``r(s)`` per joint                              thesis
==========================  ==============================================  ==============
``ConstantRate``            ``Q sgn(s)``                                    3.13
``ConstantProportional``    ``Q sgn(s) + K s``                              3.14, 4.4
``PowerRate``               ``K |s|^alpha sgn(s)``, 0 < alpha < 1           3.16
``ExponentialSmoothed``     ``Q exp(-alpha/|s|) sgn(s) + K s``              4.6 (4.12 with a fuzzy K)
``BoundaryLayer``           ``Q sat(s/phi) + K s`` or ``Q tanh(s/phi) + K s``  (baseline)
``SuperTwisting``           ``k1 |s|^(1/2) sgn(s) + z + K s``, ``z dot = k2 sgn(s)``  (baseline)
==========================  ==============================================  ==============

Reaching times from ``|s(0)| = s0`` to ``s = 0`` (:meth:`reaching_time`):
constant rate ``s0 / Q``; constant plus proportional ``ln((K s0 + Q)/Q) / K`` (eq. 3.15); power rate
``s0^(1 - alpha) / ((1 - alpha) K)`` (eq. 3.17). The exponentially smoothed law (4.6) does **not**
reach in finite time: near ``s = 0``, ``exp(-alpha/|s|)`` vanishes faster than any power of
``|s|``, so ``s dot ~ -K s`` and ``s`` only decays exponentially (the integral
``int_0^s0 ds / (Q e^{-alpha/s} + K s)`` diverges logarithmically). Theorem 1 of the thesis
(finite-time reaching with law 4.12) therefore does not hold; ``V dot < 0`` does. The same is true
of the boundary-layer laws inside the layer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scara_control import _fastmath as fm
from scara_control._jit import njit
from scara_control._validation import check_vector

__all__ = [
    "ReachingLaw",
    "ConstantRate",
    "ConstantProportional",
    "PowerRate",
    "ExponentialSmoothed",
    "BoundaryLayer",
    "SuperTwisting",
    "reaching_rate",
    "rate_of_joint",
    "N_GAIN_ROWS",
]

# Codes of the reaching laws in the compiled kernels.
REACH_CODES = ("constant", "constant-proportional", "power", "exponential", "sat", "tanh", "super-twisting")
REACH_CONSTANT, REACH_CONST_PROP, REACH_POWER, REACH_EXP, REACH_SAT, REACH_TANH, REACH_STA = range(len(REACH_CODES))
# Rows of the per-joint gain matrix (N_GAIN_ROWS, 4) read by the kernels.
GAIN_ROWS = ("Q", "K", "alpha", "phi", "k1", "k2")
ROW_Q, ROW_K, ROW_ALPHA, ROW_PHI, ROW_K1, ROW_K2 = range(len(GAIN_ROWS))
N_GAIN_ROWS = len(GAIN_ROWS)


@njit(forceinline=True)
def sign(x):
    """sgn with sgn(0) = 0 (as MATLAB's ``sign`` used by the thesis)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(forceinline=True)
def rate_constant(Q, s):
    """``Q sgn(s)`` (eq. 3.13)."""
    return Q * sign(s)


@njit(forceinline=True)
def rate_constant_proportional(Q, k, s):
    """``Q sgn(s) + k s`` (eq. 3.14): the SMC's reaching law (eqs. 4.4-4.5) with ``k = K``."""
    return Q * sign(s) + k * s


@njit(forceinline=True)
def rate_power(k, alpha, s):
    """``k |s|^alpha sgn(s)`` (eq. 3.16)."""
    return k * abs(s) ** alpha * sign(s)


@njit(forceinline=True)
def rate_exponential(Q, alpha, k, s):
    """``Q exp(-alpha/|s|) sgn(s) + k s``: the SMC-exp's law (eqs. 4.6-4.7) with ``k = K``, and the
    FSMC's (eqs. 4.12-4.13) with ``k = k_fuz(|s|)`` (:func:`~scara_control.control.fuzzy.k_fuz`).
    The smoothing factor is 0 at ``s = 0``, and underflows to 0 for ``|s| < alpha / 745``."""
    a = abs(s)
    smooth = fm.exp(-alpha / a) if a > 0.0 else 0.0
    return Q * smooth * sign(s) + k * s


@njit(forceinline=True)
def rate_boundary_sat(Q, phi, k, s):
    """``Q sat(s/phi) + k s``, ``sat(x) = min(1, max(-1, x))`` (boundary layer)."""
    x = s / phi
    x = min(1.0, max(-1.0, x))
    return Q * x + k * s


@njit(forceinline=True)
def rate_boundary_tanh(Q, phi, k, s):
    """``Q tanh(s/phi) + k s`` (smooth boundary layer)."""
    return Q * fm.tanh(s / phi) + k * s


@njit(forceinline=True)
def rate_super_twisting(k1, k, z, s):
    """``k1 |s|^(1/2) sgn(s) + z + k s``, ``z dot = k2 sgn(s)`` (super-twisting; ``z`` is state)."""
    return k1 * math.sqrt(abs(s)) * sign(s) + z + k * s


@njit(forceinline=True)
def reaching_rate(code, g, s, k, z):
    """``r(s)`` of one joint such that ``s dot = -r(s)``: the law ``code`` (``REACH_*``).

    ``g`` holds the joint's gain rows ``(Q, K, alpha, phi, k1, k2)`` (a tuple or a column of the
    (N_GAIN_ROWS, 4) matrix); ``k`` the proportional gain to use (``K``, or the fuzzy gain);
    ``z`` the super-twisting integral state of the joint.
    """
    if code == REACH_CONSTANT:
        return rate_constant(g[ROW_Q], s)
    if code == REACH_CONST_PROP:
        return rate_constant_proportional(g[ROW_Q], k, s)
    if code == REACH_POWER:
        return rate_power(k, g[ROW_ALPHA], s)
    if code == REACH_EXP:
        return rate_exponential(g[ROW_Q], g[ROW_ALPHA], k, s)
    if code == REACH_SAT:
        return rate_boundary_sat(g[ROW_Q], g[ROW_PHI], k, s)
    if code == REACH_TANH:
        return rate_boundary_tanh(g[ROW_Q], g[ROW_PHI], k, s)
    return rate_super_twisting(g[ROW_K1], k, z, s)  # REACH_STA


@njit
def rate_of_joint(code, gains, j, s, k, z):
    """:func:`reaching_rate` of joint ``j`` with the gains matrix ``gains`` (rows ``ROW_*``, at least
    N_GAIN_ROWS; the controllers' gains have more rows after these)."""
    g = (gains[0, j], gains[1, j], gains[2, j], gains[3, j], gains[4, j], gains[5, j])
    return reaching_rate(code, g, s, k, z)


@njit
def _rate_batch(code, gains, S, Kp, Z, out):
    for i in range(S.shape[0]):
        for j in range(4):
            out[i, j] = rate_of_joint(code, gains, j, S[i, j], Kp[i, j], Z[i, j])


class ReachingLaw:
    """Base of the reaching laws: a frozen dataclass with per-joint gains (SI, 1/s units)."""

    code: int = -1
    has_proportional: bool = True

    def gains(self) -> np.ndarray:
        """The (N_GAIN_ROWS, 4) gain matrix read by the compiled kernels."""
        G = np.zeros((N_GAIN_ROWS, 4))
        for row, name in enumerate(GAIN_ROWS):
            if hasattr(self, name):
                G[row] = getattr(self, name)
        return G

    def rate(self, s: np.ndarray, *, k: np.ndarray | None = None, z: np.ndarray | None = None) -> np.ndarray:
        """``r(s)`` for ``s`` of shape (4,) or (n, 4) (``k`` overrides the proportional gain)."""
        S = np.atleast_2d(np.asarray(s, dtype=float))
        if S.shape[1] != 4:
            raise ValueError(f"s must have shape (4,) or (n, 4), got {np.shape(s)}")
        G = self.gains()
        Kp = np.broadcast_to(G[ROW_K] if k is None else np.asarray(k, float), S.shape).copy()
        Z = np.zeros_like(S) if z is None else np.broadcast_to(np.asarray(z, float), S.shape).copy()
        out = np.empty_like(S)
        _rate_batch(self.code, G, np.ascontiguousarray(S), Kp, Z, out)
        return out[0] if np.ndim(s) == 1 else out

    def reaching_time(self, s0: float | np.ndarray) -> np.ndarray:
        """Time for ``|s|`` to go from ``|s0|`` to 0 under this law alone (per joint)."""
        raise NotImplementedError


@dataclass(frozen=True)
class ConstantRate(ReachingLaw):
    """``s dot = -Q sgn(s)`` (eq. 3.13)."""

    Q: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    code = REACH_CONSTANT
    has_proportional = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", check_vector("Q", self.Q, positive=True))

    def reaching_time(self, s0):
        return np.abs(np.asarray(s0, float)) / np.asarray(self.Q)


@dataclass(frozen=True)
class ConstantProportional(ReachingLaw):
    """``s dot = -Q sgn(s) - K s`` (eq. 3.14, Gao-Hung; the thesis's SMC, eq. 4.4)."""

    Q: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    K: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    code = REACH_CONST_PROP

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", check_vector("Q", self.Q, positive=True))
        object.__setattr__(self, "K", check_vector("K", self.K, positive=True))

    def reaching_time(self, s0):
        Q, K = np.asarray(self.Q), np.asarray(self.K)
        return np.log((K * np.abs(np.asarray(s0, float)) + Q) / Q) / K  # eq. 3.15


@dataclass(frozen=True)
class PowerRate(ReachingLaw):
    """``s dot = -K |s|^alpha sgn(s)``, ``0 < alpha < 1`` (eq. 3.16)."""

    K: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    alpha: tuple[float, ...] = (0.5, 0.5, 0.5, 0.5)
    code = REACH_POWER

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", check_vector("K", self.K, positive=True))
        alpha = check_vector("alpha", self.alpha, positive=True)
        for i, a in enumerate(alpha):
            if not a < 1.0:
                raise ValueError(f"alpha[{i}] of the power-rate law must be in (0, 1), got {a}")
        object.__setattr__(self, "alpha", alpha)

    def reaching_time(self, s0):
        a, K = np.asarray(self.alpha), np.asarray(self.K)
        return np.abs(np.asarray(s0, float)) ** (1 - a) / ((1 - a) * K)  # eq. 3.17


@dataclass(frozen=True)
class ExponentialSmoothed(ReachingLaw):
    """``s dot = -Q exp(-alpha/|s|) sgn(s) - K s`` (eq. 4.6; with a fuzzy K, eq. 4.12).

    ``K`` may be 0 when a fuzzy gain scheduler supplies the proportional gain.
    """

    Q: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    K: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    alpha: tuple[float, ...] = (0.8, 0.8, 0.8, 0.8)
    code = REACH_EXP

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", check_vector("Q", self.Q, positive=True))
        object.__setattr__(self, "K", check_vector("K", self.K, nonnegative=True))
        object.__setattr__(self, "alpha", check_vector("alpha", self.alpha, positive=True))

    def reaching_time(self, s0):
        """Infinite for ``s0 != 0``: the law only converges asymptotically (module docstring)."""
        s0 = np.abs(np.broadcast_to(np.asarray(s0, float), (4,)))
        return np.where(s0 > 0, math.inf, 0.0)


@dataclass(frozen=True)
class BoundaryLayer(ReachingLaw):
    """``s dot = -Q sat(s/phi) - K s`` (``shape="sat"``) or ``-Q tanh(s/phi) - K s``.

    The classic chattering fix: inside the layer ``|s| < phi`` the switching term becomes linear.
    """

    Q: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    K: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    phi: tuple[float, ...] = (0.05, 0.05, 0.05, 0.05)
    shape: str = "sat"

    def __post_init__(self) -> None:
        if self.shape not in ("sat", "tanh"):
            raise ValueError(f"shape must be 'sat' or 'tanh', got {self.shape!r}")
        object.__setattr__(self, "Q", check_vector("Q", self.Q, positive=True))
        object.__setattr__(self, "K", check_vector("K", self.K, nonnegative=True))
        object.__setattr__(self, "phi", check_vector("phi", self.phi, positive=True))

    @property
    def code(self) -> int:  # type: ignore[override]
        return REACH_SAT if self.shape == "sat" else REACH_TANH

    def reaching_time(self, s0):
        s0 = np.abs(np.broadcast_to(np.asarray(s0, float), (4,)))
        return np.where(s0 > 0, math.inf, 0.0)


@dataclass(frozen=True)
class SuperTwisting(ReachingLaw):
    """Super-twisting (second-order sliding mode): ``s dot = -k1 |s|^(1/2) sgn(s) - z - K s``,
    ``z dot = k2 sgn(s)``. Continuous control, finite-time convergence of ``s`` and ``s dot``
    for a Lipschitz disturbance when ``k2`` exceeds its Lipschitz bound and ``k1`` is large enough
    (Levant 1993; a common rule is ``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L``)."""

    k1: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    k2: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    K: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    code = REACH_STA

    def __post_init__(self) -> None:
        object.__setattr__(self, "k1", check_vector("k1", self.k1, positive=True))
        object.__setattr__(self, "k2", check_vector("k2", self.k2, positive=True))
        object.__setattr__(self, "K", check_vector("K", self.K, nonnegative=True))

    def reaching_time(self, s0):
        """No closed form (finite, depends on the initial ``z``); NaN."""
        return np.full(4, math.nan)
