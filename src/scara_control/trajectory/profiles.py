"""Scalar reference profiles with closed-form p, pd, pdd: quintic, sinusoid, ramps, via points, constant.

Each profile is a frozen dataclass that validates itself (``ValueError`` naming the field) and
evaluates on a 1-D time array. Outside its motion interval a profile holds its end value with
zero velocity and acceleration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from scara_control._validation import check_finite, check_positive, shown
from scara_control.trajectory.base import Profile, ProfileSample

__all__ = ["Constant", "LinearRamp", "Quintic", "Sinusoid", "SmoothRamp", "ViaPoints"]


def _check_after(cls: str, name: str, value: float, ref_name: str, ref: float) -> None:
    if not value > ref:
        raise ValueError(f"{cls}: {name} ({value!r} s) must be greater than {ref_name} ({ref!r} s)")


def _smoothstep5(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest quintic ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its two derivatives."""
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


@dataclass(frozen=True)
class Quintic(Profile):
    """Rest-to-rest quintic from ``p0`` at ``t0`` to ``pf`` at ``tf``.

    With ``T = tf - t0``, ``tau = (t - t0) / T`` and ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``::

        p   = p0 + (pf - p0) s(tau)
        pd  = (pf - p0) 30 tau^2 (1 - tau)^2 / T
        pdd = (pf - p0) 60 tau (1 - tau) (1 - 2 tau) / T^2

    so velocity and acceleration vanish at both ends; the peak velocity, at the midpoint, is
    ``15/8 (pf - p0) / T``. Before ``t0`` the profile holds ``p0``, after ``tf`` it holds ``pf``.

    Parameters
    ----------
    p0, pf : float
        Start and end positions (joint units: rad or m).
    t0, tf : float
        Start and end times in s, ``tf > t0``.
    """

    p0: float
    pf: float
    t0: float
    tf: float

    def __post_init__(self) -> None:
        for name in ("p0", "pf", "t0", "tf"):
            object.__setattr__(self, name, check_finite(f"Quintic: {name}", getattr(self, name)))
        _check_after("Quintic", "tf", self.tf, "t0", self.t0)

    @property
    def duration(self) -> float:
        return self.tf

    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        T = self.tf - self.t0
        tau = np.clip((t - self.t0) / T, 0.0, 1.0)
        s, ds, dds = _smoothstep5(tau)
        d = self.pf - self.p0
        return ProfileSample(self.p0 + d * s, d * ds / T, d * dds / (T * T))


@dataclass(frozen=True)
class Constant(Profile):
    """``p(t) = p`` for all t (a set-point): zero velocity and acceleration.

    Parameters
    ----------
    p : float
        The constant value (rad or m).
    """

    p: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", check_finite("Constant: p", self.p))

    @property
    def duration(self) -> float:
        return 0.0

    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        return ProfileSample(np.full_like(t, self.p), np.zeros_like(t), np.zeros_like(t))


@dataclass(frozen=True)
class Sinusoid(Profile):
    """``p = offset + amplitude sin(2 pi frequency_hz t + phase)``, for all t (periodic).

    Parameters
    ----------
    amplitude : float
        Amplitude (rad or m).
    frequency_hz : float
        Frequency in Hz, > 0.
    phase : float
        Phase in rad at ``t = 0``.
    offset : float
        Mean value (rad or m).

    Notes
    -----
    The velocity at ``t = 0`` is ``2 pi f amplitude cos(phase)``, generally not zero: a plant that
    starts at rest starts with a velocity error.
    """

    amplitude: float
    frequency_hz: float
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "phase", "offset"):
            object.__setattr__(self, name, check_finite(f"Sinusoid: {name}", getattr(self, name)))
        object.__setattr__(self, "frequency_hz", check_positive("Sinusoid: frequency_hz", self.frequency_hz))

    @property
    def duration(self) -> float:
        return math.inf

    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        w = 2.0 * math.pi * self.frequency_hz
        arg = w * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        A = self.amplitude
        return ProfileSample(self.offset + A * s, A * w * c, -A * w * w * s)


