"""Reference trajectories: boundary conditions, hand-derived values, finite differences, IK round trips."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from scara_control.model.kinematics import (
    JointLimitError,
    UnreachableError,
    ik,
    task_jacobian,
    tool_pose,
    wrap_angle,
)
from scara_control.model.params import Robot
from scara_control.trajectory import (
    SINGULARITY_MARGIN,
    CartesianCircle,
    CartesianLine,
    Constant,
    JointSpaceTrajectory,
    LinearRamp,
    Quintic,
    Sinusoid,
    SmoothRamp,
    ViaPoints,
    task_jacobian_dot,
)

H = 1e-5  # finite-difference step, s


# ---------------------------------------------------------------------------------------- helpers
def smooth_times(corners, lo=-0.5, hi=5.5, n=400, seed=7):
    """Random times in [lo, hi], none within 3 H of a corner (where the jerk jumps)."""
    t = np.sort(np.random.default_rng(seed).uniform(lo, hi, n))
    for c in corners:
        t = t[np.abs(t - c) > 3 * H]
    return t


def is_continuous_at(prof, tj):
    """Per (p, pd, pdd): is the jump across ``tj`` O(eps)? (A true jump would not shrink with eps.)"""
    def jump(eps):
        return np.array([abs(r[0] - l[0]) for l, r in zip(prof([tj - eps]), prof([tj + eps]), strict=True)])

    return jump(1e-8) <= 0.02 * jump(1e-6) + 1e-13


def assert_fd_consistent(evaluate, t, rtol=1e-8):
    """Analytic first and second derivatives equal central differences of the lower ones."""
    p, pd, pdd = evaluate(t)
    pp, pdp, _ = evaluate(t + H)
    pm, pdm, _ = evaluate(t - H)
    scale_v = max(1.0, float(np.max(np.abs(pd))))
    scale_a = max(1.0, float(np.max(np.abs(pdd))))
    np.testing.assert_allclose(pd, (pp - pm) / (2 * H), rtol=0, atol=rtol * scale_v)
    np.testing.assert_allclose(pdd, (pdp - pdm) / (2 * H), rtol=0, atol=rtol * scale_a)


# Profiles with the times at which their jerk (or velocity) is discontinuous.
PROFILES = {
    "quintic": (Quintic(0.2, 1.4, 0.5, 2.5), [0.5, 2.5]),
    "quintic-down": (Quintic(1.0, -0.5, -1.0, 0.3), [-1.0, 0.3]),
    "sinusoid": (Sinusoid(0.4, 0.7, phase=0.3, offset=0.1), []),
    "linear-ramp": (LinearRamp(0.1, 0.05, 1.0, 3.0), [1.0, 3.0]),
    "linear-ramp-endless": (LinearRamp(-0.2, 0.3), [0.0]),
    "smooth-ramp": (SmoothRamp(0.0, 0.3, 0.5, 4.0, 0.8), [0.5, 1.3, 3.2, 4.0]),
    "smooth-ramp-no-cruise": (SmoothRamp(0.2, -0.1, 0.0, 2.0, 1.0), [0.0, 1.0, 2.0]),
    "via-auto": (ViaPoints((0.0, 1.0, 2.5, 4.0), (0.0, 0.8, 0.3, 1.0)), [0.0, 1.0, 2.5, 4.0]),
    "via-given": (ViaPoints((0.5, 1.5, 3.0), (0.1, 0.9, -0.4), velocities=(0.0, -0.3, 0.0)), [0.5, 1.5, 3.0]),
    "constant": (Constant(0.7), []),
}


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.thesis()


# ---------------------------------------------------------------------------------------- quintic
def test_quintic_end_points_and_rest():
    # robotics-toolbox test_quintic style: end values, zero boundary velocity and acceleration.
    prof = Quintic(0.3, -1.2, 1.0, 3.5)
    p, pd, pdd = prof([1.0, 3.5])
    np.testing.assert_allclose(p, [0.3, -1.2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pd, [0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pdd, [0.0, 0.0], rtol=0, atol=1e-15)
    # Holds outside [t0, tf]; symmetric, so the midpoint is the mean.
    p, pd, pdd = prof([-5.0, 0.99, 3.51, 100.0])
    np.testing.assert_array_equal(p, [0.3, 0.3, -1.2, -1.2])
    np.testing.assert_array_equal(pd, 0.0)
    np.testing.assert_array_equal(pdd, 0.0)
    assert prof(2.25).p[0] == pytest.approx(-0.45, abs=1e-15)
    assert prof.duration == 3.5


def test_quintic_peak_velocity_is_15_8_of_mean():
    # Hand derivation: s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, so s'(tau) = 30 tau^2 (1 - tau)^2,
    # whose maximum on [0, 1] is where s''(tau) = 60 tau (1 - tau)(1 - 2 tau) = 0 inside, tau = 1/2:
    # s'(1/2) = 30 / 16 = 15/8. With pd = (pf - p0) s'(tau) / T, the peak is 15/8 (pf - p0) / T.
    p0, pf, t0, tf = 0.25, 1.75, 0.5, 2.5
    prof = Quintic(p0, pf, t0, tf)
    expected = 15.0 / 8.0 * (pf - p0) / (tf - t0)
    assert prof(0.5 * (t0 + tf)).pd[0] == pytest.approx(expected, rel=1e-15)
    assert prof(0.5 * (t0 + tf)).pdd[0] == pytest.approx(0.0, abs=1e-15)
    t = np.linspace(t0, tf, 10001)
    assert np.max(prof(t).pd) == pytest.approx(expected, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    p0=st.floats(-3, 3),
    pf=st.floats(-3, 3),
    t0=st.floats(-5, 5),
    T=st.floats(0.05, 20),
)
def test_quintic_boundary_property(p0, pf, t0, T):
    prof = Quintic(p0, pf, t0, t0 + T)
    p, pd, pdd = prof([t0, t0 + T])
    scale = 1 + abs(pf - p0)
    assert abs(p[0] - p0) <= 1e-14 * scale and abs(p[1] - pf) <= 1e-12 * scale
    np.testing.assert_allclose(pd, 0.0, atol=1e-12 * scale / T)
    np.testing.assert_allclose(pdd, 0.0, atol=1e-12 * scale / T**2)


# ---------------------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("name", list(PROFILES))
def test_profile_derivatives_match_finite_differences(name):
    prof, corners = PROFILES[name]
    assert_fd_consistent(lambda t: prof(t), smooth_times(corners))


def test_sinusoid_hand_values():
    # p = 0.1 + 0.4 sin(2 pi 0.5 t + pi/2) = 0.1 + 0.4 cos(pi t): at t = 1: p = -0.3, pd = 0, pdd = 0.4 pi^2.
    p, pd, pdd = Sinusoid(0.4, 0.5, phase=math.pi / 2, offset=0.1)(1.0)
    assert p[0] == pytest.approx(-0.3, abs=1e-15)
    assert pd[0] == pytest.approx(0.0, abs=1e-15)
    assert pdd[0] == pytest.approx(0.4 * math.pi**2, rel=1e-14)
    assert Sinusoid(1.0, 1.0).duration == math.inf


def test_linear_ramp_values_and_corner_convention():
    ramp = LinearRamp(0.1, 0.05, t0=1.0, t1=3.0)
    p, pd, pdd = ramp([0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(p, [0.1, 0.1, 0.15, 0.2, 0.2], rtol=0, atol=1e-16)
    np.testing.assert_array_equal(pd, [0.0, 0.05, 0.05, 0.0, 0.0])  # rate on [t0, t1)
    np.testing.assert_array_equal(pdd, 0.0)  # the corner impulses are not represented
    assert ramp.duration == 3.0
    assert LinearRamp(0.0, 1.0).duration == math.inf


# ---------------------------------------------------------------------------------------- smooth ramp
def test_smooth_ramp_is_c2_reaches_pf_and_cruises_at_the_slope():
    p0, pf, t0, tf, b = 0.05, 0.35, 0.5, 4.0, 0.8
    ramp = SmoothRamp(p0, pf, t0, tf, b)
    v = (pf - p0) / (tf - t0 - b)  # hand: displacement v b/2 + v (T - 2b) + v b/2 = v (T - b)
    assert ramp.slope == pytest.approx(v, rel=1e-15)
    for tj in (t0, t0 + b, tf - b, tf):
        assert is_continuous_at(ramp, tj).all(), f"discontinuity at t = {tj}"
    # The check does detect a corner: the unblended ramp's velocity jumps.
    assert is_continuous_at(LinearRamp(p0, v, t0, tf), t0).tolist() == [True, False, True]
    # Reaches pf at rest and stays there; starts at rest at p0.
    p, pd, pdd = ramp([t0, tf, tf + 10.0])
    np.testing.assert_allclose(p, [p0, pf, pf], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pd, 0.0, atol=1e-15)
    np.testing.assert_allclose(pdd, 0.0, atol=1e-15)
    # Middle: exactly the ramp's slope, zero acceleration, and on the unblended LinearRamp whose
    # corners are at t0 + b/2 and tf - b/2 (an independent description of the cruise line).
    t_mid = np.linspace(t0 + b, tf - b, 50)
    p, pd, pdd = ramp(t_mid)
    np.testing.assert_allclose(pd, v, rtol=1e-15)
    np.testing.assert_array_equal(pdd, 0.0)
    line = LinearRamp(p0, v, t0 + b / 2, tf - b / 2)
    np.testing.assert_allclose(p, line(t_mid).p, rtol=0, atol=1e-15)
    # Velocity never exceeds the cruise slope, acceleration peak 1.5 v / b (hand: 6 v tau(1-tau)/b at 1/2).
    t = np.linspace(t0, tf, 20001)
    assert np.max(ramp(t).pd) <= v * (1 + 1e-15)
    assert np.max(ramp(t).pdd) == pytest.approx(1.5 * v / b, rel=1e-6)


# ---------------------------------------------------------------------------------------- via points
def test_via_points_pass_through_every_point_at_rest_at_the_ends():
    times = (0.0, 1.0, 2.5, 4.0, 5.0)
    positions = (0.0, 0.8, 0.3, 1.0, 1.2)
    via = ViaPoints(times, positions)
    p, pd, pdd = via(np.array(times))
    np.testing.assert_array_equal(p, positions)
    assert pd[0] == 0.0 and pd[-1] == 0.0 and pdd[0] == 0.0 and pdd[-1] == 0.0
    np.testing.assert_allclose(pdd, 0.0, atol=1e-12)  # every via point has zero acceleration
    # Craig's heuristic: slope signs (+, -, +, +): rest at 0.8 and 0.3, mean slope at 1.0.
    np.testing.assert_allclose(via.via_velocities, [0.0, 0.0, 0.0, 0.5 * (0.7 / 1.5 + 0.2 / 1.0), 0.0])
    np.testing.assert_allclose(pd, via.via_velocities, atol=1e-14)
    # C2 across the interior via points.
    for tk in times:
        assert is_continuous_at(via, tk).all(), f"discontinuity at t = {tk}"
    # Holds outside.
    p, pd, pdd = via([-1.0, 7.0])
    np.testing.assert_array_equal(p, [0.0, 1.2])
    np.testing.assert_array_equal(pd, 0.0)
    assert via.duration == 5.0


def test_via_points_given_velocities_and_two_points_equal_quintic():
    via = ViaPoints((0.5, 1.5, 3.0), (0.1, 0.9, -0.4), velocities=(0.0, -0.3, 0.0))
    assert via(1.5).pd[0] == pytest.approx(-0.3, abs=1e-14)
    # Two via points at rest: the Hermite segment is the rest-to-rest quintic (independent formula).
    t = np.linspace(-1.0, 4.0, 301)
    a, b = ViaPoints([0.5, 3.0], [0.2, -0.7])(t), Quintic(0.2, -0.7, 0.5, 3.0)(t)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------------------- joint space
def thesis_like_reference() -> JointSpaceTrajectory:
    return JointSpaceTrajectory([
        Quintic(0.0, 1.0, 0.0, 2.0),
        Sinusoid(0.3, 0.5, phase=0.2),
        SmoothRamp(0.0, 0.2, 0.5, 4.0, 0.6),
        ViaPoints((0.0, 1.0, 3.0), (0.0, -0.5, 0.4)),
    ])


def test_joint_space_trajectory_shapes_columns_and_derivatives():
    ref = thesis_like_reference()
    one = ref(1.3)
    assert all(a.shape == (4,) for a in one)
    many = ref.evaluate(np.linspace(0, 3, 7))
    assert all(a.shape == (7, 4) for a in many)
    assert ref([]).q.shape == (0, 4)
    np.testing.assert_array_equal(one.q[2], SmoothRamp(0.0, 0.2, 0.5, 4.0, 0.6)(1.3).p[0])
    assert ref.duration == math.inf
    assert JointSpaceTrajectory([Quintic(0, 1, 0, 2), Constant(0), Constant(0), Constant(0)]).duration == 2.0
    corners = [0.0, 2.0, 0.5, 1.1, 3.4, 4.0, 1.0, 3.0]
    assert_fd_consistent(lambda t: ref(t), smooth_times(corners))
    assert Quintic(0, 1, 0, 2)(0.5).p.shape == (1,)  # profiles always return 1-D arrays


# ---------------------------------------------------------------------------------------- cartesian
def check_cartesian(robot, traj, t):
    """fk(q) is the path; J qd is the path velocity; J qdd + Jdot qd is the path acceleration."""
    q, qd, qdd = traj(t)
    x, xd, xdd = traj.task(t)
    pose = tool_pose(robot, q)
    np.testing.assert_allclose(pose[:, :3], x[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(pose[:, 3] - x[:, 3]), 0.0, atol=1e-12)
    J = task_jacobian(robot, q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, qd), xd, rtol=0, atol=1e-12)
    acc = np.einsum("nij,nj->ni", J, qdd) + np.einsum("nij,nj->ni", task_jacobian_dot(robot, q, qd), qd)
    np.testing.assert_allclose(acc, xdd, rtol=0, atol=1e-11)
    assert np.all(robot.within_limits(q, tol=1e-9))


def test_task_jacobian_dot_matches_finite_difference(robot):
    rng = np.random.default_rng(3)
    q = rng.uniform(-2, 2, (20, 4))
    qd = rng.uniform(-1, 1, (20, 4))
    fd = (task_jacobian(robot, q + H * qd) - task_jacobian(robot, q - H * qd)) / (2 * H)
    np.testing.assert_allclose(task_jacobian_dot(robot, q, qd), fd, rtol=0, atol=1e-9)
    assert task_jacobian_dot(robot, q[0], qd[0]).shape == (4, 4)


@pytest.mark.parametrize("elbow", ["right", "left"])
def test_cartesian_line_follows_the_line(robot, elbow):
    start, end = (0.5, 0.3, -0.1, 0.0), (0.2, 0.6, -0.25, 0.6)
    if elbow == "left":
        start, end = (0.6, -0.2, -0.1, 0.0), (0.3, 0.5, -0.2, 0.4)
    line = CartesianLine(robot, start, end, 0.5, 2.5, elbow=elbow)
    t = np.linspace(0.0, 3.0, 301)
    check_cartesian(robot, line, t)
    x = line.task(t).x
    # On the segment: x - start is parallel to end - start, with the rest-to-rest quintic fraction.
    d = np.subtract(end, start)
    s = Quintic(0.0, 1.0, 0.5, 2.5)(t).p
    np.testing.assert_allclose(x, np.asarray(start) + s[:, None] * d, rtol=0, atol=1e-15)
    q = line(t).q
    assert np.all(q[:, 1] > 0) if elbow == "right" else np.all(q[:, 1] < 0)
    np.testing.assert_allclose(line(0.5).qd, 0.0, atol=1e-15)
    np.testing.assert_allclose(line(2.5).qd, 0.0, atol=1e-15)
    assert_fd_consistent(lambda tt: line(tt), smooth_times([0.5, 2.5], 0.0, 3.0, 200), rtol=1e-7)
    assert line.duration == 2.5


def test_cartesian_circle_follows_the_circle(robot):
    circle = CartesianCircle(robot, (0.45, 0.25), 0.15, -0.12, 0.3, period=2.0, t0=0.5, turns=1.5)
    assert circle.blend == 0.5 and circle.duration == pytest.approx(0.5 + 3.0 + 0.5)
    t = np.linspace(0.0, 4.5, 451)
    check_cartesian(robot, circle, t)
    x, xd, _ = circle.task(t)
    np.testing.assert_allclose(np.hypot(x[:, 0] - 0.45, x[:, 1] - 0.25), 0.15, rtol=1e-14)
    # At rest at start and end; constant speed 2 pi R / period between the blends.
    np.testing.assert_allclose(circle(0.5).qd, 0.0, atol=1e-15)
    np.testing.assert_allclose(circle(circle.duration).qd, 0.0, atol=1e-15)
    cruise = np.linspace(1.0, 3.5, 50)
    speed = np.hypot(*circle.task(cruise).xd[:, :2].T)
    np.testing.assert_allclose(speed, circle.speed, rtol=1e-13)
    assert circle.speed == pytest.approx(2 * math.pi * 0.15 / 2.0)
    # 1.5 turns from angle 0: ends diametrically opposite the start.
    np.testing.assert_allclose(circle.task(10.0).x[:2], [0.30, 0.25], atol=1e-14)
    corners = [0.5, 1.0, 3.5, 4.0]
    assert_fd_consistent(lambda tt: circle(tt), smooth_times(corners, 0.0, 4.5, 200), rtol=1e-7)


def test_cartesian_circle_constant_speed_and_clockwise(robot):
    circle = CartesianCircle(robot, (0.5, 0.1), 0.1, -0.1, 0.0, period=1.0, turns=-1.0, blend=0.0,
                             start_angle=math.pi / 2)
    x, xd, _ = circle.task(np.linspace(0.0, 0.999, 40))
    np.testing.assert_allclose(np.hypot(xd[:, 0], xd[:, 1]), circle.speed, rtol=1e-13)
    ang_mom = (x[:, 0] - 0.5) * xd[:, 1] - (x[:, 1] - 0.1) * xd[:, 0]
    assert np.all(ang_mom < 0)
    check_cartesian(robot, circle, np.linspace(0.01, 0.99, 50))


def _named_time(message: str) -> float:
    match = re.search(r"t = ([-+0-9.eE]+) s", message)
    assert match, message
    return float(match.group(1))


def test_unreachable_circle_names_the_time(robot):
    # Centre (0.6, 0), radius 0.35, starting at angle pi (point (0.25, 0), reachable): the circle
    # leaves the workspace (r > a1 + a2 = 0.9) when cos(phi) = (0.81 - 0.36 - 0.1225) / (2 0.6 0.35).
    kwargs = dict(center_xy=(0.6, 0.0), radius=0.35, z=-0.1, yaw=0.0, period=2.0)
    with pytest.raises(UnreachableError, match="CartesianCircle: unreachable at t = ") as info:
        CartesianCircle(robot, **kwargs, start_angle=math.pi)
    psi = SmoothRamp(0.0, 2 * math.pi, 0.0, 2.5, 0.5)
    t_exit = brentq(lambda t: math.hypot(0.6 + 0.35 * math.cos(math.pi + psi(t).p[0]),
                                         0.35 * math.sin(math.pi + psi(t).p[0])) - 0.9, 0.0, 1.25)
    assert _named_time(str(info.value)) == pytest.approx(t_exit, abs=2 * 2.5 / 2000)
    with pytest.raises(UnreachableError, match="radius"):
        CartesianCircle(robot, (0.5, 0.0), 0.6, -0.1, 0.0, 2.0)


def test_line_through_joint_limit_names_time_and_joint(robot):
    # z from -0.1 to -0.5: d3 = -z passes its limit 0.4 where the quintic fraction s = 0.75.
    with pytest.raises(JointLimitError, match=r"d3 = 0\.4.* outside \[0, 0\.4\] m") as info:
        CartesianLine(robot, (0.5, 0.3, -0.1, 0.0), (0.5, 0.3, -0.5, 0.0), 0.0, 2.0)
    s = Quintic(0.0, 1.0, 0.0, 2.0)
    t_cross = brentq(lambda t: s(t).p[0] - 0.75, 0.0, 2.0)
    assert _named_time(str(info.value)) == pytest.approx(t_cross, abs=2 * 2.0 / 2000)


def test_wrist_crossing_pi_is_a_limit_error_not_a_jump(robot):
    # At a fixed point, turning the yaw takes q4 = yaw - q1 - q2 from 2.5 to 3.5 rad: past the
    # default limit pi. The principal IK value would wrap to -2.78 (in limits, but a 2 pi jump).
    q12 = float(np.sum(ik(robot, (0.5, 0.3, -0.1, 0.0))[:2]))
    start, end = (0.5, 0.3, -0.1, q12 + 2.5), (0.5, 0.3, -0.1, q12 + 3.5)
    with pytest.raises(JointLimitError, match="q4"):
        CartesianLine(robot, start, end, 0.0, 1.0)
    # With q4 in [0, 2 pi] the same line is fine, and q4 is continuous through pi.
    wide = robot.replace(q_min=(-2.5, -2.5, 0.0, 0.0), q_max=(2.5, 2.5, 0.4, 2 * math.pi))
    line = CartesianLine(wide, start, end, 0.0, 1.0)
    q4 = line(np.linspace(0.0, 1.0, 101)).q[:, 3]
    assert np.all(np.diff(q4) >= 0) and q4[0] == pytest.approx(2.5) and q4[-1] == pytest.approx(3.5)
    check_cartesian(wide, line, np.linspace(0.0, 1.0, 101))


def test_path_through_singularity_is_rejected(robot):
    # Centre (0.6, 0), radius 0.3: the circle touches r = a1 + a2 (q2 = 0) at angle 0.
    with pytest.raises(ValueError, match="singular") as info:
        CartesianCircle(robot, (0.6, 0.0), 0.3, -0.1, 0.0, 2.0, start_angle=math.pi)
    assert not isinstance(info.value, UnreachableError)
    assert "t = " in str(info.value) and f"{SINGULARITY_MARGIN:g}" in str(info.value)


# ---------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("t", "match"),
    [(math.nan, "t must be finite"), ([0.0, math.inf], "index 1"), (np.zeros((2, 2)), "1-D"), ("x", "real")],
)
def test_bad_times_raise(robot, t, match):
    line = CartesianLine(robot, (0.5, 0.3, -0.1, 0.0), (0.4, 0.4, -0.1, 0.0), 0.0, 1.0)
    for obj in (thesis_like_reference(), line, Quintic(0, 1, 0, 1)):
        with pytest.raises(ValueError, match=match):
            obj(t)


def test_bad_parameters_raise(robot):
    cases = [
        (lambda: JointSpaceTrajectory([Constant(0)] * 3), "exactly 4"),
        (lambda: JointSpaceTrajectory([Constant(0), 1.0, Constant(0), Constant(0)]), r"profiles\[1\] \(q2\)"),
        (lambda: Quintic(0, 1, 2.0, 2.0), "tf"),
        (lambda: Quintic(0, math.nan, 0, 1), "pf"),
        (lambda: SmoothRamp(0, 1, 1.0, 0.5, 0.1), "tf"),
        (lambda: SmoothRamp(0, 1, 0.0, 1.0, 0.6), "blend"),
        (lambda: SmoothRamp(0, 1, 0.0, 1.0, 0.0), "blend"),
        (lambda: LinearRamp(0, 1, 2.0, 1.0), "t1"),
        (lambda: Sinusoid(1.0, 0.0), "frequency_hz"),
        (lambda: ViaPoints((0, 1, 1), (0, 1, 2)), "strictly increasing"),
        (lambda: ViaPoints((0, 1), (0, 1, 2)), "positions"),
        (lambda: ViaPoints((0, 1), (0, 1), velocities=(0.1, 0.0)), r"velocities\[0\]"),
        (lambda: ViaPoints((0, 1), (0, 1), velocities="cubic"), "velocities"),
        (lambda: CartesianLine(robot, (0.5, 0.3, -0.1, 0), (0.4, 0.4, -0.1, 0), 1.0, 1.0), "tf"),
        (lambda: CartesianLine(robot, (0.5, 0.3, -0.1), (0.4, 0.4, -0.1, 0), 0.0, 1.0), "start"),
        (lambda: CartesianLine(robot, (0.5, 0.3, -0.1, 0), (0.4, 0.4, -0.1, 0), 0.0, 1.0, elbow="up"), "elbow"),
        (lambda: CartesianCircle(robot, (0.5, 0.2), -0.1, -0.1, 0.0, 2.0), "radius"),
        (lambda: CartesianCircle(robot, (0.5, 0.2), 0.1, -0.1, 0.0, 2.0, turns=0.0), "turns"),
        (lambda: CartesianCircle(robot, (0.5, 0.2), 0.1, -0.1, 0.0, 2.0, turns=0.5, blend=1.5), "blend"),
    ]
    for make, match in cases:
        with pytest.raises(ValueError, match=match):
            make()


def test_trajectories_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Quintic(0, 1, 0, 1).tf = 3.0  # type: ignore[misc]
    ref = thesis_like_reference()
    with pytest.raises(dataclasses.FrozenInstanceError):
        ref.profiles = ()  # type: ignore[misc]
