"""Cross-check of RigidBodyDynamics and the kinematics against MuJoCo, on the exported MJCF.

MuJoCo loads the MJCF written by :func:`scara_control.model.export.to_mjcf`. Checked: compiled
masses and inertias, the mass matrix (``mj_fullM``) and bias forces (``qfrc_bias = C qd + G``) at
random states, and a 1 s open-loop, torque-driven simulation integrated by MuJoCo's RK4 and by a
separately written RK4 on :meth:`RigidBodyDynamics.forward` with the same step and zero-order
hold, which must agree to 1e-6 in q and qd over the whole run. The tool site must follow
``robot.fk``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from conftest import CROSSCHECK_ROBOTS as ROBOTS  # noqa: E402
from conftest import rel_error  # noqa: E402
from scara_control.model import export  # noqa: E402
from scara_control.model.dynamics import RigidBodyDynamics  # noqa: E402
from scara_control.model.params import Robot  # noqa: E402

N_STATES = 250
RTOL = 1e-9
DT = 1e-4
T_END = 1.0
STATE_TOL = 1e-6



def _full_mass_matrix(m: object, d: object) -> np.ndarray:
    M = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, M)  # MuJoCo >= 4.0: (model, data, dst)
    except TypeError:
        mujoco.mj_fullM(m, M, d.qM)  # MuJoCo 3.x: (model, dst, qM)
    return M


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def case(request: pytest.FixtureRequest) -> dict:
    robot = ROBOTS[request.param]
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf(timestep=DT, integrator="RK4"))
    return {"robot": robot, "model": model, "dyn": RigidBodyDynamics(robot),
            "name": request.param, "seed": 7 + sorted(ROBOTS).index(request.param)}


def test_compiled_model(case: dict) -> None:
    m, robot = case["model"], case["robot"]
    assert (m.nq, m.nv, m.nu) == (4, 4, 4)
    np.testing.assert_array_equal(m.body_mass, [0.0, robot.m1, robot.m2, robot.m3, robot.m4])
    I = np.array([robot.I1, robot.I2, robot.I3, robot.I4])
    np.testing.assert_array_equal(m.body_inertia[1:], np.repeat(I[:, None], 3, axis=1))
    np.testing.assert_array_equal(m.body_ipos[1:, 0], [robot.r1, robot.r2, 0.0, 0.0])
    np.testing.assert_array_equal(m.body_ipos[1:, 1:], 0.0)
    np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -robot.g])
    assert m.opt.timestep == DT
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert not m.jnt_limited.any()
    for field in ("dof_damping", "dof_armature", "dof_frictionloss", "jnt_stiffness"):
        np.testing.assert_array_equal(getattr(m, field), 0.0, err_msg=field)
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)
    assert not m.actuator_ctrllimited.any()
    np.testing.assert_array_equal(m.jnt_axis[2], [0.0, 0.0, -1.0])


def test_mass_matrix_and_bias(case: dict) -> None:
    m, robot, dyn = case["model"], case["robot"], case["dyn"]
    d = mujoco.MjData(m)
    rng = np.random.default_rng(case["seed"])
    lo, hi = robot.limits
    Q = rng.uniform(lo, hi, size=(N_STATES, 4))
    QD = rng.normal(0.0, 2.0, size=(N_STATES, 4))
    M_ours = dyn.mass_matrix(Q)
    bias_ours = dyn.coriolis(Q, QD) + dyn.gravity(Q)
    err_M = err_b = 0.0
    for k in range(N_STATES):
        d.qpos[:] = Q[k]
        d.qvel[:] = QD[k]
        mujoco.mj_forward(m, d)
        err_M = max(err_M, rel_error(M_ours[k] - _full_mass_matrix(m, d), _full_mass_matrix(m, d)))
        err_b = max(err_b, rel_error(bias_ours[k] - d.qfrc_bias, d.qfrc_bias))
    print(f"\n[{case['name']}] max relative error vs MuJoCo: M {err_M:.2e}, "
          f"bias (C qd + G) {err_b:.2e}")
    assert err_M < RTOL, f"mass matrix: relative error {err_M:.3e} vs mj_fullM"
    assert err_b < RTOL, f"C qd + G: relative error {err_b:.3e} vs qfrc_bias"


def _torque(robot: Robot, t: float) -> np.ndarray:
    """Smooth deterministic open-loop torques (N m, N); joint 3 roughly holds the quill up."""
    w = 2.0 * math.pi
    return np.array([
        6.0 * math.sin(w * 0.7 * t) + 2.0 * math.sin(w * 1.9 * t + 0.4),
        3.0 * math.sin(w * 1.1 * t + 0.3) - 1.5 * math.cos(w * 2.3 * t),
        -(robot.m3 + robot.m4) * robot.g * (1.0 + 0.05 * math.cos(w * 1.3 * t)),
        0.2 * math.sin(w * 1.7 * t) + 0.1 * math.cos(w * 0.9 * t),
    ])


def _rk4_step(dyn: RigidBodyDynamics, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
              h: float) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of ``(q, qd)' = (qd, forward(q, qd, tau))``, tau held constant."""
    k1q, k1v = qd, dyn.forward(q, qd, tau)
    k2q = qd + 0.5 * h * k1v
    k2v = dyn.forward(q + 0.5 * h * k1q, k2q, tau)
    k3q = qd + 0.5 * h * k2v
    k3v = dyn.forward(q + 0.5 * h * k2q, k3q, tau)
    k4q = qd + h * k3v
    k4v = dyn.forward(q + h * k3q, k4q, tau)
    q_next = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
    qd_next = qd + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return q_next, qd_next


