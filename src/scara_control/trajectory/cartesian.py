"""Cartesian reference paths for the tool: a straight line and a circle, followed by inverse kinematics.

Both are :class:`~scara_control.trajectory.task_space.CartesianTrajectory` objects: they give the
joint references ``q = ik(x)``, ``qd = J^-1 xd``, ``qdd = J^-1 (xdd - Jdot qd)`` and are checked
densely for reachability, the singularity margin and the joint limits when they are built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from scara_control._validation import check_finite, check_nonnegative, check_positive
from scara_control.model.params import Robot
from scara_control.trajectory.base import Profile
from scara_control.trajectory.profiles import LinearRamp, Quintic, SmoothRamp
from scara_control.trajectory.task_space import N_CHECK_SAMPLES, CartesianTrajectory, TaskSample

__all__ = ["CartesianCircle", "CartesianLine"]


def _float_vector(cls: str, name: str, value: object, size: int) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=object)
    if arr.shape != (size,):
        raise ValueError(f"{cls}: {name} must be a sequence of {size} numbers, got shape {arr.shape}")
    return tuple(check_finite(f"{cls}: {name}[{i}]", v) for i, v in enumerate(arr))


@dataclass(frozen=True)
class CartesianLine(CartesianTrajectory):
    """Straight tool path from ``start`` to ``end`` with rest-to-rest quintic timing.

    ``x(t) = start + s(t) (end - start)`` with ``s`` the :class:`Quintic` from 0 at ``t0`` to 1
    at ``tf``; all four task coordinates ``(x, y, z, yaw)`` move together, so the tool point moves
    on the segment and the yaw changes in proportion. Before ``t0`` and after ``tf`` the pose is
    held. Yaw is interpolated between the values given, without wrapping: to turn by -0.5 rad
    from yaw 3 rad, give ``end`` yaw 2.5, not the wrapped equivalent.

    Parameters
    ----------
    robot : Robot
    start, end : sequence of 4 floats
        Tool poses ``(x, y, z, yaw)`` in m, m, m, rad (``z = -d3``, so z <= 0).
    t0, tf : float
        Start and end times in s, ``tf > t0``.
    elbow : {"right", "left"}
        Inverse-kinematics branch ("right": q2 >= 0).

    Raises
    ------
    UnreachableError
        If a point of the line lies outside the workspace annulus (message names time and pose).
    JointLimitError
        If the joint solution leaves the joint limits somewhere along the line.
    ValueError
        On invalid parameters, or if the line comes within the singularity margin
        (``|sin q2| < SINGULARITY_MARGIN``).
    """

    robot: Robot
    start: tuple[float, float, float, float]
    end: tuple[float, float, float, float]
    t0: float
    tf: float
    elbow: str = "right"

    def __post_init__(self) -> None:
        self._check_common()
        object.__setattr__(self, "start", _float_vector("CartesianLine", "start", self.start, 4))
        object.__setattr__(self, "end", _float_vector("CartesianLine", "end", self.end, 4))
        object.__setattr__(self, "t0", check_finite("CartesianLine: t0", self.t0))
        object.__setattr__(self, "tf", check_finite("CartesianLine: tf", self.tf))
        if not self.tf > self.t0:
            raise ValueError(f"CartesianLine: tf ({self.tf!r} s) must be greater than t0 ({self.t0!r} s)")
        self._prepare()

    @property
    def duration(self) -> float:
        return self.tf

    def _check_times(self) -> np.ndarray:
        return np.linspace(self.t0, self.tf, N_CHECK_SAMPLES)

    def _task(self, t: np.ndarray) -> TaskSample:
        s, sd, sdd = Quintic(0.0, 1.0, self.t0, self.tf)._evaluate(t)
        a = np.array(self.start)
        d = np.array(self.end) - a
        return TaskSample(a + s[:, None] * d, sd[:, None] * d, sdd[:, None] * d)


@dataclass(frozen=True)
class CartesianCircle(CartesianTrajectory):
    """Circle of the tool point in a horizontal plane at constant yaw, started and stopped smoothly.

    The tool point is ``center + radius (cos phi, sin phi)`` at height ``z`` with fixed ``yaw``.
    The angle ``phi(t) = start_angle + psi(t)`` where ``psi`` is a :class:`SmoothRamp` from 0 to
    ``2 pi turns``: at rest at ``t0``, a blend of ``blend`` s up to the constant angular speed
    ``2 pi / period`` (tangential speed ``2 pi radius / period``), ``|turns| period - blend`` s of
    constant-speed motion, a blend down to rest. The motion ends at ``t0 + |turns| period + blend``
    (the blends cost ``blend`` s in total compared with constant speed throughout). Before and
    after, the pose is held.

    With ``blend=0`` the circle is run at constant speed from ``t0`` (a :class:`LinearRamp` in
    ``phi``): the velocity jumps at the start and the end, and qdd there omits the impulse.

    Parameters
    ----------
    robot : Robot
    center_xy : sequence of 2 floats
        Centre of the circle, m.
    radius : float
        Radius in m, > 0.
    z : float
        Height of the tool point in m (``z = -d3``).
    yaw : float
        Constant tool yaw in rad.
    period : float
        Time in s for one turn at cruise speed, > 0.
    t0 : float
        Start time in s.
    turns : float
        Number of turns (any non-zero real; negative runs clockwise).
    elbow : {"right", "left"}
        Inverse-kinematics branch.
    start_angle : float, keyword-only
        Angle of the start point on the circle, rad, from +x about the centre.
    blend : float or None, keyword-only
        Duration in s of each speed blend, ``0 <= blend <= |turns| period``; ``None`` means a
        quarter period.

    Raises
    ------
    UnreachableError, JointLimitError, ValueError
        As for :class:`CartesianLine` (message names the time and pose).
    """

    robot: Robot
    center_xy: tuple[float, float]
    radius: float
    z: float
    yaw: float
    period: float
    t0: float = 0.0
    turns: float = 1.0
    elbow: str = "right"
    start_angle: float = field(default=0.0, kw_only=True)
    blend: float | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        cls = "CartesianCircle"
        self._check_common()
        object.__setattr__(self, "center_xy", _float_vector(cls, "center_xy", self.center_xy, 2))
        object.__setattr__(self, "radius", check_positive(f"{cls}: radius", self.radius))
        for name in ("z", "yaw", "t0", "start_angle"):
            object.__setattr__(self, name, check_finite(f"{cls}: {name}", getattr(self, name)))
        object.__setattr__(self, "period", check_positive(f"{cls}: period", self.period))
        turns = check_finite(f"{cls}: turns", self.turns)
        if turns == 0.0:
            raise ValueError(f"{cls}: turns must be non-zero")
        object.__setattr__(self, "turns", turns)
        blend = 0.25 * self.period if self.blend is None else check_nonnegative(f"{cls}: blend", self.blend)
        if blend > abs(turns) * self.period:
            raise ValueError(
                f"{cls}: blend ({blend!r} s) must be at most |turns| * period = {abs(turns) * self.period!r} s"
            )
        object.__setattr__(self, "blend", blend)
        self._prepare()

    @property
    def speed(self) -> float:
        """Cruise speed of the tool point along the circle, m/s."""
        return 2.0 * math.pi * self.radius / self.period

    @property
    def duration(self) -> float:
        return self.t0 + abs(self.turns) * self.period + self.blend

    def _angle(self) -> Profile:
        """The travelled angle ``psi(t)`` (rad), from 0 to ``2 pi turns``."""
        total = 2.0 * math.pi * self.turns
        if self.blend == 0.0:
            return LinearRamp(0.0, total / (abs(self.turns) * self.period), self.t0, self.duration)
        return SmoothRamp(0.0, total, self.t0, self.duration, self.blend)

    def _check_times(self) -> np.ndarray:
        n = max(N_CHECK_SAMPLES, 400 * math.ceil(abs(self.turns)) + 1)
        return np.linspace(self.t0, self.duration, n)

    def _task(self, t: np.ndarray) -> TaskSample:
        psi, w, wd = self._angle()._evaluate(t)
        phi = self.start_angle + psi
        c, s = np.cos(phi), np.sin(phi)
        R = self.radius
        n = t.shape[0]
        x = np.column_stack([self.center_xy[0] + R * c, self.center_xy[1] + R * s,
                             np.full(n, self.z), np.full(n, self.yaw)])
        xd = np.column_stack([-R * s * w, R * c * w, np.zeros(n), np.zeros(n)])
        xdd = np.column_stack([-R * (c * w * w + s * wd), R * (c * wd - s * w * w), np.zeros(n), np.zeros(n)])
        return TaskSample(x, xd, xdd)
