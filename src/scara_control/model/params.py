"""Robot parameters: a frozen, self-validating dataclass in SI units, and its packed array form.

The packed float64 vector (``Robot.as_array()``) is what the compiled kernels read; the index
constants ``P_*`` below are the only place its layout is written down.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from scara_control._validation import check_finite, check_nonnegative, check_positive, plain_once, shown

__all__ = ["Robot", "JOINT_NAMES", "JOINT_UNITS", "N_PARAMS"]

JOINT_NAMES = ("q1", "q2", "d3", "q4")
"""Names of the four joint coordinates: shoulder, elbow (revolute, rad), quill (prismatic, m,
positive downward) and wrist (revolute, rad)."""

JOINT_UNITS = ("rad", "rad", "m", "rad")
FORCE_UNITS = ("N m", "N m", "N", "N m")
"""The unit of the generalised force of each joint: torque on the revolute joints, force on the quill."""

# Layout of the packed parameter vector read by the compiled kernels.
P_A1, P_A2, P_M1, P_M2, P_M3, P_M4, P_I1, P_I2, P_I3, P_I4, P_R1, P_R2, P_G = range(13)
N_PARAMS = 13

_DEFAULT_Q_MIN = (-2.5, -2.5, 0.0, -math.pi)
_DEFAULT_Q_MAX = (2.5, 2.5, 0.4, math.pi)


@dataclass(frozen=True)
class Robot:
    """Parameters of a 4-DOF SCARA arm (SI units), with its kinematics and exporters.

    Joint order and conventions (docs/model.md): ``q = (q1, q2, d3, q4)``; q1 and q2 rotate about
    the vertical z axis (rad), d3 is the quill travel in m, **positive downward** (the tool point is
    at ``z = -d3``, thesis Appendix B), q4 rotates the tool about z (rad).

    Parameters
    ----------
    a1, a2 : float
        Link lengths in m (DH ``a_1``, ``a_2``).
    m1, m2, m3, m4 : float
        Link masses in kg. Link 3 is the quill, link 4 the wrist/tool.
    I1, I2, I3, I4 : float
        Moments of inertia of each link about the vertical axis through its own centre of mass,
        kg m^2. (Only the z-components enter the dynamics: every joint axis is vertical.)
    r1, r2 : float, optional
        Distance in m from joint 1 (resp. joint 2) to the centre of mass of link 1 (resp. link 2),
        measured along the link. Default: mid-link, ``a1/2`` and ``a2/2`` (what the thesis's
        ``0.25 m1 a1^2`` and ``0.25 m2 a2^2`` terms imply). The centres of mass of links 3 and 4
        lie on the quill axis.
    g : float
        Gravitational acceleration in m/s^2 (acts along -z).
    q_min, q_max : tuple of 4 floats
        Joint limits (rad, rad, m, rad). ``q_min < q_max`` element-wise.
    name : str
        Free-text label used in reports and exported models.

    Raises
    ------
    ValueError
        On a non-positive mass, length or inertia, a non-finite value, a centre of mass outside
        its link, or inverted joint limits; the message names the field.
    """

    a1: float = 0.5
    a2: float = 0.4
    m1: float = 15.0
    m2: float = 12.0
    m3: float = 3.0
    m4: float = 3.0
    I1: float = 0.02087 * 15.0
    I2: float = 0.08 * 12.0
    I3: float = 0.05
    I4: float = 0.02 * 3.0
    r1: float | None = None
    r2: float | None = None
    g: float = 9.81
    q_min: tuple[float, float, float, float] = _DEFAULT_Q_MIN
    q_max: tuple[float, float, float, float] = _DEFAULT_Q_MAX
    name: str = "scara"
    _packed: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f in ("a1", "a2", "m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4"):
            object.__setattr__(self, f, check_positive(f, getattr(self, f)))
        object.__setattr__(self, "g", check_nonnegative("g", self.g))
        for f, length in (("r1", self.a1), ("r2", self.a2)):
            value = getattr(self, f)
            value = length / 2.0 if value is None else check_nonnegative(f, value)
            if value > length:
                raise ValueError(f"{f} (centre of mass, {value} m) must lie on its link, 0..{length} m")
            object.__setattr__(self, f, value)
        lo = _limits("q_min", self.q_min)
        hi = _limits("q_max", self.q_max)
        for i, jn in enumerate(JOINT_NAMES):
            if not lo[i] < hi[i]:
                raise ValueError(
                    f"joint limits inverted for {jn}: q_min[{i}] = {lo[i]} must be < q_max[{i}] = {hi[i]}"
                )
        if lo[2] < 0.0:
            raise ValueError(f"q_min[2] (quill travel d3) must be >= 0 m, got {lo[2]}")
        for i in (0, 1, 3):
            if hi[i] - lo[i] > 2.0 * math.pi + 1e-12:
                raise ValueError(
                    f"range of {JOINT_NAMES[i]} (q_max[{i}] - q_min[{i}]) must not exceed 2*pi "
                    "(inverse kinematics would not be unique)"
                )
        object.__setattr__(self, "q_min", lo)
        object.__setattr__(self, "q_max", hi)
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {shown(self.name)}")
        packed = np.array(
            [self.a1, self.a2, self.m1, self.m2, self.m3, self.m4,
             self.I1, self.I2, self.I3, self.I4, self.r1, self.r2, self.g],
            dtype=np.float64,
        )
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)

    # ------------------------------------------------------------------ presets and copies
    @classmethod
    def thesis(cls) -> Robot:
        """The robot of the thesis, Table 4.1, with g = 10 m/s^2 as its eq. 2.31 uses.

        a1 = 0.5 m, a2 = 0.4 m; m = 15, 12, 3, 3 kg; I1 = 0.02087 m1, I2 = 0.08 m2, I3 = 0.05,
        I4 = 0.02 m4 kg m^2. Centres of mass and joint limits are not given in the thesis; the
        choices are in docs/choices.md.
        """
        return cls(g=10.0, name="thesis")

    def replace(self, **changes: object) -> Robot:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def with_payload(self, mass: float, inertia: float = 0.0) -> Robot:
        """Return the robot carrying a point-like payload on the tool axis.

        A payload on the quill axis adds ``mass`` to link 4 and ``inertia`` (about the axis,
        kg m^2) to I4; this is exact for both dynamics models.
        """
        mass = check_nonnegative("payload mass", mass)
        inertia = check_nonnegative("payload inertia", inertia)
        return self.replace(m4=self.m4 + mass, I4=self.I4 + inertia)

    # ------------------------------------------------------------------ derived values
    def as_array(self) -> np.ndarray:
        """Packed read-only float64 parameter vector for the compiled kernels (layout ``P_*``)."""
        return self._packed

    @property
    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q_min, q_max)`` as float64 arrays."""
        return np.array(self.q_min), np.array(self.q_max)

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Boolean mask: which rows of ``q`` (shape (4,) or (n, 4)) lie inside the joint limits."""
        q = np.asarray(q, dtype=float)
        lo, hi = self.limits
        return np.all((q >= lo - tol) & (q <= hi + tol), axis=-1)

    def to_dict(self) -> dict[str, object]:
        """Plain-data form (for configs and reports)."""
        return plain_once(self, "_plain", lambda: {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                                                   if f.init})

    # ------------------------------------------------------------------ kinematics (delegated)
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics: base-to-tool homogeneous transform(s); see :func:`kinematics.fk`."""
        from scara_control.model import kinematics

        return kinematics.fk(self, q)

    def ik(self, pose: np.ndarray, *, elbow: str = "right", check_limits: bool = True) -> np.ndarray:
        """Analytic inverse kinematics; see :func:`scara_control.model.kinematics.ik`."""
        from scara_control.model import kinematics

        return kinematics.ik(self, pose, elbow=elbow, check_limits=check_limits)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian(s) in the base frame, rows (vx, vy, vz, wx, wy, wz)."""
        from scara_control.model import kinematics

        return kinematics.jacobian(self, q)

    # ------------------------------------------------------------------ exporters (delegated)
    def to_urdf(self, path: str | None = None) -> str:
        """Write (if ``path`` is given) and return a URDF description; see :mod:`model.export`."""
        from scara_control.model import export

        return export.to_urdf(self, path)

    def to_mjcf(self, path: str | None = None, *, timestep: float = 1e-4, integrator: str = "RK4") -> str:
        """Write (if ``path`` is given) and return an MJCF (MuJoCo) description."""
        from scara_control.model import export

        return export.to_mjcf(self, path, timestep=timestep, integrator=integrator)


def _limits(name: str, value: object) -> tuple[float, float, float, float]:
    try:
        items = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"{name} must be a sequence of 4 numbers, got {shown(value)}") from None
    if len(items) != 4:
        raise ValueError(f"{name} must have 4 entries (q1, q2, d3, q4), got {len(items)}")
    return tuple(check_finite(f"{name}[{i}]", v) for i, v in enumerate(items))  # type: ignore[return-value]
