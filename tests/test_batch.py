"""simulate_batch: the same numbers as single runs, per-run variation, failures, validation."""

from __future__ import annotations

import numpy as np
import pytest

from scara_control import (
    PID,
    SMC,
    FuzzySMC,
    MetricOptions,
    Perturbations,
    RigidBodyDynamics,
    Robot,
    SensorNoise,
    SimOptions,
    ThesisDynamics,
    compute_metrics,
    simulate,
    thesis_scenario,
)
from scara_control.sim.batch import simulate_batch
from scara_control.sim.simulate import SimulationError

T = 0.5


@pytest.fixture(scope="module")
def setup():
    plant = ThesisDynamics(Robot.thesis())
    sc = thesis_scenario("offset")
    rng = np.random.default_rng(3)
    ctrls = [FuzzySMC.thesis(plant).replace(Q=tuple(rng.uniform(10, 40, 4))) for _ in range(5)]
    plants = [ThesisDynamics(Robot.thesis().with_payload(m)) for m in (0.0, 0.5, 1.0, 1.5, 2.0)]
    perts = [Perturbations(sensor=SensorNoise(q_std=(1e-5,) * 4), seed=i) for i in range(5)]
    q0 = sc.initial_state()[0] + rng.normal(0, 0.01, (5, 4))
    return plant, sc, ctrls, plants, perts, q0


def test_batch_equals_single_runs(setup):
    _, sc, ctrls, plants, perts, q0 = setup
    br = simulate_batch(plants, ctrls, sc.reference, T, options=SimOptions(control_dt=2e-4), q0=q0, qd0=np.zeros(4),
                        perturbations=perts)
    assert len(br) == 5 and br.ok.all()
    assert br.meta["n_runs"] == 5 and br.meta["control_dt"] == 2e-4
    for i in range(5):
        r = simulate(plants[i], ctrls[i], sc.reference, T, options=SimOptions(control_dt=2e-4), q0=q0[i],
                     qd0=np.zeros(4), perturbations=perts[i])
        m = compute_metrics(r, MetricOptions(t_ss=br.meta["t_ss"]))
        for name in ("rmse", "max_abs_e", "iae", "tv", "reaching_time", "lyapunov_fraction", "control_energy"):
            np.testing.assert_array_equal(br.metric(name)[i], m[name])
    assert np.all(np.isnan(br.metric("hf_power_fraction")))


def test_keep_series_gives_results_and_hf_fraction(setup):
    plant, sc, ctrls, *_ = setup
    br = simulate_batch(plant, ctrls[:3], sc.reference, T, keep_series=True)
    assert br.results is not None and len(br.results) == 3
    assert np.all(np.isfinite(br.metric("hf_power_fraction")))
    np.testing.assert_array_equal(br.metric("rmse")[1],
                                  compute_metrics(br.results[1], MetricOptions(t_ss=br.meta["t_ss"]))["rmse"])


def test_failed_runs_are_counted_and_explained(setup):
    plant = RigidBodyDynamics(Robot.thesis())
    sc = thesis_scenario()
    ctrls = [PID(), PID(Kp=(5e5,) * 4, Ki=(0.0,) * 4, Kd=(0.0,) * 4), PID()]
    br = simulate_batch(plant, ctrls, sc.reference, 1.0, options=SimOptions(dt=1e-3))
    assert list(br.ok) == [True, False, True]
    assert np.isnan(br.fail_time[0]) and 0 < br.fail_time[1] < 1.0
    assert br.status_messages()[1] != "ok"
    cols = br.columns()
    assert list(cols["status"]) == ["ok", "diverged", "ok"]
    assert cols["reason"][1] == br.status_messages()[1]


def test_dataframe(setup):
    pytest.importorskip("pandas")
    plant, sc, ctrls, *_ = setup
    df = simulate_batch(plant, ctrls[:2], sc.reference, 0.1).to_dataframe()
    assert len(df) == 2 and "rmse.q1" in df.columns and "status" in df.columns


def test_batch_validation(setup):
    plant, sc, ctrls, *_ = setup
    with pytest.raises(SimulationError, match="different control law"):
        simulate_batch(plant, [ctrls[0], SMC.thesis(plant)], sc.reference, 0.1)
    with pytest.raises(SimulationError, match="one model kind per batch"):
        simulate_batch([plant, RigidBodyDynamics(Robot.thesis())], ctrls[0], sc.reference, 0.1)
    with pytest.raises(SimulationError, match="plant has 2 entries but the batch has 3 runs"):
        simulate_batch([plant, plant], ctrls[:3], sc.reference, 0.1)
    with pytest.raises(SimulationError, match="fixed-step integrator"):
        simulate_batch(plant, ctrls[0], sc.reference, 0.1, options=SimOptions(integrator="adaptive"))
    with pytest.raises(SimulationError, match=r"q0 must have shape \(4,\) or \(2, 4\)"):
        simulate_batch(plant, ctrls[:2], sc.reference, 0.1, q0=np.zeros((2, 3)))
    with pytest.raises(KeyError, match="unknown metric 'rms'"):
        simulate_batch(plant, ctrls[0], sc.reference, 0.05).metric("rms")
