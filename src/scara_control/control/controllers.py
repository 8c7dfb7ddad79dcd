"""Trajectory-tracking controllers: the thesis's SMC, SMC-exp and FSMC, and the baselines.

Every controller has explicit state and one method, usable in any loop (ours, MuJoCo, a robot)::

    state = controller.initial_state()
    for each control sample t:                          # every control_dt seconds
        out = controller.step(t, q, qd, ref, state)     # ref = (q_d, qd_d, qdd_d) at t
        apply(out.u); state = out.state

Errors are ``e = q_d - q``, ``ed = qd_d - qd`` (eq. 4.1); ``I = int e dt`` is part of the state.
Model-based controllers hold their **own** dynamics model (``model``), separate from the plant, so
a mismatch is explicit; ``gravity=False`` drops the model's gravity term as the thesis's code does
(``5*(m3+2*m4)*0`` in appendix A2/A4), ``coriolis=False`` the velocity terms.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from scara_control._validation import check_vector, plain_once, shown
from scara_control.control import _kernels as CK
from scara_control.control import _layout as LY
from scara_control.control.fuzzy import N_RECURRENCE, FuzzyGainScheduler, PackedFuzzy, k_fuz, packed_normalized_gain
from scara_control.control.reaching import (
    ROW_K,
    BoundaryLayer,
    ConstantProportional,
    ExponentialSmoothed,
    ReachingLaw,
    SuperTwisting,
    rate_of_joint,
)
from scara_control.control.surfaces import SlidingSurface
from scara_control.model import _kernels as dyn_kernels
from scara_control.model.dynamics import DynamicsModel, ThesisDynamics
from scara_control.model.params import Robot

__all__ = [
    "ControlStep",
    "Controller",
    "CompiledController",
    "ControllerPack",
    "SlidingModeController",
    "SMC",
    "ExponentialSMC",
    "FuzzySMC",
    "BoundaryLayerSMC",
    "SuperTwistingSMC",
    "ComputedTorque",
    "PID",
]

Vec4 = tuple[float, float, float, float]


class ControlStep(NamedTuple):
    """What :meth:`Controller.step` returns: torque, next state, and recorded signals."""

    u: np.ndarray
    """Joint torques / quill force to apply until the next sample, (4,) in N m, N m, N, N m."""
    state: np.ndarray
    """The controller's state after this sample (pass it to the next call)."""
    s: np.ndarray | None = None
    """Sliding variable (4,), if the law has one."""
    k: np.ndarray | None = None
    """Proportional reaching gain in use (4,): K, or the fuzzy k_fuz."""


class Controller(ABC):
    """Interface of a controller: explicit state, one ``step`` per control sample.

    Subclass it (or provide the same two methods) to run your own law through
    :func:`scara_control.simulate`; it then runs on the Python path.
    """

    name: str = "controller"

    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """The state before the first sample."""

    @abstractmethod
    def step(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Any, state: np.ndarray) -> ControlStep:
        """Control at time ``t`` given the measured ``q, qd`` and the reference ``ref``.

        ``ref`` is ``(q_d, qd_d, qdd_d)`` (a :class:`TrajectorySample` or any 3-sequence of (4,)).
        Must not modify ``state``; return the next state in the :class:`ControlStep`.
        """


class ControllerPack(NamedTuple):
    """Plain-array description of built-in controllers of one law for the compiled kernels
    (layout: :mod:`scara_control.control._layout`), passed to them whole.

    The fields of :data:`PER_RUN` have one row per controller; the others are shared (they make the
    law, :meth:`CompiledController.law_signature`): the codes and the fuzzy rule base's shape, as
    in :class:`~scara_control.control.fuzzy.PackedFuzzy` (writable copies; zeros without one)."""

    codes: np.ndarray
    """(N_CODES,) int64: law, surface, reaching law, model kind, compensation flags, defuzzifier."""
    gains: np.ndarray
    """(n, N_CTRL_ROWS, 4): reaching-law rows, then lambda, Kp, Ki, Kd."""
    mp: np.ndarray
    """(n, N_EXT): extended parameters of each controller's own model."""
    fz_nk: np.ndarray
    """(n, 3, 4): fuzzy N, K1, K2 per joint (zeros without a scheduler)."""
    fz_centers: np.ndarray
    fz_sigmas: np.ndarray
    fz_inv_sigmas: np.ndarray
    fz_peaks: np.ndarray
    fz_grid: np.ndarray
    fz_outmf: np.ndarray
    fz_recurrence: np.ndarray
    fz_uniform: int