@dataclass(frozen=True)
class LinearRamp(Profile):
    """Unblended ramp: ``p0`` until ``t0``, then ``p0 + rate (t - t0)`` until ``t1``, then hold.

    Parameters
    ----------
    p0 : float
        Initial position (rad or m).
    rate : float
        Slope in units per s.
    t0 : float
        Start of the ramp, s.
    t1 : float
        End of the ramp, s, ``t1 > t0``; ``math.inf`` (default) for a ramp without end.

    Notes
    -----
    The velocity is discontinuous at the corners ``t0`` and ``t1`` (it is ``rate`` on
    ``[t0, t1)`` and 0 elsewhere). The true acceleration there is a Dirac impulse; this profile
    reports ``pdd = 0`` everywhere. A controller with acceleration feed-forward never sees the
    impulse, so expect a transient at the corners; use :class:`SmoothRamp` for a C2 ramp.
    """

    p0: float
    rate: float
    t0: float = 0.0
    t1: float = math.inf

    def __post_init__(self) -> None:
        for name in ("p0", "rate", "t0"):
            object.__setattr__(self, name, check_finite(f"LinearRamp: {name}", getattr(self, name)))
        try:
            t1 = float(self.t1)
        except (TypeError, ValueError):
            raise ValueError(f"LinearRamp: t1 must be a real number or math.inf, got {self.t1!r}") from None
        if math.isnan(t1):
            raise ValueError("LinearRamp: t1 must not be NaN")
        _check_after("LinearRamp", "t1", t1, "t0", self.t0)
        object.__setattr__(self, "t1", t1)

    @property
    def duration(self) -> float:
        return self.t1

    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        p = self.p0 + self.rate * (np.clip(t, self.t0, self.t1) - self.t0)
        pd = np.where((t >= self.t0) & (t < self.t1), self.rate, 0.0)
        return ProfileSample(p, pd, np.zeros_like(t))


