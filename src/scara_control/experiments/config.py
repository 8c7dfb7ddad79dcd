"""Experiments described in TOML: parsing and validation into ready-to-run objects.

:func:`load_config` reads a file, :func:`load_config_text` a string, :func:`load_preset` one of the
package presets (:data:`PRESETS`: the thesis's experiments) and :func:`build_experiment` an
already parsed dict. Each returns an :class:`Experiment` whose robot, plant, controllers (with
their own models), reference, initial state, perturbations and options are built and validated
when it is loaded, so a bad value fails before anything runs. :data:`EXAMPLE_CONFIG` (what
``scara init`` writes) documents every key.

Every problem raises :class:`ConfigError`, one line naming the file and the key path::

    config.toml: controllers[2].K: K[3] must be positive, got -1
    config.toml: controllers[0].lamda: unknown key (did you mean 'lam'?)

Types are checked here (numbers, 4-vectors, choices); values by the objects' own constructors,
whose ``ValueError`` is re-raised with the key path in front. Unknown keys are errors.
:func:`apply_overrides` changes dotted paths (``"controllers[*].gravity"``) of the raw dict
before validation. Running lives in :mod:`scara_control.experiments.run`.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import importlib.resources
import importlib.util
import inspect
import json
import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.analysis.plots import PLOT_KINDS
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
from scara_control.control.fuzzy import DEFUZZIFIERS, FuzzyGainScheduler
from scara_control.experiments.scenarios import THESIS_OFFSET, thesis_reference, thesis_scenario
from scara_control.metrics import MetricOptions
from scara_control.model.dynamics import DynamicsModel, dynamics_model
from scara_control.model.kinematics import check_joint_limits
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS, Robot
from scara_control.sim.options import INTEGRATORS, SimOptions
from scara_control.sim.perturbations import Actuator, Disturbance, Friction, Perturbations, SensorNoise
from scara_control.sim.result import Result
from scara_control.sim.simulate import check_friction_stiffness, prepare, simulate
from scara_control.trajectory import (
    CartesianCircle,
    CartesianLine,
    Constant,
    JointSpaceTrajectory,
    LinearRamp,
    Quintic,
    Sinusoid,
    SmoothRamp,
    Trajectory,
    ViaPoints,
)

__all__ = [
    "ConfigError",
    "Experiment",
    "EXAMPLE_CONFIG",
    "plain_data",
    "read_config_file",
    "PRESETS",
    "apply_overrides",
    "build_experiment",
    "file_stem",
    "load_config",
    "load_config_text",
    "load_preset",
]


class ConfigError(ValueError):
    """An experiment config is invalid; the message is one line naming the file and the key."""


# ============================================================================ reading values
_REQUIRED = object()


def _show(value: Any) -> str:
    """A value as TOML would spell it, shortened (for error messages)."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = json.dumps(value)
    elif isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, int | float):
        text = repr(value)
    elif isinstance(value, dict):
        return "a table"
    elif isinstance(value, list):
        text = "[" + ", ".join(_show(v) for v in value) + "]"
    else:
        text = str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _suggest(word: str, choices: Any) -> str:
    close = difflib.get_close_matches(word, [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unknown(key: str, allowed: Any, where: str = "") -> str:
    hint = _suggest(key, allowed)
    return f"unknown key{where}" + (hint or f" (allowed: {', '.join(allowed) or 'none'})")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class _Ctx:
    """The file being read: turns (key path, message) into a one-line :class:`ConfigError`."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, path: str, message: str) -> ConfigError:
        text = " ".join(str(message).split())
        return ConfigError(f"{self.source}: {path}: {text}" if path else f"{self.source}: {text}")


def _number(ctx: _Ctx, path: str, v: Any) -> int | float:
    if not _is_number(v):
        raise ctx.error(path, f"expected a number, got {_show(v)}")
    return v


def _vector(ctx: _Ctx, path: str, v: Any, *, size: int = 4, broadcast: bool = True,
            inf_string: bool = False) -> tuple[Any, ...]:
    """A list of ``size`` numbers, or one number broadcast (when allowed); "inf" strings if allowed."""

    def item(p: str, x: Any) -> Any:
        if inf_string and isinstance(x, str) and x.strip().lower() in ("inf", "+inf", "infinity"):
            return math.inf
        if not _is_number(x):
            raise ctx.error(p, f"expected a number{or_inf}, got {_show(x)}")
        return x

    or_inf = ' or "inf"' if inf_string else ""

    what = "q1, q2, d3, q4" if size == 4 else "x, y" if size == 2 else ""
    expected = f"{size} numbers" + (f" ({what})" if what else "") + (" or one number" if broadcast else "")
    if isinstance(v, list):
        if len(v) != size:
            raise ctx.error(path, f"expected {expected}, got {len(v)} number{'s' * (len(v) != 1)}")
        return tuple(item(f"{path}[{i}]", x) for i, x in enumerate(v))
    if broadcast and (_is_number(v) or (inf_string and isinstance(v, str))):
        return (item(path, v),) * size
    raise ctx.error(path, f"expected {expected}, got {_show(v)}")


def _numbers(ctx: _Ctx, path: str, v: Any) -> tuple[Any, ...]:
    if not isinstance(v, list):
        raise ctx.error(path, f"expected a list of numbers, got {_show(v)}")
    return tuple(_number(ctx, f"{path}[{i}]", x) for i, x in enumerate(v))


def _choice(ctx: _Ctx, path: str, v: Any, choices: Any) -> str:
    choices = tuple(choices)
    listed = ", ".join(json.dumps(c) for c in choices)
    if not isinstance(v, str):
        raise ctx.error(path, f"expected one of {listed}, got {_show(v)}")
    if v not in choices:
        raise ctx.error(path, f"expected one of {listed}, got {_show(v)}{_suggest(v, choices)}")
    return v


class _Section:
    """One TOML table being read: its key path; unknown keys are rejected on construction."""

    def __init__(self, ctx: _Ctx, data: Any, path: str, allowed: Any, *, where: str = "") -> None:
        if not isinstance(data, dict):
            raise ctx.error(path, f"expected a table, got {_show(data)}")
        allowed = tuple(allowed)
        for key in data:
            if key not in allowed:
                raise ctx.error(self._join(path, key), _unknown(key, allowed, where))
        self.ctx, self.data, self.path = ctx, data, path

    @staticmethod
    def _join(path: str, key: str) -> str:
        return f"{path}.{key}" if path else key

    def key(self, key: str) -> str:
        return self._join(self.path, key)

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> tuple[Any, bool]:
        if key in self.data:
            return self.data[key], True
        if default is _REQUIRED:
            raise self.ctx.error(self.key(key), "missing required key")
        return default, False

    def number(self, key: str, default: Any = _REQUIRED) -> Any:
        v, given = self._get(key, default)
        return _number(self.ctx, self.key(key), v) if given else v

    def integer(self, key: str, default: Any = _REQUIRED) -> Any:
        v, given = self._get(key, default)
        if given and (not isinstance(v, int) or isinstance(v, bool)):
            raise self.ctx.error(self.key(key), f"expected an integer, got {_show(v)}")
        return v

    def boolean(self, key: str, default: Any = _REQUIRED) -> Any:
        v, given = self._get(key, default)
        if given and not isinstance(v, bool):
            raise self.ctx.error(self.key(key), f"expected true or false, got {_show(v)}")
        return v

    def string(self, key: str, default: Any = _REQUIRED, choices: Any = None) -> Any:
        v, given = self._get(key, default)
        if not given:
            return v
        if choices is not None:
            return _choice(self.ctx, self.key(key), v, choices)
        if not isinstance(v, str):
            raise self.ctx.error(self.key(key), f"expected a string, got {_show(v)}")
        return v

    def vector(self, key: str, default: Any = _REQUIRED, **kw: Any) -> Any:
        v, given = self._get(key, default)
        return _vector(self.ctx, self.key(key), v, **kw) if given else v

    def strings(self, key: str, default: Any, choices: Any) -> tuple[str, ...]:
        v, given = self._get(key, default)
        if not given:
            return tuple(v)
        if not isinstance(v, list):
            raise self.ctx.error(self.key(key), f"expected a list of strings, got {_show(v)}")
        out = tuple(_choice(self.ctx, f"{self.key(key)}[{i}]", x, choices) for i, x in enumerate(v))
        for i, x in enumerate(out):
            if x in out[:i]:
                raise self.ctx.error(f"{self.key(key)}[{i}]", f"{_show(x)} is listed twice")
        return out

    def table(self, key: str) -> Any:
        """The raw sub-table (a dict) or None; its keys are checked by the caller's _Section."""
        v = self.data.get(key)
        if v is not None and not isinstance(v, dict):
            raise self.ctx.error(self.key(key), f"expected a table, got {_show(v)}")
        return v

    def tables(self, key: str, *, required: bool = False) -> list[dict[str, Any]] | None:
        """An array of tables (``[[key]]``), or None if absent."""
        if key not in self.data:
            if required:
                raise self.ctx.error(self.key(key), f"missing required key (at least one [[{self.key(key)}]] table)")
            return None
        v = self.data[key]
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.ctx.error(self.key(key), f"expected an array of tables ([[{self.key(key)}]]), got {_show(v)}")
        return v


def _locate(message: str, keys: Mapping[str, str], default: str, *, search: bool) -> str:
    """The config path of the key a constructor's ``ValueError`` message is about.

    The message names its field first (``"K[3] must be positive"``, ``"Quintic: tf ..."``,
    ``"friction.v_s = ..."``); failing that (with ``search``), the key named earliest in it.
    """
    body = re.sub(r"^[A-Za-z]\w*: ", "", message)
    m = re.match(r"(?:\w+\.)?(\w+)", body)
    if m and m.group(1) in keys:
        return keys[m.group(1)]
    if search:
        hits = [(mm.start(), path) for name, path in keys.items()
                if (mm := re.search(rf"\b{re.escape(name)}\b", body))]
        if hits:
            return min(hits)[1]
    return default


@contextmanager
def _building(ctx: _Ctx, default_path: str, keys: Mapping[str, str] | None = None, *,
              search: bool = True) -> Iterator[None]:
    """Re-raise a constructor's ``ValueError`` as a :class:`ConfigError` at the key it names."""
    try:
        yield
    except ConfigError:
        raise
    except ValueError as exc:
        path = _locate(str(exc), keys or {}, default_path, search=search)
        raise ctx.error(path, str(exc)) from None


# ============================================================================ overrides
_SEGMENT = re.compile(r"([A-Za-z_][\w-]*)((?:\[(?:\d+|\*)\])*)")


def _parse_path(path: str) -> list[str | int]:
    if not isinstance(path, str) or not path:
        raise ConfigError(f"override {path!r}: expected a dotted key path such as 'simulation.dt'")
    parts: list[str | int] = []
    for segment in path.split("."):
        m = _SEGMENT.fullmatch(segment.strip())
        if not m:
            raise ConfigError(
                f"override {path!r}: invalid path segment {segment!r} (use e.g. 'plant.model', "
                "'controllers[1].Q', 'controllers[*].gravity')"
            )
        parts.append(m.group(1))
        for idx in re.findall(r"\[(\d+|\*)\]", m.group(2)):
            parts.append("*" if idx == "*" else int(idx))
    return parts


def _is_key(part: str | int) -> bool:
    """A table key (as opposed to an array index or ``*``)."""
    return isinstance(part, str) and part != "*"


def _set_path(node: Any, parts: list[str | int], value: Any, path: str, done: str) -> None:
    head, rest = parts[0], parts[1:]
    if _is_key(head):
        here = f"{done}.{head}" if done else str(head)
        if not isinstance(node, dict):
            raise ConfigError(f"override {path!r}: {done} is not a table")
        if not rest:
            node[head] = copy.deepcopy(value)
            return
        if head not in node:
            if not _is_key(rest[0]):
                raise ConfigError(f"override {path!r}: {here} does not exist")
            node[head] = {}
        _set_path(node[head], rest, value, path, here)
        return
    if not isinstance(node, list):
        raise ConfigError(f"override {path!r}: {done} is not an array")
    if head == "*":
        indices = range(len(node))
        if not node:
            raise ConfigError(f"override {path!r}: {done} is empty")
    else:
        if head >= len(node):
            n = len(node)
            size = "is empty" if n == 0 else f"has {n} entr{'y' if n == 1 else 'ies'} (indices 0..{n - 1})"
            raise ConfigError(f"override {path!r}: {done} {size}")
        indices = range(head, head + 1)
    for i in indices:
        if not rest:
            node[i] = copy.deepcopy(value)
        else:
            _set_path(node[i], rest, value, path, f"{done}[{i}]")


def apply_overrides(raw: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of the raw config with dotted paths set, e.g. ``{"plant.model": "rigid-body",
    "controllers[1].Q": [30, 30, 30, 10], "controllers[*].gravity": True}``.

    Missing tables on the way are created (``"perturbations.friction.viscous"``); array entries
    must exist. The result is validated when it is built, like a file. Raises
    :class:`ConfigError` naming an invalid path.
    """
    if not isinstance(raw, dict):
        raise ConfigError(f"apply_overrides needs the raw config dict, got {type(raw).__name__}")
    out = copy.deepcopy(raw)
    for path, value in overrides.items():
        _set_path(out, _parse_path(path), value, path, "")
    return out


# ============================================================================ robot
_ROBOT_PRESETS = {"thesis": Robot.thesis, "default": Robot}
_ROBOT_SCALARS = ("a1", "a2", "m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4", "r1", "r2", "g")
_ROBOT_KEYS = ("preset", *_ROBOT_SCALARS, "q_min", "q_max", "name", "payload", "payload_inertia")


@dataclass
class _RobotSpec:
    """The typed content of a ``[robot]``-like table, and the config path of each key."""

    preset: str | None
    fields: dict[str, Any]
    payload: dict[str, Any]
    paths: dict[str, str]


def _read_robot(ctx: _Ctx, data: Any, path: str) -> _RobotSpec:
    sec = _Section(ctx, data, path, _ROBOT_KEYS)
    fields: dict[str, Any] = {}
    for f in _ROBOT_SCALARS:
        if f in sec:
            fields[f] = sec.number(f)
    for f in ("q_min", "q_max"):
        if f in sec:
            fields[f] = sec.vector(f, broadcast=False)
    if "name" in sec:
        fields["name"] = sec.string("name")
    payload = {}
    for f in ("payload", "payload_inertia"):
        if f in sec:
            value = sec.number(f)
            if value < 0:
                raise ctx.error(sec.key(f), f"{f} must be non-negative, got {_show(value)}")
            payload[f] = value
    preset = sec.string("preset", None, _ROBOT_PRESETS)
    return _RobotSpec(preset, fields, payload, {k: sec.key(k) for k in sec.data})


def _make_robot(ctx: _Ctx, spec: _RobotSpec, path: str) -> Robot:
    base = _ROBOT_PRESETS[spec.preset or "thesis"]()
    kwargs = base.to_dict()
    for r, a in (("r1", "a1"), ("r2", "a2")):
        if r not in spec.fields and kwargs[r] == kwargs[a] / 2.0:
            kwargs[r] = None  # the preset's mid-link default follows an overridden link length
    kwargs.update(spec.fields)
    with _building(ctx, path, spec.paths):
        robot = Robot(**kwargs)
        if spec.payload:
            robot = robot.with_payload(spec.payload.get("payload", 0.0), spec.payload.get("payload_inertia", 0.0))
    return robot


def _model_robot(ctx: _Ctx, plant_spec: _RobotSpec, plant_robot: Robot, csec: _Section) -> Robot:
    """The robot of a controller's model: the plant's ``[robot]`` without its payload (a payload is
    what the real robot carries, unknown to the controller), or ``model_robot`` over it (which may
    give the model a payload of its own), then ``model_error``."""
    robot = plant_robot
    if plant_spec.payload:
        nominal = _RobotSpec(plant_spec.preset, plant_spec.fields, {}, plant_spec.paths)
        robot = _make_robot(ctx, nominal, "robot")
    data = csec.table("model_robot")
    if data is not None:
        own = _read_robot(ctx, data, csec.key("model_robot"))
        if own.preset is None:  # keys not given are the plant's [robot] keys (but not its payload)
            inherited = dict.fromkeys(plant_spec.paths, csec.key("model_robot"))
            for key in plant_spec.payload:
                inherited.pop(key, None)
            own = _RobotSpec(plant_spec.preset, {**plant_spec.fields, **own.fields}, own.payload,
                             {**inherited, **own.paths})
        robot = _make_robot(ctx, own, csec.key("model_robot"))
    data = csec.table("model_error")
    if data is not None:
        sec = _Section(ctx, data, csec.key("model_error"), _ROBOT_SCALARS)
        changes = {f: getattr(robot, f) * (1.0 + sec.number(f)) for f in _ROBOT_SCALARS if f in sec}
        with _building(ctx, sec.path, {f: sec.key(f) for f in changes}):
            robot = robot.replace(**changes)
    return robot


# ============================================================================ controllers
_CONTROLLER_TYPES: dict[str, type[CompiledController]] = {
    "SMC": SMC, "SMC-exp": ExponentialSMC, "FSMC": FuzzySMC, "BL-SMC": BoundaryLayerSMC,
    "STA-SMC": SuperTwistingSMC, "CT": ComputedTorque, "PID": PID,
}
_CONTROLLER_PRESETS = {"SMC": ("thesis",), "SMC-exp": ("thesis",), "FSMC": ("thesis", "appendix")}
_FSMC_VARIANTS = {"thesis": "ch5", "appendix": "appendix"}
_NOT_GAINS = ("model", "scheduler", "gravity", "coriolis", "surface", "name", "shape")
_MODEL_CHOICES = ("same", "thesis", "rigid-body")
_FUZZY_KEYS = ("N", "s_max", "K1", "K2", "defuzzifier")
_SCALAR_GAINS = ("alpha",)


def _gains(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.init and f.name not in _NOT_GAINS)


def _options(kind: str) -> tuple[str, ...]:
    """Keys of a controller table of type ``kind`` that are not gains."""
    names = {f.name for f in dataclasses.fields(_CONTROLLER_TYPES[kind])}
    opts = ["type", "name", "model", "gravity", "model_robot", "model_error"]
    opts += [o for o in ("coriolis", "surface", "shape") if o in names]
    opts += ["preset"] * (kind in _CONTROLLER_PRESETS) + ["fuzzy"] * (kind == "FSMC")
    return tuple(opts)


def _all_gains(kind: str) -> tuple[str, ...]:
    return _gains(_CONTROLLER_TYPES[kind]) + ("omega",) * (kind == "CT")


_KNOWN_CONTROLLER_KEYS = {k for kind in _CONTROLLER_TYPES for k in (*_options(kind), *_all_gains(kind))}


def _build_controller(ctx: _Ctx, data: Any, path: str, plant: DynamicsModel, plant_spec: _RobotSpec
                      ) -> CompiledController:
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a table, got {_show(data)}")
    if "type" not in data:
        types = ", ".join(map(json.dumps, _CONTROLLER_TYPES))
        raise ctx.error(f"{path}.type", f"missing required key (one of {types})")
    kind = _choice(ctx, f"{path}.type", data["type"], _CONTROLLER_TYPES)
    cls = _CONTROLLER_TYPES[kind]
    gains, options = _all_gains(kind), _options(kind)
    for key in data:
        if key in gains or key in options:
            continue
        if key == "preset":
            raise ctx.error(f"{path}.{key}", f"{kind} has no preset (only {', '.join(_CONTROLLER_PRESETS)} have one)")
        if key == "fuzzy":
            raise ctx.error(f"{path}.{key}", f"{kind} has no fuzzy gain schedule (only FSMC has one)")
        if key in _KNOWN_CONTROLLER_KEYS:
            what = "gain" if any(key in _all_gains(k) for k in _CONTROLLER_TYPES) else "option"
            raise ctx.error(f"{path}.{key}", f"{kind} has no {what} {key!r} (its gains: {', '.join(gains)})")
        raise ctx.error(f"{path}.{key}", _unknown(key, (*options, *gains)))
    sec = _Section(ctx, data, path, (*options, *gains))

    # The controller's own model.
    model_kind = sec.string("model", "same", _MODEL_CHOICES)
    robot = _model_robot(ctx, plant_spec, plant.robot, sec)
    model = dynamics_model(plant.name if model_kind == "same" else model_kind, robot)

    preset = sec.string("preset", None, _CONTROLLER_PRESETS.get(kind, ()))
    gravity = sec.boolean("gravity", preset is None)
    values: dict[str, Any] = {}
    for g in gains:
        if g in sec:
            values[g] = sec.number(g) if g in _SCALAR_GAINS else sec.vector(g)
    if "omega" in values and ("Kp" in values or "Kd" in values):
        raise ctx.error(sec.key("omega"), "give either omega or Kp and Kd, not both")
    opts: dict[str, Any] = {}
    if "coriolis" in sec:
        opts["coriolis"] = sec.boolean("coriolis")
    for o in ("surface", "name"):
        if o in sec:
            opts[o] = sec.string(o)
    if "shape" in sec:
        opts["shape"] = sec.string("shape", choices=("sat", "tanh"))
    if "name" in opts and not opts["name"].strip():
        raise ctx.error(sec.key("name"), "must not be empty")
    scheduler = None
    if kind == "FSMC":
        scheduler = _build_scheduler(ctx, sec)

    keys = {k: sec.key(k) for k in (*values, *opts)}
    with _building(ctx, path, keys):
        if preset is not None:
            if kind == "FSMC":
                ctrl = FuzzySMC.thesis(model, gravity=gravity, variant=_FSMC_VARIANTS[preset], scheduler=scheduler)
            else:
                ctrl = cls.thesis(model, gravity=gravity)  # type: ignore[attr-defined]
            changes = {**values, **opts}
            return ctrl.replace(**changes) if changes else ctrl
        if "omega" in values:
            return ComputedTorque.critically_damped(model, values.pop("omega"), gravity=gravity, **opts)
        extra = {"scheduler": scheduler or FuzzyGainScheduler.thesis()} if kind == "FSMC" else {}
        return cls(model=model, gravity=gravity, **extra, **values, **opts)  # type: ignore[call-arg]


def _build_scheduler(ctx: _Ctx, csec: _Section) -> FuzzyGainScheduler | None:
    data = csec.table("fuzzy")
    if data is None:
        return None
    sec = _Section(ctx, data, csec.key("fuzzy"), _FUZZY_KEYS)
    kwargs: dict[str, Any] = {k: sec.vector(k) for k in ("N", "s_max", "K1", "K2") if k in sec}
    if "defuzzifier" in sec:
        kwargs["defuzzifier"] = sec.string("defuzzifier", choices=DEFUZZIFIERS)
    with _building(ctx, sec.path, {k: sec.key(k) for k in kwargs}):
        return FuzzyGainScheduler.thesis(**kwargs)


# ============================================================================ reference
_PROFILES = {"quintic": Quintic, "sinusoid": Sinusoid, "linear-ramp": LinearRamp, "smooth-ramp": SmoothRamp,
             "via-points": ViaPoints, "constant": Constant}
_SEQUENCE_ARGS = ("times", "positions", "velocities")
_REFERENCE_KEYS = {
    "thesis": ("type",),
    "joint": ("type", "joints"),
    "cartesian-line": ("type", "start", "end", "t0", "tf", "elbow"),
    "cartesian-circle": ("type", "center", "radius", "z", "yaw", "period", "t0", "turns", "elbow",
                         "start_angle", "blend"),
}
_ELBOWS = ("right", "left")


def _build_profile(ctx: _Ctx, data: Any, path: str):
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a table, got {_show(data)}")
    if "profile" not in data:
        raise ctx.error(f"{path}.profile", f"missing required key (one of {', '.join(map(json.dumps, _PROFILES))})")
    kind = _choice(ctx, f"{path}.profile", data["profile"], _PROFILES)
    cls = _PROFILES[kind]
    args = [f for f in dataclasses.fields(cls) if f.init]
    sec = _Section(ctx, data, path, ("profile", *(f.name for f in args)), where=f" for profile {json.dumps(kind)}")
    kwargs: dict[str, Any] = {}
    for f in args:
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if f.name not in sec:
            if required:
                names = ", ".join(a.name for a in args)
                raise ctx.error(sec.key(f.name), f"missing required key (profile {json.dumps(kind)} takes {names})")
            continue
        v = sec.data[f.name]
        if f.name == "velocities" and v == "auto":
            kwargs[f.name] = v
        elif f.name in _SEQUENCE_ARGS:
            kwargs[f.name] = _numbers(ctx, sec.key(f.name), v)
        else:
            kwargs[f.name] = sec.number(f.name)
    with _building(ctx, path, {k: sec.key(k) for k in kwargs}):
        return cls(**kwargs)


def _build_reference(ctx: _Ctx, data: Any, robot: Robot) -> Trajectory:
    if data is None:
        return thesis_reference()
    if not isinstance(data, dict):
        raise ctx.error("reference", f"expected a table, got {_show(data)}")
    kind = _choice(ctx, "reference.type", data.get("type", "thesis"), _REFERENCE_KEYS)
    sec = _Section(ctx, data, "reference", _REFERENCE_KEYS[kind], where=f" for reference type {json.dumps(kind)}")
    if kind == "thesis":
        return thesis_reference()
    if kind == "joint":
        joints = sec.tables("joints", required=True)
        if len(joints) != 4:
            raise ctx.error("reference.joints", f"expected 4 [[reference.joints]] tables (q1, q2, d3, q4), "
                                                f"got {len(joints)}")
        profiles = [_build_profile(ctx, j, f"reference.joints[{i}]") for i, j in enumerate(joints)]
        return JointSpaceTrajectory(profiles)
    keys = {k: sec.key(k) for k in sec.data}
    if kind == "cartesian-line":
        kwargs = {"start": sec.vector("start", broadcast=False), "end": sec.vector("end", broadcast=False),
                  "t0": sec.number("t0", 0.0), "tf": sec.number("tf"), "elbow": sec.string("elbow", "right", _ELBOWS)}
        with _building(ctx, "reference", keys, search=False):
            return CartesianLine(robot, **kwargs)
    kwargs = {"center_xy": sec.vector("center", size=2, broadcast=False), "radius": sec.number("radius"),
              "z": sec.number("z"), "yaw": sec.number("yaw", 0.0), "period": sec.number("period"),
              "t0": sec.number("t0", 0.0), "turns": sec.number("turns", 1.0),
              "elbow": sec.string("elbow", "right", _ELBOWS), "start_angle": sec.number("start_angle", 0.0),
              "blend": sec.number("blend", None)}
    keys["center_xy"] = "reference.center"
    with _building(ctx, "reference", keys, search=False):
        return CartesianCircle(robot, **kwargs)


def _check_reference_limits(ctx: _Ctx, robot: Robot, t: np.ndarray, q: np.ndarray) -> None:
    lo, hi = robot.limits
    bad = (q < lo - 1e-9) | (q > hi + 1e-9)
    if np.any(bad):
        row, j = map(int, np.argwhere(bad)[0])
        u = JOINT_UNITS[j]
        raise ctx.error("reference", f"{JOINT_NAMES[j]} = {q[row, j]:.6g} {u} at t = {t[row]:.6g} s is outside its "
                                     f"joint limits [{lo[j]:.6g}, {hi[j]:.6g}] {u} (robot.q_min, robot.q_max)")


# ============================================================================ other sections
_SIM_DEFAULTS = SimOptions()
_T_FINAL_DEFAULT = inspect.signature(thesis_scenario).parameters["t_final"].default
_SIM_KEYS = ("t_final", "dt", "control_dt", "integrator", "limit_margin", "u_bound")
_START_MODES = ("on-reference", "offset", "explicit")
_PERTURBATION_PARTS = {  # table -> (class, {key: "vec" | "vec-inf" | "num" | "str" | "int"})
    "friction": (Friction, {"viscous": "vec", "coulomb": "vec", "v_s": "num"}),
    "disturbance": (Disturbance, {"kind": "str", "amplitude": "vec", "t0": "num", "frequency": "num", "phase": "num"}),
    "sensor": (SensorNoise, {"q_std": "vec", "qd_std": "vec", "q_step": "vec", "qd_step": "vec"}),
    "actuator": (Actuator, {"tau_max": "vec-inf", "rate_max": "vec-inf", "delay": "int"}),
}
_SAVE_FORMATS = ("npz", "parquet")
_FIGURE_FORMATS = ("png", "svg", "pdf")
_PLOTS = (*PLOT_KINDS, "compare")


def _read_simulation(ctx: _Ctx, data: Any) -> tuple[float, SimOptions]:
    sec = _Section(ctx, {} if data is None else data, "simulation", _SIM_KEYS)
    t_final = sec.number("t_final", _T_FINAL_DEFAULT)
    kw = {k: sec.number(k, getattr(_SIM_DEFAULTS, k)) for k in ("dt", "limit_margin", "u_bound")}
    kw["control_dt"] = sec.number("control_dt", kw["dt"])
    kw["integrator"] = sec.string("integrator", _SIM_DEFAULTS.integrator, INTEGRATORS)
    with _building(ctx, "simulation", {k: sec.key(k) for k in kw}):
        return t_final, SimOptions(**kw)


def _read_initial(ctx: _Ctx, data: Any, robot: Robot, q_ref0: np.ndarray, qd_ref0: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    sec = _Section(ctx, {} if data is None else data, "initial", ("start", "q0", "qd0"))
    start = sec.string("start", "on-reference", _START_MODES)
    if start != "explicit":
        for k in ("q0", "qd0"):
            if k in sec:
                raise ctx.error(sec.key(k), f'only used with start = "explicit" (start is {json.dumps(start)})')
    if start == "on-reference":
        q0, qd0 = q_ref0.copy(), qd_ref0.copy()
    elif start == "offset":  # thesis_scenario("offset"): the errors THESIS_OFFSET, at rest
        q0, qd0 = q_ref0 + np.asarray(THESIS_OFFSET), np.zeros(4)
    else:
        q0 = np.array(sec.vector("q0", broadcast=False), dtype=float)
        qd0 = np.array(sec.vector("qd0", (0.0,) * 4), dtype=float)
    with _building(ctx, sec.key("q0") if start == "explicit" else "initial"):
        check_joint_limits(robot, q0, what=f'initial configuration q0 (start = "{start}")')
    for a in (q0, qd0):
        a.setflags(write=False)
    return q0, qd0


def _read_perturbations(ctx: _Ctx, data: Any) -> Perturbations | None:
    if data is None:
        return None
    sec = _Section(ctx, data, "perturbations", ("seed", *_PERTURBATION_PARTS))
    parts: dict[str, Any] = {}
    for name, (cls, spec) in _PERTURBATION_PARTS.items():
        table = sec.table(name)
        if table is None:
            continue
        psec = _Section(ctx, table, sec.key(name), spec)
        kwargs: dict[str, Any] = {}
        for key, kind in spec.items():
            if key not in psec:
                continue
            if kind in ("vec", "vec-inf"):
                kwargs[key] = psec.vector(key, inf_string=kind == "vec-inf")
            elif kind == "num":
                kwargs[key] = psec.number(key)
            elif kind == "int":
                kwargs[key] = psec.integer(key)
            else:
                kwargs[key] = psec.string(key)
        with _building(ctx, psec.path, {k: psec.key(k) for k in kwargs}):
            parts[name] = cls(**kwargs)
    seed = sec.integer("seed", 0)
    with _building(ctx, sec.key("seed"), {}):
        return Perturbations(seed=seed, **parts)


def _read_metrics(ctx: _Ctx, data: Any, t_final: float) -> MetricOptions:
    sec = _Section(ctx, {} if data is None else data, "metrics", ("t_ss", "band", "hf_cutoff"))
    kw: dict[str, Any] = {}
    if "t_ss" in sec:
        kw["t_ss"] = sec.number("t_ss")
        if kw["t_ss"] >= t_final:
            raise ctx.error(sec.key("t_ss"), f"the steady-state window must start before t_final = {t_final:g} s, "
                                             f"got {kw['t_ss']:g} s")
    if "band" in sec:  # one number, or 4
        kw["band"] = sec.number("band") if _is_number(sec.data["band"]) else sec.vector("band")
    if "hf_cutoff" in sec:
        kw["hf_cutoff"] = sec.number("hf_cutoff")
    with _building(ctx, "metrics", {k: sec.key(k) for k in kw}):
        return MetricOptions(**kw)


def _read_output(ctx: _Ctx, data: Any) -> dict[str, Any]:
    sec = _Section(ctx, {} if data is None else data, "output", ("dir", "format", "save", "plots"))
    directory = sec.string("dir", "scara-results")
    if not directory.strip():
        raise ctx.error(sec.key("dir"), "must not be empty")
    save = sec.strings("save", ("npz",), _SAVE_FORMATS)
    if "parquet" in save and importlib.util.find_spec("pyarrow") is None:
        raise ctx.error(sec.key("save"), "saving Parquet needs pyarrow: pip install 'scara-control[io]'")
    return {"dir": Path(directory), "format": sec.string("format", "png", _FIGURE_FORMATS), "save": save,
            "plots": sec.strings("plots", ("overview",), _PLOTS)}


_TOP_KEYS = ("name", "robot", "plant", "controllers", "reference", "initial", "simulation", "perturbations",
             "metrics", "output")


def file_stem(name: str) -> str:
    """``name`` made safe as a file name stem (``"FSMC (A4 gains)"`` -> ``"FSMC_A4_gains"``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "run"


# ============================================================================ the experiment
@dataclass(frozen=True, eq=False)
class Experiment:
    """A validated experiment: everything :func:`scara_control.simulate` needs, per controller.

    Attributes
    ----------
    name, source : str
        Label of the outputs; the file it came from (or ``"<string>"``, ``"preset:<name>"``).
    raw : dict
        The parsed TOML after overrides (plain data, for reports and :meth:`with_overrides`).
    robot : Robot
        The plant's robot (payload included).
    plant : DynamicsModel
    controllers : tuple of CompiledController
        Built with their own models, run in order; names are unique.
    reference : Trajectory
    q0, qd0 : ndarray, shape (4,)
        Initial state (read-only).
    t_final : float
        End of every run, s.
    options : SimOptions
        How the runs are integrated (``[simulation]`` without ``t_final``).
    perturbations : Perturbations or None
    metrics : MetricOptions
        Options of :func:`scara_control.compute_metrics` (``[metrics]``).
    output : dict
        ``dir`` (Path, relative to the current directory), ``format``, ``save``, ``plots``.
    """

    name: str
    source: str
    raw: dict[str, Any]
    robot: Robot
    plant: DynamicsModel
    controllers: tuple[CompiledController, ...]
    reference: Trajectory
    q0: np.ndarray
    qd0: np.ndarray
    t_final: float
    options: SimOptions
    perturbations: Perturbations | None
    metrics: MetricOptions
    output: dict[str, Any]

    @property
    def controller_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controllers)

    def _index(self, controller: int | str) -> int:
        if isinstance(controller, str):
            if controller not in self.controller_names:
                raise ValueError(f"no controller named {controller!r}; the experiment has "
                                 f"{', '.join(self.controller_names)}")
            return self.controller_names.index(controller)
        if isinstance(controller, bool) or not isinstance(controller, int | np.integer) \
                or not 0 <= controller < len(self.controllers):
            raise ValueError(f"controller_index must be 0..{len(self.controllers) - 1}, got {controller!r}")
        return int(controller)

    def run(self, controller_index: int | str = 0) -> Result:
        """Simulate controller ``controller_index`` (an index, or a controller name)."""
        ctrl = self.controllers[self._index(controller_index)]
        return simulate(self.plant, ctrl, self.reference, self.t_final, options=self.options, q0=self.q0,
                        qd0=self.qd0, perturbations=self.perturbations, label=ctrl.name)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Experiment:
        """The experiment rebuilt from :attr:`raw` with overrides (see :func:`apply_overrides`)."""
        return build_experiment(apply_overrides(self.raw, overrides), source=self.source, default_name=self.name)

    def describe(self) -> dict[str, Any]:
        """Plain, JSON-safe data for reports (non-finite numbers as the strings "inf", "nan")."""
        ref = self.raw.get("reference") or {}
        controllers = []
        for c in self.controllers:
            d = c.describe()
            model = getattr(c, "model", None)
            if model is not None:
                d["model_robot"] = model.robot.to_dict()
            controllers.append(d)
        out = {
            "name": self.name,
            "source": self.source,
            "robot": self.robot.to_dict(),
            "plant": self.plant.name,
            "controllers": controllers,
            "reference": {"type": ref.get("type", "thesis"), **{k: v for k, v in ref.items() if k != "type"},
                          "class": type(self.reference).__name__, "duration": self.reference.duration},
            "initial": {"start": (self.raw.get("initial") or {}).get("start", "on-reference"),
                        "q0": self.q0.tolist(), "qd0": self.qd0.tolist()},
            "simulation": {"t_final": self.t_final, **self.options.to_dict()},
            "perturbations": None if self.perturbations is None else self.perturbations.describe(),
            "metrics": self.metrics.to_dict(),
            "output": {**self.output, "dir": str(self.output["dir"])},
            "config": self.raw,
        }
        return plain_data(out)


def plain_data(v: Any) -> Any:
    """Plain JSON data (tuples as lists, arrays as lists, non-finite floats as strings), comparable by value."""
    if isinstance(v, dict):
        return {str(k): plain_data(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [plain_data(x) for x in v]
    if isinstance(v, np.ndarray):
        return plain_data(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if v is None or isinstance(v, bool | int | float | str):
        return v
    return str(v)


def build_experiment(raw: Mapping[str, Any], *, source: str = "<dict>", default_name: str = "experiment"
                     ) -> Experiment:
    """Validate a parsed config (a dict, as from ``tomllib``) and build the :class:`Experiment`.

    ``source`` prefixes every error message; ``default_name`` is used when ``name`` is absent.
    """
    ctx = _Ctx(source)
    raw = copy.deepcopy(dict(raw))
    top = _Section(ctx, raw, "", _TOP_KEYS)
    name = top.string("name", default_name)
    if not name.strip():
        raise ctx.error("name", "must not be empty")

    robot_spec = _read_robot(ctx, top.table("robot") or {}, "robot")
    robot = _make_robot(ctx, robot_spec, "robot")
    psec = _Section(ctx, top.table("plant") or {}, "plant", ("model",))
    plant = dynamics_model(psec.string("model", "thesis", ("thesis", "rigid-body")), robot)

    t_final, options = _read_simulation(ctx, top.table("simulation"))
    reference = _build_reference(ctx, top.data.get("reference"), robot)
    sim_keys = {k: f"simulation.{k}" for k in _SIM_KEYS}
    with _building(ctx, "simulation", sim_keys):
        pr = prepare(plant, reference, t_final, options)
    _check_reference_limits(ctx, robot, pr.t_grid, pr.ref_q)
    q0, qd0 = _read_initial(ctx, top.table("initial"), robot, pr.ref_q[0], pr.ref_qd[0])

    tables = top.tables("controllers", required=True)
    if not tables:
        raise ctx.error("controllers", "expected at least one [[controllers]] table, got none")
    controllers = tuple(_build_controller(ctx, c, f"controllers[{i}]", plant, robot_spec)
                        for i, c in enumerate(tables))
    seen: dict[str, int] = {}
    for i, c in enumerate(controllers):
        stem = file_stem(c.name)
        if stem in seen:
            j = seen[stem]
            raise ctx.error(f"controllers[{i}].name", f"controllers[{j}] and controllers[{i}] are both named "
                                                       f"{c.name!r} (or the same as a file name); give each a name")
        seen[stem] = i

    perturbations = _read_perturbations(ctx, top.table("perturbations"))
    if perturbations is not None and options.integrator != "adaptive":
        x0 = np.concatenate([q0, qd0])
        with _building(ctx, "perturbations.friction.v_s"):
            check_friction_stiffness(plant, perturbations.pack(), x0, options.dt)
    return Experiment(
        name=name, source=source, raw=raw, robot=robot, plant=plant, controllers=controllers,
        reference=reference, q0=q0, qd0=qd0, t_final=t_final, options=options, perturbations=perturbations,
        metrics=_read_metrics(ctx, top.table("metrics"), t_final), output=_read_output(ctx, top.table("output")),
    )


# ============================================================================ loading
def _parse(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _Ctx(source).error("", f"invalid TOML: {exc}") from None


def load_config_text(text: str, source: str = "<string>", *, overrides: Mapping[str, Any] | None = None,
                     default_name: str = "experiment") -> Experiment:
    """Build an :class:`Experiment` from TOML text (``source`` names it in error messages)."""
    raw = _parse(text, source)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return build_experiment(raw, source=source, default_name=default_name)


def read_config_file(path: str | Path) -> str:
    """The text of a config file, or one ConfigError naming the file (missing, a directory,
    unreadable, not UTF-8)."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{source}: is a directory, not a config file") from None
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read the file ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{source}: not a UTF-8 text file (byte {exc.start})") from None
    return text


def load_config(path: str | Path, *, overrides: Mapping[str, Any] | None = None) -> Experiment:
    """Read and build the experiment in the TOML file ``path`` (default name: the file's stem)."""
    return load_config_text(read_config_file(path), str(path), overrides=overrides, default_name=Path(path).stem)


def _preset_files() -> dict[str, Any]:
    folder = importlib.resources.files("scara_control.experiments").joinpath("presets")
    return {f.name[:-5]: f for f in folder.iterdir() if f.name.endswith(".toml")}


PRESETS: tuple[str, ...] = tuple(sorted(_preset_files()))
"""Names of the package presets (``src/scara_control/experiments/presets/*.toml``)."""


def load_preset(name: str, *, overrides: Mapping[str, Any] | None = None) -> Experiment:
    """One of the package presets (:data:`PRESETS`), e.g. ``load_preset("thesis-offset")``."""
    files = _preset_files()
    if name not in files:
        raise ConfigError(f"unknown preset {name!r}{_suggest(name, files)}; available: {', '.join(sorted(files))}")
    return load_config_text(files[name].read_text(encoding="utf-8"), f"preset:{name}", overrides=overrides,
                            default_name=name)


# ============================================================================ the example
EXAMPLE_CONFIG = (Path(__file__).with_name("templates") / "example.toml").read_text(encoding="utf-8")
"""The commented example experiment that ``scara init`` writes (loadable as is);
``experiments/templates/example.toml`` in the package."""