PER_RUN = ("gains", "mp", "fz_nk")
"""The fields of a :class:`ControllerPack` that have a row per controller."""


def stack_packs(packs: list[ControllerPack]) -> ControllerPack:
    """One pack of ``len(packs)`` rows from packs of one law (the first gives the shared fields)."""
    return packs[0]._replace(**{f: np.ascontiguousarray(np.concatenate([getattr(p, f) for p in packs]))
                                for f in PER_RUN})


def pack_row(pack: ControllerPack, i: int) -> ControllerPack:
    """Row ``i`` of ``pack``, as a pack of one row (views)."""
    return pack._replace(**{f: getattr(pack, f)[i:i + 1] for f in PER_RUN})


_NO_FUZZY = PackedFuzzy(
    centers=np.zeros((4, 5)), sigmas=np.ones((4, 5)), inv_sigmas=np.ones((4, 5)), peaks_by_rule=np.zeros(5),
    out_grid=np.zeros(1), out_mf_by_rule=np.zeros((5, 1)), recurrence=np.zeros((4, N_RECURRENCE)), N=np.zeros(4),
    K1=np.zeros(4), K2=np.zeros(4), mode=0, uniform=0,
)


class CompiledController(Controller):
    """A built-in controller: its law runs in the compiled kernel :func:`control_step`.

    Subclasses are frozen dataclasses; they define :meth:`_configure` returning the law's codes
    and gains. The simulator runs them on the compiled path.
    """

    def _configure(self) -> tuple[dict[int, int], dict[int, tuple[float, ...]]]:  # pragma: no cover
        raise NotImplementedError

    def _finish_init(self) -> None:
        for flag in ("gravity", "coriolis"):  # compensation switches: a bool, not a truthy number
            value = getattr(self, flag, False)
            if not isinstance(value, bool | np.bool_):
                raise ValueError(f"{flag} must be True or False, got {shown(value)}")
            object.__setattr__(self, flag, bool(value))
        codes_map, rows = self._configure()
        codes = np.zeros(LY.N_CODES, dtype=np.int64)
        codes[LY.C_FUZZY] = LY.FUZZY_NONE
        for key, value in codes_map.items():
            codes[key] = value
        gains = np.zeros((LY.N_CTRL_ROWS, 4))
        for row, values in rows.items():
            gains[row] = values
        model = getattr(self, "model", None)
        if model is not None:
            codes[LY.C_MODEL] = model.kind
            mp = np.ascontiguousarray(model.params, dtype=np.float64)
        else:
            mp = np.zeros(dyn_kernels.N_EXT)
        scheduler = getattr(self, "scheduler", None)
        if scheduler is not None:
            pk = scheduler.packed()
            codes[LY.C_FUZZY] = pk.mode
            # Writable copies (one array type for every kernel call); treat them as read-only.
            fz = PackedFuzzy(*(np.array(x) if isinstance(x, np.ndarray) else x for x in pk))
        else:
            fz = _NO_FUZZY
        pack = ControllerPack(codes, gains[None].copy(), mp[None].copy(), np.array([[fz.N, fz.K1, fz.K2]]),
                              fz.centers, fz.sigmas, fz.inv_sigmas, fz.peaks_by_rule, fz.out_grid, fz.out_mf_by_rule,
                              fz.recurrence, fz.uniform)
        object.__setattr__(self, "_pack", pack)
        object.__setattr__(self, "_fuzzy", fz)

    def pack(self) -> ControllerPack:
        """The arrays the compiled kernels read, one row (do not modify them)."""
        return self._pack  # type: ignore[attr-defined]

    def law_signature(self) -> tuple:
        """What must be equal for two controllers to run in one batch: the control law (its codes:
        law, surface, reaching law, model kind, compensation flags, defuzzifier) and the fuzzy rule
        base's shape parameters. Gains, N, K1, K2 and the model's parameters may differ. Hashable."""
        pk = self._pack  # type: ignore[attr-defined]
        return tuple(tuple(np.asarray(getattr(pk, f)).ravel().tolist())
                     for f in ControllerPack._fields if f not in PER_RUN)

    def initial_state(self) -> np.ndarray:
        return np.zeros(LY.N_STATE)

    def step(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Any, state: np.ndarray) -> ControlStep:
        qr, qdr, qddr = (np.ascontiguousarray(x, dtype=np.float64) for x in ref)
        q = np.ascontiguousarray(q, dtype=np.float64)
        qd = np.ascontiguousarray(qd, dtype=np.float64)
        for name, arr in (("q", q), ("qd", qd), ("ref q", qr), ("ref qd", qdr), ("ref qdd", qddr)):
            if arr.shape != (4,):
                raise ValueError(f"{name} must have shape (4,), got {arr.shape}")
        new_state = np.array(state, dtype=np.float64, copy=True)
        if new_state.shape != (LY.N_STATE,):
            raise ValueError(f"state must have shape ({LY.N_STATE},), got {new_state.shape}")
        u, s, k = np.empty(4), np.empty(4), np.empty(4)
        CK.control_step(self._pack, float(t), q, qd, qr, qdr, qddr, new_state, u, s, k,  # type: ignore[attr-defined]
                        np.empty(LY.N_CB))
        has_s = self._pack.codes[LY.C_LAW] == LY.LAW_SMC  # type: ignore[attr-defined]
        return ControlStep(u, new_state, s if has_s else None, k if has_s else None)

    def reaching_rate(self, s: float, joint: int) -> float:
        """``r(s)`` of joint ``joint`` (0..3) such that, on the controller's own model, ``s dot = -r(s)``.

        The reaching law with this controller's gains - for FSMC with ``k_fuz(|s|)`` and its clamp
        to ``[K1, K2]`` (eq. 4.13); for super-twisting with ``z = 0``. The kernels of the compiled
        controller evaluate it (:func:`~scara_control.control.fuzzy.k_fuz`,
        :func:`~scara_control.control.reaching.reaching_rate`). Only for laws with a sliding
        variable (SMC family); raises ``ValueError`` otherwise.
        """
        pk = self._pack  # type: ignore[attr-defined]
        if pk.codes[LY.C_LAW] != LY.LAW_SMC:
            raise ValueError(f"{self.name} has no sliding variable, hence no reaching law")
        if isinstance(joint, bool) or not isinstance(joint, int | np.integer) or not 0 <= joint < 4:
            raise ValueError(f"joint must be 0..3, got {joint!r}")
        j = int(joint)
        s = float(s)
        if pk.codes[LY.C_FUZZY] == LY.FUZZY_NONE:
            k = pk.gains[0, ROW_K, j]
        else:
            k = k_fuz(packed_normalized_gain(self._fuzzy, j, abs(s)), *pk.fz_nk[0, :, j])  # type: ignore[attr-defined]
        return float(rate_of_joint(int(pk.codes[LY.C_REACH]), pk.gains[0], j, s, k, 0.0))

    def replace(self, **changes: Any) -> CompiledController:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def describe(self) -> dict[str, Any]:
        """Name, class and every gain, for reports and configs."""
        return plain_once(self, "_description", self._describe)

    def _describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "type": type(self).__name__}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if not f.init or f.name == "name":
                continue
            v = getattr(self, f.name)
            if isinstance(v, DynamicsModel):
                v = f"{v.name} ({v.robot.name})"
            elif isinstance(v, FuzzyGainScheduler):
                v = f"fuzzy scheduler, N = {tuple(float(x) for x in v.N)}, {v.defuzzifier}"
            out[f.name] = v
        return out


