"""simulate_batch: the same numbers as single runs, per-run variation, failures, validation."""

from __future__ import annotations

import dataclasses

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
from scara_control._jit import JIT_ENABLED
from scara_control.sim.batch import simulate_batch
from scara_control.sim.result import SIGNALS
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


# ----------------------------------------------------------------------------- the vectorised kernel
# Every built-in law on both plant models, each batch mixing every perturbation a sweep uses (one
# kind per run, so that the batch kernel's block takes the path with all of them on) and a batch
# of each perturbation alone (its own path). The vectorised batch kernel ("soa", blocks of LANES runs
# in lock-step) must give the numbers of the single-run kernel: simulate() + compute_metrics of its
# recorded series, and the batch's "scalar" kernel. They run the same IEEE operations in the same
# order (the lanes are independent; no fast-math reassociation or FMA contraction is compiled), so
# the bound is zero: equality, for the sign-switching SMC as for the continuous laws (the 1e-10
# and 1e-6-relative tolerances one would allow otherwise are met with no margin used).
from scara_control import (  # noqa: E402
    Actuator,
    BoundaryLayerSMC,
    ComputedTorque,
    Disturbance,
    ExponentialSMC,
    Friction,
    FuzzyGainScheduler,
    SuperTwistingSMC,
)
from scara_control.sim import _kernels as SK  # noqa: E402

LAWS = {
    "SMC": lambda m: SMC.thesis(m),
    "SMC-exp": lambda m: ExponentialSMC.thesis(m, gravity=True),
    "FSMC": lambda m: FuzzySMC.thesis(m),
    "FSMC-centroid": lambda m: FuzzySMC.thesis(m, scheduler=FuzzyGainScheduler.thesis(defuzzifier="centroid")),
    "BL-SMC": lambda m: BoundaryLayerSMC(m),
    "BL-SMC-tanh": lambda m: BoundaryLayerSMC(m, shape="tanh"),
    "STA-SMC": lambda m: SuperTwistingSMC(m),
    "CT": lambda m: ComputedTorque(m),
    "PID": lambda m: PID(model=m, gravity=True),
}
PERTURBATIONS = {
    "friction": Perturbations(friction=Friction(viscous=(0.5, 0.3, 2.0, 0.01), coulomb=(0.4, 0.2, 1.0, 0.01),
                                                v_s=0.05)),
    "constant": Perturbations(disturbance=Disturbance("constant", amplitude=(2.0, -1.0, 3.0, 0.1))),
    "step": Perturbations(disturbance=Disturbance("step", amplitude=(2.0, 1.0, -3.0, 0.1), t0=0.05)),
    "sine": Perturbations(disturbance=Disturbance("sine", amplitude=(2.0, 1.0, 3.0, 0.1), frequency=7.0, phase=0.3)),
    "noise": Perturbations(disturbance=Disturbance("noise", amplitude=(3.0, 2.0, 4.0, 0.1), frequency=20.0), seed=4),
    "sensor": Perturbations(sensor=SensorNoise(q_std=(1e-5,) * 4, qd_std=(1e-4,) * 4), seed=11),
    "quantisation": Perturbations(sensor=SensorNoise(q_step=(1e-5,) * 4, qd_step=(1e-3,) * 4)),
    "saturation": Perturbations(actuator=Actuator(tau_max=(150.0, 60.0, 200.0, 4.0))),
    "rate": Perturbations(actuator=Actuator(rate_max=(2e4, 2e4, 3e4, 500.0))),
    "delay": Perturbations(actuator=Actuator(delay=1)),
}
T_AGREE = 0.15


def _batch_cases(Plant, make):
    """Plants (with payloads), controllers (with model errors) and perturbations of one law: one run
    per perturbation, two more with a payload and a controller model 10 % off."""
    robot = Robot.thesis()
    model = Plant(robot)
    perts = list(PERTURBATIONS.values()) + [None, Perturbations(seed=3)]
    plants = [Plant(robot)] * len(PERTURBATIONS) + [Plant(robot.with_payload(1.5)), Plant(robot.with_payload(0.7))]
    wrong = Plant(dataclasses.replace(robot, m2=robot.m2 * 1.1, I2=robot.I2 * 0.9))
    ctrls = [make(model)] * (len(perts) - 1) + [make(wrong)]
    return plants, ctrls, perts


def _assert_batch_is_single_runs(plants, ctrls, perts, sc, kernel="soa", options=None, t_final=T_AGREE):
    opts = options or SimOptions(dt=1e-4, control_dt=2e-4)
    q0 = sc.initial_state()[0]
    br = simulate_batch(plants, ctrls, sc.reference, t_final, options=opts, q0=q0, perturbations=perts,
                        kernel=kernel)
    for i in range(len(br)):
        r = simulate(plants[i], ctrls[i], sc.reference, t_final, options=opts, q0=q0, perturbations=perts[i])
        assert br.status[i] == r.meta["status_code"]
        if not r.ok:  # the result keeps the failing sample; the batch's metrics stop before it
            r = dataclasses.replace(r, **{f: getattr(r, f)[:-1] for f in ("t", *SIGNALS)})
        m = compute_metrics(r, MetricOptions(t_ss=br.meta["t_ss"]))
        for name in br.names[:-1]:  # hf_power_fraction needs series: NaN in the batch
            np.testing.assert_array_equal(br.metric(name)[i], m[name], err_msg=f"run {i}, {name}")
    return br