def test_open_loop_simulation(case: dict, record_property: pytest.RecordProperty) -> None:
    m, robot, dyn = case["model"], case["robot"], case["dyn"]
    d = mujoco.MjData(m)
    lo, hi = robot.limits
    q_init = lo + np.array([0.45, 0.6, 0.5, 0.5]) * (hi - lo)
    q, qd = q_init.copy(), np.array([0.3, -0.4, 0.0, 0.5])
    d.qpos[:] = q
    d.qvel[:] = qd
    n_steps = round(T_END / DT)
    err_q = err_qd = err_site = 0.0
    travel = np.zeros(4)
    for n in range(n_steps):
        tau = _torque(robot, n * DT)  # zero-order hold over [t_n, t_n + DT)
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
        q, qd = _rk4_step(dyn, q, qd, tau, DT)
        err_q = max(err_q, float(np.max(np.abs(d.qpos - q))))
        err_qd = max(err_qd, float(np.max(np.abs(d.qvel - qd))))
        travel = np.maximum(travel, np.abs(q - q_init))
        if n % 20 == 0 or n == n_steps - 1:
            # After an RK4 step MuJoCo's derived quantities (site_xpos, ...) belong to the last
            # Runge-Kutta stage (q_n + h k3), not to the new qpos: recompute the kinematics of the
            # current state before reading the site.
            mujoco.mj_kinematics(m, d)
            T = robot.fk(d.qpos)
            err_site = max(err_site,
                           float(np.max(np.abs(d.site_xpos[0] - T[:3, 3]))),
                           float(np.max(np.abs(d.site_xmat[0] - T[:3, :3].ravel()))))
    assert d.time == pytest.approx(T_END, abs=1e-12)
    print(f"\n[{case['name']}] open loop over {T_END} s (RK4, dt = {DT}): max |q error| "
          f"{err_q:.2e}, max |qd error| {err_qd:.2e}, max tool site error {err_site:.2e}; "
          f"max joint travel {np.array2string(travel, precision=3)}")
    record_property("max_q_error", err_q)
    record_property("max_qd_error", err_qd)
    record_property("max_site_error", err_site)
    # The motion must be non-trivial (all joints move) yet moderate (quill stays in range).
    assert np.all(travel > 0.01)
    assert lo[2] <= q[2] <= hi[2]
    assert err_q < STATE_TOL, f"max |q_mujoco - q_ours| = {err_q:.3e} over {T_END} s"
    assert err_qd < STATE_TOL, f"max |qd_mujoco - qd_ours| = {err_qd:.3e} over {T_END} s"
    assert err_site < 1e-12, f"tool site pose differs from robot.fk by {err_site:.3e}"


def test_exporter_validation(tmp_path: Path) -> None:
    robot = Robot.thesis()
    for bad in (0.0, -1e-3, math.inf, math.nan):
        with pytest.raises(ValueError, match="timestep"):
            robot.to_mjcf(timestep=bad)
    for bad in ("rk4", "RK45", ""):
        with pytest.raises(ValueError, match="integrator"):
            robot.to_mjcf(integrator=bad)
    integrators = ["Euler", "RK4", "implicit", "implicitfast"]
    if hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):  # MuJoCo >= 4.0
        integrators.append("discrete")
    for integrator in integrators:
        m = mujoco.MjModel.from_xml_string(robot.to_mjcf(timestep=2e-3, integrator=integrator))
        assert m.opt.timestep == 2e-3
    with pytest.raises(ValueError, match="robot"):
        export.to_mjcf("not a robot")
    with pytest.raises(ValueError, match="robot"):
        export.to_urdf(None)
    target = tmp_path / "a" / "b" / "scara.xml"
    text = robot.to_mjcf(target)
    assert target.read_text() == text
    mujoco.MjModel.from_xml_path(str(target))
    urdf = tmp_path / "c" / "scara.urdf"
    assert robot.to_urdf(urdf) == urdf.read_text()
    with pytest.raises(ValueError, match="path"):
        robot.to_mjcf(tmp_path)  # a directory, not a file
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError, match="cannot write"):
        robot.to_urdf(blocker / "scara.urdf")  # parent is a regular file
