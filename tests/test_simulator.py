"""The simulator: compiled and Python paths agree, integrator orders, adaptive cross-check,
controller step interface, input validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scara_control import RigidBodyDynamics, Robot, SimOptions, ThesisDynamics
from scara_control.control.controllers import (
    PID,
    SMC,
    BoundaryLayerSMC,
    ComputedTorque,
    ControlStep,
    ExponentialSMC,
    FuzzySMC,
    SuperTwistingSMC,
)
from scara_control.control.fuzzy import FuzzyGainScheduler
from scara_control.sim.perturbations import Actuator, Disturbance, Friction, Perturbations, SensorNoise
from scara_control.sim.simulate import SimulationError, simulate
from scara_control.trajectory import Constant, JointSpaceTrajectory
from scara_control.trajectory.thesis import thesis_scenario

ALL = [
    lambda p: SMC.thesis(p),
    lambda p: ExponentialSMC.thesis(p),
    lambda p: FuzzySMC.thesis(p),
    lambda p: FuzzySMC.thesis(p, variant="appendix",
                              scheduler=FuzzyGainScheduler.thesis(defuzzifier="centroid")),
    lambda p: BoundaryLayerSMC(p),
    lambda p: SuperTwistingSMC(p),
    lambda p: ComputedTorque(p),
    lambda p: PID(model=p, gravity=True),
]


@pytest.mark.parametrize("make", ALL)
@pytest.mark.parametrize("Plant", [RigidBodyDynamics, ThesisDynamics])
def test_compiled_and_python_paths_agree(make, Plant):
    plant = Plant(Robot.thesis())
    ctl = make(plant)
    sc = thesis_scenario("offset")
    q0, qd0 = sc.initial_state()
    pert = Perturbations(
        friction=Friction(viscous=(0.5, 0.3, 2.0, 0.01), coulomb=(0.4, 0.2, 1.0, 0.01), v_s=0.05),
        disturbance=Disturbance("sine", amplitude=(2.0, 1.0, 3.0, 0.1), frequency=2.0),
        sensor=SensorNoise(q_std=(1e-5,) * 4, qd_std=(1e-4,) * 4, q_step=(1e-6,) * 4),
        actuator=Actuator(tau_max=(300.0, 120.0, 150.0, 10.0), rate_max=(1e5,) * 4, delay=1),
        seed=7,
    )
    kw = dict(options=SimOptions(dt=1e-4, control_dt=2e-4), q0=q0, qd0=qd0, perturbations=pert)
    a = simulate(plant, ctl, sc.reference, 0.6, backend="compiled", **kw)
    b = simulate(plant, ctl, sc.reference, 0.6, backend="python", **kw)
    assert a.meta["backend"] == "compiled" and b.meta["backend"] == "python"
    assert a.status == b.status
    for name in ("q", "qd", "u", "s", "k"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12, equal_nan=True)


def _constant_torque_controller(tau):
    class Constant_:
        name = "constant torque"

        def initial_state(self):
            return np.zeros(0)

        def step(self, t, q, qd, ref, state):
            return ControlStep(np.asarray(tau, float), state)

    return Constant_()


@pytest.mark.parametrize(("integrator", "order"), [("rk4", 4), ("euler", 1)])
def test_integrator_order_on_a_linear_plant(integrator, order):
    """Joint 3 with viscous friction is linear: m d'' = u - b d' + (m3 + m4) g. With the other
    joints at rest (no torque, no velocity) it is exactly m d'' + b d' = f; solved in closed form."""
    robot = Robot.thesis()
    plant = RigidBodyDynamics(robot)
    m, b = robot.m3 + robot.m4, 30.0
    pert = Perturbations(friction=Friction(viscous=(0.0, 0.0, b, 0.0)))
    ref = JointSpaceTrajectory([Constant(0.0), Constant(0.5), Constant(0.05), Constant(0.0)])
    T = 1.0
    # m d'' = u3 - b d' - G3 with G3 = -m g: from rest, d' -> v_inf = (u3 + m g) / b with rate k = b / m
    u3 = -25.0 - m * robot.g  # lifts the quill with 25 N net
    k, v_inf = b / m, (u3 + m * robot.g) / b
    d_exact = 0.05 + v_inf * T - v_inf / k * (1 - np.exp(-k * T))
    errs = []
    for n in (40, 80, 160, 320):
        r = simulate(plant, _constant_torque_controller([0, 0, u3, 0]), ref, T,
                     options=SimOptions(dt=T / n, control_dt=T, integrator=integrator, limit_margin=None),
                     perturbations=pert)
        errs.append(abs(r.q[-1, 2] - d_exact))  # the last recorded sample is t = T
        assert np.all(r.q[:, [0, 1, 3]] == r.q[0, [0, 1, 3]])
    slopes = -np.diff(np.log(errs)) / np.log(2)
    np.testing.assert_allclose(slopes, order, atol=0.1)


