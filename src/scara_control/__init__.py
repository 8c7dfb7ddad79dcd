"""scara-control: simulation and trajectory-tracking control of a 4-DOF SCARA robot arm.

Public API (everything else is internal and may change). Each name is imported from its module
when first used, so ``import scara_control`` loads no compiled kernels and no plotting library:

>>> from scara_control import Robot, RigidBodyDynamics, FuzzySMC, simulate, thesis_scenario
>>> robot = Robot.thesis()
>>> plant = RigidBodyDynamics(robot)
>>> scenario = thesis_scenario()
>>> result = simulate(plant, FuzzySMC.thesis(plant), scenario.reference, 0.1)
>>> result.ok
True
"""

from typing import TYPE_CHECKING

from scara_control._lazy import lazy_exports

__version__ = "0.1.0"

_WHERE = {
    "PID": "control.controllers",
    "SMC": "control.controllers",
    "BoundaryLayerSMC": "control.controllers",
    "CompiledController": "control.controllers",
    "ComputedTorque": "control.controllers",
    "Controller": "control.controllers",
    "ControlStep": "control.controllers",
    "ExponentialSMC": "control.controllers",
    "FuzzySMC": "control.controllers",
    "SlidingModeController": "control.controllers",
    "SuperTwistingSMC": "control.controllers",
    "FuzzyGainScheduler": "control.fuzzy",
    "Scenario": "trajectory.thesis",
    "thesis_reference": "trajectory.thesis",
    "thesis_scenario": "trajectory.thesis",
    "MetricOptions": "metrics",
    "Metrics": "metrics",
    "compute_metrics": "metrics",
    "DynamicsModel": "model.dynamics",
    "RigidBodyDynamics": "model.dynamics",
    "ThesisDynamics": "model.dynamics",
    "dynamics_model": "model.dynamics",
    "JointLimitError": "model.kinematics",
    "UnreachableError": "model.kinematics",
    "JOINT_NAMES": "model.params",
    "JOINT_UNITS": "model.params",
    "Robot": "model.params",
    "SimOptions": "sim.options",
    "Actuator": "sim.perturbations",
    "Disturbance": "sim.perturbations",
    "Friction": "sim.perturbations",
    "Perturbations": "sim.perturbations",
    "SensorNoise": "sim.perturbations",
    "Result": "sim.result",
    "SimulationError": "sim.simulate",
    "simulate": "sim.simulate",
}
"""Public name -> the module (under scara_control) that defines it."""

__all__ = [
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
    "JOINT_NAMES",
    "JOINT_UNITS",
    "JointLimitError",
    "MetricOptions",
    "Metrics",
    "PID",
    "Perturbations",
    "Result",
    "RigidBodyDynamics",
    "Robot",
    "SMC",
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
__getattr__, __dir__ = lazy_exports(__name__, {k: f"{__name__}.{v}" for k, v in _WHERE.items()})

if TYPE_CHECKING:  # the same names, for type checkers and editors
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
    from scara_control.metrics import MetricOptions, Metrics, compute_metrics
    from scara_control.model.dynamics import DynamicsModel, RigidBodyDynamics, ThesisDynamics, dynamics_model
    from scara_control.model.kinematics import JointLimitError, UnreachableError
    from scara_control.model.params import JOINT_NAMES, JOINT_UNITS, Robot
    from scara_control.sim.options import SimOptions
    from scara_control.sim.perturbations import Actuator, Disturbance, Friction, Perturbations, SensorNoise
    from scara_control.sim.result import Result
    from scara_control.sim.simulate import SimulationError, simulate
    from scara_control.trajectory.thesis import Scenario, thesis_reference, thesis_scenario
