"""The controller step interface driving an external simulator: MuJoCo, on the exported MJCF.

This is the documented use outside our simulator (README, docs/controllers.md): the same
FSMC object, its state explicit, closes the loop around MuJoCo; the result must equal our own
simulation of the rigid-body plant (same RK4, same step, zero-order hold).
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from scara_control import RigidBodyDynamics, Robot, SimOptions  # noqa: E402
from scara_control.control.controllers import FuzzySMC  # noqa: E402
from scara_control.sim.simulate import simulate  # noqa: E402
from scara_control.trajectory.thesis import thesis_scenario  # noqa: E402


def test_fsmc_drives_mujoco_like_our_simulator():
    robot = Robot.thesis()
    plant = RigidBodyDynamics(robot)
    controller = FuzzySMC.thesis(plant)  # controller model: the rigid-body model, gravity dropped
    sc = thesis_scenario("offset")
    q0, qd0 = sc.initial_state()
    dt, T = 1e-4, 0.5

    model = mujoco.MjModel.from_xml_string(robot.to_mjcf(timestep=dt, integrator="RK4"))
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    data.qvel[:] = qd0
    state = controller.initial_state()
    n = int(round(T / dt)) + 1
    q_log = np.empty((n, 4))
    for i in range(n):
        t = i * dt
        ref = sc.reference.evaluate(t)
        out = controller.step(t, data.qpos.copy(), data.qvel.copy(), ref, state)
        state = out.state
        q_log[i] = data.qpos
        data.ctrl[:] = out.u
        mujoco.mj_step(model, data)

    ours = simulate(plant, controller, sc.reference, T, options=SimOptions(dt=dt), q0=q0, qd0=qd0)
    np.testing.assert_allclose(q_log, ours.q, atol=1e-9)
    assert np.abs(ours.e[-1]).max() < 1e-3  # and it tracks
