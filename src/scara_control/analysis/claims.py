"""The thesis's claims, each with a rule that turns measured metrics into a verdict.

Every claim is checked per case of the case matrix (plant, controller model, gravity, perturbations:
:mod:`scara_control.metrics.cases`), per start and per joint where it applies. Each check gives
one :class:`Outcome`:

* ``yes`` - the claim is true there;
* ``no`` - it is not (e.g. an error above the claimed order);
* ``better`` - an "of order 10^k" value *below* the claimed range: better than claimed by N
  decades. Not a pass: it says the setups differ;
* ``opposite`` - the opposite of the claim is measured (e.g. SMC-exp's error *below* SMC's when
  the claim is that it is above);
* ``tie`` - two controllers' metrics differ by less than :data:`TIE_REL` (1 %): indistinguishable.

and the claim's verdict is computed from them (:func:`combine`):

* ``holds`` - ``yes`` everywhere;
* ``contradicted`` - ``opposite`` in more than half of the checks;
* ``holds in part`` - ``yes`` somewhere (the breakdown lists where, and where not);
* ``does not hold`` - ``yes`` nowhere;
* ``not testable`` - nothing to check (no data), or ``tie`` everywhere.

Rules, in the thesis's words:

* "of order 10^k": within half a decade, ``10^(k-0.5) <= x <= 10^(k+0.5)`` (:func:`order_outcome`);
* "A less than B": A below B by at least 1 %; within 1 %, indistinguishable (:func:`compare_outcome`);
* "chattering": judged on measures that do not depend on the control period: the torque's
  high-frequency power fraction at every sampled period, and how its total variation scales with
  the period (log-log slope: about -1 for a switching torque, whose TV grows as 1/control_dt,
  about 0 for a smooth one).

Verdicts are computed from :class:`~scara_control.metrics.Metrics` only (never typed in), so a
metric moved across a threshold changes the verdict (tests/test_claims.py). Each claim names the
window it is checked on (:attr:`Claim.window`) and why.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from scara_control.metrics import Metrics
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS

__all__ = [
    "Claim", "Verdict", "Outcome", "CaseEvidence", "Evidence", "CLAIMS", "evaluate_claims", "combine",
    "order_outcome", "compare_outcome", "loglog_slope", "HOLDS", "HOLDS_IN_PART", "FAILS", "CONTRADICTED",
    "NOT_TESTABLE", "VERDICTS", "YES", "NO", "BETTER", "OPPOSITE", "TIE", "TIE_REL", "ON_REF", "OFFSET",
    "FSMC_ORDERS", "SMC_ORDERS", "REVOLUTE", "ERROR_WINDOWS", "HALF_DECADE",
]

HOLDS, HOLDS_IN_PART, FAILS, CONTRADICTED, NOT_TESTABLE = (
    "holds", "holds in part", "does not hold", "contradicted", "not testable")
VERDICTS = (HOLDS, HOLDS_IN_PART, FAILS, CONTRADICTED, NOT_TESTABLE)
YES, NO, BETTER, OPPOSITE, TIE = "yes", "no", "better", "opposite", "tie"

ON_REF, OFFSET = "on-reference", "offset"
"""The two starts (``[initial] start`` of the presets)."""

REVOLUTE = (0, 1, 3)

# Thresholds interpreting the thesis's words.
HALF_DECADE = 0.5
"""'Of order 10^k': |log10(x) - k| <= 0.5."""
TIE_REL = 0.01
"""Two values within 1 % of the larger are indistinguishable."""
CHATTER_HF_MAX = 0.01
"""'Chattering removed': at most 1 % of the torque's power above the cut-off frequency."""
SMC_CHATTER_HF_MIN = 0.5
"""'SMC shows chattering': more than half of the torque's power above the cut-off."""
SMOOTH_TV_SLOPE = -0.2
"""d log TV / d log control_dt above this: the TV does not grow as the period shrinks (a smooth torque)."""
SWITCHING_TV_SLOPE = -0.8
"""... at or below this: TV ~ 1/control_dt, the signature of a switching (chattering) torque."""
EXPONENTIAL_RATIO = 0.5
"""Successive decade times of |s| that stay above half of each other mean an exponential approach."""
FINITE_TIME_RATIO = 0.2
"""Successive decade times shrinking at least fivefold mean a finite-time approach."""


