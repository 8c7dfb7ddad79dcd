"""The ``[robot]`` table and the robots of the controllers' models.

``[robot]`` is the plant's ("true") robot: a preset (:data:`ROBOT_PRESETS`) with any field
overridden and a payload the real robot carries. A controller's model gets the same robot
*without* that payload (the payload is unknown to it) unless its ``model_robot`` table says
otherwise; ``model_error`` then scales its parameters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from scara_control.experiments.config.schema import Context, Section, building, show
from scara_control.model.params import Robot

__all__ = ["ROBOT_PRESETS", "ROBOT_SCALARS", "ROBOT_KEYS", "RobotSpec", "read_robot", "make_robot", "model_robot"]

ROBOT_PRESETS: dict[str, Callable[[], Robot]] = {"thesis": Robot.thesis, "default": Robot}
"""``[robot] preset`` values: Table 4.1 of the thesis (g = 10 m/s^2), or the class defaults."""
ROBOT_SCALARS = ("a1", "a2", "m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4", "r1", "r2", "g")
ROBOT_KEYS = ("preset", *ROBOT_SCALARS, "q_min", "q_max", "name", "payload", "payload_inertia")


@dataclass(frozen=True)
class RobotSpec:
    """The typed content of a ``[robot]``-like table, and the config path of each key."""

    preset: str | None
    fields: dict[str, Any]
    payload: dict[str, Any]
    paths: dict[str, str]

    def without_payload(self) -> RobotSpec:
        return RobotSpec(self.preset, self.fields, {}, self.paths)


def read_robot(ctx: Context, data: Any, path: str) -> RobotSpec:
    """Read a ``[robot]``-like table at ``path`` (types only; values are checked by :func:`make_robot`)."""
    sec = Section(ctx, data, path, ROBOT_KEYS)
    fields: dict[str, Any] = {}
    for f in ROBOT_SCALARS:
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
                raise ctx.error(sec.key(f), f"{f} must be non-negative, got {show(value)}")
            payload[f] = value
    preset = sec.string("preset", None, ROBOT_PRESETS)
    return RobotSpec(preset, fields, payload, {k: sec.key(k) for k in sec.data})


def make_robot(ctx: Context, spec: RobotSpec, path: str) -> Robot:
    """The :class:`Robot` of a spec: its preset, its fields, then its payload."""
    base = ROBOT_PRESETS[spec.preset or "thesis"]()
    kwargs = base.to_dict()
    for r, a in (("r1", "a1"), ("r2", "a2")):
        if r not in spec.fields and kwargs[r] == kwargs[a] / 2.0:
            kwargs[r] = None  # the preset's mid-link default follows an overridden link length
    kwargs.update(spec.fields)
    with building(ctx, path, spec.paths):
        robot = Robot(**kwargs)
        if spec.payload:
            robot = robot.with_payload(spec.payload.get("payload", 0.0), spec.payload.get("payload_inertia", 0.0))
    return robot


def model_robot(ctx: Context, plant_spec: RobotSpec, plant_robot: Robot, csec: Section) -> Robot:
    """The robot of a controller's model: the plant's ``[robot]`` without its payload (a payload is
    what the real robot carries, unknown to the controller), or ``model_robot`` over it (which may
    give the model a payload of its own), then ``model_error``."""
    robot = plant_robot
    if plant_spec.payload:
        robot = make_robot(ctx, plant_spec.without_payload(), "robot")
    data = csec.table("model_robot")
    if data is not None:
        own = read_robot(ctx, data, csec.key("model_robot"))
        if own.preset is None:  # keys not given are the plant's [robot] keys (but not its payload)
            inherited = dict.fromkeys(plant_spec.paths, csec.key("model_robot"))
            for key in plant_spec.payload:
                inherited.pop(key, None)
            own = RobotSpec(plant_spec.preset, {**plant_spec.fields, **own.fields}, own.payload,
                            {**inherited, **own.paths})
        robot = make_robot(ctx, own, csec.key("model_robot"))
    data = csec.table("model_error")
    if data is not None:
        sec = Section(ctx, data, csec.key("model_error"), ROBOT_SCALARS)
        changes = {f: getattr(robot, f) * (1.0 + sec.number(f)) for f in ROBOT_SCALARS if f in sec}
        with building(ctx, sec.path, {f: sec.key(f) for f in changes}):
            robot = robot.replace(**changes)
    return robot
