"""The app's model: the page's widget values as a plain dataclass, turned into a raw config dict.

:class:`AppState` holds what the page shows (robot, plant, controller and its gains, fuzzy
schedule, the controller's own model, perturbations, scenario, simulation options).
:meth:`AppState.to_raw` writes it as the raw config dict of :mod:`scara_control.experiments.config`
(what a TOML file parses into), and :func:`build` validates it with
:func:`~scara_control.experiments.config.build_experiment`: the page's experiment, its error
messages (:class:`~scara_control.experiments.config.ConfigError`, one line naming the key path)
and its TOML download are those of ``scara simulate``, not a second implementation.

What a controller type offers is read from the public controller classes
(:data:`CONTROLLER_CLASSES`): its config name is the default of the class's ``name`` field, its
gains are the fields whose default is a number (a scalar gain such as ``alpha``) or a 4-vector (a
per-joint gain such as ``lam``), its options are ``gravity``, ``coriolis``, ``surface`` and
``shape`` where the class has them. Preset values come from building the preset through the
config layer (:func:`controller_defaults`). Nothing here imports Panel.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scara_control.control.controllers import (
    PID,
    SMC,
    BoundaryLayerSMC,
    CompiledController,
    ComputedTorque,
    ExponentialSMC,
    FuzzySMC,
    SuperTwistingSMC,
)
from scara_control.control.fuzzy import FuzzyGainScheduler
from scara_control.experiments.config import Experiment, build_experiment
from scara_control.model.dynamics import RigidBodyDynamics, ThesisDynamics
from scara_control.model.params import Robot
from scara_control.trajectory.thesis import START_MODES

__all__ = [
    "AppState",
    "CONTROLLER_CLASSES",
    "CONTROLLER_PRESETS",
    "CONTROLLER_TYPES",
    "DISTURBANCE_KINDS",
    "FUZZY_KEYS",
    "MODEL_ERROR_PARAMETERS",
    "MODEL_CHOICES",
    "PLANT_MODELS",
    "REFERENCE_TYPES",
    "ROBOT_PARAMETERS",
    "ROBOT_PRESETS",
    "SOURCE",
    "START_MODES",
    "SURFACES",
    "SHAPES",
    "build",
    "controller_defaults",
    "controller_options",
    "gain_names",
    "is_vector_gain",
    "robot_preset",
]

SOURCE = "scara-app.toml"
"""The name the page's config goes by: the file name of its TOML download and the prefix of its
error messages, so a message reads exactly as ``scara simulate scara-app.toml`` would print it."""

CONTROLLER_CLASSES: tuple[type[CompiledController], ...] = (
    SMC, ExponentialSMC, FuzzySMC, BoundaryLayerSMC, SuperTwistingSMC, ComputedTorque, PID)
"""The controllers a config can build, in the order the page lists them."""


def _default(cls: type, name: str) -> Any:
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default


CONTROLLER_TYPES: dict[str, type[CompiledController]] = {_default(c, "name"): c for c in CONTROLLER_CLASSES}
"""Config ``type`` -> class ("SMC", "SMC-exp", "FSMC", "BL-SMC", "STA-SMC", "CT", "PID"): the
default of each class's ``name`` field, which is the name the config layer uses."""

CONTROLLER_PRESETS: dict[str, tuple[str, ...]] = {"SMC": ("thesis",), "SMC-exp": ("thesis",),
                                                  "FSMC": ("thesis", "appendix")}
"""Controller presets the config accepts per type (the classes with a ``thesis`` constructor;
FSMC's two gain sets, ch. 5 and the appendix A4 code). Checked against the config layer by the tests."""

PLANT_MODELS: tuple[str, ...] = (ThesisDynamics.name, RigidBodyDynamics.name)
MODEL_CHOICES: tuple[str, ...] = ("same", *PLANT_MODELS)
"""The controller's own model: the plant's kind ("same") or a named one."""
SURFACES = ("PID", "PD")
"""Sliding surfaces of the reaching-law controllers (``"PI"`` has relative degree two)."""
SHAPES = ("sat", "tanh")
"""Boundary-layer shapes of BL-SMC."""
ROBOT_PRESETS = {"thesis": Robot.thesis, "default": Robot}
ROBOT_PARAMETERS: tuple[str, ...] = ("a1", "a2", "m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4", "r1", "r2", "g")
"""Scalar fields of :class:`~scara_control.model.params.Robot` that the page can override."""
MODEL_ERROR_PARAMETERS: tuple[str, ...] = ("m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4")
REFERENCE_TYPES = ("thesis", "cartesian-circle")
DISTURBANCE_KINDS: tuple[str, ...] = ("none", "constant", "step", "sine", "noise")
"""``"none"`` or a :class:`~scara_control.sim.perturbations.Disturbance` kind (checked by the tests)."""
FUZZY_KEYS: tuple[str, ...] = tuple(inspect.signature(FuzzyGainScheduler.thesis).parameters)
"""Parameters of the FSMC gain schedule: N, s_max, K1, K2, defuzzifier (from
:meth:`FuzzyGainScheduler.thesis`, which is what a ``[controllers.fuzzy]`` table calls)."""