@pytest.mark.parametrize("law", list(LAWS))
@pytest.mark.parametrize("Plant", [RigidBodyDynamics, ThesisDynamics])
def test_vectorised_batch_equals_single_runs_for_every_law_plant_and_perturbation(law, Plant):
    sc = thesis_scenario("offset")
    plants, ctrls, perts = _batch_cases(Plant, LAWS[law])
    br = _assert_batch_is_single_runs(plants, ctrls, perts, sc)
    assert br.meta["kernel"] == "soa" and len(br) > SK.LANES // 2
    # and the scalar batch kernel (the single-run kernel on each run) gives the same metrics
    sr = simulate_batch(plants, ctrls, sc.reference, T_AGREE, options=SimOptions(dt=1e-4, control_dt=2e-4),
                        q0=sc.initial_state()[0], perturbations=perts, kernel="scalar")
    np.testing.assert_array_equal(br.metrics, sr.metrics)
    np.testing.assert_array_equal(br.status, sr.status)


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_vectorised_batch_with_one_perturbation_kind(name):
    """Every run of the block with the same kind: the block takes that kind's own path."""
    sc = thesis_scenario("offset")
    plant = RigidBodyDynamics(Robot.thesis())
    p = PERTURBATIONS[name]
    perts = [dataclasses.replace(p, seed=s) for s in range(5)]  # per-run noise seeds
    ctrls = [FuzzySMC.thesis(plant).replace(Q=(35.0 + i, 30.0, 33.0, 10.0)) for i in range(5)]
    _assert_batch_is_single_runs([plant] * 5, ctrls, perts, sc)


def test_a_diverging_run_does_not_disturb_its_block():
    """Run 2 of a block is unstable (a wrist gain far beyond what RK4 at dt = 1e-4 s resolves: the
    discrete loop diverges in 30 samples); it stops with the status and time of its own single run,
    and the other runs of its block give the numbers they give without it."""
    plant = RigidBodyDynamics(Robot.thesis())
    sc = thesis_scenario()
    ctrls = [PID(model=plant, gravity=True).replace(Kp=tuple(np.array(PID.Kp) * (1 + 0.01 * i))) for i in range(7)]
    ctrls[2] = ctrls[2].replace(Kp=(2250.0, 560.0, 1350.0, 5e7))
    opts = SimOptions(dt=1e-4)
    br = simulate_batch(plant, ctrls, sc.reference, 0.2, options=opts)
    assert list(br.ok) == [True, True, False, True, True, True, True]
    alone = simulate(plant, ctrls[2], sc.reference, 0.2, options=opts)
    assert not alone.ok and br.status[2] == alone.meta["status_code"] == SK.STATUS_TORQUE_BOUND
    assert 0.001 < br.fail_time[2] == alone.meta["fail_time"] < 0.2
    _assert_batch_is_single_runs([plant] * 7, ctrls, [None] * 7, sc, options=opts, t_final=0.2)
    rest = simulate_batch(plant, ctrls[:2] + ctrls[3:], sc.reference, 0.2, options=opts)
    np.testing.assert_array_equal(rest.metrics, np.delete(br.metrics, 2, axis=0))


def test_batch_larger_than_one_block_and_thread_split():
    """More runs than a block, split over threads at block boundaries: the same numbers as one thread."""
    plant = ThesisDynamics(Robot.thesis())
    sc = thesis_scenario("offset")
    rng = np.random.default_rng(5)
    n = 2 * SK.LANES + 3
    ctrls = [FuzzySMC.thesis(plant).replace(lam=tuple(rng.uniform(25, 35, 4))) for _ in range(n)]
    one = simulate_batch(plant, ctrls, sc.reference, 0.1, n_threads=1)
    two = simulate_batch(plant, ctrls, sc.reference, 0.1, n_threads=2)
    np.testing.assert_array_equal(one.metrics, two.metrics)
    r = simulate(plant, ctrls[-1], sc.reference, 0.1)
    single = compute_metrics(r, MetricOptions(t_ss=one.meta["t_ss"]))
    np.testing.assert_array_equal(one.metric("rmse")[-1], single["rmse"])


def test_unknown_batch_kernel_is_refused(setup):
    plant, sc, ctrls, *_ = setup
    with pytest.raises(SimulationError, match="kernel must be one of"):
        simulate_batch(plant, ctrls[0], sc.reference, 0.1, kernel="gpu")


_VECTORISED = """
import re, sys
from scara_control import FuzzySMC, ThesisDynamics, Robot, thesis_scenario
from scara_control.sim import _kernels as SK
from scara_control.sim.batch import simulate_batch
from scara_control.sim.result import SIGNALS
plant = ThesisDynamics(Robot.thesis())
simulate_batch(plant, FuzzySMC.thesis(plant), thesis_scenario().reference, 0.01)
asm = SK.run_block.inspect_asm(SK.run_block.signatures[0])
print(len(re.findall(r"\\bv(?:mul|add|sub|div)pd\\s+%[yz]mm", asm)))
"""


@pytest.mark.slow
@pytest.mark.skipif(not JIT_ENABLED, reason="needs the compiled kernels")
def test_batch_kernel_is_vectorised(tmp_path):
    """The loops over lanes of the batch kernel compile to packed (SIMD) arithmetic. Compiled afresh
    in a subprocess with an empty cache (numba shows no assembly for a kernel loaded from its cache)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", _VECTORISED], env=env, capture_output=True, text=True, check=True)
    assert int(out.stdout.strip().splitlines()[-1]) > 500
