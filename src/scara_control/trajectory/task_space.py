"""Task-space references mapped to joint space: the base class, and the time derivative of the Jacobian.

A :class:`CartesianTrajectory` describes the tool pose ``x(t) = (x, y, z, yaw)`` with analytic
``xd``, ``xdd``; it turns them into joint references by analytic inverse kinematics and::

    qd  = J(q)^-1 xd
    qdd = J(q)^-1 (xdd - Jdot(q, qd) qd)

with ``J`` the 4x4 task Jacobian (:func:`scara_control.model.kinematics.task_jacobian`) and
``Jdot`` its analytic time derivative (:func:`task_jacobian_dot`). At construction the path is
sampled densely and checked for reachability, the singularity margin and the joint limits, so a
bad path fails when it is built, with the time and pose named, not in the middle of a simulation.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from scara_control._validation import as_joint_array
from scara_control.model.kinematics import JointLimitError, UnreachableError, ik, task_jacobian
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS, Robot
from scara_control.trajectory.base import Trajectory, TrajectorySample, as_time_array

__all__ = ["CartesianTrajectory", "N_CHECK_SAMPLES", "SINGULARITY_MARGIN", "TaskSample", "task_jacobian_dot"]

SINGULARITY_MARGIN = 1e-3
"""A Cartesian path is rejected where ``|sin q2|`` falls below this (arm nearly stretched/folded)."""

N_CHECK_SAMPLES = 2001
"""Default number of samples at which a Cartesian path is checked when it is built."""

_LIMIT_TOL = 1e-9  # same tolerance as kinematics.check_joint_limits


class TaskSample(NamedTuple):
    """Tool pose ``(x, y, z, yaw)`` (m, m, m, rad) and its first two time derivatives.

    Shapes (4,) for one time or (n, 4) for n times.
    """

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray


def task_jacobian_dot(robot: Robot, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Time derivative of the task Jacobian, ``dJ/dt`` along a motion ``(q, qd)``.

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shape (4,) or (n, 4)
        Joint positions and velocities.

    Returns
    -------
    ndarray, shape (4, 4) or (n, 4, 4)

    Notes
    -----
    Derivation. With ``q12 = q1 + q2``, ``x = a1 c1 + a2 c12`` and ``y = a1 s1 + a2 s12``, the
    task Jacobian of ``(x, y, z, yaw)`` with respect to ``(q1, q2, d3, q4)`` is::

        J = [[-y, -a2 s12,  0, 0],
             [ x,  a2 c12,  0, 0],
             [ 0,  0,      -1, 0],
             [ 1,  1,       0, 1]]

    Only the upper-left 2x2 block depends on q, and only through q1 and q12 (never d3 or q4).
    Differentiating each entry with the chain rule, ``d/dt c1 = -s1 q1d``,
    ``d/dt c12 = -s12 (q1d + q2d)`` and so on::

        d/dt (-y)      = -(a1 c1 q1d + a2 c12 q12d)      (= -yd)
        d/dt (-a2 s12) = -a2 c12 q12d
        d/dt ( x)      = -(a1 s1 q1d + a2 s12 q12d)      (=  xd)
        d/dt ( a2 c12) = -a2 s12 q12d

    with ``q12d = q1d + q2d``; all other entries of ``Jdot`` are zero.
    """
    Q, single = as_joint_array("q", q)
    QD, single_d = as_joint_array("qd", qd)
    if Q.shape != QD.shape:
        raise ValueError(f"q and qd must have the same shape, got {np.shape(q)} and {np.shape(qd)}")
    q1, q12 = Q[:, 0], Q[:, 0] + Q[:, 1]
    q1d, q12d = QD[:, 0], QD[:, 0] + QD[:, 1]
    a1, a2 = robot.a1, robot.a2
    c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)
    Jd = np.zeros((Q.shape[0], 4, 4))
    Jd[:, 0, 0] = -(a1 * c1 * q1d + a2 * c12 * q12d)
    Jd[:, 0, 1] = -a2 * c12 * q12d
    Jd[:, 1, 0] = -(a1 * s1 * q1d + a2 * s12 * q12d)
    Jd[:, 1, 1] = -a2 * s12 * q12d
    return Jd[0] if single and single_d else Jd


def _fmt_pose(x: np.ndarray) -> str:
    return f"(x, y, z, yaw) = ({x[0]:.6g} m, {x[1]:.6g} m, {x[2]:.6g} m, {x[3]:.6g} rad)"


