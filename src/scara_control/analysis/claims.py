"""The thesis's claims, each with a rule that turns measured metrics into a verdict.

A claim is checked per plant model and per joint where it applies; the verdict is

* ``holds`` - true in every case checked,
* ``does not hold`` - false in every case,
* ``depends`` - true in some cases only; the breakdown says which (model, joint, sample period).

Verdicts are computed from :class:`~scara_control.metrics.Metrics` only (never typed in),
so changing a metric changes the verdict (tested). The thresholds that interpret the thesis's
words ("of order 1e-5", "removed chattering") are stated next to each rule and in the report.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from scara_control.metrics import Metrics
from scara_control.model.params import JOINT_NAMES

__all__ = ["Claim", "Verdict", "Evidence", "CLAIMS", "evaluate_claims", "HOLDS", "FAILS", "DEPENDS"]

HOLDS, FAILS, DEPENDS = "holds", "does not hold", "depends"

REVOLUTE = (0, 1, 3)
QUILL = (2,)

# Thresholds interpreting the thesis's words.
CHATTER_HF_MAX = 0.01
"""'Chattering removed': at most 1 % of the torque's power above the cut-off frequency ..."""
CHATTER_TV_RATIO = 10.0
"""... and a total variation at least 10x lower than sign-SMC's."""
SMC_CHATTER_HF_MIN = 0.5
"""'SMC shows chattering': more than half of the torque's power above the cut-off."""
ORDER_SLACK = math.sqrt(10.0)
"""'Of order 1e-5' read as: at most 1e-5 * sqrt(10) (rounds to 1e-5 or less on a log scale)."""


@dataclass(frozen=True)
class Evidence:
    """What the claims are checked against.

    ``runs[model][scenario][controller]`` -> Metrics for the main runs (scenario "thesis" = on the
    reference, "thesis-offset" = initial error at rest); ``sensitivity[model][controller]`` ->
    list of ``(control_dt, Metrics)``; ``decay[label]["FSMC"]`` -> (4, n) times |s| takes to fall
    through successive decades (1 -> 1e-1 -> ...) under FSMC's reaching law (NaN where not reached).
    """

    runs: dict[str, dict[str, dict[str, Metrics]]]
    sensitivity: dict[str, dict[str, list[tuple[float, Metrics]]]] = field(default_factory=dict)
    decay: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)


@dataclass(frozen=True)
class Verdict:
    status: str
    measured: str
    explanation: str
    cases: list[tuple[str, bool]]
    """(case label, holds?) for every case checked."""


@dataclass(frozen=True)
class Claim:
    key: str
    text: str
    source: str
    rule: str
    check: Callable[[Evidence], Verdict]


def _fmt(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.2g}"


def _combine(cases: list[tuple[str, bool]], measured: str, explanation: str) -> Verdict:
    if not cases:
        return Verdict(DEPENDS, measured, "no data: " + explanation, cases)
    ok = [c for _, c in cases]
    status = HOLDS if all(ok) else FAILS if not any(ok) else DEPENDS
    if status == DEPENDS:
        yes = ", ".join(label for label, c in cases if c)
        no = ", ".join(label for label, c in cases if not c)
        explanation = f"{explanation} Holds for: {yes}. Not for: {no}."
    return Verdict(status, measured, explanation, cases)


def _main(ev: Evidence, scenario: str = "thesis"):
    for model, scen in ev.runs.items():
        if scenario in scen:
            yield model, scen[scenario]


def _per_joint(ev: Evidence, controller: str, metric: str, joints, test, scenario: str = "thesis"):
    cases, parts = [], []
    for model, runs in _main(ev, scenario):
        if controller not in runs:
            continue
        v = runs[controller][metric]
        for j in joints:
            cases.append((f"{model} {JOINT_NAMES[j]}", bool(test(v[j], j))))
        parts.append(f"{model}: " + ", ".join(f"{JOINT_NAMES[j]} {_fmt(v[j])}" for j in joints))
    return cases, "; ".join(parts)


