"""Joint-space dynamics ``M(q) qdd + C(q, qd) qd + G(q) = tau``: two models behind one interface.

* :class:`RigidBodyDynamics` (default) - derived from first principles by Euler-Lagrange with
  sympy (:mod:`scara_control.model.derivation`); checked against Pinocchio and MuJoCo.
* :class:`ThesisDynamics` - the thesis's appendix A1 equations exactly as published, so that its
  results can be reproduced; where they depart from rigid-body physics is listed in docs/model.md.

Every method takes one state (arrays of shape (4,)) or a batch (shape (n, 4)) and returns the
matching shape. The arithmetic lives in compiled kernels (:mod:`._kernels`) shared with the
simulator.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from scara_control._validation import as_joint_array
from scara_control.model import _kernels as K
from scara_control.model.params import Robot

__all__ = ["DynamicsModel", "RigidBodyDynamics", "ThesisDynamics", "dynamics_model"]


class DynamicsModel:
    """Common interface of the SCARA dynamics models (not instantiated directly).

    Parameters
    ----------
    robot : Robot
        Physical parameters (SI units). Use :meth:`Robot.thesis` for the thesis's robot.
    """

    kind: ClassVar[int]
    name: ClassVar[str]

    def __init__(self, robot: Robot) -> None:
        if not isinstance(robot, Robot):
            raise ValueError(f"robot must be a scara_control.Robot, got {type(robot).__name__}")
        self._robot = robot
        # The base parameters and this model's parameter-only coefficients, computed once (the
        # kernels' hot path evaluates only the state-dependent part). Writable: numba compiles
        # read-only arrays as a distinct type, i.e. a second time.
        self._p = K.extended_params(self.kind, robot.as_array())

    @property
    def robot(self) -> Robot:
        """The robot parameters this model evaluates."""
        return self._robot

    @property
    def params(self) -> np.ndarray:
        """Extended parameter vector passed to the compiled kernels: ``Robot.as_array()`` followed
        by derived coefficients (do not modify it)."""
        return self._p

    def with_robot(self, robot: Robot) -> DynamicsModel:
        """The same model kind evaluated with other parameters."""
        return type(self)(robot)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(robot={self._robot.name!r})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.robot == self.robot  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._robot))

    # ------------------------------------------------------------------ evaluation
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)``, shape (4, 4) or (n, 4, 4)."""
        Q, single = as_joint_array("q", q)
        out = np.empty((Q.shape[0], 4, 4))
        K.mass_matrix_batch(self.kind, self._p, Q, out)
        return out[0] if single else out

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal torques: the vector ``C(q, qd) qd``, shape (4,) or (n, 4)."""
        Q, QD, single = self._pair(q, qd)
        out = np.empty_like(Q)
        K.coriolis_batch(self.kind, self._p, Q, QD, out)
        return out[0] if single else out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques ``G(q)``, shape (4,) or (n, 4)."""
        Q, single = as_joint_array("q", q)
        out = np.empty_like(Q)
        K.gravity_batch(self.kind, self._p, Q, out)
        return out[0] if single else out

    def inverse(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics ``tau = M(q) qdd + C(q, qd) qd + G(q)``."""
        return self._state_and(K.inverse_batch, q, qd, "qdd", qdd)

    def forward(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics ``qdd = M(q)^-1 (tau - C(q, qd) qd - G(q))``."""
        return self._state_and(K.forward_batch, q, qd, "tau", tau)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``1/2 qd^T M(q) qd`` in J, shape () or (n,)."""
        Q, QD, single = self._pair(q, qd)
        M = self.mass_matrix(Q)
        T = 0.5 * np.einsum("ni,nij,nj->n", QD, M, QD)
        return T[0] if single else T

    def potential_energy(self, q: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """Potential energy in J (zero at d3 = 0) whose gradient is :meth:`gravity`."""
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers
    def _state_and(self, kernel, q: np.ndarray, qd: np.ndarray, name: str, third: np.ndarray) -> np.ndarray:
        """Run a batched kernel on (q, qd, third), broadcasting single rows; match the input shape."""
        Q, QD, single = self._pair(q, qd)
        X, _ = as_joint_array(name, third)
        X = self._match(name, X, Q.shape[0])
        out = np.empty_like(Q)
        kernel(self.kind, self._p, Q, QD, X, out)
        return out[0] if single else out

    @staticmethod
    def _match(name: str, arr: np.ndarray, n: int) -> np.ndarray:
        if arr.shape[0] == n:
            return arr
        if arr.shape[0] == 1:
            return np.ascontiguousarray(np.broadcast_to(arr, (n, 4)))
        raise ValueError(f"{name} has {arr.shape[0]} rows but q has {n}")

    def _pair(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        Q, single_q = as_joint_array("q", q)
        QD, single_qd = as_joint_array("qd", qd)
        n = max(Q.shape[0], QD.shape[0])
        return self._match("q", Q, n), self._match("qd", QD, n), single_q and single_qd


class RigidBodyDynamics(DynamicsModel):
    """Rigid-body SCARA dynamics derived by Euler-Lagrange (thesis ch. 2), physically correct.

    With ``h = a1 (m2 r2 + (m3 + m4) a2)`` and ``I234 = I2 + I3 + I4``::

        M11 = I1 + m1 r1^2 + I234 + m2 (a1^2 + r2^2) + (m3 + m4)(a1^2 + a2^2) + 2 h cos q2
        M12 = I234 + m2 r2^2 + (m3 + m4) a2^2 + h cos q2
        M22 = I234 + m2 r2^2 + (m3 + m4) a2^2
        M33 = m3 + m4,   M14 = M24 = M44 = I4,   M13 = M23 = M34 = 0
        C qd = h sin q2 [-(2 q1d q2d + q2d^2), q1d^2, 0, 0]
        G    = [0, 0, -(m3 + m4) g, 0]          (quill positive downward)

    Also provides the Christoffel-form matrix :meth:`coriolis_matrix` (``Mdot - 2 C`` is skew).
    """

    kind = K.RIGID_BODY
    name = "rigid-body"

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Christoffel-form ``C(q, qd)``, shape (4, 4) or (n, 4, 4)."""
        Q, QD, single = self._pair(q, qd)
        out = np.empty((Q.shape[0], 4, 4))
        K.coriolis_matrix_batch(self._p, Q, QD, out)
        return out[0] if single else out

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """``-(m3 + m4) g d3`` (links 1 and 2 move horizontally)."""
        Q, single = as_joint_array("q", q)
        r = self._robot
        P = -(r.m3 + r.m4) * r.g * Q[:, 2]
        return P[0] if single else P


class ThesisDynamics(DynamicsModel):
    """The thesis's dynamics exactly as published in appendix A1 (MATLAB), for reproduction.

    Only the unbalanced parenthesis of ``m11`` is fixed (per Appendix B). As published, the model
    depends on the base angle q1 (``m12`` contains ``cos(2 q1 + q2)``, ``b211`` contains
    ``sin q1 cos(q1 + q2)``), counts ``m2 a1^2`` twice and omits ``m3 a2^2`` in ``m11``, omits I1
    and (in ``m22``) I3, uses ``m33 = 0.25 m3 + m4`` and gravity ``+5 (m3 + 2 m4)`` on the quill.
    docs/model.md lists every departure from :class:`RigidBodyDynamics` with a test for each.
    """

    kind = K.THESIS
    name = "thesis"

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """``g (m3/2 + m4) d3``, the potential whose gradient is the thesis's gravity vector."""
        Q, single = as_joint_array("q", q)
        r = self._robot
        P = r.g * (0.5 * r.m3 + r.m4) * Q[:, 2]
        return P[0] if single else P


_MODELS: dict[str, type[DynamicsModel]] = {
    "rigid-body": RigidBodyDynamics,
    "thesis": ThesisDynamics,
}


def dynamics_model(name: str, robot: Robot) -> DynamicsModel:
    """Construct a model by name: ``"rigid-body"`` or ``"thesis"``."""
    try:
        cls = _MODELS[name]
    except KeyError:
        raise ValueError(f"unknown dynamics model {name!r}; choose one of {sorted(_MODELS)}") from None
    return cls(robot)