Vec4 = tuple[float, float, float, float]


def robot_preset(name: str) -> Robot:
    """The robot of a ``[robot] preset``."""
    return ROBOT_PRESETS[name]()


def is_vector_gain(value: Any) -> bool:
    return isinstance(value, tuple) and len(value) == 4


def gain_names(kind: str) -> tuple[str, ...]:
    """The gains of controller type ``kind``, in the class's field order: fields whose default is a
    number (scalar gain) or a 4-tuple of numbers (per-joint gain)."""
    out = []
    for f in dataclasses.fields(CONTROLLER_TYPES[kind]):
        d = f.default
        if not f.init or isinstance(d, bool):
            continue
        if isinstance(d, float) or (is_vector_gain(d) and all(isinstance(x, float) for x in d)):
            out.append(f.name)
    return tuple(out)


def controller_options(kind: str) -> tuple[str, ...]:
    """Which of the options gravity, coriolis, surface, shape controller type ``kind`` has."""
    names = {f.name for f in dataclasses.fields(CONTROLLER_TYPES[kind])}
    return tuple(o for o in ("gravity", "coriolis", "surface", "shape") if o in names)


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, list | tuple):
        return tuple(_plain(x) for x in v)
    if isinstance(v, np.generic):
        return v.item()
    return v


def controller_defaults(kind: str, preset: str | None) -> dict[str, Any]:
    """Gains, options and (FSMC) fuzzy schedule of controller ``kind`` with ``preset`` (or the
    class defaults), as the config layer builds them: ``{"gains": {...}, "options": {...},
    "fuzzy": {...} or None}``. ``fuzzy`` holds N, s_max (the centre of the VL set, where the
    thesis schedule puts s_max), K1, K2 and defuzzifier."""
    table: dict[str, Any] = {"type": kind}
    if preset is not None:
        table["preset"] = preset
    ctrl = build_experiment({"controllers": [table], "simulation": {"t_final": 0.01}},
                            source="<preset>").controllers[0]
    out: dict[str, Any] = {
        "gains": {g: _plain(getattr(ctrl, g)) for g in gain_names(kind)},
        "options": {o: getattr(ctrl, o) for o in controller_options(kind)},
        "fuzzy": None,
    }
    scheduler = getattr(ctrl, "scheduler", None)
    if isinstance(scheduler, FuzzyGainScheduler):
        out["fuzzy"] = {"N": _plain(scheduler.N), "s_max": _plain(scheduler.centers[:, -1]),
                        "K1": _plain(scheduler.K1), "K2": _plain(scheduler.K2), "defuzzifier": scheduler.defuzzifier}
    return out


def _vec(v: Any) -> list[Any]:
    """A 4-vector as a TOML list; infinite entries as the string "inf" (the config's spelling)."""
    return [("inf" if x > 0 else "-inf") if isinstance(x, float) and math.isinf(x) else x for x in v]


_FSMC_DEFAULTS = controller_defaults("FSMC", "thesis")


