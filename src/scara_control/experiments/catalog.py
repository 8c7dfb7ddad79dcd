"""What each preset name of a config stands for: ``scara presets``.

:func:`preset_catalog` lists, as plain data, the robot presets (``[robot] preset``), the controller
presets (``[[controllers]] preset`` per type: their gains and, for FSMC, the fuzzy schedule), the
start modes of ``[initial]`` and the experiment presets shipped with the package
(:data:`~scara_control.experiments.config.PRESETS`, what ``scara reproduce`` runs). The values are
read from the objects the presets build, never written out by hand, so the listing cannot drift
from what a config gets.
"""

from __future__ import annotations

from typing import Any

from scara_control.control.fuzzy import FuzzyGainScheduler
from scara_control.experiments.config.controllers import CONTROLLER_PRESETS, CONTROLLER_TYPES, FSMC_VARIANTS, gain_keys
from scara_control.experiments.config.experiment import plain_data
from scara_control.experiments.config.loading import PRESETS, load_preset, preset_text
from scara_control.experiments.config.robot import ROBOT_PRESETS
from scara_control.model.dynamics import ThesisDynamics
from scara_control.model.params import Robot
from scara_control.trajectory.thesis import THESIS_OFFSET

__all__ = ["preset_catalog", "SECTIONS"]

SECTIONS = ("robots", "controllers", "starts", "experiments")
"""The parts of the catalog, in order."""

_ROBOT_NOTES = {"thesis": "Table 4.1 of the thesis (g = 10 m/s^2)", "default": "the class defaults of Robot"}
_START_NOTES = {
    "on-reference": "q0, qd0 from the reference at t = 0",
    "offset": "at rest, off the reference by THESIS_OFFSET (rad, rad, m, rad)",
    "explicit": "q0 (and qd0, default zeros) given in [initial]",
}


def _scheduler(s: FuzzyGainScheduler) -> dict[str, Any]:
    return {"N": s.N, "K1": s.K1, "K2": s.K2, "defuzzifier": s.defuzzifier}


def _controller(kind: str, preset: str) -> dict[str, Any]:
    model = ThesisDynamics(Robot.thesis())
    cls = CONTROLLER_TYPES[kind]
    if kind == "FSMC":
        ctrl = cls.thesis(model, variant=FSMC_VARIANTS[preset])  # type: ignore[attr-defined]
    else:
        ctrl = cls.thesis(model)  # type: ignore[attr-defined]
    out: dict[str, Any] = {"type": kind, "preset": preset, "name": ctrl.name, "gravity": ctrl.gravity}
    out.update({g: getattr(ctrl, g) for g in gain_keys(kind) if hasattr(ctrl, g)})
    if kind == "FSMC":
        out["fuzzy"] = _scheduler(ctrl.scheduler)
    return out


def _experiment(name: str) -> dict[str, Any]:
    exp = load_preset(name)
    lines = []
    for line in preset_text(name).splitlines():  # the file's opening comment
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").rstrip())
    return {"name": name, "about": " ".join(x for x in lines if x), "plant": exp.plant.name,
            "robot": exp.robot.name, "controllers": list(exp.controller_names),
            "reference": (exp.raw.get("reference") or {}).get("type", "thesis"),
            "start": (exp.raw.get("initial") or {}).get("start", "on-reference"), "t_final": exp.t_final,
            "dt": exp.options.dt, "control_dt": exp.options.sample_period}


def preset_catalog(sections: tuple[str, ...] = SECTIONS) -> dict[str, Any]:
    """Plain data (JSON-safe) of the presets in ``sections`` (any of :data:`SECTIONS`)."""
    out: dict[str, Any] = {}
    if "robots" in sections:
        out["robots"] = [{"preset": name, "about": _ROBOT_NOTES.get(name, ""), **make().to_dict()}
                         for name, make in ROBOT_PRESETS.items()]
    if "controllers" in sections:
        out["controllers"] = [_controller(kind, p) for kind, presets in CONTROLLER_PRESETS.items() for p in presets]
    if "starts" in sections:
        out["starts"] = [{"start": s, "about": n, **({"offset": THESIS_OFFSET} if s == "offset" else {})}
                         for s, n in _START_NOTES.items()]
    if "experiments" in sections:
        out["experiments"] = [_experiment(name) for name in PRESETS]
    return plain_data(out)