def test_rk4_agrees_with_adaptive_integration():
    plant = ThesisDynamics(Robot.thesis())
    sc = thesis_scenario("offset")
    q0, qd0 = sc.initial_state()
    kw = dict(q0=q0, qd0=qd0)
    fsmc = FuzzySMC.thesis(plant)
    rk4 = simulate(plant, fsmc, sc.reference, 0.5, options=SimOptions(dt=1e-4, control_dt=1e-3), **kw)
    adaptive = SimOptions(dt=1e-3, control_dt=1e-3, integrator="adaptive", rtol=1e-11, atol=1e-13)
    ada = simulate(plant, fsmc, sc.reference, 0.5, options=adaptive, **kw)
    assert ada.meta["backend"] == "python"
    # RK4 at dt = 1e-4 has a local error ~ (dt)^5 f^(5): both agree far below the tracking error.
    np.testing.assert_allclose(rk4.q, ada.q, atol=1e-9)
    np.testing.assert_allclose(rk4.qd, ada.qd, atol=1e-7)


def test_step_interface_is_functional_and_integrates_by_trapezoid():
    plant = RigidBodyDynamics(Robot.thesis())
    smc = SMC.thesis(plant)
    state = smc.initial_state()
    q = np.zeros(4)
    ref = (np.full(4, 0.1), np.zeros(4), np.zeros(4))  # constant error e = 0.1
    out1 = smc.step(0.0, q, q, ref, state)
    np.testing.assert_array_equal(state, 0)  # the input state is not modified
    out2 = smc.step(0.5, q, q, ref, out1.state)
    # integral of e over [0, 0.5] by the trapezoid: 0.5 * (0.1 + 0.1) / 2 = 0.05
    lam = np.array(smc.lam)
    np.testing.assert_allclose(out2.s, lam * 0.1 + (lam / 2) ** 2 * 0.05)
    np.testing.assert_allclose(out1.s, lam * 0.1)
    assert isinstance(out2, ControlStep) and out2.u.shape == (4,)
    np.testing.assert_array_equal(out2.k, smc.K)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\)"):
        smc.step(0.0, np.zeros(3), q, ref, state)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(dt=1e-4, control_dt=2.5e-4), "control_dt .* must be an integer multiple of dt"),
        (dict(dt=-1.0), "dt must be positive"),
        (dict(integrator="rk45"), "integrator must be one of"),
        (dict(backend="gpu"), "backend must be one of"),
        (dict(q0=[0, 0, -0.2, 0]), r"initial configuration q0: d3 = -0.2 is outside its limits"),
        (dict(q0=[0, 0, 0]), "q0 must be 4 finite numbers"),
        (dict(perturbations="friction"), "perturbations must be a Perturbations object"),
        (dict(perturbations=Perturbations(friction=Friction(coulomb=(50.0, 0, 0, 0), v_s=1e-4))),
         r"friction.v_s = 0.0001 is too small for dt"),
    ],
)
def test_bad_options_raise_one_clear_error(kwargs, match):
    plant = RigidBodyDynamics(Robot.thesis())
    fields = {f.name for f in dataclasses.fields(SimOptions)}
    with pytest.raises(ValueError, match=match):  # SimOptions validates itself; simulate the rest
        options = SimOptions(**{k: v for k, v in kwargs.items() if k in fields})
        simulate(plant, PID(), thesis_scenario().reference, 0.1, options=options,
                 **{k: v for k, v in kwargs.items() if k not in fields})