def _thesis_model() -> DynamicsModel:
    return ThesisDynamics(Robot.thesis())


def _check_model(model: object) -> None:
    if not isinstance(model, DynamicsModel):
        raise ValueError(f"model must be a DynamicsModel (e.g. RigidBodyDynamics(robot)), got {type(model).__name__}")


class _SlidingFamily(CompiledController):
    """Shared construction of the reaching-law controllers: a surface from ``surface``/``lam``, a
    reaching law from the subclass's gains (:meth:`_law`), validated values written back."""

    def __post_init__(self) -> None:
        _check_model(self.model)  # type: ignore[attr-defined]
        self._finish_init()

    def _law(self) -> ReachingLaw:  # pragma: no cover - abstract
        raise NotImplementedError

    def _configure(self):
        surface = SlidingSurface(self.surface, self.lam)  # type: ignore[attr-defined]
        law = self._law()
        object.__setattr__(self, "lam", surface.lam)
        own = self.__dataclass_fields__  # type: ignore[attr-defined]
        for f in dataclasses.fields(law):  # type: ignore[arg-type]
            if f.name in own:
                value = getattr(law, f.name)
                object.__setattr__(self, f.name, value[0] if f.name == "alpha" else value)
        return _smc_rows(surface, law, self.gravity, self.coriolis)  # type: ignore[attr-defined]


