"""Kinematics against the thesis's printed Appendix B, round trips, and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_q
from scara_control.model.kinematics import (
    JointLimitError,
    UnreachableError,
    fk,
    ik,
    jacobian,
    task_jacobian,
    tool_pose,
)
from scara_control.model.params import Robot


def appendix_b_T(a1, a2, q):
    """0T4 exactly as printed in the thesis, Appendix B (entries Ax..Pz)."""
    q1, q2, d3, q4 = q
    c1, s1, c2, s2, c4, s4 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2), np.cos(q4), np.sin(q4)
    Ax = c4 * (c1 * c2 - s1 * s2) - s4 * (c1 * s2 + s1 * c2)
    Ay = c4 * (c2 * s1 + c1 * s2) - s4 * (s1 * s2 - c1 * c2)
    Bx = s4 * (s1 * s2 - c1 * c2) - c4 * (c1 * s2 + s1 * c2)
    By = -s4 * (c2 * s1 + c1 * s2) + c4 * (-s1 * s2 + c1 * c2)
    Px = a2 * (c1 * c2 - s1 * s2) + a1 * c1
    Py = a2 * (c2 * s1 + c1 * s2) + a1 * s1
    Pz = -d3
    return np.array([[Ax, Bx, 0, Px], [Ay, By, 0, Py], [0, 0, 1, Pz], [0, 0, 0, 1]])


def test_fk_equals_appendix_b(thesis_robot, rng):
    Q = random_q(thesis_robot, rng, 200)
    T = fk(thesis_robot, Q)
    for qi, Ti in zip(Q, T, strict=True):
        np.testing.assert_allclose(Ti, appendix_b_T(0.5, 0.4, qi), atol=1e-14)


def test_fk_single_and_hand_values(thesis_robot):
    # q = (pi/2, -pi/2, 0.1, 0): link 1 along +y to (0, 0.5), link 2 back along +x to (0.4, 0.5).
    T = thesis_robot.fk([np.pi / 2, -np.pi / 2, 0.1, 0.0])
    np.testing.assert_allclose(T[:3, 3], [0.4, 0.5, -0.1], atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-15)


def test_fk_matches_chain_of_dh_transforms(odd_robot, rng):
    """Product of the four modified-DH link transforms (eq. 2.1) with the quill pointing down."""

    def link(a, theta, d):
        c, s = np.cos(theta), np.sin(theta)
        return np.array([[c, -s, 0, a], [s, c, 0, 0], [0, 0, 1, d], [0, 0, 0, 1]])

    for q in random_q(odd_robot, rng, 50):
        T = link(0, q[0], 0) @ link(odd_robot.a1, q[1], 0) @ link(odd_robot.a2, 0, -q[2]) @ link(0, q[3], 0)
        np.testing.assert_allclose(fk(odd_robot, q), T, atol=1e-14)


@pytest.mark.parametrize("elbow", ["right", "left"])
def test_ik_round_trip_both_branches(thesis_robot, rng, elbow):
    Q = random_q(thesis_robot, rng, 1500)
    Q[:, 1] = np.abs(Q[:, 1]) if elbow == "right" else -np.abs(Q[:, 1])
    Q = Q[thesis_robot.within_limits(Q)]
    assert Q.shape[0] >= 1000
    back = ik(thesis_robot, tool_pose(thesis_robot, Q), elbow=elbow)
    # Near the singular q2 = 0 the map is ill-conditioned; acos loses ~sqrt(eps).
    err = np.abs(back - Q)
    well = np.abs(np.sin(Q[:, 1])) > 1e-3
    assert err[well].max() < 1e-9
    assert err.max() < 1e-6
    # And through the 4x4 transform input.
    back_T = ik(thesis_robot, fk(thesis_robot, Q), elbow=elbow)
    np.testing.assert_allclose(back_T[well], Q[well], atol=1e-9)


def test_ik_branches_differ_and_both_reach(thesis_robot):
    pose = np.array([0.6, 0.3, -0.1, 0.2])
    qr = ik(thesis_robot, pose, elbow="right")
    ql = ik(thesis_robot, pose, elbow="left")
    assert qr[1] > 0 > ql[1]
    np.testing.assert_allclose(tool_pose(thesis_robot, qr), pose, atol=1e-12)
    np.testing.assert_allclose(tool_pose(thesis_robot, ql), pose, atol=1e-12)


def test_ik_unreachable_and_limits(thesis_robot):
    with pytest.raises(UnreachableError, match=r"radius 1\.2 m, outside the reachable annulus \[0\.1, 0\.9\]"):
        ik(thesis_robot, [1.2, 0.0, 0.0, 0.0])
    with pytest.raises(UnreachableError, match="outside the reachable annulus"):
        ik(thesis_robot, [0.05, 0.0, 0.0, 0.0])
    with pytest.raises(JointLimitError, match=r"d3 = -0\.1 is outside its limits"):
        ik(thesis_robot, [0.6, 0.2, 0.1, 0.0])  # z = +0.1 means d3 = -0.1 (above the top stop)
    with pytest.raises(UnreachableError, match="cannot tilt"):
        T = np.eye(4)
        T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
        T[0, 3] = 0.6
        ik(thesis_robot, T)
    with pytest.raises(ValueError, match="elbow must be"):
        ik(thesis_robot, [0.6, 0.2, -0.1, 0.0], elbow="up")
    with pytest.raises(ValueError, match=r"pose must have shape"):
        ik(thesis_robot, [0.6, 0.2])
    # check_limits=False returns the raw solution.
    q = ik(thesis_robot, [0.6, 0.2, 0.1, 0.0], check_limits=False)
    assert q[2] == pytest.approx(-0.1)


def test_jacobian_against_finite_differences(odd_robot, rng):
    h = 1e-6
    for q in random_q(odd_robot, rng, 100):
        J = jacobian(odd_robot, q)
        for j in range(4):
            dq = np.zeros(4)
            dq[j] = h
            Tp, Tm = fk(odd_robot, q + dq), fk(odd_robot, q - dq)
            dp = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            # Angular velocity from dR R^T (skew part).
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ fk(odd_robot, q)[:3, :3].T
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            np.testing.assert_allclose(J[:3, j], dp, atol=1e-8)
            np.testing.assert_allclose(J[3:, j], w, atol=1e-8)


def test_task_jacobian_is_singular_when_stretched(thesis_robot):
    assert abs(np.linalg.det(task_jacobian(thesis_robot, [0.3, 0.0, 0.1, 0.0]))) < 1e-15
    # Expanding along the q4 column (only the yaw entry, 1), then the z row (-1): the (x, y)
    # block [[-y, -a2 s12], [x, a2 c12]] has det a2 (x s12 - y c12) = a1 a2 s2, so det = -a1 a2 s2.
    det = np.linalg.det(task_jacobian(thesis_robot, [0.3, 0.7, 0.1, 0.0]))
    assert det == pytest.approx(-0.5 * 0.4 * np.sin(0.7), rel=1e-12)


def test_batched_shapes(thesis_robot, rng):
    Q = random_q(thesis_robot, rng, 7)
    assert fk(thesis_robot, Q).shape == (7, 4, 4)
    assert jacobian(thesis_robot, Q).shape == (7, 6, 4)
    assert ik(thesis_robot, tool_pose(thesis_robot, Q), check_limits=False).shape == (7, 4)
    with pytest.raises(ValueError, match="q contains NaN"):
        fk(thesis_robot, [np.nan, 0, 0, 0])


def test_default_robot_differs_only_in_gravity():
    assert Robot().replace(g=10.0, name="thesis") == Robot.thesis()
