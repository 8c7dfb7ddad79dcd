"""scara-control: simulation and trajectory-tracking control of a 4-DOF SCARA robot arm.

Public API (everything else is internal and may change):

>>> from scara_control import Robot, RigidBodyDynamics, FuzzySMC, simulate, thesis_scenario
>>> robot = Robot.thesis()
>>> plant = RigidBodyDynamics(robot)
>>> scenario = thesis_scenario()
>>> result = simulate(plant, FuzzySMC.thesis(plant), scenario.reference, 0.1)
>>> result.ok
True
"""

from scara_control.control.controllers import (
    PID,
    SMC,
    BoundaryLayerSMC,
    CompiledController,
    ComputedTorque,
    Controller,
    ControlStep,
    ExponentialSMC,
    FuzzySMC,
    SlidingModeController,
    SuperTwistingSMC,
)
from scara_control.control.fuzzy import FuzzyGainScheduler
from scara_control.experiments.scenarios import Scenario, thesis_reference, thesis_scenario
from scara_control.metrics import MetricOptions, Metrics, compute_metrics
from scara_control.model.dynamics import (
    DynamicsModel,
    RigidBodyDynamics,
    ThesisDynamics,
    dynamics_model,
)
from scara_control.model.kinematics import JointLimitError, UnreachableError
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS, Robot
from scara_control.sim.options import SimOptions
from scara_control.sim.perturbations import Actuator, Disturbance, Friction, Perturbations, SensorNoise
from scara_control.sim.result import Result
from scara_control.sim.simulate import SimulationError, simulate

__version__ = "0.1.0"

__all__ = [
    "JOINT_NAMES",
    "JOINT_UNITS",
    "PID",
    "SMC",
    "Actuator",
    "BoundaryLayerSMC",
    "CompiledController",
    "ComputedTorque",
    "ControlStep",
    "Controller",
    "Disturbance",
    "DynamicsModel",
    "ExponentialSMC",
    "Friction",
    "FuzzyGainScheduler",
    "FuzzySMC",
    "JointLimitError",
    "MetricOptions",
    "Metrics",
    "Perturbations",
    "Result",
    "RigidBodyDynamics",
    "Robot",
    "Scenario",
    "SensorNoise",
    "SimOptions",
    "SimulationError",
    "SlidingModeController",
    "SuperTwistingSMC",
    "ThesisDynamics",
    "UnreachableError",
    "compute_metrics",
    "dynamics_model",
    "simulate",
    "thesis_reference",
    "thesis_scenario",
    "__version__",
]