def _smc_codes(surface: SlidingSurface, reaching: ReachingLaw, gravity: bool, coriolis: bool) -> dict[int, int]:
    if not surface.relative_degree_one:
        raise ValueError(
            "surface 'PI' has relative degree two with respect to the torque (s dot contains no qdd); "
            "use 'PID' or 'PD' with a reaching-law controller"
        )
    return {LY.C_LAW: LY.LAW_SMC, LY.C_SURFACE: surface.code, LY.C_REACH: reaching.code,
            LY.C_GRAVITY: int(gravity), LY.C_CORIOLIS: int(coriolis)}


@dataclass(frozen=True)
class SlidingModeController(CompiledController):
    """General sliding-mode controller with a reaching law (thesis sec. 3.2.3 and 4.1).

    Control law, with ``v`` the acceleration-free part of ``s dot`` for the chosen surface
    (PID: ``v = lam ed + (lam/2)^2 e``)::

        u = M^(q) [ qdd_d + v(e, ed) + r(s) ] + C^(q, qd) qd + G^(q)

    so that on the model ``s dot = -r(s)``: the reaching law (:mod:`.reaching`). Hats denote the
    controller's own ``model``. With a fuzzy ``scheduler`` the law's proportional gain K is
    replaced by ``k_fuz(|s|)`` (eqs. 4.8-4.12).

    Assumptions: the model's ``M`` is invertible; the surface has relative degree one.
    Signals: ``s`` (sliding variable), ``k`` (proportional gain in use), ``u``.
    """

    model: DynamicsModel
    surface: SlidingSurface
    reaching: ReachingLaw
    scheduler: FuzzyGainScheduler | None = None
    gravity: bool = True
    coriolis: bool = True
    name: str = "SMC"

    def __post_init__(self) -> None:
        _check_model(self.model)
        if not isinstance(self.surface, SlidingSurface):
            raise ValueError("surface must be a SlidingSurface")
        if not isinstance(self.reaching, ReachingLaw):
            raise ValueError("reaching must be a ReachingLaw")
        if self.scheduler is not None and not self.reaching.has_proportional:
            raise ValueError("a fuzzy scheduler needs a reaching law with a proportional term K s")
        self._finish_init()

    def _configure(self):
        return _smc_rows(self.surface, self.reaching, self.gravity, self.coriolis)


