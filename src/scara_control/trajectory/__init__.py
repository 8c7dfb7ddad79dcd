"""Reference trajectories with analytic q, qd, qdd: scalar profiles, joint-space and Cartesian paths.

>>> from scara_control.trajectory import JointSpaceTrajectory, Quintic, Sinusoid, SmoothRamp, Constant
>>> ref = JointSpaceTrajectory([
...     Quintic(0.0, 1.0, 0.0, 2.0),            # q1, rad
...     Sinusoid(0.3, 0.5),                     # q2, rad
...     SmoothRamp(0.0, 0.2, 0.0, 4.0, 0.5),    # d3, m
...     Constant(0.0),                          # q4, rad
... ])
>>> ref(1.0).q.shape, ref([0.0, 0.5, 1.0]).qd.shape
((4,), (3, 4))

Modules: :mod:`.base` (interfaces), :mod:`.profiles` (scalar profiles), :mod:`.task_space`
(task-to-joint mapping, ``task_jacobian_dot``), :mod:`.cartesian` (line, circle), :mod:`.thesis`
(the thesis's reference and scenario).
"""

from scara_control.trajectory.base import (
    JointSpaceTrajectory,
    Profile,
    ProfileSample,
    Trajectory,
    TrajectorySample,
)
from scara_control.trajectory.cartesian import CartesianCircle, CartesianLine
from scara_control.trajectory.profiles import Constant, LinearRamp, Quintic, Sinusoid, SmoothRamp, ViaPoints
from scara_control.trajectory.task_space import (
    SINGULARITY_MARGIN,
    CartesianTrajectory,
    TaskSample,
    task_jacobian_dot,
)
from scara_control.trajectory.thesis import THESIS_OFFSET, Scenario, thesis_reference, thesis_scenario

__all__ = [
    "SINGULARITY_MARGIN",
    "THESIS_OFFSET",
    "CartesianCircle",
    "CartesianLine",
    "CartesianTrajectory",
    "Constant",
    "JointSpaceTrajectory",
    "LinearRamp",
    "Profile",
    "ProfileSample",
    "Quintic",
    "Scenario",
    "Sinusoid",
    "SmoothRamp",
    "TaskSample",
    "Trajectory",
    "TrajectorySample",
    "ViaPoints",
    "task_jacobian_dot",
    "thesis_reference",
    "thesis_scenario",
]
