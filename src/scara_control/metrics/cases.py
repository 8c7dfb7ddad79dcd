"""What a run used, described from its objects: the case of a run, and its label.

A :class:`Case` is built from the objects that went into :func:`~scara_control.simulate` (the
plant, the controller with its own model, the perturbations, the reference and the initial
state) by :meth:`Case.of`, or from a :class:`~scara_control.sim.result.Result`'s metadata by
:func:`case_of_result`. Every sentence and label that says what a run used (report text, table
headers, figure titles, ``metrics.csv`` columns, ``claims.json``) is generated here, so a change
of the config changes the label; nothing is typed in by hand.

Example labels::

    rigid-body plant; controller model: thesis equations; gravity not compensated; start on the reference
    rigid-body plant (m4 = 5 kg); controller model: rigid-body equations (m2 -20 %, m4 3 kg vs 5 kg);
        gravity not compensated; disturbance sine 2 Hz; start on the reference
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.model.params import JOINT_NAMES, JOINT_UNITS

__all__ = ["Case", "case_of_result", "ROBOT_FIELDS", "MODEL_WORDS"]

ROBOT_FIELDS = ("a1", "a2", "m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4", "r1", "r2", "g")
"""Robot parameters compared between the plant and a controller's model."""
_FIELD_UNITS = {"a1": "m", "a2": "m", "r1": "m", "r2": "m", "g": "m/s^2", **{f"m{i}": "kg" for i in range(1, 5)},
                **{f"I{i}": "kg m^2" for i in range(1, 5)}}
MODEL_WORDS = {"thesis": "thesis equations", "rigid-body": "rigid-body equations"}
"""How a dynamics model's ``name`` reads in a label."""


def _g(x: float) -> str:
    return f"{x:.3g}"


