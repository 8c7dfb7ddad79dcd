"""``[[controllers]]`` tables: the control law, its preset and gains, and its own model.

:data:`CONTROLLER_TYPES` maps a ``type`` to its class; the gains a table accepts are that
class's dataclass fields (:func:`gain_keys`), so a new gain needs no change here. A table of
one type naming a gain of another is told so ("SMC has no gain 'alpha'").
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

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
from scara_control.experiments.config.robot import RobotSpec, model_robot
from scara_control.experiments.config.schema import Context, Section, building, choice, show, unknown_key
from scara_control.model.dynamics import DynamicsModel, dynamics_model

__all__ = ["CONTROLLER_TYPES", "CONTROLLER_PRESETS", "FSMC_VARIANTS", "MODEL_CHOICES", "gain_keys", "option_keys",
           "build_controller"]

CONTROLLER_TYPES: dict[str, type[CompiledController]] = {
    "SMC": SMC, "SMC-exp": ExponentialSMC, "FSMC": FuzzySMC, "BL-SMC": BoundaryLayerSMC,
    "STA-SMC": SuperTwistingSMC, "CT": ComputedTorque, "PID": PID,
}
CONTROLLER_PRESETS: dict[str, tuple[str, ...]] = {"SMC": ("thesis",), "SMC-exp": ("thesis",),
                                                  "FSMC": ("thesis", "appendix")}
"""``preset`` values per type: ``"thesis"`` (ch. 5 gains); FSMC also ``"appendix"`` (the A4 code's)."""
FSMC_VARIANTS = {"thesis": "ch5", "appendix": "appendix"}
MODEL_CHOICES = ("same", "thesis", "rigid-body")
_NOT_GAINS = ("model", "scheduler", "gravity", "coriolis", "surface", "name", "shape")
_FUZZY_KEYS = ("N", "s_max", "K1", "K2", "defuzzifier")
_SCALAR_GAINS = ("alpha",)


def gain_keys(kind: str) -> tuple[str, ...]:
    """Gains a table of type ``kind`` accepts (``omega`` too for CT)."""
    cls = CONTROLLER_TYPES[kind]
    fields = tuple(f.name for f in dataclasses.fields(cls) if f.init and f.name not in _NOT_GAINS)
    return fields + ("omega",) * (kind == "CT")


def option_keys(kind: str) -> tuple[str, ...]:
    """Keys of a controller table of type ``kind`` that are not gains."""
    names = {f.name for f in dataclasses.fields(CONTROLLER_TYPES[kind])}
    opts = ["type", "name", "model", "gravity", "model_robot", "model_error"]
    opts += [o for o in ("coriolis", "surface", "shape") if o in names]
    opts += ["preset"] * (kind in CONTROLLER_PRESETS) + ["fuzzy"] * (kind == "FSMC")
    return tuple(opts)


_KNOWN_KEYS = {k for kind in CONTROLLER_TYPES for k in (*option_keys(kind), *gain_keys(kind))}


def _check_keys(ctx: Context, data: dict[str, Any], path: str, kind: str) -> None:
    gains, options = gain_keys(kind), option_keys(kind)
    for key in data:
        if key in gains or key in options:
            continue
        if key == "preset":
            raise ctx.error(f"{path}.{key}", f"{kind} has no preset (only {', '.join(CONTROLLER_PRESETS)} have one)")
        if key == "fuzzy":
            raise ctx.error(f"{path}.{key}", f"{kind} has no fuzzy gain schedule (only FSMC has one)")
        if key in _KNOWN_KEYS:
            what = "gain" if any(key in gain_keys(k) for k in CONTROLLER_TYPES) else "option"
            raise ctx.error(f"{path}.{key}", f"{kind} has no {what} {key!r} (its gains: {', '.join(gains)})")
        raise ctx.error(f"{path}.{key}", unknown_key(key, (*options, *gains)))


def build_controller(ctx: Context, data: Any, path: str, plant: DynamicsModel, plant_spec: RobotSpec
                     ) -> CompiledController:
    """The controller of the table ``data`` at ``path``, with its own model of the plant."""
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a table, got {show(data)}")
    if "type" not in data:
        types = ", ".join(map(json.dumps, CONTROLLER_TYPES))
        raise ctx.error(f"{path}.type", f"missing required key (one of {types})")
    kind = choice(ctx, f"{path}.type", data["type"], CONTROLLER_TYPES)
    cls = CONTROLLER_TYPES[kind]
    _check_keys(ctx, data, path, kind)
    gains = gain_keys(kind)
    sec = Section(ctx, data, path, (*option_keys(kind), *gains))

    # The controller's own model.
    model_kind = sec.string("model", "same", MODEL_CHOICES)
    robot = model_robot(ctx, plant_spec, plant.robot, sec)
    model = dynamics_model(plant.name if model_kind == "same" else model_kind, robot)

    preset = sec.string("preset", None, CONTROLLER_PRESETS.get(kind, ()))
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
    scheduler = _build_scheduler(ctx, sec) if kind == "FSMC" else None

    keys = {k: sec.key(k) for k in (*values, *opts)}
    with building(ctx, path, keys):
        if preset is not None:
            if kind == "FSMC":
                ctrl = FuzzySMC.thesis(model, gravity=gravity, variant=FSMC_VARIANTS[preset], scheduler=scheduler)
            else:
                ctrl = cls.thesis(model, gravity=gravity)  # type: ignore[attr-defined]
            changes = {**values, **opts}
            return ctrl.replace(**changes) if changes else ctrl
        if "omega" in values:
            return ComputedTorque.critically_damped(model, values.pop("omega"), gravity=gravity, **opts)
        extra = {"scheduler": scheduler or FuzzyGainScheduler.thesis()} if kind == "FSMC" else {}
        return cls(model=model, gravity=gravity, **extra, **values, **opts)  # type: ignore[call-arg]


def _build_scheduler(ctx: Context, csec: Section) -> FuzzyGainScheduler | None:
    data = csec.table("fuzzy")
    if data is None:
        return None
    sec = Section(ctx, data, csec.key("fuzzy"), _FUZZY_KEYS)
    kwargs: dict[str, Any] = {k: sec.vector(k) for k in ("N", "s_max", "K1", "K2") if k in sec}
    if "defuzzifier" in sec:
        kwargs["defuzzifier"] = sec.string("defuzzifier", choices=DEFUZZIFIERS)
    with building(ctx, sec.path, {k: sec.key(k) for k in kwargs}):
        return FuzzyGainScheduler.thesis(**kwargs)
