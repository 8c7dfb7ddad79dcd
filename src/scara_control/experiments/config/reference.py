"""The ``[reference]`` table: the thesis reference, per-joint profiles, or a Cartesian path.

A joint profile's keys are its class's dataclass fields (:data:`PROFILES`), so the schema follows
the classes. A reference outside the workspace or the joint limits is an error
(:func:`check_reference_limits`, on the time grid of the run).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from scara_control.experiments.config.schema import Context, Section, building, choice, numbers, show
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS, Robot
from scara_control.trajectory.base import JointSpaceTrajectory, Profile, Trajectory
from scara_control.trajectory.cartesian import CartesianCircle, CartesianLine
from scara_control.trajectory.profiles import Constant, LinearRamp, Quintic, Sinusoid, SmoothRamp, ViaPoints
from scara_control.trajectory.thesis import thesis_reference

__all__ = ["PROFILES", "REFERENCE_KEYS", "build_profile", "build_reference", "check_reference_limits"]

PROFILES: dict[str, type[Profile]] = {"quintic": Quintic, "sinusoid": Sinusoid, "linear-ramp": LinearRamp,
                                      "smooth-ramp": SmoothRamp, "via-points": ViaPoints, "constant": Constant}
REFERENCE_KEYS = {
    "thesis": ("type",),
    "joint": ("type", "joints"),
    "cartesian-line": ("type", "start", "end", "t0", "tf", "elbow"),
    "cartesian-circle": ("type", "center", "radius", "z", "yaw", "period", "t0", "turns", "elbow",
                         "start_angle", "blend"),
}
"""Keys of ``[reference]`` per ``type``."""
_SEQUENCE_ARGS = ("times", "positions", "velocities")
_ELBOWS = ("right", "left")


def build_profile(ctx: Context, data: Any, path: str) -> Profile:
    """The scalar profile of one ``[[reference.joints]]`` table."""
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a table, got {show(data)}")
    if "profile" not in data:
        raise ctx.error(f"{path}.profile", f"missing required key (one of {', '.join(map(json.dumps, PROFILES))})")
    kind = choice(ctx, f"{path}.profile", data["profile"], PROFILES)
    cls = PROFILES[kind]
    args = [f for f in dataclasses.fields(cls) if f.init]
    sec = Section(ctx, data, path, ("profile", *(f.name for f in args)), where=f" for profile {json.dumps(kind)}")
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
            kwargs[f.name] = numbers(ctx, sec.key(f.name), v)
        else:
            kwargs[f.name] = sec.number(f.name)
    with building(ctx, path, {k: sec.key(k) for k in kwargs}):
        return cls(**kwargs)


def build_reference(ctx: Context, data: Any, robot: Robot) -> Trajectory:
    """The reference of a ``[reference]`` table (None: the thesis reference)."""
    if data is None:
        return thesis_reference()
    if not isinstance(data, dict):
        raise ctx.error("reference", f"expected a table, got {show(data)}")
    kind = choice(ctx, "reference.type", data.get("type", "thesis"), REFERENCE_KEYS)
    sec = Section(ctx, data, "reference", REFERENCE_KEYS[kind], where=f" for reference type {json.dumps(kind)}")
    if kind == "thesis":
        return thesis_reference()
    if kind == "joint":
        joints = sec.tables("joints", required=True)
        if len(joints) != 4:
            raise ctx.error("reference.joints", f"expected 4 [[reference.joints]] tables (q1, q2, d3, q4), "
                                                f"got {len(joints)}")
        profiles = [build_profile(ctx, j, f"reference.joints[{i}]") for i, j in enumerate(joints)]
        return JointSpaceTrajectory(profiles)
    keys = {k: sec.key(k) for k in sec.data}
    if kind == "cartesian-line":
        kwargs = {"start": sec.vector("start", broadcast=False), "end": sec.vector("end", broadcast=False),
                  "t0": sec.number("t0", 0.0), "tf": sec.number("tf"), "elbow": sec.string("elbow", "right", _ELBOWS)}
        with building(ctx, "reference", keys, search=False):
            return CartesianLine(robot, **kwargs)
    kwargs = {"center_xy": sec.vector("center", size=2, broadcast=False), "radius": sec.number("radius"),
              "z": sec.number("z"), "yaw": sec.number("yaw", 0.0), "period": sec.number("period"),
              "t0": sec.number("t0", 0.0), "turns": sec.number("turns", 1.0),
              "elbow": sec.string("elbow", "right", _ELBOWS), "start_angle": sec.number("start_angle", 0.0),
              "blend": sec.number("blend", None)}
    keys["center_xy"] = "reference.center"
    with building(ctx, "reference", keys, search=False):
        return CartesianCircle(robot, **kwargs)


def check_reference_limits(ctx: Context, robot: Robot, t: np.ndarray, q: np.ndarray) -> None:
    """Every sample of the reference positions ``q`` (at times ``t``) inside the joint limits."""
    lo, hi = robot.limits
    bad = (q < lo - 1e-9) | (q > hi + 1e-9)
    if np.any(bad):
        row, j = map(int, np.argwhere(bad)[0])
        u = JOINT_UNITS[j]
        raise ctx.error("reference", f"{JOINT_NAMES[j]} = {q[row, j]:.6g} {u} at t = {t[row]:.6g} s is outside its "
                                     f"joint limits [{lo[j]:.6g}, {hi[j]:.6g}] {u} (robot.q_min, robot.q_max)")
