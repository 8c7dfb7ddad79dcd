"""Shared fixtures: the thesis robot, a deliberately asymmetric robot, seeded random states."""

from __future__ import annotations

import numpy as np
import pytest

from scara_control.model.params import Robot


@pytest.fixture
def thesis_robot() -> Robot:
    return Robot.thesis()


@pytest.fixture
def odd_robot() -> Robot:
    """A robot with no symmetry or coincidence to hide sign or index errors."""
    return Robot(
        a1=0.47, a2=0.33, m1=9.1, m2=6.3, m3=1.7, m4=2.9,
        I1=0.21, I2=0.17, I3=0.031, I4=0.012, r1=0.19, r2=0.23, g=9.81, name="odd",
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def random_q(robot: Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    lo, hi = robot.limits
    return rng.uniform(lo, hi, size=(n, 4))


CROSSCHECK_ROBOTS = {
    "thesis": Robot.thesis(),
    "asymmetric": Robot(
        a1=0.62, a2=0.37, m1=9.3, m2=5.1, m3=1.7, m4=2.45,
        I1=0.41, I2=0.137, I3=0.0123, I4=0.0311, r1=0.19, r2=0.29, g=9.81,
        q_min=(-2.9, -2.2, 0.02, -3.0), q_max=(2.6, 2.4, 0.35, 2.8), name="asymmetric",
    ),
}
"""Robots for the Pinocchio and MuJoCo cross-checks: the thesis's and one without symmetries."""


def rel_error(diff: np.ndarray, ref: np.ndarray) -> float:
    """``|diff| / |ref|`` (2-norms), guarded against a zero reference."""
    return float(np.linalg.norm(diff) / max(np.linalg.norm(ref), 1e-300))
