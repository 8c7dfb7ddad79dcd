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
