"""Perturbations of the closed loop: friction, external disturbance torques, sensor noise and
quantisation, actuator saturation / rate limit / delay. Frozen, validated, composable.

Payload and plant-versus-controller parameter error are not here: they are a different
:class:`~scara_control.model.params.Robot` for the plant (``Robot.with_payload``) or for the
controller's own model.

Friction model (applied by the plant, per joint)::

    tau_f = b qd + Fc tanh(qd / v_s)

a viscous term plus Coulomb friction regularised by ``tanh`` with velocity scale ``v_s``. There
is no true stick phase: below ``|qd| ~ v_s`` friction acts like a steep viscous damper
``Fc / v_s``, which a fixed-step integrator can only resolve if ``(Fc / v_s) / M_jj * dt`` stays
small; :func:`scara_control.simulate` refuses a ``v_s`` too small for its ``dt`` rather than
produce a numerically unstable (chattering) friction force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from scara_control._validation import check_nonnegative, check_positive, check_vector, shown
from scara_control.sim import _kernels as SK

__all__ = ["Friction", "Disturbance", "SensorNoise", "Actuator", "Perturbations"]

_DIST_KINDS = {"constant": SK.DIST_CONSTANT, "step": SK.DIST_STEP, "sine": SK.DIST_SINE, "noise": SK.DIST_NOISE}


@dataclass(frozen=True)
class Friction:
    """Viscous plus (tanh-regularised) Coulomb joint friction ``b qd + Fc tanh(qd / v_s)``.

    Parameters
    ----------
    viscous : 4 floats >= 0
        ``b`` in N m s/rad (N s/m for the quill).
    coulomb : 4 floats >= 0
        ``Fc`` in N m (N for the quill).
    v_s : float > 0
        Velocity scale of the regularisation, rad/s (m/s).
    """

    viscous: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    coulomb: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    v_s: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "viscous", check_vector("friction.viscous", self.viscous, nonnegative=True))
        object.__setattr__(self, "coulomb", check_vector("friction.coulomb", self.coulomb, nonnegative=True))
        object.__setattr__(self, "v_s", check_positive("friction.v_s", self.v_s))


@dataclass(frozen=True)
class Disturbance:
    """External disturbance torque added to the actuator torque.

    ``kind``: ``"constant"`` (``amplitude``), ``"step"`` (``amplitude`` from ``t0`` on),
    ``"sine"`` (``amplitude sin(2 pi frequency t + phase)``) or ``"noise"`` (band-limited: white
    noise through a first-order low-pass of cut-off ``frequency`` Hz, standard deviation
    ``amplitude``, one sample per control period, from ``t0`` on).
    """

    kind: str = "constant"
    amplitude: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    t0: float = 0.0
    frequency: float = 1.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in _DIST_KINDS:
            raise ValueError(f"disturbance.kind must be one of {sorted(_DIST_KINDS)}, got {self.kind!r}")
        amp = check_vector("disturbance.amplitude", self.amplitude, nonnegative=self.kind == "noise")
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "t0", check_nonnegative("disturbance.t0", self.t0))
        object.__setattr__(self, "frequency", check_positive("disturbance.frequency", self.frequency))
        object.__setattr__(self, "phase", check_vector("disturbance.phase", self.phase, size=1)[0])


@dataclass(frozen=True)
class SensorNoise:
    """Measurement model: ``q_meas = quantise(q + N(0, q_std^2), q_step)``, same for ``qd``."""

    q_std: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    qd_std: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    q_step: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    qd_step: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for f in ("q_std", "qd_std", "q_step", "qd_step"):
            object.__setattr__(self, f, check_vector(f"sensor.{f}", getattr(self, f), nonnegative=True))


@dataclass(frozen=True)
class Actuator:
    """Actuator limits: ``|u| <= tau_max``, ``|du/dt| <= rate_max``, and ``delay`` samples
    (0 or 1) between the controller's command and its application (the first applied torque is 0)."""

    tau_max: tuple[float, ...] = (math.inf,) * 4
    rate_max: tuple[float, ...] = (math.inf,) * 4
    delay: int = 0

    def __post_init__(self) -> None:
        for f in ("tau_max", "rate_max"):
            vals = np.asarray(getattr(self, f), dtype=float)
            vals = np.broadcast_to(vals, (4,)) if vals.ndim == 0 else vals
            if vals.shape != (4,) or np.any(np.isnan(vals)) or np.any(vals <= 0):
                raise ValueError(f"actuator.{f} must be 4 positive numbers (inf = no limit), "
                                 f"got {shown(getattr(self, f))}")
            object.__setattr__(self, f, tuple(float(v) for v in vals))
        if self.delay not in (0, 1) or isinstance(self.delay, bool):
            raise ValueError(f"actuator.delay must be 0 or 1 samples, got {self.delay!r}")