# ============================================================================ evidence
@dataclass(frozen=True)
class CaseEvidence:
    """The metrics of one case of the case matrix.

    ``label`` is the case's generated label (without the start); ``runs[start][controller]``
    the Metrics of each run (``start`` is :data:`ON_REF` or :data:`OFFSET`);
    ``sensitivity[controller]`` a list of ``(control_dt, Metrics)`` from the on-reference start.
    """

    label: str
    runs: dict[str, dict[str, Metrics]]
    sensitivity: dict[str, list[tuple[float, Metrics]]] = field(default_factory=dict)


@dataclass(frozen=True)
class Evidence:
    """What the claims are checked against: ``cases[key]`` (key: the case's letter, e.g. "b"),
    and ``decay[law]`` -> (4, n) times |s| takes to fall through successive decades under that
    law's reaching law (NaN where not reached; from :func:`~scara_control.experiments.reproduce.law_decades`)."""

    cases: dict[str, CaseEvidence]
    decay: dict[str, np.ndarray] = field(default_factory=dict)

    def runs(self, start: str, *controllers: str) -> Iterator[tuple[str, dict[str, Metrics]]]:
        """``(case key, runs)`` of every case that has ``start`` and all ``controllers``."""
        for key, c in self.cases.items():
            per = c.runs.get(start)
            if per is not None and all(n in per for n in controllers):
                yield key, per


@dataclass(frozen=True)
class Outcome:
    """One check of a claim: where (case key and ``where``, e.g. "on-ref. q1"), the result
    (:data:`YES`, :data:`NO`, :data:`BETTER`, :data:`OPPOSITE`, :data:`TIE`) and the value."""

    case: str
    where: str
    result: str
    value: str

    def to_dict(self) -> dict[str, str]:
        return {"case": self.case, "where": self.where, "result": self.result, "value": self.value}