@dataclass(frozen=True)
class Case:
    """The conditions of one run, as plain data.

    Attributes
    ----------
    plant_model : str
        ``plant.name`` ("thesis" or "rigid-body").
    controller_model : str
        The controller's own model's ``name``, or ``"none"`` for a law without a model (PID).
    gravity : bool or None
        Whether the controller compensates gravity (None: it has no such option).
    model_error : tuple of (field, model value, plant value)
        Robot parameters in which the controller's model differs from the plant (relative
        difference above 1e-9), e.g. an unknown payload shows as ``("m4", 3.0, 5.0)``.
    perturbations : tuple of str
        One phrase per active perturbation (friction, disturbance, sensor noise, actuator limits).
    start : str
        ``"on the reference"`` when ``q0 = q_d(0)`` and ``qd0 = qd_d(0)``, else the initial
        error ``e(0) = q_d(0) - q0`` (and the initial velocity error, when not zero).
    reference : str
        The reference's kind, from its object (per-joint profiles).
    """

    plant_model: str
    controller_model: str
    gravity: bool | None
    model_error: tuple[tuple[str, float, float], ...] = ()
    perturbations: tuple[str, ...] = ()
    start: str = "on the reference"
    reference: str = ""

    # ------------------------------------------------------------------ construction
    @classmethod
    def of(cls, plant: Any, controller: Any, *, q0: Any, qd0: Any, q_ref0: Any, qd_ref0: Any,
           perturbations: Any = None, reference: Any = None) -> Case:
        """The case of ``simulate(plant, controller, reference, ..., q0=q0, qd0=qd0,
        perturbations=perturbations)``; ``q_ref0, qd_ref0`` are the reference at the first sample."""
        model = getattr(controller, "model", None)
        errors: list[tuple[str, float, float]] = []
        if model is not None:
            pr, mr = plant.robot, model.robot
            for f in ROBOT_FIELDS:
                a, b = float(getattr(mr, f)), float(getattr(pr, f))
                if abs(a - b) > 1e-9 * max(abs(a), abs(b), 1e-300):
                    errors.append((f, a, b))
        gravity = getattr(controller, "gravity", None)
        return cls(
            plant_model=str(plant.name),
            controller_model="none" if model is None else str(model.name),
            gravity=None if gravity is None else bool(gravity),
            model_error=tuple(errors),
            perturbations=_perturbation_phrases(None if perturbations is None else perturbations.describe()),
            start=_start(q0, qd0, q_ref0, qd_ref0),
            reference=_reference_words(reference),
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Case:
        """Inverse of :meth:`to_dict` (as stored in a result's ``meta["case"]``)."""
        kw = {f.name: d[f.name] for f in dataclasses.fields(cls) if f.name in d}
        kw["model_error"] = tuple(tuple(x) for x in kw.get("model_error", ()))
        kw["perturbations"] = tuple(kw.get("perturbations", ()))
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["model_error"] = [list(x) for x in self.model_error]
        d["perturbations"] = list(self.perturbations)
        d["label"] = self.label()
        d["short"] = self.short()
        return d

    # ------------------------------------------------------------------ words
    @property
    def gravity_words(self) -> str:
        return {True: "gravity compensated", False: "gravity not compensated", None: "no gravity term"}[self.gravity]

    def model_words(self) -> str:
        """The controller's model, with how it differs from the plant's robot."""
        if self.controller_model == "none":
            return "no model"
        words = MODEL_WORDS.get(self.controller_model, self.controller_model)
        if self.model_error:
            diffs = []
            for f, a, b in self.model_error:
                rel = (a - b) / b if b else math.inf
                diffs.append(f"{f} {a:.4g} vs {b:.4g} {_FIELD_UNITS.get(f, '')} ({rel:+.0%})".replace("  ", " "))
            words += " with " + ", ".join(diffs) + " (model vs plant)"
        return words

    def label(self) -> str:
        """The whole case in one line (report text, claims.json)."""
        parts = [f"{self.plant_model} plant", f"controller model: {self.model_words()}", self.gravity_words]
        parts += list(self.perturbations)
        if self.reference:
            parts.append(f"reference: {self.reference}")
        if self.start:
            parts.append(f"start {self.start}" if self.start == "on the reference" else f"start with {self.start}")
        return "; ".join(parts)

    def short(self) -> str:
        """A compact label (figure titles, table headers)."""
        model = self.controller_model if self.controller_model != "none" else "no"
        parts = [f"{self.plant_model} plant", f"{model} model" + (" with errors" if self.model_error else ""),
                 {True: "G comp.", False: "no G comp.", None: "-"}[self.gravity]]
        if self.perturbations:
            parts.append(" + ".join(p.split(" ")[0] for p in self.perturbations))
        if self.start:
            parts.append("on-ref. start" if self.start == "on the reference" else "offset start")
        return ", ".join(parts)

    def without_start(self) -> Case:
        """The same case whatever the start (for grouping the two starts of one case)."""
        return dataclasses.replace(self, start="")


def _start(q0: Any, qd0: Any, q_ref0: Any, qd_ref0: Any) -> str:
    e0 = np.asarray(q_ref0, dtype=float) - np.asarray(q0, dtype=float)
    ed0 = np.asarray(qd_ref0, dtype=float) - np.asarray(qd0, dtype=float)
    if np.all(np.abs(e0) <= 1e-12) and np.all(np.abs(ed0) <= 1e-12):
        return "on the reference"
    out = "initial error e(0) = (" + ", ".join(f"{_g(-x)} {u}" if x else f"0 {u}" for x, u in
                                               zip(-e0, JOINT_UNITS, strict=True)) + ")"
    if np.any(np.abs(ed0) > 1e-12):
        out += ", ed(0) = (" + ", ".join(f"{_g(x)} {u}/s" for x, u in zip(ed0, JOINT_UNITS, strict=True)) + ")"
    return out


def _vec(v: Any, unit: str = "") -> str:
    """One number when all entries are equal, else the tuple; then the unit."""
    a = np.atleast_1d(np.asarray(v, dtype=float))
    body = _g(a[0]) if np.all(a == a[0]) else "(" + ", ".join(_g(x) for x in a) + ")"
    return body + (f" {unit}" if unit else "")


def _perturbation_phrases(d: Mapping[str, Any] | None) -> tuple[str, ...]:
    """One phrase per active part of ``Perturbations.describe()``."""
    if not d:
        return ()
    out = []
    dist = d.get("disturbance")
    if dist and np.any(np.asarray(dist.get("amplitude", 0.0), dtype=float) != 0.0):
        kind = dist.get("kind", "constant")
        amp = _vec(dist["amplitude"], "N m / N")
        extra = f" {_g(dist['frequency'])} Hz" if kind in ("sine", "noise") else ""
        since = f" from t = {_g(dist['t0'])} s" if dist.get("t0") and kind in ("step", "noise") else ""
        out.append(f"disturbance {kind}{extra}, amplitude {amp}{since}")
    fr = d.get("friction")
    if fr and (np.any(np.asarray(fr.get("viscous", 0.0)) != 0) or np.any(np.asarray(fr.get("coulomb", 0.0)) != 0)):
        out.append(f"friction viscous {_vec(fr['viscous'])}, Coulomb {_vec(fr['coulomb'])}")
    sn = d.get("sensor")
    if sn and any(np.any(np.asarray(sn.get(k, 0.0)) != 0) for k in ("q_std", "qd_std", "q_step", "qd_step")):
        out.append(f"sensor noise q_std {_vec(sn['q_std'])}, qd_std {_vec(sn['qd_std'])}")
    ac = d.get("actuator")
    if ac and (np.any(np.isfinite(np.asarray(ac.get("tau_max", math.inf), dtype=float)))
               or np.any(np.isfinite(np.asarray(ac.get("rate_max", math.inf), dtype=float))) or ac.get("delay")):
        out.append(f"actuator limits tau_max {_vec(ac['tau_max'])}, rate_max {_vec(ac['rate_max'])}, "
                   f"delay {ac.get('delay', 0)} samples")
    return tuple(out)


def _reference_words(reference: Any) -> str:
    profiles = getattr(reference, "profiles", None)
    if profiles is None:
        return "" if reference is None else type(reference).__name__
    names = [type(p).__name__ for p in profiles]
    groups: dict[str, list[str]] = {}
    for n, jn in zip(names, JOINT_NAMES, strict=True):
        groups.setdefault(n, []).append(jn)
    return "; ".join(f"{n} on {', '.join(j)}" for n, j in groups.items())


def case_of_result(result: Any) -> Case:
    """The :class:`Case` of a result: ``meta["case"]`` when the run stored one, else what the
    metadata tells (plant, controller model and gravity from ``controller_params``, the
    perturbations, and the start from the first samples); model errors are then unknown."""
    meta = result.meta
    if "case" in meta:
        return Case.from_dict(meta["case"])
    params = meta.get("controller_params") or {}
    model = params.get("model")
    return Case(
        plant_model=str(meta.get("plant_model", "?")),
        controller_model="none" if model is None else str(model).split(" (")[0],
        gravity=params.get("gravity"),
        perturbations=_perturbation_phrases(meta.get("perturbations")),
        start=_start(result.q[0], result.qd[0], result.q_ref[0], result.qd_ref[0]),
    )