@dataclass(frozen=True)
class Perturbations:
    """Everything that makes the loop less than ideal; each part optional (``None`` = absent).

    ``seed`` fixes the noise (sensor noise and noise disturbances) so runs are reproducible.
    """

    friction: Friction | None = None
    disturbance: Disturbance | None = None
    sensor: SensorNoise | None = None
    actuator: Actuator | None = None
    seed: int = 0
    _packed: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, cls in (("friction", Friction), ("disturbance", Disturbance), ("sensor", SensorNoise),
                          ("actuator", Actuator)):
            v = getattr(self, name)
            if v is not None and not isinstance(v, cls):
                raise ValueError(f"{name} must be a {cls.__name__} or None, got {type(v).__name__}")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must be an integer in [0, 2**32), got {self.seed!r}")
        object.__setattr__(self, "_packed", self._pack())

    def pack(self) -> np.ndarray:
        """A copy of the perturbation vector read by the compiled kernels (layout ``PT_*``)."""
        return self._packed.copy()

    def _pack(self) -> np.ndarray:
        pert = SK.neutral_perturbations()
        if self.friction is not None:
            pert[SK.PT_VISCOUS:SK.PT_VISCOUS + 4] = self.friction.viscous
            pert[SK.PT_COULOMB:SK.PT_COULOMB + 4] = self.friction.coulomb
            pert[SK.PT_STRIBECK_V] = self.friction.v_s
        if self.disturbance is not None:
            d = self.disturbance
            pert[SK.PT_DIST_KIND] = _DIST_KINDS[d.kind]
            pert[SK.PT_DIST_AMP:SK.PT_DIST_AMP + 4] = d.amplitude
            pert[SK.PT_DIST_T0] = d.t0
            pert[SK.PT_DIST_FREQ] = d.frequency
            pert[SK.PT_DIST_PHASE] = d.phase
        if self.sensor is not None:
            s = self.sensor
            pert[SK.PT_NOISE_Q:SK.PT_NOISE_Q + 4] = s.q_std
            pert[SK.PT_NOISE_QD:SK.PT_NOISE_QD + 4] = s.qd_std
            pert[SK.PT_QUANT_Q:SK.PT_QUANT_Q + 4] = s.q_step
            pert[SK.PT_QUANT_QD:SK.PT_QUANT_QD + 4] = s.qd_step
        if self.actuator is not None:
            a = self.actuator
            pert[SK.PT_TAU_MAX:SK.PT_TAU_MAX + 4] = a.tau_max
            pert[SK.PT_RATE_MAX:SK.PT_RATE_MAX + 4] = a.rate_max
            pert[SK.PT_DELAY] = a.delay
        pert[SK.PT_SEED] = self.seed
        return pert

    @property
    def is_neutral(self) -> bool:
        return all(getattr(self, f) is None for f in ("friction", "disturbance", "sensor", "actuator"))

    def describe(self) -> dict[str, object]:
        """Plain-data summary for result metadata and reports."""
        out: dict[str, object] = {}
        for f in ("friction", "disturbance", "sensor", "actuator"):
            v = getattr(self, f)
            if v is not None:
                out[f] = {k: getattr(v, k) for k in v.__dataclass_fields__}
        out["seed"] = self.seed
        return out