@dataclass(frozen=True)
class SmoothRamp(Profile):
    """Linear ramp from ``p0`` (at rest at ``t0``) to ``pf`` (at rest at ``tf``) with blended corners.

    The motion is three pieces, each analytic, joined with continuous p, pd and pdd (C2)::

        t0 .. t0+b     speed-up blend:  pd = v tau^2 (3 - 2 tau),   tau = (t - t0) / b
        t0+b .. tf-b   cruise:          p = p0 + v (t - t0 - b/2),  pd = v,  pdd = 0
        tf-b .. tf     slow-down blend (mirror image of the speed-up blend)

    with ``b = blend`` and cruise slope ``v = (pf - p0) / (tf - t0 - b)``. Each blend is the
    unique quintic meeting the six end conditions (p, pd, pdd at both of its ends; its t^5
    coefficient happens to vanish): ``p = p0 + v b (tau^3 - tau^4 / 2)``, ``pdd = 6 v tau (1 - tau)
    / b``. Equivalently this is the unblended :class:`LinearRamp` with corners at ``t0 + b/2``
    and ``tf - b/2`` (slope ``v``) with each corner replaced by a blend centred on it: the cruise
    line is exactly that ramp. The jerk is discontinuous at the four junctions.

    Parameters
    ----------
    p0, pf : float
        Start and end positions (rad or m).
    t0, tf : float
        Start and end times in s, ``tf > t0``.
    blend : float
        Duration in s of each blend, ``0 < blend <= (tf - t0) / 2`` (at the upper bound there
        is no cruise phase).
    """

    p0: float
    pf: float
    t0: float
    tf: float
    blend: float

    def __post_init__(self) -> None:
        for name in ("p0", "pf", "t0", "tf"):
            object.__setattr__(self, name, check_finite(f"SmoothRamp: {name}", getattr(self, name)))
        _check_after("SmoothRamp", "tf", self.tf, "t0", self.t0)
        b = check_positive("SmoothRamp: blend", self.blend)
        half = 0.5 * (self.tf - self.t0)
        if b > half * (1.0 + 1e-12):
            raise ValueError(f"SmoothRamp: blend ({b!r} s) must be at most (tf - t0) / 2 = {half!r} s")
        object.__setattr__(self, "blend", min(b, half))

    @property
    def slope(self) -> float:
        """Cruise velocity ``(pf - p0) / (tf - t0 - blend)`` (units per s)."""
        return (self.pf - self.p0) / (self.tf - self.t0 - self.blend)

    @property
    def duration(self) -> float:
        return self.tf

    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        b, v = self.blend, self.slope
        # Speed-up blend (also the hold before t0: tau clips to 0).
        u = np.clip((t - self.t0) / b, 0.0, 1.0)
        p_up = self.p0 + v * b * u**3 * (1.0 - 0.5 * u)
        pd_up = v * u * u * (3.0 - 2.0 * u)
        pdd_up = 6.0 * v * u * (1.0 - u) / b
        # Slow-down blend, mirrored in time (also the hold after tf).
        w = np.clip((self.tf - t) / b, 0.0, 1.0)
        p_dn = self.pf - v * b * w**3 * (1.0 - 0.5 * w)
        pd_dn = v * w * w * (3.0 - 2.0 * w)
        pdd_dn = -6.0 * v * w * (1.0 - w) / b
        up = t < self.t0 + b
        dn = t > self.tf - b
        p = np.where(up, p_up, np.where(dn, p_dn, self.p0 + v * (t - self.t0 - 0.5 * b)))
        pd = np.where(up, pd_up, np.where(dn, pd_dn, v))
        pdd = np.where(up, pdd_up, np.where(dn, pdd_dn, 0.0))
        return ProfileSample(p, pd, pdd)