@dataclass
class AppState:
    """The values of the page's widgets (SI units; per-joint values as 4-tuples q1, q2, d3, q4).

    ``robot`` holds robot parameters as the page shows them; those that differ from the preset
    are written, and with a link length its centre of mass (``r1`` with ``a1``), so the robot is
    the one on the page. ``gains`` holds the current controller type's gains (:func:`gain_names`); ``fuzzy`` the FSMC
    schedule, with ``fuzzy_auto_clamp`` leaving K1, K2 to their defaults (0.02 N and N, the
    thesis schedule's). ``payload`` is carried by the plant's robot; the controller's model knows
    it only with ``model_knows_payload``. ``model_error`` gives relative errors of the model's
    parameters (``{"m2": 0.2}``: the model's m2 is 20 % high). A ``disturbance`` of ``"none"``,
    zero ``noise_q_std`` and infinite ``tau_max`` leave those perturbations out of the config.
    """

    robot_preset: str = "thesis"
    robot: dict[str, float] = field(default_factory=dict)
    payload: float = 0.0
    plant: str = "thesis"

    controller: str = "FSMC"
    preset: str | None = "thesis"
    gains: dict[str, Any] = field(default_factory=lambda: dict(_FSMC_DEFAULTS["gains"]))
    options: dict[str, Any] = field(default_factory=lambda: dict(_FSMC_DEFAULTS["options"]))
    fuzzy: dict[str, Any] = field(default_factory=lambda: dict(_FSMC_DEFAULTS["fuzzy"]))
    fuzzy_auto_clamp: bool = True

    model: str = "same"
    model_knows_payload: bool = False
    model_error: dict[str, float] = field(default_factory=dict)

    reference: str = "thesis"
    circle: dict[str, Any] = field(default_factory=lambda: {"center": (0.55, 0.0), "radius": 0.15, "z": -0.1,
                                                              "period": 2.0})
    start: str = "offset"
    t_final: float = 4.0
    dt: float = 1e-4
    control_dt: float = 1e-4

    disturbance: str = "none"
    disturbance_amplitude: Vec4 = (5.0, 2.0, 5.0, 0.1)
    disturbance_frequency: float = 2.0
    disturbance_t0: float = 1.0
    noise_q_std: Vec4 = (0.0, 0.0, 0.0, 0.0)
    tau_max: Vec4 = (math.inf,) * 4
    seed: int = 0

    name: str = "scara-app"

    def copy(self) -> AppState:
        return copy.deepcopy(self)

    def with_controller(self, kind: str, preset: str | None) -> AppState:
        """A copy with another controller type or preset, its gains and options reset to what the
        config layer builds for them (the fuzzy schedule too, for FSMC)."""
        d = controller_defaults(kind, preset)
        out = self.copy()
        out.controller, out.preset = kind, preset
        out.gains, out.options = dict(d["gains"]), dict(d["options"])
        if d["fuzzy"] is not None:
            out.fuzzy = dict(d["fuzzy"])
        return out

    # ------------------------------------------------------------------ raw config
    def _robot_table(self) -> dict[str, Any]:
        base = robot_preset(self.robot_preset)
        table: dict[str, Any] = {"preset": self.robot_preset}
        for k, v in self.robot.items():
            if v != getattr(base, k):  # only what differs from the preset
                table[k] = v
        for r, a in (("r1", "a1"), ("r2", "a2")):
            if a in table and r in self.robot:  # as shown: the config would otherwise move r to the new a / 2
                table.setdefault(r, self.robot[r])
        if self.payload:
            table["payload"] = self.payload
        return table

    def _controller_table(self) -> dict[str, Any]:
        kind = self.controller
        table: dict[str, Any] = {"type": kind}
        if self.preset is not None:
            table["preset"] = self.preset
        for g in gain_names(kind):
            v = self.gains[g]
            table[g] = list(v) if is_vector_gain(v) else v
        for o in controller_options(kind):
            table[o] = self.options[o]
        table["model"] = self.model
        if kind == "FSMC":
            fz: dict[str, Any] = {k: list(self.fuzzy[k]) for k in ("N", "s_max")}
            if not self.fuzzy_auto_clamp:
                fz.update({k: list(self.fuzzy[k]) for k in ("K1", "K2")})
            fz["defuzzifier"] = self.fuzzy["defuzzifier"]
            table["fuzzy"] = fz
        if self.model_knows_payload and self.payload:
            table["model_robot"] = {"payload": self.payload}
        errors = {k: v for k, v in self.model_error.items() if v}
        if errors:
            table["model_error"] = errors
        return table

    def _reference_table(self) -> dict[str, Any]:
        if self.reference == "thesis":
            return {"type": "thesis"}
        c = self.circle
        return {"type": "cartesian-circle", "center": list(c["center"]), "radius": c["radius"], "z": c["z"],
                "period": c["period"]}

    def _perturbations_table(self) -> dict[str, Any] | None:
        out: dict[str, Any] = {}
        if self.disturbance != "none":
            d: dict[str, Any] = {"kind": self.disturbance, "amplitude": list(self.disturbance_amplitude)}
            if self.disturbance in ("sine", "noise"):
                d["frequency"] = self.disturbance_frequency
            if self.disturbance in ("step", "noise"):
                d["t0"] = self.disturbance_t0
            out["disturbance"] = d
        if any(self.noise_q_std):
            out["sensor"] = {"q_std": list(self.noise_q_std)}
        if not all(math.isinf(x) and x > 0 for x in self.tau_max):
            out["actuator"] = {"tau_max": _vec(self.tau_max)}
        if not out:
            return None
        return {"seed": self.seed, **out}

    def to_raw(self) -> dict[str, Any]:
        """The raw config dict (TOML data) of this state: what :func:`build` validates and the
        page's TOML download holds."""
        raw: dict[str, Any] = {
            "name": self.name,
            "robot": self._robot_table(),
            "plant": {"model": self.plant},
            "controllers": [self._controller_table()],
            "reference": self._reference_table(),
            "initial": {"start": self.start},
            "simulation": {"t_final": self.t_final, "dt": self.dt, "control_dt": self.control_dt},
        }
        pert = self._perturbations_table()
        if pert is not None:
            raw["perturbations"] = pert
        return raw


def build(state: AppState) -> Experiment:
    """Validate the state's config and build its :class:`Experiment` (raises ``ConfigError``)."""
    return build_experiment(state.to_raw(), source=SOURCE, default_name=state.name)

