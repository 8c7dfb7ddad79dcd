"""SCARA kinematics from the thesis's DH table (Table 1): forward, analytic inverse, Jacobians.

Convention (modified DH, Craig; thesis eq. 2.1): ``T_i = Rot_x(alpha_{i-1}) Trans_x(a_{i-1})
Rot_z(theta_i) Trans_z(d_i)`` with the table

====  ===========  =========  =====  =========
link  alpha_{i-1}  a_{i-1}    d_i    theta_i
====  ===========  =========  =====  =========
1     0            0          0      q1
2     0            a1         0      q2
3     0            a2         d3     0
4     0            0          0      q4
====  ===========  =========  =====  =========

and, as in the thesis's Appendix B, the quill moves **down** for positive d3: ``Pz = -d3``.
The tool orientation is a pure rotation about z by ``yaw = q1 + q2 + q4``.

All functions accept one configuration ``(4,)`` or a batch ``(n, 4)`` and return matching shapes.
"""

from __future__ import annotations

import numpy as np

from scara_control._validation import as_joint_array
from scara_control.model.params import JOINT_NAMES, Robot

__all__ = [
    "fk",
    "ik",
    "jacobian",
    "task_jacobian",
    "tool_pose",
    "UnreachableError",
    "JointLimitError",
    "wrap_angle",
]


class UnreachableError(ValueError):
    """The requested tool pose lies outside the arm's workspace."""


class JointLimitError(ValueError):
    """A joint configuration (given, or found by inverse kinematics) violates the joint limits."""


def wrap_angle(x: np.ndarray | float) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(x) + np.pi) % (2.0 * np.pi) - np.pi


