"""Closed-loop behaviour each controller was designed for, on a perfectly known plant, and the
thesis's chattering claims. Expected responses come from the linear error dynamics the laws
impose (analytic solutions), not from earlier runs."""

from __future__ import annotations

import numpy as np
import pytest

from scara_control import MetricOptions, RigidBodyDynamics, Robot, SimOptions, ThesisDynamics
from scara_control.control.controllers import (
    PID,
    SMC,
    BoundaryLayerSMC,
    ComputedTorque,
    ExponentialSMC,
    FuzzySMC,
    SuperTwistingSMC,
)
from scara_control.metrics import compute_metrics
from scara_control.sim.simulate import simulate
from scara_control.trajectory import Constant, JointSpaceTrajectory
from scara_control.trajectory.thesis import thesis_scenario

Q_C = (0.3, 0.6, 0.15, -0.2)
E0 = np.array([0.05, -0.03, 0.01, 0.04])


def hold_reference():
    return JointSpaceTrajectory([Constant(v) for v in Q_C])


@pytest.fixture
def plant():
    return RigidBodyDynamics(Robot.thesis())


@pytest.mark.parametrize("control_dt", [1e-4, 1e-5])
def test_computed_torque_gives_the_chosen_second_order_response(plant, control_dt):
    omega = 20.0
    ct = ComputedTorque.critically_damped(plant, omega)
    r = simulate(plant, ct, hold_reference(), 0.5, options=SimOptions(dt=control_dt), q0=np.array(Q_C) - E0,
                 qd0=np.zeros(4))
    # e'' + 2 w e' + w^2 e = 0, e(0) = E0, e'(0) = 0  ->  e(t) = E0 (1 + w t) exp(-w t)
    expected = E0 * ((1 + omega * r.t) * np.exp(-omega * r.t))[:, None]
    dev = np.abs(r.e - expected).max() / np.abs(E0).max()
    # The only departure is the zero-order hold: first order in the sample period.
    assert dev < 2 * omega * control_dt