@dataclass(frozen=True)
class Verdict:
    status: str
    measured: str
    explanation: str
    outcomes: tuple[Outcome, ...]

    def per_case(self) -> dict[str, str]:
        """The verdict of each case alone (same rules as the whole), by case key."""
        keys = dict.fromkeys(o.case for o in self.outcomes)
        return {k: _status([o for o in self.outcomes if o.case == k]) for k in keys}


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis: ``key`` (an identifier: claims.json, tests), ``title`` (a short
    human name for the abstract and tables), ``text`` (the claim in the thesis's words), ``source``
    (where the thesis says it), ``rule`` (the rule in brief), the window it is checked on and why,
    and ``check`` (evidence -> verdict)."""

    key: str
    title: str
    text: str
    source: str
    rule: str
    window: str
    """The part of the runs the claim is checked on."""
    why: str
    """Why that window."""
    check: Callable[[Evidence], Verdict]


# ============================================================================ rules
def _fmt(x: float) -> str:
    from scara_control.analysis.report import fmt_number

    return fmt_number(x, 2)


def order_outcome(x: float, k: float) -> tuple[str, str]:
    """``(result, text)`` of "x is of order 10^k": within half a decade is :data:`YES`; above,
    :data:`NO` (worse than claimed by N decades); below, :data:`BETTER` (better by N decades)."""
    d = math.log10(x) - k if x > 0 else -math.inf
    if abs(d) <= HALF_DECADE:
        return YES, f"{_fmt(x)} (of order 1e{k:g})"
    if d > 0:
        return NO, f"{_fmt(x)} (worse than claimed by {d:.1f} decades)"
    return BETTER, f"{_fmt(x)} (better than claimed by {-d:.1f} decades)" if math.isfinite(d) else "0"


def compare_outcome(a: float, b: float) -> str:
    """The claim "a < b": :data:`YES` if a is below b by more than :data:`TIE_REL` of the larger,
    :data:`OPPOSITE` if above by as much, else :data:`TIE`."""
    scale = max(abs(a), abs(b))
    if scale == 0 or abs(a - b) <= TIE_REL * scale:
        return TIE
    return YES if a < b else OPPOSITE


def loglog_slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of log10(y) against log10(x) over the positive finite pairs (NaN with
    fewer than 3)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 3:
        return math.nan
    return float(np.polyfit(np.log10(x[ok]), np.log10(y[ok]), 1)[0])


def _status(outcomes: list[Outcome]) -> str:
    if not outcomes:
        return NOT_TESTABLE
    results = [o.result for o in outcomes]
    n = len(results)
    if all(r == TIE for r in results):
        return NOT_TESTABLE
    if all(r == YES for r in results):
        return HOLDS
    if results.count(OPPOSITE) > n / 2:
        return CONTRADICTED
    return HOLDS_IN_PART if YES in results else FAILS


_RESULT_WORDS = {YES: "holds", NO: "does not hold", BETTER: "better than claimed (setups differ)",
                 OPPOSITE: "opposite", TIE: "indistinguishable (< 1 %)"}


def combine(outcomes: list[Outcome], measured: str, rule: str) -> Verdict:
    """The verdict of a claim from its outcomes (module docstring), with a per-case breakdown."""
    status = _status(outcomes)
    if not outcomes:
        return Verdict(status, measured, f"{rule} No data.", ())
    lines = []
    for case in dict.fromkeys(o.case for o in outcomes):
        mine = [o for o in outcomes if o.case == case]
        parts = []
        for result in (YES, NO, BETTER, OPPOSITE, TIE):
            where = [o.where for o in mine if o.result == result]
            if where:
                parts.append(f"{_RESULT_WORDS[result]}: {', '.join(where)}")
        lines.append(f"({case}) {_status(mine)} [{len(mine)} checks; {'; '.join(parts)}]")
    n_better = sum(o.result == BETTER for o in outcomes)
    note = ""
    if n_better:
        note = (f" {n_better} of {len(outcomes)} checks are better than claimed by more than half a decade: "
                "a sign that the thesis's setup differs from ours, not a pass.")
    return Verdict(status, measured, f"{rule} Breakdown: " + " ".join(lines) + note, tuple(outcomes))


def _abbrev(start: str) -> str:
    return "on-ref." if start == ON_REF else "offset"


ERROR_WINDOWS = ((ON_REF, "max_abs_e"), (OFFSET, "max_abs_e_ss"))
"""Where error claims are checked: the whole run from the on-reference start (the thesis's error
curves start at zero error and span the run), and the steady window from the offset start (its
whole-run maximum is only the imposed initial error)."""
ERROR_WINDOW = "whole run (on-ref. start); t >= t_ss (offset start)"
ERROR_WHY = ("the thesis's error figures start at zero error and span the run; from the offset start the whole-run "
             "maximum is only the imposed initial error, so the steady window is used there")


_VELOCITY_METRIC = {"max_abs_e": "max_abs_ed", "max_abs_e_ss": "max_abs_ed_ss"}


def _error_checks(ev: Evidence, controller: str, test, *, metric_e: str = "e", joints=range(4)):
    """Outcomes of ``test(value, joint) -> (result, text)`` on the error windows of ERROR_WINDOWS."""
    out, parts = [], []
    for start, metric in ERROR_WINDOWS:
        metric = metric if metric_e == "e" else _VELOCITY_METRIC[metric]
        for key, runs in ev.runs(start, controller):
            v = runs[controller][metric]
            for j in joints:
                if not np.isfinite(v[j]):
                    continue
                result, text = test(float(v[j]), j)
                out.append(Outcome(key, f"{_abbrev(start)} {JOINT_NAMES[j]}", result, text))
            parts.append(f"({key}) {_abbrev(start)}: " + ", ".join(f"{JOINT_NAMES[j]} {_fmt(v[j])}" for j in joints))
    return out, "; ".join(parts)


def _order_claim(controller: str, orders: dict[int, float]):
    def check(ev: Evidence) -> Verdict:
        outcomes, measured = _error_checks(ev, controller, lambda v, j: order_outcome(v, orders[j]),
                                           joints=tuple(orders))
        wanted = ", ".join(f"{JOINT_NAMES[j]} 1e{k:g} {JOINT_UNITS[j]}" for j, k in orders.items())
        return combine(outcomes, f"{controller} max |e|: " + measured,
                       f"Rule: of order ({wanted}) = within half a decade, 10^(k-0.5) <= max |e| <= 10^(k+0.5).")
    return check


def _velocity_band(ev: Evidence) -> Verdict:
    def test(v: float, j: int) -> tuple[str, str]:
        band = 0.015 if j == 2 else 0.04
        below = math.log10(band / v) if v > 0 else math.inf
        return (YES if v <= band else NO), f"{_fmt(v)} ({below:.1f} decades below the band edge)"

    outcomes, measured = _error_checks(ev, "FSMC", test, metric_e="ed")
    return combine(outcomes, "FSMC max |ed| (rad/s, m/s): " + measured,
                   "Rule: max |ed| <= 0.04 rad/s (joints 1, 2, 4) and <= 0.015 m/s (joint 3); read literally as a "
                   "bound (the decades below the band edge are given with each value).")


def _ranking(ev: Evidence, better: str, others: tuple[str, ...]) -> tuple[list[Outcome], str]:
    """``better``'s error below each of ``others``' on the error windows."""
    outcomes, parts = [], []
    for start, metric in ERROR_WINDOWS:
        for other in others:
            for key, runs in ev.runs(start, better, other):
                a, b = runs[better][metric], runs[other][metric]
                for j in range(4):
                    if np.isfinite(a[j]) and np.isfinite(b[j]):
                        outcomes.append(Outcome(key, f"{_abbrev(start)} vs {other} {JOINT_NAMES[j]}",
                                                compare_outcome(a[j], b[j]), f"ratio {_fmt(a[j] / b[j])}"))
                parts.append(f"({key}) {_abbrev(start)} {better}/{other}: " + ", ".join(
                    _fmt(a[j] / b[j]) for j in range(4)))
    return outcomes, "; ".join(parts)


def _fsmc_best(ev: Evidence) -> Verdict:
    outcomes, measured = _ranking(ev, "FSMC", ("SMC", "SMC-exp"))
    return combine(outcomes, "max |e| ratios per joint: " + measured,
                   "Rule: FSMC's max |e| below SMC's and SMC-exp's by more than 1 % on every joint; within 1 %, "
                   "indistinguishable.")


def _exp_worse(ev: Evidence) -> Verdict:
    # the claim "SMC-exp's error above SMC's" is "SMC's below SMC-exp's"
    outcomes, measured = _ranking(ev, "SMC", ("SMC-exp",))
    outcomes = [Outcome(o.case, o.where.replace("vs SMC-exp", "SMC-exp vs SMC"), o.result, o.value)
                for o in outcomes]
    return combine(outcomes, "SMC/SMC-exp max |e| ratios per joint: " + measured,
                   "Rule: SMC-exp's max |e| above SMC's by more than 1 %; below by more than 1 % is the opposite.")


def _less_effort(ev: Evidence) -> Verdict:
    outcomes, parts = [], []
    for start in (ON_REF, OFFSET):
        for key, runs in ev.runs(start, "FSMC", "SMC"):
            for metric in ("peak_abs_u", "control_energy"):
                a, b = runs["FSMC"][metric], runs["SMC"][metric]
                for j in range(4):
                    outcomes.append(Outcome(key, f"{_abbrev(start)} {metric} {JOINT_NAMES[j]}",
                                            compare_outcome(a[j], b[j]), f"FSMC/SMC {_fmt(a[j] / b[j])}"))
                parts.append(f"({key}) {_abbrev(start)} {metric} FSMC/SMC: " + ", ".join(
                    _fmt(a[j] / b[j]) for j in range(4)))
    return combine(outcomes, "; ".join(parts),
                   "Rule: FSMC's peak |u| and control energy below SMC's by more than 1 %, every joint, both starts.")


def _tv_slopes(case: CaseEvidence, controller: str) -> np.ndarray:
    items = sorted(case.sensitivity.get(controller, []), key=lambda x: x[0])
    if len(items) < 3:
        return np.full(4, np.nan)
    x = np.array([c for c, _ in items])
    return np.array([loglog_slope(x, np.array([m["tv"][j] for _, m in items])) for j in range(4)])


def _hf_checks(ev: Evidence, controller: str, judge) -> tuple[list[Outcome], list[str]]:
    """HF fraction of ``controller`` on both starts and at every sampled period, and the TV slope."""
    outcomes, parts = [], []
    for start in (ON_REF, OFFSET):
        for key, runs in ev.runs(start, controller):
            hf = runs[controller]["hf_power_fraction"]
            for j in range(4):
                if np.isfinite(hf[j]):
                    outcomes.append(Outcome(key, f"{_abbrev(start)} HF {JOINT_NAMES[j]}", judge("hf", hf[j]),
                                            f"HF fraction {_fmt(hf[j])}"))
            parts.append(f"({key}) {_abbrev(start)} {controller} HF fraction max {_fmt(np.nanmax(hf))}")
    for key, case in ev.cases.items():
        items = sorted(case.sensitivity.get(controller, []), key=lambda x: x[0])
        for cdt, m in items:
            hf = m["hf_power_fraction"]
            for j in range(4):
                if np.isfinite(hf[j]):
                    outcomes.append(Outcome(key, f"control_dt={cdt:g} HF {JOINT_NAMES[j]}", judge("hf", hf[j]),
                                            f"HF fraction {_fmt(hf[j])}"))
        slopes = _tv_slopes(case, controller)
        for j in range(4):
            if np.isfinite(slopes[j]):
                outcomes.append(Outcome(key, f"TV slope {JOINT_NAMES[j]}", judge("slope", slopes[j]),
                                        f"d log TV / d log control_dt = {slopes[j]:.2f}"))
        if np.any(np.isfinite(slopes)):
            parts.append(f"({key}) {controller} TV ~ control_dt^p, p = " + ", ".join(f"{p:.2f}" for p in slopes))
    return outcomes, parts


def _smc_chatters(ev: Evidence) -> Verdict:
    def judge(kind: str, v: float) -> str:
        if kind == "hf":
            return YES if v > SMC_CHATTER_HF_MIN else OPPOSITE if v <= CHATTER_HF_MAX else NO
        return YES if v <= SWITCHING_TV_SLOPE else OPPOSITE if v > SMOOTH_TV_SLOPE else NO

    outcomes, parts = _hf_checks(ev, "SMC", judge)
    return combine(outcomes, "; ".join(parts),
                   f"Rule: more than {SMC_CHATTER_HF_MIN:g} of the torque's power above the cut-off, at the nominal "
                   f"and at every sampled control period, and TV ~ control_dt^p with p <= {SWITCHING_TV_SLOPE:g} "
                   f"(a switching torque); HF fraction <= {CHATTER_HF_MAX:g} or p > {SMOOTH_TV_SLOPE:g} is the "
                   "opposite.")


def _chattering_removed(ev: Evidence) -> Verdict:
    def judge(kind: str, v: float) -> str:
        if kind == "hf":
            return YES if v <= CHATTER_HF_MAX else OPPOSITE if v > SMC_CHATTER_HF_MIN else NO
        return YES if v > SMOOTH_TV_SLOPE else OPPOSITE if v <= SWITCHING_TV_SLOPE else NO

    outcomes, parts = [], []
    for name in ("SMC-exp", "FSMC"):
        o, p = _hf_checks(ev, name, judge)
        outcomes += [Outcome(x.case, f"{name} {x.where}", x.result, x.value) for x in o]
        parts += p
    for key, case in ev.cases.items():  # the TV ratio to sign-SMC: reported, not judged (period-dependent)
        s_smc = _tv_slopes(case, "SMC")
        for name in ("SMC-exp", "FSMC"):
            s = _tv_slopes(case, name)
            if np.any(np.isfinite(s - s_smc)):
                parts.append(f"({key}) TV(SMC)/TV({name}) ~ control_dt^p, p = " + ", ".join(
                    f"{p:.2f}" for p in s_smc - s))
    return combine(outcomes, "; ".join(parts),
                   f"Rule: HF power fraction <= {CHATTER_HF_MAX:g} on every joint, both starts, at the nominal and at "
                   f"every sampled control period, and TV ~ control_dt^p with p > {SMOOTH_TV_SLOPE:g} (the TV does "
                   f"not grow as the period shrinks). HF > {SMC_CHATTER_HF_MIN:g} or p <= {SWITCHING_TV_SLOPE:g} is "
                   "the opposite. The ratio of TVs to sign-SMC is reported with its scaling but not judged: it "
                   "grows as 1/control_dt, a property of the period, not of the laws.")


def _lyapunov(ev: Evidence) -> Verdict:
    outcomes, parts = [], []
    for key, runs in ev.runs(OFFSET, "FSMC"):
        v = runs["FSMC"]["lyapunov_fraction"]
        for j in range(4):
            if np.isfinite(v[j]):
                outcomes.append(Outcome(key, f"offset {JOINT_NAMES[j]}", YES if v[j] >= 1.0 else NO,
                                        f"fraction {_fmt(v[j])}"))
        parts.append(f"({key}): " + ", ".join(f"{JOINT_NAMES[j]} {_fmt(v[j])}" for j in range(4)))
    return combine(outcomes, "FSMC fraction of out-of-band samples with V_k <= V_(k-1), offset start: " +
                   "; ".join(parts), "Rule: V = s^2/2 never increases while |s| is outside the band (eqs. 4.14-4.17).")


def _finite_time(ev: Evidence) -> Verdict:
    outcomes, ratios = [], []
    times = ev.decay.get("FSMC")
    if times is not None:
        for j in range(4):
            tj = times[j][np.isfinite(times[j])]
            if tj.size < 3:
                ratios.append(math.nan)
                continue
            ratio = float(tj[-1] / tj[-2])  # the asymptotic behaviour: the last two decades
            ratios.append(ratio)
            if ratio >= EXPONENTIAL_RATIO:
                outcomes.append(Outcome("law", JOINT_NAMES[j], NO, f"ratio {_fmt(ratio)} (exponential)"))
            elif ratio <= FINITE_TIME_RATIO:
                outcomes.append(Outcome("law", JOINT_NAMES[j], YES, f"ratio {_fmt(ratio)} (finite-time)"))
    return combine(outcomes, "ratio of the last two decade times of |s|: " + ", ".join(
        f"{JOINT_NAMES[j]} {_fmt(r)}" for j, r in enumerate(ratios)),
        f"Rule: with >= 3 decades of |s| measured, a last decade time at least {EXPONENTIAL_RATIO:g}x the one "
        f"before means an exponential approach (no finite-time reaching); at most {FINITE_TIME_RATIO:g}x, "
        "finite-time. Analytically, exp(-alpha/|s|) vanishes faster than any power of |s|, so s dot ~ -k s "
        "near s = 0.")


FSMC_ORDERS = {0: -5, 1: -5, 2: -4, 3: -5}
"""The thesis's claimed order of FSMC's max |e|, log10, per joint index (1e-5 rad, 1e-4 m on d3)."""
SMC_ORDERS = {1: -3, 2: -3, 3: -3}
"""The thesis's 'order of 1e-3' of SMC's error on joints 2, 3, 4."""

_WHOLE_BOTH = "whole run, both starts"
_WHOLE_WHY = "effort and chattering concern the whole torque history, reaching phase included"
CLAIMS: tuple[Claim, ...] = (
    Claim("smc_chatters", "sign-SMC chatters",
          "SMC is showing higher magnitude of chattering.", "ch. 5, Figs. 5.1-5.2",
          "HF fraction > 0.5 at every period; TV ~ 1/control_dt", _WHOLE_BOTH + "; every sampled control period",
          _WHOLE_WHY + "; every period, because chattering depends on it", _smc_chatters),
    Claim("chattering_removed", "the exponential reaching law removes chattering",
          "The exponential reaching law (SMC-exp, FSMC) completely removes chattering from the input torque.",
          "Abstract; ch. 5 (Figs. 5.20-5.21, 5.38-5.39); ch. 6",
          "HF fraction <= 0.01 at every period; TV independent of the period", _WHOLE_BOTH +
          "; every sampled control period", _WHOLE_WHY + "; every period, because chattering depends on it",
          _chattering_removed),
    Claim("less_effort", "FSMC needs less torque than SMC",
          "The proposed controller minimizes the magnitude of the control effort (requires less torque than SMC).",
          "Abstract; ch. 5 'Comparison of the control effort'; ch. 6",
          "FSMC peak |u| and energy < SMC by > 1 %", _WHOLE_BOTH, _WHOLE_WHY, _less_effort),
    Claim("position_order", "FSMC's errors are of order 1e-5 rad and 1e-4 m",
          "Tracking error of order 1e-5 rad for joints 1, 2, 4 and 1e-4 m for joint 3 (FSMC).",
          "Abstract; ch. 5 (Figs. 5.42-5.48)", "within half a decade of 1e-5 rad / 1e-4 m", ERROR_WINDOW, ERROR_WHY,
          _order_claim("FSMC", FSMC_ORDERS)),
    Claim("smc_order", "SMC's errors are of order 1e-3",
          "SMC's tracking error is of order 1e-3 (joints 2, 3, 4; 'reduced from order of 1e-3' by FSMC).",
          "ch. 5 (Figs. 5.44, 5.46, 5.48 text)", "within half a decade of 1e-3", ERROR_WINDOW, ERROR_WHY,
          _order_claim("SMC", SMC_ORDERS)),
    Claim("velocity_band", "FSMC's velocity errors stay within 0.04 rad/s and 0.015 m/s",
          "Velocity errors within [-0.04, 0.04] rad/s (joints 1, 2, 4) and [-0.015, 0.015] m/s (joint 3) with FSMC.",
          "ch. 5 (Figs. 5.49-5.56)", "max |ed| within the band", ERROR_WINDOW, ERROR_WHY, _velocity_band),
    Claim("fsmc_best", "FSMC tracks more accurately than SMC and SMC-exp",
          "FSMC's tracking errors are remarkably reduced compared with SMC and SMC-exp.",
          "ch. 5 'Tracking error comparison'; ch. 6", "FSMC max |e| < SMC, SMC-exp by > 1 %", ERROR_WINDOW, ERROR_WHY,
          _fsmc_best),
    Claim("exp_worse", "the exponential term increases the error",
          "Adding the exponential function to the reaching law increases the tracking error (SMC-exp vs SMC).",
          "ch. 4.1; ch. 5", "SMC-exp max |e| > SMC by > 1 %", ERROR_WINDOW, ERROR_WHY, _exp_worse),
    Claim("lyapunov", "the reaching condition V dot < 0 holds",
          "V dot < 0 for s != 0: the reaching condition holds (Theorem 1, eqs. 4.14-4.17).",
          "ch. 4.1 'Stability analysis'", "no V increase outside the band",
          "reaching phase (|s| outside the band), offset start", "the on-reference start has no reaching phase",
          _lyapunov),
    Claim("finite_time", "the sliding surface is reached in finite time",
          "The system trajectory reaches the switching surface in finite time (Theorem 1).",
          "ch. 4.1 'Stability analysis'", "|s| must not decay merely exponentially",
          "FSMC's reaching law alone, integrated exactly from |s| = 1.5",
          "the theorem's setting is the nominal closed loop in continuous time; a sampled run cannot resolve |s| "
          "below its discretisation level", _finite_time),
)


def evaluate_claims(evidence: Evidence, claims: tuple[Claim, ...] = CLAIMS) -> list[tuple[Claim, Verdict]]:
    """Every claim with its verdict."""
    return [(c, c.check(evidence)) for c in claims]