# ----------------------------------------------------------------------------------- the rules
def _chattering_removed(ev: Evidence) -> Verdict:
    cases, parts = [], []
    for model, runs in _main(ev):
        if "SMC" not in runs:
            continue
        for name in ("SMC-exp", "FSMC"):
            if name not in runs:
                continue
            hf = runs[name]["hf_power_fraction"]
            ratio = runs["SMC"]["tv"] / np.maximum(runs[name]["tv"], 1e-300)
            for j in range(4):
                cases.append((f"{model} {name} {JOINT_NAMES[j]}",
                              bool(hf[j] <= CHATTER_HF_MAX and ratio[j] >= CHATTER_TV_RATIO)))
            parts.append(f"{model} {name}: HF fraction max {_fmt(np.nanmax(hf))}, TV(SMC)/TV min {_fmt(ratio.min())}")
    for model, per in ev.sensitivity.items():
        for name in ("SMC-exp", "FSMC"):
            for cdt, m in per.get(name, []):
                hf = m["hf_power_fraction"]
                cases.append((f"{model} {name} control_dt={cdt:g}", bool(np.all(hf <= CHATTER_HF_MAX))))
    return _combine(cases, "; ".join(parts),
                    f"Rule: HF power fraction <= {CHATTER_HF_MAX:g} and TV at least {CHATTER_TV_RATIO:g}x below "
                    "sign-SMC's, every joint; also the HF fraction at every sampled control period.")


def _smc_chatters(ev: Evidence) -> Verdict:
    cases, measured = _per_joint(ev, "SMC", "hf_power_fraction", range(4), lambda v, j: v > SMC_CHATTER_HF_MIN)
    return _combine(cases, "HF power fraction of SMC torque: " + measured,
                    f"Rule: more than {SMC_CHATTER_HF_MIN:g} of the torque's power above the cut-off frequency.")


def _less_effort(ev: Evidence) -> Verdict:
    cases, parts = [], []
    for model, runs in _main(ev):
        if "SMC" not in runs or "FSMC" not in runs:
            continue
        for metric in ("peak_abs_u", "control_energy"):
            a, b = runs["FSMC"][metric], runs["SMC"][metric]
            for j in range(4):
                cases.append((f"{model} {metric} {JOINT_NAMES[j]}", bool(a[j] <= b[j])))
            parts.append(f"{model} {metric} FSMC/SMC: " + ", ".join(_fmt(a[j] / b[j]) for j in range(4)))
    return _combine(cases, "; ".join(parts), "Rule: FSMC's peak |u| and control energy <= SMC's, every joint.")


def _position_order(ev: Evidence) -> Verdict:
    def test(v: float, j: int) -> bool:
        return v <= (1e-4 if j == 2 else 1e-5) * ORDER_SLACK

    cases, measured = _per_joint(ev, "FSMC", "max_abs_e", range(4), test)
    return _combine(cases, "FSMC max |e| (rad, m): " + measured,
                    "Rule: max |e| over the run <= 1e-5 x sqrt(10) rad (joints 1, 2, 4) and <= 1e-4 x sqrt(10) m "
                    "(joint 3).")


def _velocity_band(ev: Evidence) -> Verdict:
    cases, measured = _per_joint(ev, "FSMC", "max_abs_ed", range(4), lambda v, j: v <= (0.015 if j == 2 else 0.04))
    return _combine(cases, "FSMC max |ed| (rad/s, m/s): " + measured,
                    "Rule: max |ed| <= 0.04 rad/s (joints 1, 2, 4) and <= 0.015 m/s (joint 3).")


def _fsmc_best(ev: Evidence) -> Verdict:
    cases, parts = [], []
    for model, runs in _main(ev):
        if "FSMC" not in runs:
            continue
        for other in ("SMC", "SMC-exp"):
            if other not in runs:
                continue
            a, b = runs["FSMC"]["max_abs_e"], runs[other]["max_abs_e"]
            for j in range(4):
                cases.append((f"{model} vs {other} {JOINT_NAMES[j]}", bool(a[j] < b[j])))
            parts.append(f"{model} FSMC/{other} max|e|: " + ", ".join(_fmt(a[j] / b[j]) for j in range(4)))
    return _combine(cases, "; ".join(parts), "Rule: FSMC's max |e| below SMC's and SMC-exp's, every joint.")


def _exp_worse(ev: Evidence) -> Verdict:
    cases, parts = [], []
    for model, runs in _main(ev):
        if "SMC" not in runs or "SMC-exp" not in runs:
            continue
        a, b = runs["SMC-exp"]["max_abs_e"], runs["SMC"]["max_abs_e"]
        for j in range(4):
            cases.append((f"{model} {JOINT_NAMES[j]}", bool(a[j] > b[j])))
        parts.append(f"{model} SMC-exp/SMC max|e|: " + ", ".join(_fmt(a[j] / b[j]) for j in range(4)))
    return _combine(cases, "; ".join(parts), "Rule: SMC-exp's max |e| above SMC's.")