def test_computed_torque_zoh_error_is_first_order(plant):
    omega = 20.0
    devs = []
    for cdt in (4e-4, 2e-4, 1e-4):
        r = simulate(plant, ComputedTorque.critically_damped(plant, omega), hold_reference(), 0.4,
                     options=SimOptions(dt=cdt), q0=np.array(Q_C) - E0, qd0=np.zeros(4))
        expected = E0 * ((1 + omega * r.t) * np.exp(-omega * r.t))[:, None]
        devs.append(np.abs(r.e - expected).max())
    ratios = np.array(devs[:-1]) / np.array(devs[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.1)


def test_smc_pid_surface_reaches_then_decays_with_double_pole(plant):
    smc = SMC(plant, gravity=True)  # thesis gains, perfect model
    lam = np.array(smc.lam)
    Q, K = np.array(smc.Q), np.array(smc.K)
    r = simulate(plant, smc, hold_reference(), 0.6, options=SimOptions(dt=1e-5), q0=np.array(Q_C) - E0, qd0=np.zeros(4))
    s0 = lam * E0  # s(0) = ed + lam e + (lam/2)^2 * 0
    np.testing.assert_allclose(r.s[0], s0, rtol=1e-12)
    # Reaching phase: s' = -Q sgn(s) - K s exactly on the model -> s(t) = (s0 + Q/K) e^{-Kt} - Q/K
    T_reach = np.log((K * np.abs(s0) + Q) / Q) / K  # eq. 3.15
    for j in range(4):
        before = r.t < 0.9 * T_reach[j]
        analytic = np.sign(s0[j]) * ((np.abs(s0[j]) + Q[j] / K[j]) * np.exp(-K[j] * r.t[before]) - Q[j] / K[j])
        np.testing.assert_allclose(r.s[before, j], analytic, atol=2e-3 * abs(s0[j]))
    m = compute_metrics(r, MetricOptions(band=5e-3))
    t_band = np.log((K * np.abs(s0) + Q) / (K * 5e-3 + Q)) / K
    np.testing.assert_allclose(m["reaching_time"], t_band, atol=3e-4)
    # Sliding phase: on s = 0, e'' + lam e' + (lam/2)^2 e = 0 -> double pole at -lam/2.
    for j in range(4):
        t1 = T_reach[j] + 0.01
        i1 = int(np.searchsorted(r.t, t1))
        tau = r.t[i1:] - r.t[i1]
        e1, ed1 = r.e[i1, j], r.ed[i1, j]
        a = lam[j] / 2
        predicted = (e1 + (ed1 + a * e1) * tau) * np.exp(-a * tau)
        window = tau < 0.15
        scale = max(abs(e1), abs(ed1) / a)
        assert np.abs(r.e[i1:, j][window] - predicted[window]).max() < 0.02 * scale


@pytest.mark.parametrize("make", [
    lambda p: ExponentialSMC(p, gravity=True),
    lambda p: FuzzySMC.thesis(p, gravity=True),
    lambda p: SMC(p, gravity=True),
])
def test_lyapunov_decrease_on_the_nominal_model(plant, make):
    """Eqs. 4.14-4.17: with the plant known exactly, V = s^2/2 decreases at every sample outside
    the band."""
    r = simulate(plant, make(plant), hold_reference(), 1.0, options=SimOptions(dt=1e-4), q0=np.array(Q_C) - E0,
                 qd0=np.zeros(4))
    m = compute_metrics(r, MetricOptions(band=1e-2))
    np.testing.assert_array_equal(m["lyapunov_fraction"], 1.0)


def test_super_twisting_and_boundary_layer_converge(plant):
    for ctl in (SuperTwistingSMC(plant, gravity=True), BoundaryLayerSMC(plant, gravity=True),
                BoundaryLayerSMC(plant, gravity=True, shape="tanh")):
        r = simulate(plant, ctl, hold_reference(), 1.5, options=SimOptions(dt=1e-4), q0=np.array(Q_C) - E0,
                     qd0=np.zeros(4))
        assert r.ok
        assert np.abs(r.e[-1]).max() < 1e-4, ctl.name


def test_pid_regulates_with_gravity_compensation(plant):
    r = simulate(plant, PID(model=plant, gravity=True), hold_reference(), 2.0, q0=np.array(Q_C) - E0,
                 qd0=np.zeros(4))
    assert np.abs(r.e[-1]).max() < 1e-3
    # Without gravity compensation the integral term has to take the quill's weight.
    r = simulate(plant, PID(), hold_reference(), 4.0, q0=np.array(Q_C) - E0, qd0=np.zeros(4))
    assert abs(r.e[-1, 2]) < 1e-3


@pytest.mark.parametrize("Plant", [ThesisDynamics, RigidBodyDynamics])
def test_sign_smc_chatters_and_smoothed_laws_cut_total_variation(Plant):
    """Thesis ch. 5: SMC chatters, the exponential reaching law removes it. Measured on the thesis
    scenario with the thesis's controller setup (own model, gravity dropped)."""
    plant = Plant(Robot.thesis())
    sc = thesis_scenario()
    res = {c.name: simulate(plant, c, sc.reference, sc.t_final, options=SimOptions(dt=1e-4))
           for c in (SMC.thesis(plant), ExponentialSMC.thesis(plant), FuzzySMC.thesis(plant))}
    assert all(r.ok for r in res.values())
    assert len(res["SMC"]) == 40001  # the sign law does not stall the fixed-step simulator
    m = {k: compute_metrics(r) for k, r in res.items()}
    assert np.all(m["SMC"]["hf_power_fraction"] > 0.5)
    assert np.all(m["SMC"]["s_switches_per_s"] > 1000)
    for smooth in ("SMC-exp", "FSMC"):
        assert np.all(m["SMC"]["tv"] >= 10 * m[smooth]["tv"]), smooth
        assert np.all(m[smooth]["hf_power_fraction"] < 0.05), smooth


def test_divergence_is_detected_and_reported(plant):
    # Independent-joint PID with huge gains sampled slowly: the discrete loop is unstable.
    wild = PID(Kp=(5e5,) * 4, Ki=(0.0,) * 4, Kd=(0.0,) * 4)
    r = simulate(plant, wild, hold_reference(), 2.0, options=SimOptions(dt=1e-3), q0=np.array(Q_C) - E0,
                 qd0=np.zeros(4))
    assert not r.ok
    assert r.meta["status_message"] in ("a joint went past its limit by more than the margin",
                                        "|u| exceeded the torque bound", "state became NaN or inf")
    assert 0 < r.meta["fail_time"] < 2.0
    assert len(r) < 2001 and r.t[-1] == pytest.approx(r.meta["fail_time"])


def test_nan_from_a_user_controller_is_reported(plant):
    class Broken:
        name = "broken"

        def initial_state(self):
            return np.zeros(1)

        def step(self, t, q, qd, ref, state):
            return (np.full(4, np.nan) if t > 0.05 else np.zeros(4)), state

    r = simulate(plant, Broken(), hold_reference(), 0.2, options=SimOptions(dt=1e-3))
    assert r.status == "diverged"
    assert r.meta["status_message"] == "the controller returned NaN or inf"
    assert r.meta["fail_time"] == pytest.approx(0.051)