def _shift_into_limits(q: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Shift a continuous angle branch by a multiple of 2 pi so it lies in [lo, hi], if one does."""
    if q.min() >= lo - _LIMIT_TOL and q.max() <= hi + _LIMIT_TOL:
        return q
    k = math.ceil((lo - _LIMIT_TOL - q.min()) / (2.0 * math.pi))
    shifted = q + 2.0 * math.pi * k
    return shifted if shifted.max() <= hi + _LIMIT_TOL else q


@dataclass(frozen=True)
class CartesianTrajectory(Trajectory):
    """Base class: a tool-pose path ``x(t)`` followed in joint space by analytic inverse kinematics.

    Subclasses are frozen dataclasses with fields ``robot`` (:class:`Robot`) and ``elbow``
    (``"right"`` or ``"left"``), implement :meth:`_task` and :meth:`_check_times`, and call
    :meth:`_prepare` at the end of ``__post_init__``.

    Angle branches: q1 and q4 are followed *continuously* along the path (no jump of 2 pi where
    the principal inverse-kinematics value would wrap), shifted by a whole turn if that is what
    fits the joint limits. A path that needs q4 beyond +-pi therefore raises
    :class:`JointLimitError` instead of jumping.
    """

    _branch: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ subclass interface
    @abstractmethod
    def _task(self, t: np.ndarray) -> TaskSample:
        """Pose, velocity, acceleration (each (n, 4)) on a validated 1-D time array."""

    @abstractmethod
    def _check_times(self) -> np.ndarray:
        """Times at which the path is checked at construction (covering the whole motion)."""

    # ------------------------------------------------------------------ public
    def task(self, t: float | np.ndarray) -> TaskSample:
        """The desired tool pose ``(x, y, z, yaw)`` and its derivatives at time(s) ``t``.

        Shapes (4,) for a scalar ``t``, (n, 4) for a 1-D array. Yaw is not wrapped.
        """
        ts, scalar = as_time_array(t)
        x, xd, xdd = self._task(ts)
        if scalar:
            return TaskSample(x[0], xd[0], xdd[0])
        return TaskSample(x, xd, xdd)

    # ------------------------------------------------------------------ machinery
    def _check_common(self) -> None:
        name = type(self).__name__
        if not isinstance(self.robot, Robot):
            raise ValueError(f"{name}: robot must be a Robot, got {self.robot!r}")
        if self.elbow not in ("right", "left"):
            raise ValueError(f"{name}: elbow must be 'right' or 'left', got {self.elbow!r}")

    def _prepare(self) -> None:
        """Check the path densely; store the continuous q1, q4 branches for :meth:`_evaluate`."""
        name = type(self).__name__
        robot = self.robot
        t = self._check_times()
        X = self._task(t).x
        # 1. Reachability (same test and tolerance as kinematics.ik).
        a1, a2 = robot.a1, robot.a2
        c2 = (X[:, 0] ** 2 + X[:, 1] ** 2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
        bad = np.flatnonzero(np.abs(c2) > 1.0 + 1e-12)
        if bad.size:
            i = int(bad[0])
            reason = f"radius {math.hypot(X[i, 0], X[i, 1]):.6g} m outside [{abs(a1 - a2):.6g}, {a1 + a2:.6g}] m"
            try:
                ik(robot, X[i], elbow=self.elbow, check_limits=False)
            except UnreachableError as exc:
                reason = str(exc)
            raise UnreachableError(f"{name}: unreachable at t = {t[i]:.6g} s, pose {_fmt_pose(X[i])}: {reason}")
        Q = ik(robot, X, elbow=self.elbow, check_limits=False)
        # 2. Singularity margin.
        s2 = np.abs(np.sin(Q[:, 1]))
        bad = np.flatnonzero(s2 < SINGULARITY_MARGIN)
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"{name}: the path comes within the singularity margin at t = {t[i]:.6g} s, pose "
                f"{_fmt_pose(X[i])}: |sin q2| = {s2[i]:.3g} < {SINGULARITY_MARGIN:g} (arm stretched or "
                "folded; the task Jacobian is singular there)"
            )
        # 3. Continuous branches of q1 and q4, then the joint limits.
        lo, hi = robot.limits
        Q[:, 0] = _shift_into_limits(np.unwrap(Q[:, 0]), lo[0], hi[0])
        Q[:, 3] = _shift_into_limits(np.unwrap(Q[:, 3]), lo[3], hi[3])
        out = (Q < lo - _LIMIT_TOL) | (Q > hi + _LIMIT_TOL)
        rows = np.flatnonzero(out.any(axis=1))
        if rows.size:
            i = int(rows[0])
            j = int(np.flatnonzero(out[i])[0])
            raise JointLimitError(
                f"{name}: outside the joint limits at t = {t[i]:.6g} s, pose {_fmt_pose(X[i])}: the "
                f"{self.elbow}-elbow solution needs {JOINT_NAMES[j]} = {Q[i, j]:.6g} {JOINT_UNITS[j]}, "
                f"outside [{lo[j]:.6g}, {hi[j]:.6g}] {JOINT_UNITS[j]}"
            )
        branch = (t, Q[:, 0].copy(), Q[:, 3].copy())
        for a in branch:
            a.setflags(write=False)
        object.__setattr__(self, "_branch", branch)

    def _evaluate(self, t: np.ndarray) -> TrajectorySample:
        X, Xd, Xdd = self._task(t)
        Q = ik(self.robot, X, elbow=self.elbow, check_limits=False)
        # Put q1 and q4 on the continuous branch found at construction: the principal value plus
        # the whole number of turns that brings it nearest to the (interpolated) stored branch.
        tb, q1b, q4b = self._branch
        tc = np.clip(t, tb[0], tb[-1])
        for j, ref in ((0, q1b), (3, q4b)):
            Q[:, j] += 2.0 * math.pi * np.round((np.interp(tc, tb, ref) - Q[:, j]) / (2.0 * math.pi))
        J = task_jacobian(self.robot, Q).reshape(-1, 4, 4)
        qd = np.linalg.solve(J, Xd[:, :, None])[:, :, 0]
        Jd = task_jacobian_dot(self.robot, Q, qd).reshape(-1, 4, 4)
        rhs = Xdd - np.einsum("nij,nj->ni", Jd, qd)
        qdd = np.linalg.solve(J, rhs[:, :, None])[:, :, 0]
        return TrajectorySample(Q, qd, qdd)
