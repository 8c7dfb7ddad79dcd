"""Dynamics: rigid-body model against a hand derivation and physics properties; the thesis model
against its published equations, with one test for each way it departs from rigid-body physics."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_q
from scara_control.model.dynamics import RigidBodyDynamics, ThesisDynamics, dynamics_model
from scara_control.model.params import Robot


def hand_rigid_body(r: Robot, q, qd):
    """Closed form derived by hand (docs/model.md, 'Rigid-body model'), independent of sympy."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m34 = r.m3 + r.m4
    h = r.a1 * (r.m2 * r.r2 + m34 * r.a2)
    I234 = r.I2 + r.I3 + r.I4
    m22 = I234 + r.m2 * r.r2**2 + m34 * r.a2**2
    M = np.zeros((4, 4))
    M[0, 0] = r.I1 + r.m1 * r.r1**2 + r.m2 * r.a1**2 + m34 * r.a1**2 + m22 + 2 * h * c2
    M[0, 1] = M[1, 0] = m22 + h * c2
    M[1, 1] = m22
    M[2, 2] = m34
    M[0, 3] = M[3, 0] = M[1, 3] = M[3, 1] = M[3, 3] = r.I4
    c = h * s2 * np.array([-(2 * qd[0] * qd[1] + qd[1] ** 2), qd[0] ** 2, 0, 0])
    G = np.array([0, 0, -m34 * r.g, 0])
    return M, c, G


def thesis_published(r: Robot, q, qd):
    """Appendix A1 transcribed once more, term by term, from the printed MATLAB."""
    a1, a2, m1, m2, m3, m4, I2, I3, I4 = r.a1, r.a2, r.m1, r.m2, r.m3, r.m4, r.I2, r.I3, r.I4
    q1, q2 = q[0], q[1]
    C1, S1, C12, S12 = np.cos(q1), np.sin(q1), np.cos(q1 + q2), np.sin(q1 + q2)
    m11 = (0.25 * m1 * a1**2 + m2 * a1**2 + m2 * a1 * a2 * (C1 * C12) + m2 * a1**2 + m2 * a1 * a2 * S1 * S12
           + 0.25 * m2 * a2**2 + I2 + m3 * a1**2 + 2 * m3 * a1 * a2 * (C1 * C12 + S1 * S12) + I3
           + m4 * (a1**2 + a2**2 + 2 * a1 * a2 * (C1 * C12 + S1 * S12)) + I4)
    m12 = (0.25 * m2 * a2**2 + 0.5 * m2 * a1 * a2 * (C1 * C12 + S1 * S12) + I2
           + m3 * (a2**2 + a1 * a2 * (C1 * C12 - S1 * S12)) + I3 + m4 * (a2**2 + a1 * a2 * (C1 * C12 - S1 * S12)) + I4)
    m22 = 0.25 * m2 * a2**2 + I2 + m3 * a2**2 + m4 * a2**2 + I4
    M = np.array([[m11, m12, 0, I4], [m12, m22, 0, I4], [0, 0, 0.25 * m3 + m4, 0], [I4, I4, 0, I4]])
    b112 = (m2 * a1 * a2 * (S1 * C12 - C1 * S12) + 2 * m3 * a1 * a2 * (S1 * C12 - S12 * C1)
            + 2 * m4 * a1 * a2 * (C12 * S1 - C1 * S12))
    b122 = (0.5 * m2 * a1 * a2 * (S1 * C12 - C1 * S12) - m3 * a1 * a2 * (S1 * C12 - C1 * S12)
            - m4 * a1 * a2 * (S1 * C12 - C1 * S12))
    b211 = -2 * m3 * a1 * a2 * S1 * C12 - 2 * m4 * a1 * a2 * S1 * C12 - m2 * a1 * a2 * (S1 * C12 - C1 * S12)
    N = np.array([b112 * qd[0] * qd[1] + b122 * qd[1] ** 2, b211 * qd[0] ** 2, 5 * (m3 + 2 * m4), 0])
    return M, N


@pytest.fixture(params=["thesis_robot", "odd_robot"])
def robot(request):
    return request.getfixturevalue(request.param)


