"""Each perturbation acts in the expected direction (issue: robustness studies).

A fixed-gain computed-torque controller with the nominal model (and, for noise, FSMC) tracks the
thesis reference; adding a perturbation must worsen the metric it should worsen, monotonically
in its size. Plus unit checks of the friction, disturbance, sensor and actuator models against
hand-computed values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_control import (
    Actuator,
    ComputedTorque,
    Disturbance,
    Friction,
    FuzzySMC,
    Perturbations,
    RigidBodyDynamics,
    Robot,
    SensorNoise,
    SimOptions,
    compute_metrics,
    simulate,
    thesis_scenario,
)
from scara_control.sim import _kernels as SK

T = 2.0


@pytest.fixture(scope="module")
def nominal():
    robot = Robot.thesis()
    plant = RigidBodyDynamics(robot)
    return robot, plant, ComputedTorque.critically_damped(plant, 15.0), thesis_scenario()


def max_err(plant, ctl, sc, **kw):
    r = simulate(plant, ctl, sc.reference, T, options=SimOptions(dt=1e-4), **kw)
    assert r.ok, r.meta["status_message"]
    return compute_metrics(r)


def test_more_payload_more_error_for_fixed_gain_computed_torque(nominal):
    robot, _, ctl, sc = nominal  # controller model: the nominal robot, no payload
    errs = [max_err(RigidBodyDynamics(robot.with_payload(m)), ctl, sc)["max_abs_e"] for m in (0.0, 1.0, 3.0, 5.0)]
    # the quill carries the payload's weight: its error grows strictly with the mass
    assert all(errs[i][2] < errs[i + 1][2] for i in range(3))
    assert all(np.all(errs[i][[0, 1]] < errs[i + 1][[0, 1]]) for i in range(3))


def test_model_error_increases_tracking_error(nominal):
    robot, plant, _, sc = nominal
    errs = []
    for f in (1.0, 1.1, 1.3):
        model = RigidBodyDynamics(robot.replace(m2=robot.m2 * f, I2=robot.I2 * f))
        errs.append(max_err(plant, ComputedTorque.critically_damped(model, 15.0), sc)["rmse"][:2])
    assert np.all(errs[0] < errs[1]) and np.all(errs[1] < errs[2])


def test_friction_increases_error(nominal):
    _, plant, ctl, sc = nominal
    errs = [max_err(plant, ctl, sc, perturbations=Perturbations(friction=Friction(viscous=(b,) * 4, coulomb=(c,) * 4,
                                                                                  v_s=0.05)))["rmse"]
            for b, c in ((0, 0), (1.0, 0.5), (3.0, 2.0))]
    assert np.all(errs[0][[0, 1]] < errs[1][[0, 1]]) and np.all(errs[1][[0, 1]] < errs[2][[0, 1]])


@pytest.mark.parametrize("kind", ["constant", "step", "sine", "noise"])
def test_disturbance_increases_error(nominal, kind):
    _, plant, ctl, sc = nominal
    errs = []
    for a in (0.0, 2.0, 6.0):
        d = Disturbance(kind, amplitude=(a, a, a, a / 10), t0=0.5, frequency=3.0)
        errs.append(max_err(plant, ctl, sc, perturbations=Perturbations(disturbance=d, seed=1))["max_abs_e"])
    assert np.all(errs[0] < errs[1]) and np.all(errs[1] < errs[2])


def test_sensor_noise_increases_chattering_and_error(nominal):
    robot, plant, _, sc = nominal
    fsmc = FuzzySMC.thesis(plant, gravity=True)
    ms = [max_err(plant, fsmc, sc, perturbations=Perturbations(sensor=SensorNoise(q_std=(s,) * 4, qd_std=(10 * s,) * 4),
                                                                seed=3)) for s in (0.0, 1e-5, 1e-4)]
    for name in ("tv_per_s", "rmse"):
        assert np.all(ms[0][name] < ms[1][name]) and np.all(ms[1][name] < ms[2][name]), name


def test_quantisation_increases_error(nominal):
    _, plant, ctl, sc = nominal
    ms = [max_err(plant, ctl, sc, perturbations=Perturbations(sensor=SensorNoise(q_step=(h,) * 4)))
          for h in (0.0, 1e-5, 1e-4)]
    assert np.all(ms[0]["rmse"] < ms[1]["rmse"]) and np.all(ms[1]["rmse"] < ms[2]["rmse"])


def test_saturation_rate_limit_and_delay_increase_error(nominal):
    _, plant, ctl, sc = nominal
    free = max_err(plant, ctl, sc)
    peak = free["peak_abs_u"]
    # Saturate the arm joints at 60 % of their unconstrained peak; the quill keeps its full force
    # (below its 60 N weight it would fall, which the divergence check reports).
    limit = 0.6 * peak
    limit[2] = np.inf
    sat = max_err(plant, ctl, sc, perturbations=Perturbations(actuator=Actuator(tau_max=tuple(limit))))
    assert np.all(sat["peak_abs_u"][[0, 1, 3]] <= limit[[0, 1, 3]] + 1e-9)
    assert np.all(sat["max_abs_e"][[0, 1, 3]] > free["max_abs_e"][[0, 1, 3]])
    # (the actuators start at 0: the quill needs 60 N quickly, so it gets a faster rate limit)
    slow = Actuator(rate_max=(300.0, 300.0, 3000.0, 50.0))
    rate = max_err(plant, ctl, sc, perturbations=Perturbations(actuator=slow))
    assert rate["max_abs_e"][0] > free["max_abs_e"][0]
    delay = max_err(plant, ctl, sc, perturbations=Perturbations(actuator=Actuator(delay=1)))
    assert np.all(delay["rmse"] > free["rmse"])


def test_longer_control_period_increases_error(nominal):
    _, plant, ctl, sc = nominal
    errs = [compute_metrics(simulate(plant, ctl, sc.reference, T, options=SimOptions(dt=1e-4, control_dt=c)))["rmse"]
            [[0, 1, 3]] for c in (1e-4, 1e-3, 5e-3)]
    # (the quill's linear reference is tracked exactly by computed torque at any period: rounding only)
    assert np.all(errs[0] < errs[1]) and np.all(errs[1] < errs[2])


# ----------------------------------------------------------------------------- unit checks by hand
def test_kernels_by_hand():
    pert = Perturbations(friction=Friction(viscous=(2.0, 0, 0, 0), coulomb=(3.0, 0, 0, 0), v_s=0.1),
                         disturbance=Disturbance("sine", amplitude=(1.0, 2.0, 0, 0), frequency=0.5, phase=0.25)).pack()
    qd = np.array([0.05, 0.0, 0.0, 0.0])
    # b qd + Fc tanh(qd / v_s) = 0.1 + 3 tanh(0.5)
    assert SK.friction(pert, qd, 0) == pytest.approx(0.1 + 3 * math.tanh(0.5))
    # amplitude sin(2 pi f t + phase) at t = 0.5: sin(pi/2 + 0.25) = cos(0.25)
    assert SK.disturbance(pert, 0.5, np.zeros(4), 1) == pytest.approx(2 * math.cos(0.25))
    act = Perturbations(actuator=Actuator(tau_max=(5.0,) * 4, rate_max=(100.0,) * 4)).pack()
    out = np.empty(4)
    # rate limit 100 N m/s over 0.01 s: at most 1 N m from the previous 0; saturation 5
    SK.actuate(act, np.array([10.0, -0.5, 3.0, -10.0]), np.zeros(4), 0.01, out)
    np.testing.assert_allclose(out, [1.0, -0.5, 1.0, -1.0])
    SK.actuate(act, np.array([10.0, 0, 0, 0]), np.array([4.5, 0, 0, 0]), 0.01, out)
    assert out[0] == 5.0  # 4.5 + 1 = 5.5, then saturated at 5
    sens = Perturbations(sensor=SensorNoise(q_step=(0.01, 0, 0, 0))).pack()
    qm, qdm = np.empty(4), np.empty(4)
    SK.measure(sens, np.array([0.123, 0.2, 0.3, 0.4]), np.zeros(4), qm, qdm, *SK.scratch(1))
    assert qm[0] == pytest.approx(0.12) and qm[1] == 0.2


def test_noise_disturbance_has_the_stated_standard_deviation():
    """Band-limited noise: stationary std equals the amplitude (first-order low-pass of white noise)."""
    noise = Disturbance("noise", amplitude=(2.0, 0.5, 1.0, 0.1), frequency=5.0)
    pert = Perturbations(disturbance=noise, seed=11).pack()
    W, mt, aux = SK.scratch(1)
    SK.seed_noise(11, mt, aux)
    d = np.zeros(4)
    samples = np.empty((200_000, 4))
    for k in range(samples.shape[0]):
        SK.advance_noise(pert, 1e-3, d, W, mt, aux)
        samples[k] = d
    np.testing.assert_allclose(samples[20_000:].std(axis=0), [2.0, 0.5, 1.0, 0.1], rtol=0.05)
    # correlation time 1/(2 pi f): lag-one autocorrelation exp(-2 pi f Tc)
    x = samples[20_000:, 0]
    rho = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert rho == pytest.approx(math.exp(-2 * math.pi * 5.0 * 1e-3), abs=0.01)


def test_same_seed_same_run_other_seed_other_run(nominal):
    _, plant, ctl, sc = nominal
    p = [Perturbations(sensor=SensorNoise(q_std=(1e-4,) * 4), seed=s) for s in (5, 5, 6)]
    runs = [simulate(plant, ctl, sc.reference, 0.2, perturbations=x) for x in p]
    np.testing.assert_array_equal(runs[0].u, runs[1].u)
    assert not np.array_equal(runs[0].u, runs[2].u)


def test_perturbation_validation():
    with pytest.raises(ValueError, match=r"friction.viscous\[1\] must be non-negative"):
        Friction(viscous=(0, -1, 0, 0))
    with pytest.raises(ValueError, match="disturbance.kind must be one of"):
        Disturbance("impulse")
    with pytest.raises(ValueError, match="actuator.delay must be 0 or 1"):
        Actuator(delay=2)
    with pytest.raises(ValueError, match="actuator.tau_max must be 4 positive numbers"):
        Actuator(tau_max=(1, 1, 0, 1))
    with pytest.raises(ValueError, match="seed must be an integer"):
        Perturbations(seed=-1)