@dataclass(frozen=True)
class ViaPoints(Profile):
    """Piecewise-quintic path through via points, at rest at the first and last one.

    Between consecutive via points ``(t_k, p_k)`` and ``(t_k+1, p_k+1)`` the profile is the
    quintic Hermite segment with the given end positions, velocities ``v_k``, ``v_k+1`` and zero
    end accelerations. Every via point is hit exactly, ``v_0 = v_last = 0``, and p, pd, pdd are
    continuous everywhere (C2), including the holds before ``times[0]`` and after ``times[-1]``.

    Parameters
    ----------
    times : sequence of float, length n >= 2
        Strictly increasing via-point times in s.
    positions : sequence of float, length n
        Via-point positions (rad or m).
    velocities : "auto" or sequence of float, length n
        Velocities at the via points. ``"auto"`` uses Craig's heuristic (Introduction to
        Robotics, sec. 7.3): zero where the neighbouring segment slopes differ in sign (or one
        is zero), otherwise their mean; ends zero. An explicit sequence must have zero ends.

    Notes
    -----
    Why piecewise quintic rather than ``scipy.interpolate.CubicSpline(bc_type="clamped")``:
    the clamped cubic spline also hits the via points with zero end velocity and is C2 inside,
    but its end *accelerations* are not zero, so holding the end point gives a step in pdd
    (a jump in the computed-torque feed-forward) at ``times[0]`` and ``times[-1]``; and it is
    global (moving one via point changes the whole path) and can overshoot between via points.
    The quintic segments are local, C2 across the holds, and with the heuristic velocities do
    not overshoot at local extrema. The price: pdd passes through zero at every via point.
    """

    times: tuple[float, ...]
    positions: tuple[float, ...]
    velocities: str | tuple[float, ...] = "auto"
    _coef: np.ndarray = field(init=False, repr=False, compare=False)
    _v: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        times = _float_tuple("ViaPoints: times", self.times)
        if len(times) < 2:
            raise ValueError(f"ViaPoints: times must hold at least 2 via points, got {len(times)}")
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ValueError(
                    f"ViaPoints: times must be strictly increasing: times[{i}] = {times[i]!r} "
                    f"<= times[{i - 1}] = {times[i - 1]!r}"
                )
        positions = _float_tuple("ViaPoints: positions", self.positions)
        if len(positions) != len(times):
            raise ValueError(
                f"ViaPoints: positions must have one entry per time ({len(times)}), got {len(positions)}"
            )
        t = np.array(times)
        p = np.array(positions)
        if isinstance(self.velocities, str):
            if self.velocities != "auto":
                raise ValueError(f"ViaPoints: velocities must be 'auto' or a sequence, got {self.velocities!r}")
            velocities: str | tuple[float, ...] = "auto"
            v = _heuristic_velocities(t, p)
        else:
            velocities = _float_tuple("ViaPoints: velocities", self.velocities)
            if len(velocities) != len(times):
                raise ValueError(
                    f"ViaPoints: velocities must have one entry per time ({len(times)}), got {len(velocities)}"
                )
            for i in (0, len(velocities) - 1):
                if velocities[i] != 0.0:
                    raise ValueError(
                        f"ViaPoints: velocities[{i}] must be 0 (the profile rests before the first and "
                        f"after the last via point), got {velocities[i]!r}"
                    )
            v = np.array(velocities)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "velocities", velocities)
        # Quintic Hermite coefficients in tau = (t - t_k) / h_k, zero end accelerations:
        #   c0 = p_k, c1 = h v_k, c2 = 0, c3 = 10 D - 6 h v_k - 4 h v_k+1,
        #   c4 = -15 D + 8 h v_k + 7 h v_k+1, c5 = 6 D - 3 h v_k - 3 h v_k+1,  D = p_k+1 - p_k.
        h = np.diff(t)
        D = np.diff(p)
        hv0, hv1 = h * v[:-1], h * v[1:]
        coef = np.column_stack([
            p[:-1], hv0, np.zeros_like(h),
            10.0 * D - 6.0 * hv0 - 4.0 * hv1,
            -15.0 * D + 8.0 * hv0 + 7.0 * hv1,
            6.0 * D - 3.0 * hv0 - 3.0 * hv1,
        ])
        coef.setflags(write=False)
        object.__setattr__(self, "_coef", coef)
        object.__setattr__(self, "_v", v)

    @property
    def via_velocities(self) -> np.ndarray:
        """The velocities used at the via points (resolved if ``velocities="auto"``), a copy."""
        return self._v.copy()

    @property
    def duration(self) -> float:
        return self.times[-1]

    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        knots = np.array(self.times)
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        h = knots[k + 1] - knots[k]
        tau = np.clip((t - knots[k]) / h, 0.0, 1.0)
        c0, c1, c2, c3, c4, c5 = self._coef[k].T
        p = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
        dp = c1 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5)))
        ddp = 2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5))
        inside = (t >= knots[0]) & (t < knots[-1])
        p = np.where(t >= knots[-1], self.positions[-1], p)
        return ProfileSample(p, np.where(inside, dp / h, 0.0), np.where(inside, ddp / (h * h), 0.0))


def _float_tuple(name: str, value: object) -> tuple[float, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise ValueError(f"{name} must be a 1-D sequence of numbers, got {shown(value)}")
    arr = np.asarray(value, dtype=object)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    return tuple(check_finite(f"{name}[{i}]", x) for i, x in enumerate(arr))


def _heuristic_velocities(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Craig's via-point velocity heuristic: mean of the neighbouring slopes, 0 at a sign change."""
    m = np.diff(p) / np.diff(t)
    v = np.zeros_like(p)
    same_sign = m[:-1] * m[1:] > 0.0
    v[1:-1] = np.where(same_sign, 0.5 * (m[:-1] + m[1:]), 0.0)
    return v