def test_rigid_body_matches_hand_derivation(robot, rng):
    dyn = RigidBodyDynamics(robot)
    for q, qd in zip(random_q(robot, rng, 300), rng.normal(0, 2, (300, 4)), strict=True):
        M, c, G = hand_rigid_body(robot, q, qd)
        np.testing.assert_allclose(dyn.mass_matrix(q), M, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(dyn.coriolis(q, qd), c, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dyn.gravity(q), G, rtol=1e-14)


def test_thesis_model_is_appendix_a1(thesis_robot, rng):
    dyn = ThesisDynamics(thesis_robot)
    for q, qd in zip(random_q(thesis_robot, rng, 300), rng.normal(0, 2, (300, 4)), strict=True):
        M, N = thesis_published(thesis_robot, q, qd)
        np.testing.assert_allclose(dyn.mass_matrix(q), M, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(dyn.coriolis(q, qd) + dyn.gravity(q), N, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("cls", [RigidBodyDynamics, ThesisDynamics])
def test_batched_equals_single_and_forward_inverts_inverse(cls, odd_robot, rng):
    dyn = cls(odd_robot)
    Q = random_q(odd_robot, rng, 50)
    QD = rng.normal(0, 2, (50, 4))
    QDD = rng.normal(0, 5, (50, 4))
    tau = dyn.inverse(Q, QD, QDD)
    np.testing.assert_allclose(dyn.forward(Q, QD, tau), QDD, rtol=1e-10, atol=1e-10)
    for i in (0, 17, 49):
        np.testing.assert_array_equal(dyn.mass_matrix(Q[i]), dyn.mass_matrix(Q)[i])
        np.testing.assert_array_equal(dyn.inverse(Q[i], QD[i], QDD[i]), tau[i])
    # inverse against M qdd + C qd + G assembled from the parts
    M = dyn.mass_matrix(Q)
    np.testing.assert_allclose(
        tau, np.einsum("nij,nj->ni", M, QDD) + dyn.coriolis(Q, QD) + dyn.gravity(Q), rtol=1e-13, atol=1e-12
    )
    # forward against numpy's solver
    np.testing.assert_allclose(
        dyn.forward(Q, QD, tau), np.linalg.solve(M, (tau - dyn.coriolis(Q, QD) - dyn.gravity(Q))[..., None])[..., 0],
        rtol=1e-10, atol=1e-10,
    )


def test_input_validation(thesis_robot):
    dyn = RigidBodyDynamics(thesis_robot)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\) or \(n, 4\), got \(3,\)"):
        dyn.mass_matrix([0, 0, 0])
    with pytest.raises(ValueError, match="qd contains NaN"):
        dyn.coriolis(np.zeros(4), [0, np.nan, 0, 0])
    with pytest.raises(ValueError, match="tau has 2 rows but q has 3"):
        dyn.forward(np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="unknown dynamics model 'ideal'"):
        dynamics_model("ideal", thesis_robot)
    with pytest.raises(ValueError, match="robot must be a scara_control.Robot"):
        RigidBodyDynamics({"m1": 1})


# ----------------------------------------------------------------------------- physics properties
def test_mass_matrix_symmetric_positive_definite(robot, rng):
    M = RigidBodyDynamics(robot).mass_matrix(random_q(robot, rng, 2000))
    np.testing.assert_array_equal(M, np.transpose(M, (0, 2, 1)))
    assert np.linalg.eigvalsh(M).min() > 0


def test_mdot_minus_2c_is_skew_symmetric(robot, rng):
    dyn = RigidBodyDynamics(robot)
    h = 1e-6
    for q, qd in zip(random_q(robot, rng, 100), rng.normal(0, 2, (100, 4)), strict=True):
        Mdot = (dyn.mass_matrix(q + h * qd) - dyn.mass_matrix(q - h * qd)) / (2 * h)
        N = Mdot - 2 * dyn.coriolis_matrix(q, qd)
        np.testing.assert_allclose(N + N.T, 0, atol=1e-7)
        np.testing.assert_allclose(dyn.coriolis_matrix(q, qd) @ qd, dyn.coriolis(q, qd), atol=1e-12)


def _rk4_energy_drift(dyn, q0, qd0, dt=1e-4, t_final=2.0):
    x = np.concatenate([q0, qd0])
    tau = np.zeros(4)

    def f(x):
        return np.concatenate([x[4:], dyn.forward(x[:4], x[4:], tau)])

    def energy(x):
        return dyn.kinetic_energy(x[:4], x[4:]) + dyn.potential_energy(x[:4])

    e0 = energy(x)
    worst = 0.0
    for _ in range(int(round(t_final / dt))):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(energy(x) - e0) / e0)
    return worst


def test_energy_conserved_without_torque_and_gravity(odd_robot):
    dyn = RigidBodyDynamics(odd_robot.replace(g=0.0))
    drift = _rk4_energy_drift(dyn, np.array([0.2, 0.9, 0.1, -0.4]), np.array([1.5, -2.0, 0.3, 3.0]))
    assert drift < 1e-9


# ----------------------------------------------------------------------------- thesis departures
# Each test documents one way the published equations differ from rigid-body physics
# (docs/model.md, "Where the thesis model departs from physics").
def test_thesis_depends_on_base_angle_q1(thesis_robot):
    """A SCARA's dynamics are invariant to rotating the whole arm about the base axis."""
    th, rb = ThesisDynamics(thesis_robot), RigidBodyDynamics(thesis_robot)
    q_a = np.array([0.0, 0.8, 0.1, 0.3])
    q_b = np.array([1.1, 0.8, 0.1, 0.3])
    qd = np.array([1.0, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(rb.mass_matrix(q_a), rb.mass_matrix(q_b), atol=1e-14)
    np.testing.assert_allclose(rb.coriolis(q_a, qd), rb.coriolis(q_b, qd), atol=1e-14)
    assert abs(th.mass_matrix(q_a)[0, 1] - th.mass_matrix(q_b)[0, 1]) > 0.5
    assert abs(th.coriolis(q_a, qd)[1] - th.coriolis(q_b, qd)[1]) > 0.1


def test_thesis_m12_uses_cos_2q1_plus_q2(thesis_robot, rng):
    r = thesis_robot
    th = ThesisDynamics(r)
    for q in random_q(r, rng, 50):
        expect = (0.25 * r.m2 * r.a2**2 + 0.5 * r.m2 * r.a1 * r.a2 * np.cos(q[1]) + r.I2 + r.I3 + r.I4
                  + (r.m3 + r.m4) * (r.a2**2 + r.a1 * r.a2 * np.cos(2 * q[0] + q[1])))
        assert th.mass_matrix(q)[0, 1] == pytest.approx(expect, rel=1e-13)


def test_thesis_m33_is_quarter_m3_plus_m4(thesis_robot):
    M = ThesisDynamics(thesis_robot).mass_matrix(np.zeros(4))
    assert M[2, 2] == pytest.approx(0.25 * 3 + 3)  # A1 code; Appendix B prints 0.5 m3 + m4
    assert RigidBodyDynamics(thesis_robot).mass_matrix(np.zeros(4))[2, 2] == pytest.approx(6.0)


def test_thesis_ignores_I1_and_r(thesis_robot):
    q = np.array([0.3, 0.7, 0.1, 0.2])
    base = ThesisDynamics(thesis_robot).mass_matrix(q)
    other = ThesisDynamics(thesis_robot.replace(I1=5.0, r1=0.1, r2=0.3)).mass_matrix(q)
    np.testing.assert_array_equal(base, other)
    rb = RigidBodyDynamics(thesis_robot)
    assert RigidBodyDynamics(thesis_robot.replace(I1=5.0)).mass_matrix(q)[0, 0] - rb.mass_matrix(q)[0, 0] == (
        pytest.approx(5.0 - thesis_robot.I1)
    )


def test_thesis_m11_double_counts_m2_a1sq_and_drops_m3_a2sq(thesis_robot):
    """With q1 = 0 the q1-dependence vanishes and the difference in m11 is exactly
    (m2 a1^2 + 0.25 m2 a2^2 ... ) bookkeeping: thesis - physics = m2 a1^2 - m3 a2^2 - I1."""
    r = thesis_robot
    for q2 in (-1.2, 0.0, 0.4, 2.0):
        q = np.array([0.0, q2, 0.0, 0.0])
        th = ThesisDynamics(r).mass_matrix(q)[0, 0]
        rb = RigidBodyDynamics(r).mass_matrix(q)[0, 0]
        assert th - rb == pytest.approx(r.m2 * r.a1**2 - r.m3 * r.a2**2 - r.I1, rel=1e-12)


def test_thesis_m22_omits_I3(thesis_robot):
    q = np.array([0.0, 0.5, 0.0, 0.0])
    d22 = ThesisDynamics(thesis_robot).mass_matrix(q)[1, 1] - RigidBodyDynamics(thesis_robot).mass_matrix(q)[1, 1]
    assert d22 == pytest.approx(-thesis_robot.I3, rel=1e-12)


def test_thesis_gravity_sign_and_magnitude(thesis_robot):
    q = np.array([0.1, 0.2, 0.15, 0.0])
    assert ThesisDynamics(thesis_robot).gravity(q)[2] == pytest.approx(45.0)  # 5 (3 + 2*3)
    assert RigidBodyDynamics(thesis_robot).gravity(q)[2] == pytest.approx(-60.0)  # -(m3 + m4) g


def test_thesis_velocity_terms(thesis_robot):
    """b112 equals physics (for mid-link COMs); b122 flips the sign of the m3, m4 part; b211 uses
    m2 instead of m2/2 and replaces sin(q2) by -2 sin(q1) cos(q1 + q2) for the m3, m4 part."""
    r = thesis_robot
    th, rb = ThesisDynamics(r), RigidBodyDynamics(r)
    q = np.array([0.0, 0.9, 0.0, 0.0])  # q1 = 0 isolates the q2-dependence
    s2 = np.sin(0.9)
    only_12 = np.array([1.0, 1.0, 0, 0])
    only_22 = np.array([0.0, 1.0, 0, 0])
    only_11 = np.array([1.0, 0.0, 0, 0])
    # q1d q2d coefficient: rigid -2h s2 where h = a1 (m2 a2/2 + (m3+m4) a2)
    h = r.a1 * r.a2 * (0.5 * r.m2 + r.m3 + r.m4)
    c12_th = th.coriolis(q, only_12)[0] - th.coriolis(q, only_22)[0]
    assert c12_th == pytest.approx(-2 * h * s2, rel=1e-12)
    assert rb.coriolis(q, only_12)[0] - rb.coriolis(q, only_22)[0] == pytest.approx(-2 * h * s2, rel=1e-12)
    # q2d^2 coefficient: physics -h s2; thesis (-m2/2 + m3 + m4) a1 a2 s2
    assert rb.coriolis(q, only_22)[0] == pytest.approx(-h * s2, rel=1e-12)
    assert th.coriolis(q, only_22)[0] == pytest.approx((-0.5 * r.m2 + r.m3 + r.m4) * r.a1 * r.a2 * s2, rel=1e-12)
    # q1d^2 on joint 2: physics +h s2; thesis m2 a1 a2 s2 - 2 (m3+m4) a1 a2 sin(q1) cos(q1+q2) (= m2 a1 a2 s2 at q1 = 0)
    assert rb.coriolis(q, only_11)[1] == pytest.approx(h * s2, rel=1e-12)
    assert th.coriolis(q, only_11)[1] == pytest.approx(r.m2 * r.a1 * r.a2 * s2, rel=1e-12)


def test_thesis_velocity_terms_are_not_the_christoffel_terms_of_its_own_M(thesis_robot):
    """An internally consistent Lagrangian model conserves energy; the thesis model does not."""
    r = thesis_robot.replace(g=0.0)
    q0, qd0 = np.array([0.2, 0.9, 0.1, -0.4]), np.array([1.5, -2.0, 0.3, 3.0])
    assert _rk4_energy_drift(ThesisDynamics(r), q0, qd0, dt=1e-3) > 1e-2
    assert _rk4_energy_drift(RigidBodyDynamics(r), q0, qd0, dt=1e-3) < 1e-6


def test_thesis_mass_matrix_still_positive_definite_for_the_thesis_robot(thesis_robot, rng):
    """Not guaranteed by construction (q1 enters), but true for Table 4.1 over the joint range."""
    M = ThesisDynamics(thesis_robot).mass_matrix(random_q(thesis_robot, rng, 2000))
    assert np.linalg.eigvalsh(M).min() > 0
