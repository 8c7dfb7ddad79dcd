"""scara-control: simulation and trajectory-tracking control of a 4-DOF SCARA robot arm.

Public API (everything else is internal and may change):

>>> from scara_control import Robot, RigidBodyDynamics, ThesisDynamics
>>> robot = Robot.thesis()
>>> T = robot.fk([0.3, 0.5, 0.1, 0.0])          # 4x4 base-to-tool transform
>>> q = robot.ik(T, elbow="right")              # back to joint space
>>> M = RigidBodyDynamics(robot).mass_matrix(q)  # 4x4 joint-space inertia
"""

from scara_control.model.dynamics import (
    DynamicsModel,
    RigidBodyDynamics,
    ThesisDynamics,
    dynamics_model,
)
from scara_control.model.kinematics import JointLimitError, UnreachableError
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS, Robot

__version__ = "0.1.0"

__all__ = [
    "JOINT_NAMES",
    "JOINT_UNITS",
    "DynamicsModel",
    "JointLimitError",
    "RigidBodyDynamics",
    "Robot",
    "ThesisDynamics",
    "UnreachableError",
    "dynamics_model",
    "__version__",
]
