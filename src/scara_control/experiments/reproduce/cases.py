"""The case matrix of ``scara reproduce``: which presets run, with which changes, from which starts.

A :class:`CaseSpec` only says *how to build* a case (a package preset and config overrides); what
the case *is* (plant, controller model, gravity, perturbations, start) is read back from the built
objects by :class:`~scara_control.metrics.cases.Case`, and every label in the report comes from
there. The letters are identifiers, nothing more.

=====  ====================  ==============================================================
key    preset                built as
=====  ====================  ==============================================================
a      thesis                thesis plant, the thesis's equations as the controllers' model,
                             gravity dropped: the thesis as published
b      thesis-real-robot     rigid-body plant, thesis-equation controllers, gravity dropped:
                             the thesis's controllers on the real robot
c      thesis-matched        rigid-body plant, rigid-body-model controllers, gravity dropped
d1     thesis + gravity      (a) with the controllers' gravity term put back (diagnostic)
d2     thesis-gravity        (c) with gravity compensated (diagnostic)
u      thesis-uncertain      (c) with an unknown 2 kg payload, a 20 % error on m2 and I2 in
                             the controllers' model and a 2 Hz disturbance
=====  ====================  ==============================================================

Each runs from both starts (:data:`STARTS`). Cases of role ``"claims"`` enter the verdicts; the
``"diagnostic"`` ones (gravity compensated: not the thesis's controllers) explain them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from scara_control.analysis.claims import OFFSET, ON_REF
from scara_control.experiments.config import Experiment, load_preset

__all__ = ["CaseSpec", "CASE_MATRIX", "STARTS", "FSMC_VARIANTS", "SINUSOID_REFERENCE", "T_SS", "steady_start",
           "build", "controller_index"]

STARTS = (ON_REF, OFFSET)


@dataclass(frozen=True)
class CaseSpec:
    """How to build one case: ``load_preset(preset, overrides=overrides)``; ``role`` is "claims"
    or "diagnostic"; ``sensitivity``: also sweep the control period on it; ``figures``: draw its
    comparison figures (a case close to another one is left to the tables)."""

    key: str
    preset: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    role: str = "claims"
    sensitivity: bool = False
    figures: bool = True

    def __post_init__(self) -> None:
        if self.role not in ("claims", "diagnostic"):
            raise ValueError(f"role must be 'claims' or 'diagnostic', got {self.role!r}")


CASE_MATRIX: tuple[CaseSpec, ...] = (
    CaseSpec("a", "thesis", sensitivity=True),
    CaseSpec("b", "thesis-real-robot", sensitivity=True),
    CaseSpec("c", "thesis-matched", figures=False),  # within 1 % of (a) on q1, q2, q4: see the tables
    CaseSpec("d1", "thesis", {"controllers[*].gravity": True}, role="diagnostic"),
    CaseSpec("d2", "thesis-gravity", role="diagnostic"),
    CaseSpec("u", "thesis-uncertain"),
)

FSMC_VARIANTS: dict[str, tuple[dict[str, Any], str]] = {
    "narrow sets": ({"fuzzy.s_max": [0.01, 0.01, 0.005, 0.01]},
                    "input sets spread over |s| <= 0.01 rad/s (0.005 m/s on d3), 100x narrower: the gain "
                    "varies over the |s| actually met near the surface"),
    "wide sets": ({"fuzzy.s_max": [10.0, 10.0, 5.0, 10.0]},
                  "input sets spread over |s| <= 10 rad/s (5 m/s), 10x wider: k_fuz stays near N"),
    "centroid": ({"fuzzy.defuzzifier": "centroid"},
                 "Mamdani min-max inference with centroid defuzzification (eq. 3.32) instead of the weighted "
                 "average of eqs. 4.8-4.10; same sets"),
}
"""Alternative membership-function parameterisations of FSMC (the thesis gives them only as
pictures, Figs. 4.2-4.6): overrides of the FSMC table, and what each means (docs/choices.md)."""

SINUSOID_REFERENCE: dict[str, Any] = {
    "type": "joint",
    "joints": [
        {"profile": "sinusoid", "amplitude": 0.5, "frequency_hz": 0.5, "offset": 0.5},
        {"profile": "sinusoid", "amplitude": 0.5, "frequency_hz": 0.5, "offset": 0.5},
        {"profile": "sinusoid", "amplitude": 0.05, "frequency_hz": 0.5, "offset": 0.15},
        {"profile": "sinusoid", "amplitude": 0.5, "frequency_hz": 0.5, "offset": 0.5},
    ],
}
"""A second plausible reference: 0.5 Hz sinusoids of 0.5 rad about 0.5 rad on q1, q2, q4 (peak
speed 1.57 rad/s, the thesis quintic's 1.25) and of 5 cm about 15 cm on d3, for the whole run."""

T_SS = 2.0
"""Start of the steady window, s: the thesis reference's quintic ends at 1.5 s; 0.5 s more for
the transients to decay."""


def steady_start(t_final: float) -> float:
    """:data:`T_SS`, or the middle of the run when the run is shorter than ``2 T_SS``."""
    return min(T_SS, 0.5 * t_final)


def build(spec: CaseSpec, start: str, *, t_final: float | None = None,
          extra: Mapping[str, Any] | None = None) -> Experiment:
    """The experiment of ``spec`` from ``start`` (:data:`STARTS`), shortened to ``t_final`` when
    given, with ``extra`` overrides (e.g. a variant's) on top."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    overrides = {**spec.overrides, "initial.start": start, **(extra or {})}
    if t_final is not None:
        overrides["simulation.t_final"] = float(t_final)
        overrides["metrics.t_ss"] = steady_start(float(t_final))
    else:
        overrides["metrics.t_ss"] = T_SS
    return load_preset(spec.preset, overrides=overrides)


def controller_index(exp: Experiment, kind: str) -> int:
    """Index of the first ``[[controllers]]`` table of ``type = kind`` in the experiment's config."""
    for i, c in enumerate(exp.raw.get("controllers", [])):
        if c.get("type") == kind:
            return i
    raise ValueError(f"{exp.name} has no {kind} controller")
