"""Sliding surfaces PD, PI and PID (thesis eqs. 3.4-3.6, 4.2), per joint, with the integral of
the tracking error as explicit controller state.

With ``e = q_d - q`` (eq. 4.1) and ``I = int_0^t e dt``::

    s_PD  = ed + lam e                       (3.4)
    s_PI  =      lam e + (lam/2)^2 I         (3.5)
    s_PID = ed + lam e + (lam/2)^2 I         (3.6, 4.2)

For PD and PID ``s dot = (qdd_d - qdd) + v`` with the known part ``v = lam ed (+ (lam/2)^2 e)``;
they have relative degree one with respect to the torque. ``s_PI`` does not contain ``ed``, so
its derivative does not contain ``qdd`` (relative degree two): it cannot be used with the
reaching-law design of ch. 4, and the controllers reject it.

On ``s = 0`` the PID surface gives ``ed + lam e + (lam/2)^2 I = 0``, i.e. (differentiating)
``edd + lam ed + (lam/2)^2 e = 0``: a double pole at ``-lam/2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scara_control._jit import njit
from scara_control._validation import check_vector

__all__ = ["SlidingSurface", "SURFACE_PD", "SURFACE_PI", "SURFACE_PID", "surface_value", "surface_known_rate"]

SURFACE_PD, SURFACE_PI, SURFACE_PID = 0, 1, 2
_KINDS = {"PD": SURFACE_PD, "PI": SURFACE_PI, "PID": SURFACE_PID}


@njit(forceinline=True)
def surface_value(kind, lam, e, ed, ie):
    """Scalar sliding variable of one joint (``kind`` = SURFACE_PD / PI / PID)."""
    if kind == SURFACE_PD:
        return ed + lam * e
    if kind == SURFACE_PI:
        return lam * e + 0.25 * lam * lam * ie
    return ed + lam * e + 0.25 * lam * lam * ie


@njit(forceinline=True)
def surface_known_rate(kind, lam, e, ed):
    """The part ``v`` of ``s dot = (qdd_d - qdd) + v`` that does not involve accelerations."""
    if kind == SURFACE_PD:
        return lam * ed
    return lam * ed + 0.25 * lam * lam * e


@dataclass(frozen=True)
class SlidingSurface:
    """A per-joint sliding surface ``s(e, ed, I)``.

    Parameters
    ----------
    kind : {"PID", "PD", "PI"}
    lam : float or sequence of 4 floats
        Slope ``lambda`` > 0 per joint, 1/s.
    """

    kind: str = "PID"
    lam: tuple[float, float, float, float] = (40.0, 40.0, 60.0, 60.0)

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"surface kind must be one of {sorted(_KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "lam", check_vector("lam", self.lam, positive=True))

    @property
    def code(self) -> int:
        return _KINDS[self.kind]

    @property
    def relative_degree_one(self) -> bool:
        """Whether ``s dot`` contains the joint acceleration (PD, PID: yes; PI: no)."""
        return self.kind != "PI"

    def value(self, e: np.ndarray, ed: np.ndarray, ie: np.ndarray) -> np.ndarray:
        """``s`` for errors of shape (..., 4)."""
        lam = np.asarray(self.lam)
        e, ed, ie = np.asarray(e, float), np.asarray(ed, float), np.asarray(ie, float)
        if self.kind == "PD":
            return ed + lam * e
        if self.kind == "PI":
            return lam * e + (lam / 2) ** 2 * ie
        return ed + lam * e + (lam / 2) ** 2 * ie

    def double_pole(self) -> np.ndarray:
        """Closed-loop error poles on ``s = 0``: ``-lam/2`` (double) for PID, ``-lam`` for PD."""
        lam = np.asarray(self.lam)
        return -lam / 2 if self.kind == "PID" else -lam