@dataclass(frozen=True)
class SMC(_SlidingFamily):
    """Sliding-mode control with a PID surface and the constant-plus-proportional reaching law
    (thesis eq. 4.5)::

        s = ed + lam e + (lam/2)^2 int e                                       (4.2)
        u = M^ [ Q sgn(s) + K s + qdd_d + lam ed + (lam/2)^2 e ] + C^ qd + G^   (4.5)

    ``Q``, ``K``, ``lam`` are per joint (diagonal). :meth:`thesis` gives the ch. 5 gains.
    Signals: ``s``, ``k`` (= K), ``u``.
    """

    model: DynamicsModel
    lam: Vec4 = (40.0, 40.0, 60.0, 60.0)
    Q: Vec4 = (20.0, 15.0, 28.0, 8.0)
    K: Vec4 = (60.0, 20.0, 13.0, 11.0)
    gravity: bool = True
    coriolis: bool = True
    surface: str = "PID"
    name: str = "SMC"

    def _law(self) -> ReachingLaw:
        return ConstantProportional(self.Q, self.K)

    @classmethod
    def thesis(cls, model: DynamicsModel | None = None, *, gravity: bool = False) -> SMC:
        """Ch. 5 gains: lam = [40, 40, 60, 60], Q = [20, 15, 28, 8], K = [60, 20, 13, 11]; the
        thesis's own model with gravity dropped (appendix A2) unless told otherwise."""
        return cls(model or _thesis_model(), gravity=gravity)


@dataclass(frozen=True)
class ExponentialSMC(_SlidingFamily):
    """SMC with the exponentially smoothed reaching law (thesis eqs. 4.6-4.7)::

        u = M^ [ Q exp(-alpha/|s|) sgn(s) + K s + qdd_d + lam ed + (lam/2)^2 e ] + C^ qd + G^

    Near the surface ``exp(-alpha/|s|) -> 0``: the switching term fades out and the law becomes
    linear in ``s`` (no chattering, but also no finite-time reaching; see :mod:`.reaching`).
    Signals: ``s``, ``k`` (= K), ``u``.
    """

    model: DynamicsModel
    lam: Vec4 = (40.0, 40.0, 90.0, 60.0)
    Q: Vec4 = (35.0, 25.0, 30.0, 20.0)
    K: Vec4 = (20.0, 30.0, 11.0, 3.0)
    alpha: float = 0.8
    gravity: bool = True
    coriolis: bool = True
    surface: str = "PID"
    name: str = "SMC-exp"

    def _law(self) -> ReachingLaw:
        return ExponentialSmoothed(self.Q, self.K, (self.alpha,) * 4)

    @classmethod
    def thesis(cls, model: DynamicsModel | None = None, *, gravity: bool = False) -> ExponentialSMC:
        """Ch. 5 gains: lam = [40, 40, 90, 60], Q = [35, 25, 30, 20], K = [20, 30, 11, 3], alpha = 0.8."""
        return cls(model or _thesis_model(), gravity=gravity)


THESIS_FSMC_GAINS = {
    "ch5": {"lam": (30.0, 30.0, 35.0, 35.0), "Q": (35.0, 30.0, 33.0, 10.0)},
    "appendix": {"lam": (30.0, 30.0, 41.0, 35.0), "Q": (35.0, 15.0, 50.0, 10.0)},
}
"""FSMC gains as printed in ch. 5 and, differently, in the appendix A4 code."""


