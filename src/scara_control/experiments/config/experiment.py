"""The :class:`Experiment` and :func:`build_experiment`: a parsed config validated into the
objects :func:`scara_control.simulate` takes, so a bad value fails before anything runs."""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.control.controllers import CompiledController
from scara_control.experiments.config.controllers import build_controller
from scara_control.experiments.config.reference import build_reference, check_reference_limits
from scara_control.experiments.config.robot import make_robot, read_robot
from scara_control.experiments.config.schema import Context, Section, building, locate
from scara_control.experiments.config.sections import (
    SIM_KEYS,
    budget_key,
    read_initial,
    read_metrics,
    read_output,
    read_perturbations,
    read_simulation,
)
from scara_control.metrics.compute import MetricOptions
from scara_control.model.dynamics import DynamicsModel, dynamics_model
from scara_control.model.params import Robot
from scara_control.sim.options import SimOptions
from scara_control.sim.perturbations import Perturbations
from scara_control.sim.result import Result
from scara_control.sim.simulate import check_friction_stiffness, prepare, simulate
from scara_control.trajectory.base import Trajectory

__all__ = ["Experiment", "TOP_KEYS", "build_experiment", "file_stem", "plain_data"]

TOP_KEYS = ("name", "robot", "plant", "controllers", "reference", "initial", "simulation", "perturbations",
            "metrics", "output")
"""The top-level keys of an experiment config."""


def file_stem(name: str) -> str:
    """``name`` made safe as a file name stem (``"FSMC (A4 gains)"`` -> ``"FSMC_A4_gains"``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "run"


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

    def controller_index(self, controller: int | str) -> int:
        """The index of ``controller`` (an index, or a controller name); ValueError if there is none."""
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
        ctrl = self.controllers[self.controller_index(controller_index)]
        return simulate(self.plant, ctrl, self.reference, self.t_final, options=self.options, q0=self.q0,
                        qd0=self.qd0, perturbations=self.perturbations, label=ctrl.name)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Experiment:
        """The experiment rebuilt from :attr:`raw` with overrides (see :func:`apply_overrides`)."""
        from scara_control.experiments.config.overrides import apply_overrides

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


def build_experiment(raw: Mapping[str, Any], *, source: str = "<dict>", default_name: str = "experiment"
                     ) -> Experiment:
    """Validate a parsed config (a dict, as from ``tomllib``) and build the :class:`Experiment`.

    ``source`` prefixes every error message; ``default_name`` is used when ``name`` is absent.
    """
    ctx = Context(source)
    raw = copy.deepcopy(dict(raw))
    top = Section(ctx, raw, "", TOP_KEYS)
    name = top.string("name", default_name)
    if not name.strip():
        raise ctx.error("name", "must not be empty")

    robot_spec = read_robot(ctx, top.table("robot") or {}, "robot")
    robot = make_robot(ctx, robot_spec, "robot")
    psec = Section(ctx, top.table("plant") or {}, "plant", ("model",))
    plant = dynamics_model(psec.string("model", "thesis", ("thesis", "rigid-body")), robot)

    sim_data = top.table("simulation")
    t_final, options = read_simulation(ctx, sim_data)
    reference = build_reference(ctx, top.data.get("reference"), robot)
    try:
        pr = prepare(plant, reference, t_final, options)
    except ValueError as exc:
        message = str(exc)
        if "max_steps" in message or "max_record_bytes" in message:  # the run is too long: which key made it so
            key = budget_key(t_final, options, sim_data)
        else:
            key = locate(message, {k: f"simulation.{k}" for k in SIM_KEYS}, "simulation", search=True)
        raise ctx.error(key, message) from None
    check_reference_limits(ctx, robot, pr.t_grid, pr.ref_q)
    q0, qd0 = read_initial(ctx, top.table("initial"), robot, pr.ref_q[0], pr.ref_qd[0])

    tables = top.tables("controllers", required=True)
    if not tables:
        raise ctx.error("controllers", "expected at least one [[controllers]] table, got none")
    controllers = tuple(build_controller(ctx, c, f"controllers[{i}]", plant, robot_spec)
                        for i, c in enumerate(tables))
    seen: dict[str, int] = {}
    for i, c in enumerate(controllers):
        stem = file_stem(c.name)
        if stem in seen:
            j = seen[stem]
            raise ctx.error(f"controllers[{i}].name", f"controllers[{j}] and controllers[{i}] are both named "
                                                       f"{c.name!r} (or the same as a file name); give each a name")
        seen[stem] = i

    perturbations = read_perturbations(ctx, top.table("perturbations"))
    if perturbations is not None and options.integrator != "adaptive":
        x0 = np.concatenate([q0, qd0])
        with building(ctx, "perturbations.friction.v_s"):
            check_friction_stiffness(plant, perturbations.pack(), x0, options.dt)
    return Experiment(
        name=name, source=source, raw=raw, robot=robot, plant=plant, controllers=controllers,
        reference=reference, q0=q0, qd0=qd0, t_final=t_final, options=options, perturbations=perturbations,
        metrics=read_metrics(ctx, top.table("metrics"), t_final), output=read_output(ctx, top.table("output")),
    )
