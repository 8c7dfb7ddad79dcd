"""Reference-trajectory interfaces: samples, scalar profiles, joint trajectories, time validation.

A reference is evaluated once on the simulator's whole control-time grid, so every ``evaluate``
takes a scalar time or a 1-D array of times and is vectorised NumPy. Each reference returns its
position, velocity and acceleration from closed-form expressions (never numerical differences).

Conventions
-----------
``duration``
    The time in s, measured from ``t = 0`` (not from the start of the motion), after which the
    reference is constant; ``math.inf`` for a reference that never comes to rest (a sinusoid, a
    ramp without end). A simulator can use it as a default final time.
Outside its motion interval a profile holds its end values with zero velocity and acceleration.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from scara_control._validation import shown
from scara_control.model.params import JOINT_NAMES

__all__ = [
    "JointSpaceTrajectory",
    "Profile",
    "ProfileSample",
    "Trajectory",
    "TrajectorySample",
    "as_time_array",
]


class TrajectorySample(NamedTuple):
    """Joint reference at one time (arrays of shape (4,)) or at n times (arrays of shape (n, 4)).

    Columns are ``(q1, q2, d3, q4)`` in rad, rad, m, rad (and per second, per second squared).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class ProfileSample(NamedTuple):
    """One scalar coordinate at n times: position, velocity, acceleration, each of shape (n,)."""

    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray


def as_time_array(t: object, name: str = "t") -> tuple[np.ndarray, bool]:
    """Validate times: return ``(times_1d, was_scalar)``.

    Parameters
    ----------
    t : float or array_like, shape (n,)
        Time(s) in s.
    name : str
        Name used in error messages.

    Raises
    ------
    ValueError
        If ``t`` is not numeric, has more than one dimension, or contains NaN or inf.
    """
    try:
        arr = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number or a 1-D array of times, got {shown(t)}") from None
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array of times, got shape {arr.shape}")
    scalar = arr.ndim == 0
    arr = np.atleast_1d(arr)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        where = "" if scalar else f" (first at index {int(bad[0])})"
        raise ValueError(f"{name} must be finite, got {arr[bad[0]]!r}{where}")
    return arr, scalar


class Profile(ABC):
    """A scalar reference ``p(t)`` with analytic first and second time derivatives.

    Subclasses implement :meth:`_evaluate` on a validated 1-D time array and :attr:`duration`.
    """

    def evaluate(self, t: float | np.ndarray) -> ProfileSample:
        """Position, velocity and acceleration at time(s) ``t`` (s).

        Returns 1-D arrays: shape (n,) for n times, shape (1,) for a scalar ``t``.

        Raises
        ------
        ValueError
            If ``t`` is not a finite scalar or 1-D array.
        """
        ts, _ = as_time_array(t)
        return self._evaluate(ts)

    def __call__(self, t: float | np.ndarray) -> ProfileSample:
        """Same as :meth:`evaluate`."""
        return self.evaluate(t)

    @property
    @abstractmethod
    def duration(self) -> float:
        """Time (s, from t = 0) after which the profile is constant; ``math.inf`` if never."""

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> ProfileSample:
        """Evaluate on a validated, finite 1-D float64 array."""


class Trajectory(ABC):
    """A joint-space reference ``q(t)`` for ``(q1, q2, d3, q4)`` with analytic ``qd`` and ``qdd``.

    Subclasses implement :meth:`_evaluate` (validated 1-D times -> three (n, 4) arrays) and
    :attr:`duration`.
    """

    def evaluate(self, t: float | np.ndarray) -> TrajectorySample:
        """Reference at time(s) ``t`` (s).

        Parameters
        ----------
        t : float or array_like, shape (n,)

        Returns
        -------
        TrajectorySample
            ``(q, qd, qdd)``, each of shape (4,) for a scalar ``t`` and (n, 4) for an array.

        Raises
        ------
        ValueError
            If ``t`` is not a finite scalar or 1-D array.
        """
        ts, scalar = as_time_array(t)
        q, qd, qdd = self._evaluate(ts)
        if scalar:
            return TrajectorySample(q[0], qd[0], qdd[0])
        return TrajectorySample(q, qd, qdd)

    def __call__(self, t: float | np.ndarray) -> TrajectorySample:
        """Same as :meth:`evaluate`."""
        return self.evaluate(t)

    @property
    @abstractmethod
    def duration(self) -> float:
        """Time (s, from t = 0) after which the reference is constant; ``math.inf`` if never."""

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> TrajectorySample:
        """Evaluate on a validated, finite 1-D float64 array; return (n, 4) arrays."""


@dataclass(frozen=True)
class JointSpaceTrajectory(Trajectory):
    """Four independent scalar profiles, one per joint, in the order ``(q1, q2, d3, q4)``.

    Parameters
    ----------
    profiles : sequence of 4 Profile
        Profiles for q1 (rad), q2 (rad), d3 (m, positive downward) and q4 (rad).

    Raises
    ------
    ValueError
        If there are not exactly four profiles or one of them is not a :class:`Profile`.

    Notes
    -----
    Joint limits are not checked here (the trajectory does not know the robot); check
    ``robot.within_limits(traj(t).q)`` on the simulation grid if needed.
    """

    profiles: tuple[Profile, ...]

    def __post_init__(self) -> None:
        profiles = self.profiles
        if isinstance(profiles, Profile) or not isinstance(profiles, Sequence):
            raise ValueError(
                f"profiles must be a sequence of 4 Profile objects (q1, q2, d3, q4), got {profiles!r}"
            )
        profiles = tuple(profiles)
        if len(profiles) != 4:
            raise ValueError(
                f"profiles must hold exactly 4 profiles, one per joint (q1, q2, d3, q4), got {len(profiles)}"
            )
        for i, p in enumerate(profiles):
            if not isinstance(p, Profile):
                raise ValueError(f"profiles[{i}] ({JOINT_NAMES[i]}) must be a Profile, got {p!r}")
        object.__setattr__(self, "profiles", profiles)

    @property
    def duration(self) -> float:
        """The largest duration of the four profiles (``math.inf`` if any is unbounded)."""
        return max(p.duration for p in self.profiles)

    def _evaluate(self, t: np.ndarray) -> TrajectorySample:
        samples = [p._evaluate(t) for p in self.profiles]
        return TrajectorySample(
            np.column_stack([s.p for s in samples]),
            np.column_stack([s.pd for s in samples]),
            np.column_stack([s.pdd for s in samples]),
        )