@dataclass(frozen=True)
class FuzzySMC(_SlidingFamily):
    """Fuzzy sliding-mode control, the thesis's proposed controller (eqs. 4.8-4.13)::

        k_fuz = clip(N k_f(|s|), K1, K2)          (4.10, 4.11; 5-rule fuzzy system, docs/fuzzy.md)
        u = M^ [ Q exp(-alpha/|s|) sgn(s) + k_fuz s + qdd_d + lam ed + (lam/2)^2 e ] + C^ qd + G^

    per joint. The appendix A4 code prints no ``k_fuz s`` term (it is added by the Simulink fuzzy
    block of Fig. 4.10); we implement eq. 4.13. Signals: ``s``, ``k`` (= k_fuz), ``u``.
    """

    model: DynamicsModel
    scheduler: FuzzyGainScheduler
    lam: Vec4 = THESIS_FSMC_GAINS["ch5"]["lam"]
    Q: Vec4 = THESIS_FSMC_GAINS["ch5"]["Q"]
    alpha: float = 0.8
    gravity: bool = True
    coriolis: bool = True
    surface: str = "PID"
    name: str = "FSMC"

    def __post_init__(self) -> None:
        if not isinstance(self.scheduler, FuzzyGainScheduler):
            raise ValueError("scheduler must be a FuzzyGainScheduler")
        super().__post_init__()

    def _law(self) -> ReachingLaw:
        return ExponentialSmoothed(self.Q, (0.0,) * 4, (self.alpha,) * 4)  # K s replaced by k_fuz s

    @classmethod
    def thesis(
        cls,
        model: DynamicsModel | None = None,
        *,
        gravity: bool = False,
        variant: str = "ch5",
        scheduler: FuzzyGainScheduler | None = None,
    ) -> FuzzySMC:
        """Thesis gains, ``variant="ch5"`` (lam = [30, 30, 35, 35], Q = [35, 30, 33, 10]) or
        ``"appendix"`` (A4 code: lam = [30, 30, 41, 35], Q = [35, 15, 50, 10]); N = [120, 120, 80, 65],
        alpha = 0.8 in both. The membership functions are our choice (docs/fuzzy.md)."""
        if variant not in THESIS_FSMC_GAINS:
            raise ValueError(f"variant must be one of {sorted(THESIS_FSMC_GAINS)}, got {variant!r}")
        g = THESIS_FSMC_GAINS[variant]
        return cls(model or _thesis_model(), scheduler or FuzzyGainScheduler.thesis(), lam=g["lam"], Q=g["Q"],
                   gravity=gravity, name="FSMC" if variant == "ch5" else "FSMC (A4 gains)")


@dataclass(frozen=True)
class BoundaryLayerSMC(_SlidingFamily):
    """Boundary-layer SMC, the textbook chattering fix (Slotine & Li)::

        u = M^ [ Q sat(s/phi) + K s + qdd_d + lam ed + (lam/2)^2 e ] + C^ qd + G^   (shape="sat")

    or with ``tanh(s/phi)`` (shape="tanh"). Inside ``|s| < phi`` the law is linear; the
    steady error is bounded by the layer width. Signals: ``s``, ``k``, ``u``.
    """

    model: DynamicsModel
    lam: Vec4 = (40.0, 40.0, 60.0, 60.0)
    Q: Vec4 = (20.0, 15.0, 28.0, 8.0)
    K: Vec4 = (60.0, 20.0, 13.0, 11.0)
    phi: Vec4 = (0.05, 0.05, 0.05, 0.05)
    shape: str = "sat"
    gravity: bool = True
    coriolis: bool = True
    surface: str = "PID"
    name: str = "BL-SMC"

    def _law(self) -> ReachingLaw:
        return BoundaryLayer(self.Q, self.K, self.phi, self.shape)


@dataclass(frozen=True)
class SuperTwistingSMC(_SlidingFamily):
    """Super-twisting sliding-mode control (second-order SMC, Levant)::

        u = M^ [ k1 |s|^(1/2) sgn(s) + z + K s + qdd_d + lam ed + (lam/2)^2 e ] + C^ qd + G^
        z dot = k2 sgn(s)                  (z is controller state, advanced at each sample)

    The torque is continuous; on the model ``s`` and ``s dot`` reach 0 in finite time.
    Signals: ``s``, ``k`` (= K), ``u``.
    """

    model: DynamicsModel
    lam: Vec4 = (40.0, 40.0, 60.0, 60.0)
    k1: Vec4 = (15.0, 15.0, 15.0, 15.0)
    k2: Vec4 = (50.0, 50.0, 50.0, 50.0)
    K: Vec4 = (20.0, 20.0, 20.0, 20.0)
    gravity: bool = True
    coriolis: bool = True
    surface: str = "PID"
    name: str = "STA-SMC"

    def _law(self) -> ReachingLaw:
        return SuperTwisting(self.k1, self.k2, self.K)