def test_bad_objects_raise():
    plant = RigidBodyDynamics(Robot.thesis())
    ref = thesis_scenario().reference
    with pytest.raises(SimulationError, match="plant must be a DynamicsModel"):
        simulate(Robot.thesis(), PID(), ref, 0.1)
    with pytest.raises(SimulationError, match="controller must have initial_state"):
        simulate(plant, object(), ref, 0.1)
    with pytest.raises(SimulationError, match="reference must be a Trajectory"):
        simulate(plant, PID(), [0, 0, 0, 0], 0.1)
    with pytest.raises(SimulationError, match="backend 'compiled' needs a built-in controller"):
        simulate(plant, _constant_torque_controller(np.zeros(4)), ref, 0.1, backend="compiled")
    with pytest.raises(ValueError, match="surface 'PI' has relative degree two"):
        SMC(plant, surface="PI")
    with pytest.raises(ValueError, match="model must be a DynamicsModel"):
        SMC(Robot.thesis())
    with pytest.raises(ValueError, match="gravity compensation needs a model"):
        PID(gravity=True)
    with pytest.raises(ValueError, match=r"K\[3\] must be positive"):
        SMC(plant, K=(1, 1, 1, -1))
    with pytest.raises(ValueError, match="variant must be one of"):
        FuzzySMC.thesis(variant="A5")


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(control_dt=2.5e-4), r"control_dt \(0.00025 s\) must be an integer multiple of dt"),
    (dict(limit_margin=-0.1), "limit_margin must be non-negative"),
    (dict(u_bound=0.0), "u_bound must be positive"),
    (dict(max_steps=0), "max_steps must be a positive integer"),
    (dict(max_steps=1.5), "max_steps must be a positive integer"),
])
def test_sim_options_validate_themselves(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimOptions(**kwargs)


def test_sim_options_derived_quantities():
    o = SimOptions(dt=1e-4, control_dt=5e-4)
    assert (o.sample_period, o.substeps, o.n_samples(4.0)) == (5e-4, 5, 8001)
    assert SimOptions(dt=1e-3).sample_period == 1e-3  # control_dt defaults to dt


def test_runs_too_long_or_too_large_are_refused_before_allocating():
    from scara_control.sim.batch import simulate_batch

    plant = RigidBodyDynamics(Robot.thesis())
    ref = thesis_scenario().reference
    # 1e9 s at dt = 1e-4: 1e13 steps - refused by the step count, with an estimate, in well under a second
    with pytest.raises(SimulationError, match=r"needs 1e\+13 integration steps \(about .* h at 0.5 us per step\)"):
        simulate(plant, PID(), ref, 1e9)
    # a sample period of 1e-12 s behind a 1e-4 s control period: 1e8 steps per sample
    with pytest.raises(SimulationError, match="more than max_steps"):
        simulate(plant, PID(), ref, 0.2, options=SimOptions(dt=1e-12, control_dt=1e-4))
    # 1e4 s recorded at 1e-4 s: 1e8 samples of 264 bytes = 24.6 GiB, over the 2 GiB default
    with pytest.raises(SimulationError, match=r"records 1e\+08 samples \(24.6 GiB\)"):
        simulate(plant, PID(), ref, 1e4, options=SimOptions(max_steps=10**9))
    # the batch path records nothing, so only the step limit applies to it
    with pytest.raises(SimulationError, match="more than max_steps = 100"):
        simulate_batch(plant, PID(), ref, 1.0, options=SimOptions(max_steps=100))


class _MutableReference:
    """A user reference that is not a frozen built-in: it may change between calls."""

    def __init__(self, level: float) -> None:
        self.level = level

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        z = np.zeros((t.shape[0], 4))
        return z + self.level, z.copy(), z.copy()


def test_reference_evaluated_once_per_grid_and_results_get_copies():
    """The built-in reference is evaluated once per value and control grid and kept (simulate's
    per-call overhead; a sweep builds an equal reference for every run); a result's reference
    arrays are its own, a new grid or a user reference that changed is evaluated again, and the
    same inputs give the same numbers."""
    from scara_control.sim import simulate as S

    plant = ThesisDynamics(Robot.thesis())
    ctrl = ComputedTorque(model=plant)
    ref = thesis_scenario().reference
    calls = []
    original = type(ref)._evaluate

    def counting(self, t):
        calls.append(t.shape[0])
        return original(self, t)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(S, "_REF_CACHE", type(S._REF_CACHE)())  # empty: earlier tests ran the same references
        mp.setattr(S, "_REF_LAST", [None])
        mp.setattr(type(ref), "_evaluate", counting)
        a = simulate(plant, ctrl, ref, 0.01)
        b = simulate(plant, ctrl, thesis_scenario().reference, 0.01)  # equal, not the same object
        c = simulate(plant, ctrl, ref, 0.02)
        other = dataclasses.replace(ref, profiles=(Constant(0.1), *ref.profiles[1:]))
        simulate(plant, ctrl, other, 0.01)  # a different reference on the same grid
    assert calls == [101, 201, 101]
    q_ref_direct = ref.evaluate(a.t).q
    np.testing.assert_array_equal(a.q_ref, q_ref_direct)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(c.q[:101], a.q)
    a.q_ref[:] = 0.0  # a result's arrays belong to it: the next run still sees the reference
    np.testing.assert_array_equal(simulate(plant, ctrl, ref, 0.01).q_ref, q_ref_direct)

    user = _MutableReference(0.1)
    r1 = simulate(plant, ctrl, user, 0.01)
    user.level = 0.2
    r2 = simulate(plant, ctrl, user, 0.01)
    assert r1.q_ref[0, 0] == 0.1 and r2.q_ref[0, 0] == 0.2
    assert not any(k[0] is user for k in S._REF_CACHE)


def test_metadata_summaries_are_kept_per_object_and_handed_out_as_copies():
    """A run's metadata (controller gains, robot, options) is built once per frozen object: the
    kept summary equals a walk of the object's fields, each call gets its own dict, and a
    replaced object describes its new values."""
    plant = ThesisDynamics(Robot.thesis())
    ctrl = FuzzySMC.thesis(plant)
    opts = SimOptions(dt=1e-4, control_dt=1e-3)
    run = simulate(plant, ctrl, thesis_scenario().reference, 0.01, options=opts)
    fields = {f.name: getattr(ctrl, f.name) for f in dataclasses.fields(ctrl) if f.init and f.name != "name"}
    described = run.meta["controller_params"]
    assert described["name"] == "FSMC" and described["type"] == "FuzzySMC"
    assert {k for k in described if k not in ("name", "type")} == set(fields)
    np.testing.assert_array_equal(described["lam"], ctrl.lam)
    assert run.meta["robot"] == {f.name: getattr(plant.robot, f.name) for f in dataclasses.fields(plant.robot)
                                 if f.init}
    assert run.meta["options"]["control_dt"] == 1e-3 and run.meta["options"] == dataclasses.asdict(opts)

    for summary in (ctrl.describe, plant.robot.to_dict, opts.to_dict):
        first = summary()
        first["name" if "name" in first else "dt"] = "changed by a caller"
        assert summary() != first and summary() is not summary()
    assert ctrl.replace(name="tuned").describe()["name"] == "tuned"
    assert plant.robot.replace(m4=5.0).to_dict()["m4"] == 5.0 and plant.robot.to_dict()["m4"] == 3.0
    assert opts.replace(dt=5e-4, control_dt=None).to_dict()["dt"] == 5e-4


def test_bad_values_of_the_python_api_raise_one_line_value_errors():
    """Objects built in Python get the CLI's promise too: an odd value (an array where a number is
    expected, a float as a switch, an overflowing margin) raises one ValueError line naming it."""
    import warnings

    plant = ThesisDynamics(Robot.thesis())
    grid = np.zeros((4, 4))  # its repr spans four lines
    cases = [
        (lambda: SimOptions(dt=grid), "dt must be a real number, got array([[0., 0., 0., 0.], [0., 0., 0., 0.],"),
        (lambda: Robot(name=grid), "name must be a string, got array("),
        (lambda: SMC(plant, gravity=1e308), "gravity must be True or False, got 1e+308"),
        (lambda: ComputedTorque(model=plant, coriolis=float("inf")), "coriolis must be True or False, got inf"),
        (lambda: simulate(plant, SMC.thesis(plant), thesis_scenario().reference, 0.01, q0=grid),
         "q0 must be 4 finite numbers, got array("),
    ]
    for make, start in cases:
        with pytest.raises(ValueError) as info:
            make()
        assert str(info.value).startswith(start) and "\n" not in str(info.value), str(info.value)
    assert len(str(pytest.raises(ValueError, SimOptions, dt=np.zeros((40, 40))).value)) < 120
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # limit_margin = 1e308 is no limit, without an overflow warning
        r = simulate(plant, SMC.thesis(plant), thesis_scenario().reference, 0.01,
                     options=SimOptions(limit_margin=1e308))
    assert r.ok
    assert SMC(plant, gravity=np.bool_(True)).gravity is True  # numpy's bool is a bool