def fk(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Forward kinematics: the base-to-tool transform ``0T4`` (thesis eq. 2.4, Appendix B).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (4,) or (n, 4)
        ``(q1, q2, d3, q4)`` in rad, rad, m, rad.

    Returns
    -------
    ndarray, shape (4, 4) or (n, 4, 4)
    """
    Q, single = as_joint_array("q", q)
    q1, q2, d3, q4 = Q.T
    q12 = q1 + q2
    yaw = q12 + q4
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.zeros((Q.shape[0], 4, 4))
    T[:, 0, 0] = c
    T[:, 0, 1] = -s
    T[:, 1, 0] = s
    T[:, 1, 1] = c
    T[:, 2, 2] = 1.0
    T[:, 0, 3] = robot.a1 * np.cos(q1) + robot.a2 * np.cos(q12)
    T[:, 1, 3] = robot.a1 * np.sin(q1) + robot.a2 * np.sin(q12)
    T[:, 2, 3] = -d3
    T[:, 3, 3] = 1.0
    return T[0] if single else T


def tool_pose(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Tool pose ``(x, y, z, yaw)`` for joint configuration(s) ``q``; yaw wrapped to [-pi, pi)."""
    Q, single = as_joint_array("q", q)
    q1, q2, d3, q4 = Q.T
    q12 = q1 + q2
    out = np.column_stack([
        robot.a1 * np.cos(q1) + robot.a2 * np.cos(q12),
        robot.a1 * np.sin(q1) + robot.a2 * np.sin(q12),
        -d3,
        wrap_angle(q12 + q4),
    ])
    return out[0] if single else out


def _pose_to_xyzyaw(pose: np.ndarray) -> tuple[np.ndarray, bool]:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape[-2:] == (4, 4):
        single = p.ndim == 2
        P = p.reshape(-1, 4, 4)
        if not np.all(np.isfinite(P)):
            raise ValueError("pose contains NaN or inf")
        R = P[:, :3, :3]
        # A SCARA tool can only rotate about z: reject any tilt.
        tilt = np.abs(R[:, 2, :]).sum(axis=1) - 1.0 + np.abs(R[:, :2, 2]).sum(axis=1)
        if np.any(np.abs(tilt) > 1e-6):
            raise UnreachableError(
                "pose orientation is not a pure rotation about z; a SCARA tool cannot tilt"
            )
        yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        return np.column_stack([P[:, 0, 3], P[:, 1, 3], P[:, 2, 3], yaw]), single
    X, single = as_joint_array("pose", p)
    return X, single


def ik(robot: Robot, pose: np.ndarray, *, elbow: str = "right", check_limits: bool = True) -> np.ndarray:
    """Analytic inverse kinematics (both elbow branches), derived in docs/model.md.

    With ``r^2 = x^2 + y^2``::

        c2 = (r^2 - a1^2 - a2^2) / (2 a1 a2)         (thesis eq. 2.10)
        q2 = +atan2(sqrt(1 - c2^2), c2)  (elbow="right")  or  -...  (elbow="left")
        q1 = atan2(y (a1 + a2 c2) - x a2 s2,  x (a1 + a2 c2) + y a2 s2)   (eq. 2.9, corrected)
        d3 = -z                                       (eq. 2.11)
        q4 = yaw - q1 - q2, wrapped to [-pi, pi)      (eq. 2.12, corrected)

    Parameters
    ----------
    pose : array_like
        ``(x, y, z, yaw)`` with shape (4,) or (n, 4), or homogeneous transform(s) (4, 4) / (n, 4, 4).
    elbow : {"right", "left"}
        Branch: "right" gives ``q2 >= 0``, "left" gives ``q2 <= 0``.
    check_limits : bool
        Raise :class:`JointLimitError` if the solution is outside the joint limits.

    Raises
    ------
    UnreachableError
        If a target lies outside the annulus ``|a1 - a2| <= r <= a1 + a2`` or the pose tilts.
    JointLimitError
        If ``check_limits`` and the solution violates a joint limit.
    """
    if elbow not in ("right", "left"):
        raise ValueError(f"elbow must be 'right' or 'left', got {elbow!r}")
    X, single = _pose_to_xyzyaw(pose)
    x, y, z, yaw = X.T
    a1, a2 = robot.a1, robot.a2
    r2 = x * x + y * y
    c2 = (r2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    tol = 1e-12
    bad = np.flatnonzero((c2 > 1.0 + tol) | (c2 < -1.0 - tol))
    if bad.size:
        i = int(bad[0])
        raise UnreachableError(
            f"target {'' if single else f'#{i} '}(x={x[i]:.6g}, y={y[i]:.6g}) m is at radius "
            f"{np.sqrt(r2[i]):.6g} m, outside the reachable annulus "
            f"[{abs(a1 - a2):.6g}, {a1 + a2:.6g}] m"
        )
    c2 = np.clip(c2, -1.0, 1.0)
    s2 = np.sqrt(1.0 - c2 * c2)
    if elbow == "left":
        s2 = -s2
    q2 = np.arctan2(s2, c2)
    k1 = a1 + a2 * c2
    k2 = a2 * s2
    q1 = np.arctan2(y * k1 - x * k2, x * k1 + y * k2)
    d3 = -z
    q4 = wrap_angle(yaw - q1 - q2)
    Q = np.column_stack([q1, q2, d3, q4])
    if check_limits:
        check_joint_limits(robot, Q, what="inverse-kinematics solution")
    return Q[0] if single else Q


def check_joint_limits(robot: Robot, q: np.ndarray, *, what: str = "q", tol: float = 1e-9) -> None:
    """Raise :class:`JointLimitError` naming the first joint of ``q`` outside the limits."""
    Q = np.atleast_2d(q)
    lo, hi = robot.limits
    bad = (Q < lo - tol) | (Q > hi + tol)
    if np.any(bad):
        row, j = map(int, np.argwhere(bad)[0])
        where = f" (row {row})" if Q.shape[0] > 1 else ""
        raise JointLimitError(
            f"{what}{where}: {JOINT_NAMES[j]} = {Q[row, j]:.6g} is outside its limits "
            f"[{lo[j]:.6g}, {hi[j]:.6g}]"
        )


def jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Geometric Jacobian of the tool frame origin in the base frame.

    Returns shape (6, 4) or (n, 6, 4); rows ``(vx, vy, vz, wx, wy, wz)`` so that
    ``[v; w] = J(q) qd``. Columns: joints 1, 2, 4 rotate about +z; joint 3 moves along -z.
    """
    Q, single = as_joint_array("q", q)
    q1, q2 = Q[:, 0], Q[:, 1]
    q12 = q1 + q2
    a1, a2 = robot.a1, robot.a2
    x = a1 * np.cos(q1) + a2 * np.cos(q12)
    y = a1 * np.sin(q1) + a2 * np.sin(q12)
    J = np.zeros((Q.shape[0], 6, 4))
    J[:, 0, 0] = -y
    J[:, 1, 0] = x
    J[:, 0, 1] = -a2 * np.sin(q12)
    J[:, 1, 1] = a2 * np.cos(q12)
    J[:, 2, 2] = -1.0
    J[:, 5, 0] = 1.0
    J[:, 5, 1] = 1.0
    J[:, 5, 3] = 1.0
    return J[0] if single else J


def task_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Jacobian of the task coordinates ``(x, y, z, yaw)``: rows 0-2 and 5 of :func:`jacobian`.

    Square (4, 4); singular exactly when ``sin(q2) = 0`` (arm stretched or folded).
    """
    J = jacobian(robot, q)
    return J[..., [0, 1, 2, 5], :]
