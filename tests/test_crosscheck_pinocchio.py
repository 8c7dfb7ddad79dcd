"""Cross-check of RigidBodyDynamics and the kinematics against Pinocchio, on the exported URDF.

Pinocchio (an independent spatial-algebra implementation: CRBA, RNEA, ABA) loads the URDF written
by :func:`scara_control.model.export.to_urdf`; M, C qd, G, forward dynamics and the tool frame
placement must agree with ours to round-off, for the thesis robot and for a deliberately
asymmetric one (centres of mass off mid-link, unequal masses and inertias, g = 9.81).
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from conftest import CROSSCHECK_ROBOTS as ROBOTS  # noqa: E402
from conftest import rel_error  # noqa: E402
from scara_control.model.dynamics import RigidBodyDynamics  # noqa: E402

N_STATES = 250
RTOL = 1e-9



@pytest.fixture(scope="module", params=sorted(ROBOTS))
def case(request: pytest.FixtureRequest) -> dict:
    robot = ROBOTS[request.param]
    model = pin.buildModelFromXML(robot.to_urdf())
    model.gravity.linear = np.array([0.0, 0.0, -robot.g])
    rng = np.random.default_rng(20240611 + sorted(ROBOTS).index(request.param))
    lo, hi = robot.limits
    q = rng.uniform(lo, hi, size=(N_STATES, 4))
    qd = rng.normal(0.0, 2.0, size=(N_STATES, 4))
    tau = rng.normal(0.0, 20.0, size=(N_STATES, 4))
    return {"robot": robot, "model": model, "data": model.createData(), "q": q, "qd": qd,
            "tau": tau, "dyn": RigidBodyDynamics(robot), "name": request.param}


def test_model_structure(case: dict) -> None:
    model = case["model"]
    assert (model.nq, model.nv) == (4, 4)
    assert [model.names[i] for i in range(1, model.njoints)] == ["q1", "q2", "d3", "q4"]
    robot = case["robot"]
    masses = [model.inertias[i].mass for i in range(1, model.njoints)]
    np.testing.assert_array_equal(masses, [robot.m1, robot.m2, robot.m3, robot.m4])
    np.testing.assert_array_equal(model.lowerPositionLimit, robot.q_min)
    np.testing.assert_array_equal(model.upperPositionLimit, robot.q_max)


def test_mass_coriolis_gravity(case: dict) -> None:
    model, data, dyn = case["model"], case["data"], case["dyn"]
    M_ours = dyn.mass_matrix(case["q"])
    C_ours = dyn.coriolis(case["q"], case["qd"])
    G_ours = dyn.gravity(case["q"])
    err = {"M": 0.0, "Cqd": 0.0, "G": 0.0}
    for k, (q, qd) in enumerate(zip(case["q"], case["qd"], strict=True)):
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T  # CRBA fills the upper triangle only
        G = pin.computeGeneralizedGravity(model, data, q).copy()
        Cqd = pin.nonLinearEffects(model, data, q, qd).copy() - G
        err["M"] = max(err["M"], rel_error(M_ours[k] - M, M))
        err["Cqd"] = max(err["Cqd"], rel_error(C_ours[k] - Cqd, Cqd))
        err["G"] = max(err["G"], rel_error(G_ours[k] - G, G))
    print(f"\n[{case['name']}] max relative error vs Pinocchio: "
          + ", ".join(f"{k} {v:.2e}" for k, v in err.items()))
    for k, v in err.items():
        assert v < RTOL, f"{k}: relative error {v:.3e} vs Pinocchio"


def test_coriolis_without_gravity(case: dict) -> None:
    """Same C qd through RNEA with zero acceleration and zero gravity (a second route)."""
    model, dyn = case["model"], case["dyn"]
    model0 = model.copy()
    model0.gravity.linear = np.zeros(3)
    data0 = model0.createData()
    C_ours = dyn.coriolis(case["q"], case["qd"])
    worst = 0.0
    for k, (q, qd) in enumerate(zip(case["q"], case["qd"], strict=True)):
        Cqd = pin.rnea(model0, data0, q, qd, np.zeros(4)).copy()
        worst = max(worst, rel_error(C_ours[k] - Cqd, Cqd))
    assert worst < RTOL, f"C qd (RNEA, g = 0): relative error {worst:.3e}"


def test_forward_dynamics(case: dict) -> None:
    model, data, dyn = case["model"], case["data"], case["dyn"]
    qdd_ours = dyn.forward(case["q"], case["qd"], case["tau"])
    worst = 0.0
    for k in range(N_STATES):
        qdd = pin.aba(model, data, case["q"][k], case["qd"][k], case["tau"][k]).copy()
        worst = max(worst, rel_error(qdd_ours[k] - qdd, qdd))
    print(f"\n[{case['name']}] max relative error of forward dynamics vs pinocchio.aba: "
          f"{worst:.2e}")
    assert worst < RTOL, f"forward dynamics: relative error {worst:.3e} vs pinocchio.aba"


def test_tool_frame_matches_fk(case: dict) -> None:
    model, data, robot = case["model"], case["data"], case["robot"]
    fid = model.getFrameId("tool")
    T_ours = robot.fk(case["q"])
    worst = 0.0
    for k, q in enumerate(case["q"]):
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[fid].homogeneous
        worst = max(worst, float(np.max(np.abs(T - T_ours[k]))))
    assert worst < 1e-12, f"tool frame placement differs from robot.fk by {worst:.3e}"
