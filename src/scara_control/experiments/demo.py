"""``scara demo``: the thesis robot's kinematics and both dynamics models at a glance, and a plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from scara_control.model.dynamics import RigidBodyDynamics, ThesisDynamics
from scara_control.model.kinematics import tool_pose
from scara_control.model.params import Robot

__all__ = ["run_demo", "arm_figure"]


def arm_figure(robot: Robot, configs: dict[str, np.ndarray]) -> Figure:
    """Top view of the arm in the given configurations, with the reachable annulus."""
    fig = Figure(figsize=(5.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    th = np.linspace(0, 2 * np.pi, 400)
    for rad in (robot.a1 + robot.a2, abs(robot.a1 - robot.a2)):
        ax.plot(rad * np.cos(th), rad * np.sin(th), color="0.7", lw=0.8)
    for label, q in configs.items():
        x1, y1 = robot.a1 * np.cos(q[0]), robot.a1 * np.sin(q[0])
        x2, y2, _, _ = tool_pose(robot, q)
        ax.plot([0, x1, x2], [0, y1, y2], "o-", lw=2.5, label=f"{label}: q = {np.round(q, 3)}")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{robot.name} SCARA, top view (workspace annulus in grey)")
    ax.legend(fontsize=7, loc="lower left")
    return fig


def run_demo(out: Path, *, fmt: str = "png") -> Path:
    """Print FK/IK and dynamics of ``Robot.thesis()`` and write ``out/arm.<fmt>``."""
    np.set_printoptions(precision=4, suppress=True)
    robot = Robot.thesis()
    q = np.array([0.4, 0.9, 0.1, -0.3])
    qd = np.array([0.5, -0.8, 0.05, 1.0])
    T = robot.fk(q)
    print(f"Robot: {robot}")
    print(f"\nq = {q}  (q1 rad, q2 rad, d3 m, q4 rad)")
    print(f"fk(q) =\n{T}")
    right = robot.ik(T, elbow="right")
    left = robot.ik(T, elbow="left")
    print(f"ik(fk(q), elbow='right') = {right}")
    print(f"ik(fk(q), elbow='left')  = {left}")
    print(f"jacobian(q) (rows vx vy vz wx wy wz) =\n{robot.jacobian(q)}")
    for model in (RigidBodyDynamics(robot), ThesisDynamics(robot)):
        print(f"\n[{model.name} dynamics] at qd = {qd}")
        print(f"M(q) =\n{model.mass_matrix(q)}")
        print(f"C(q, qd) qd = {model.coriolis(q, qd)}")
        print(f"G(q) = {model.gravity(q)}")
        print(f"forward(q, qd, tau=0) = {model.forward(q, qd, np.zeros(4))}")
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"arm.{fmt}"
    arm_figure(robot, {"elbow right": right, "elbow left": left}).savefig(path, dpi=120)
    print(f"\nwrote {path}")
    return path