def _lyapunov(ev: Evidence) -> Verdict:
    cases, measured = _per_joint(ev, "FSMC", "lyapunov_fraction", range(4),
                                 lambda v, j: bool(np.isfinite(v) and v >= 1.0), scenario="thesis-offset")
    return _combine(cases, "FSMC fraction of out-of-band samples with V_k <= V_(k-1), offset start: " + measured,
                    "Rule: V = s^2/2 never increases while |s| is outside the band (eqs. 4.14-4.17).")


EXPONENTIAL_RATIO = 0.5
"""Successive decade times of |s| that stay above half of each other mean an exponential approach."""
FINITE_TIME_RATIO = 0.2
"""Successive decade times shrinking at least fivefold mean a finite-time approach."""


def _finite_time(ev: Evidence) -> Verdict:
    cases, parts = [], []
    for model, d in ev.decay.items():
        times = d["FSMC"]
        ratios = []
        for j in range(4):
            tj = times[j][np.isfinite(times[j])]
            if tj.size < 3:
                ratios.append(math.nan)
                continue  # not enough decades to tell
            ratio = tj[-1] / tj[-2]  # the asymptotic behaviour: the last two decades
            ratios.append(ratio)
            if ratio >= EXPONENTIAL_RATIO:
                cases.append((f"{model} {JOINT_NAMES[j]}", False))
            elif ratio <= FINITE_TIME_RATIO:
                cases.append((f"{model} {JOINT_NAMES[j]}", True))
        parts.append(f"{model}: ratio of the last two decade times of |s| " + ", ".join(
            f"{JOINT_NAMES[j]} {_fmt(r)}" for j, r in enumerate(ratios)))
    return _combine(cases, "; ".join(parts),
                    f"Rule: with >= 3 decades of |s| measured, a last decade time at least {EXPONENTIAL_RATIO:g}x "
                    f"the one before means an exponential approach (no finite-time reaching); at most "
                    f"{FINITE_TIME_RATIO:g}x, finite-time. Analytically, exp(-alpha/|s|) vanishes "
                    "faster than any power of |s|, so s dot ~ -k s near s = 0.")


CLAIMS: tuple[Claim, ...] = (
    Claim("smc_chatters", "SMC is showing higher magnitude of chattering.", "ch. 5, Figs. 5.1-5.2",
          "HF power fraction of u > 0.5", _smc_chatters),
    Claim("chattering_removed", "The exponential reaching law (SMC-exp, FSMC) completely removes chattering from "
          "the input torque.", "Abstract; ch. 5 (Figs. 5.20-5.21, 5.38-5.39); ch. 6",
          "HF fraction <= 0.01 and TV >= 10x below SMC", _chattering_removed),
    Claim("less_effort", "The proposed controller minimizes the magnitude of the control effort (requires less "
          "torque than SMC).", "Abstract; ch. 5 'Comparison of the control effort'; ch. 6",
          "FSMC peak |u| and energy <= SMC", _less_effort),
    Claim("position_order", "Tracking error of order 1e-5 rad for joints 1, 2, 4 and 1e-4 m for joint 3 (FSMC).",
          "Abstract; ch. 5 (Figs. 5.42-5.48)", "max |e| <= 10^(-5 or -4) x sqrt(10)", _position_order),
    Claim("velocity_band", "Velocity errors within [-0.04, 0.04] rad/s (joints 1, 2, 4) and [-0.015, 0.015] m/s "
          "(joint 3) with FSMC.", "ch. 5 (Figs. 5.49-5.56)", "max |ed| within the band", _velocity_band),
    Claim("fsmc_best", "FSMC's tracking errors are remarkably reduced compared with SMC and SMC-exp.",
          "ch. 5 'Tracking error comparison'; ch. 6", "FSMC max |e| < SMC, SMC-exp", _fsmc_best),
    Claim("exp_worse", "Adding the exponential function to the reaching law increases the tracking error "
          "(SMC-exp vs SMC).", "ch. 1.2; ch. 4.1; ch. 5", "SMC-exp max |e| > SMC", _exp_worse),
    Claim("lyapunov", "V dot < 0 for s != 0: the reaching condition holds (Theorem 1, eqs. 4.14-4.17).",
          "ch. 4.1 'Stability analysis'", "no V increase outside the band", _lyapunov),
    Claim("finite_time", "The system trajectory reaches the switching surface in finite time (Theorem 1).",
          "ch. 4.1 'Stability analysis'", "|s| must not decay merely exponentially", _finite_time),
)


def evaluate_claims(evidence: Evidence, claims: tuple[Claim, ...] = CLAIMS) -> list[tuple[Claim, Verdict]]:
    """Every claim with its verdict."""
    return [(c, c.check(evidence)) for c in claims]