@dataclass(frozen=True)
class ComputedTorque(CompiledController):
    """Computed-torque (inverse-dynamics) control with PD feedback::

        u = M^(q) [ qdd_d + Kd ed + Kp e ] + C^(q, qd) qd + G^(q)

    On a perfectly known plant the error obeys ``edd + Kd ed + Kp e = 0`` per joint; the default
    gains place a double pole at ``-omega`` (``Kp = omega^2``, ``Kd = 2 omega``), see
    :meth:`critically_damped`. Signals: ``u``.
    """

    model: DynamicsModel
    Kp: Vec4 = (400.0, 400.0, 400.0, 400.0)
    Kd: Vec4 = (40.0, 40.0, 40.0, 40.0)
    gravity: bool = True
    coriolis: bool = True
    name: str = "CT"

    def __post_init__(self) -> None:
        _check_model(self.model)
        self._finish_init()

    def _configure(self):
        object.__setattr__(self, "Kp", check_vector("Kp", self.Kp, positive=True))
        object.__setattr__(self, "Kd", check_vector("Kd", self.Kd, positive=True))
        codes = {LY.C_LAW: LY.LAW_COMPUTED_TORQUE, LY.C_GRAVITY: int(self.gravity), LY.C_CORIOLIS: int(self.coriolis)}
        return codes, {LY.ROW_KP: self.Kp, LY.ROW_KD: self.Kd}

    @classmethod
    def critically_damped(cls, model: DynamicsModel, omega: float | Vec4 = 20.0, **kw: Any) -> ComputedTorque:
        """Gains for a double closed-loop pole at ``-omega`` (rad/s) per joint."""
        w = np.asarray(check_vector("omega", omega, positive=True))
        return cls(model, Kp=tuple(w**2), Kd=tuple(2 * w), **kw)


@dataclass(frozen=True)
class PID(CompiledController):
    """Independent-joint PID, optionally with model gravity compensation::

        u = Kp e + Ki int e dt + Kd ed  [+ G^(q) if gravity and a model is given]

    The default gains treat each joint as a double integrator with the thesis robot's typical
    diagonal inertia ``m_j`` = (10, 2.5, 6, 0.06) and place its PD poles at -15 rad/s
    (``Kp = m w^2``, ``Kd = 2 m w``, ``Ki = Kp w / 10``); coupling is left to the feedback.
    Signals: ``u``.
    """

    Kp: Vec4 = (2250.0, 560.0, 1350.0, 13.5)
    Ki: Vec4 = (3400.0, 840.0, 2000.0, 20.0)
    Kd: Vec4 = (300.0, 75.0, 180.0, 1.8)
    model: DynamicsModel | None = None
    gravity: bool = False
    name: str = "PID"

    def __post_init__(self) -> None:
        if self.model is not None:
            _check_model(self.model)
        elif self.gravity:
            raise ValueError("gravity compensation needs a model")
        self._finish_init()

    def _configure(self):
        object.__setattr__(self, "Kp", check_vector("Kp", self.Kp, nonnegative=True))
        object.__setattr__(self, "Ki", check_vector("Ki", self.Ki, nonnegative=True))
        object.__setattr__(self, "Kd", check_vector("Kd", self.Kd, nonnegative=True))
        codes = {LY.C_LAW: LY.LAW_PID, LY.C_GRAVITY: int(self.gravity)}
        return codes, {LY.ROW_KP: self.Kp, LY.ROW_KI: self.Ki, LY.ROW_KD: self.Kd}


def _smc_rows(surface: SlidingSurface, law: ReachingLaw, gravity: bool, coriolis: bool):
    codes = _smc_codes(surface, law, gravity, coriolis)
    G = law.gains()
    rows = {i: tuple(G[i]) for i in range(G.shape[0])}
    rows[LY.ROW_LAM] = surface.lam
    return codes, rows
