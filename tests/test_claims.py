"""The report's verdicts follow from the metrics: move a metric across a threshold, the verdict changes.

Every verdict word (holds, holds in part, does not hold, contradicted, not testable) is produced
here from metrics built by hand, and each rule's threshold is crossed from both sides.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_control.analysis.claims import (
    BETTER,
    CLAIMS,
    CONTRADICTED,
    FAILS,
    HOLDS,
    HOLDS_IN_PART,
    NO,
    NOT_TESTABLE,
    OFFSET,
    ON_REF,
    OPPOSITE,
    TIE,
    YES,
    CaseEvidence,
    Evidence,
    compare_outcome,
    evaluate_claims,
    loglog_slope,
    order_outcome,
)
from scara_control.metrics import METRIC_NAMES, Metrics

PERIODS = (1e-5, 1e-4, 1e-3)


def metrics(**values) -> Metrics:
    base = {n: np.full(4, 1.0) for n in METRIC_NAMES}
    for k, v in values.items():
        base[k] = np.broadcast_to(np.asarray(v, float), (4,)).copy()
    return Metrics(base, {"dt": 1e-4, "control_dt": 1e-4})


def _runs():
    # errors: SMC of order 1e-3 (q2, d3, q4), SMC-exp above SMC, FSMC of order 1e-5 / 1e-4 and best
    smc_e, exp_e, fsmc_e = (1e-3, 1e-3, 1e-3, 1e-3), (2e-3, 2e-3, 2e-3, 2e-3), (1e-5, 1e-5, 1e-4, 1e-5)
    smc = metrics(hf_power_fraction=0.9, tv=1e6, max_abs_e=smc_e, max_abs_e_ss=smc_e, peak_abs_u=100.0,
                  control_energy=1e3)
    exp = metrics(hf_power_fraction=1e-4, tv=10.0, max_abs_e=exp_e, max_abs_e_ss=exp_e, peak_abs_u=50.0,
                  control_energy=5e2)
    fsmc = metrics(hf_power_fraction=1e-4, tv=10.0, max_abs_e=fsmc_e, max_abs_e_ss=fsmc_e, max_abs_ed=0.01,
                   max_abs_ed_ss=0.01, peak_abs_u=50.0, control_energy=5e2, lyapunov_fraction=1.0)
    return {"SMC": smc, "SMC-exp": exp, "FSMC": fsmc}


def _sens():
    """SMC's TV grows as 1/control_dt (slope -1); the exponential laws' TV does not depend on it."""
    return {"SMC": [(c, metrics(hf_power_fraction=0.9, tv=10.0 / c)) for c in PERIODS],
            "SMC-exp": [(c, metrics(hf_power_fraction=1e-4, tv=10.0)) for c in PERIODS],
            "FSMC": [(c, metrics(hf_power_fraction=1e-4, tv=10.0)) for c in PERIODS]}


def good_evidence() -> Evidence:
    """Numbers for which every claim of the thesis holds, in two cases."""
    cases = {k: CaseEvidence(f"case {k}", {ON_REF: _runs(), OFFSET: _runs()}, _sens()) for k in ("a", "b")}
    decay = {"FSMC": np.tile([1e-2, 1e-3, 1e-4, 1e-5], (4, 1))}  # shrinking tenfold: finite time
    return Evidence(cases, decay)


def verdicts(ev):
    return {c.key: v for c, v in evaluate_claims(ev)}


def change(ev: Evidence, controller: str, *, cases=("a", "b"), starts=(ON_REF, OFFSET), sens=None, **values):
    """``ev`` with metrics of ``controller`` set in ``cases`` and ``starts`` (and its sweep replaced)."""
    out = {}
    for key, c in ev.cases.items():
        runs = {s: dict(per) for s, per in c.runs.items()}
        if key in cases:
            for s in starts:
                old = runs[s][controller]
                new = {n: old[n].copy() for n in old}
                for k, v in values.items():
                    new[k] = np.broadcast_to(np.asarray(v, float), (4,)).copy()
                runs[s][controller] = Metrics(new, old.conditions)
        sensitivity = dict(c.sensitivity)
        if sens is not None and key in cases:
            sensitivity[controller] = sens
        out[key] = CaseEvidence(c.label, runs, sensitivity)
    return Evidence(out, ev.decay)


def test_every_claim_holds_on_good_numbers():
    assert {k: v.status for k, v in verdicts(good_evidence()).items()} == {c.key: HOLDS for c in CLAIMS}


# ----------------------------------------------------------------------------- the rules themselves
@pytest.mark.parametrize(("x", "k", "result"), [
    (1e-5, -5, YES), (10 ** -4.51, -5, YES), (10 ** -5.49, -5, YES),      # inside half a decade
    (10 ** -4.49, -5, NO),                                                # 0.51 decades above
    (10 ** -5.51, -5, BETTER), (1.5e-7, -5, BETTER),                       # below: better than claimed
])
def test_order_of_magnitude_is_two_sided(x, k, result):
    got, text = order_outcome(x, k)
    assert got == result
    if result == BETTER:  # log10(1e-5 / 1.5e-7) = 1.82 decades
        assert f"better than claimed by {k - math.log10(x):.1f} decades" in text


@pytest.mark.parametrize(("a", "b", "result"), [
    (0.98, 1.0, YES), (0.995, 1.0, TIE), (1.0, 0.995, TIE), (1.02, 1.0, OPPOSITE), (0.0, 0.0, TIE)])
def test_comparisons_tie_within_one_percent(a, b, result):
    assert compare_outcome(a, b) == result


def test_loglog_slope_recovers_a_power_law():
    x = np.array([1e-5, 2e-5, 5e-5, 1e-4, 1e-3])
    assert loglog_slope(x, 3.0 * x ** -1.0) == pytest.approx(-1.0, abs=1e-12)
    assert loglog_slope(x, np.full(5, 7.0)) == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(loglog_slope(x[:2], x[:2]))


# ----------------------------------------------------------------------------- every verdict word
@pytest.mark.parametrize(("key", "controller", "kw", "status"), [
    # one joint of one case 0.6 decades above the claimed order: holds in part
    ("position_order", "FSMC", {"cases": ("a",), "starts": (ON_REF,), "max_abs_e": (10 ** -4.4, 1e-5, 1e-4, 1e-5)},
     HOLDS_IN_PART),
    # every error 100x below the claim: better than claimed everywhere is not a pass
    ("position_order", "FSMC", {"max_abs_e": 1e-8, "max_abs_e_ss": 1e-8}, FAILS),
    ("smc_order", "SMC", {"max_abs_e": 7e-6, "max_abs_e_ss": 7e-6}, FAILS),
    ("smc_order", "SMC", {"cases": ("b",), "max_abs_e": 7e-6, "max_abs_e_ss": 7e-6}, HOLDS_IN_PART),
    ("velocity_band", "FSMC", {"max_abs_ed": (0.01, 0.01, 0.09, 0.01)}, HOLDS_IN_PART),
    ("velocity_band", "FSMC", {"max_abs_ed": 1.0, "max_abs_ed_ss": 1.0}, FAILS),
    # SMC-exp's error below SMC's everywhere: the opposite of the claim
    ("exp_worse", "SMC-exp", {"max_abs_e": 1e-4, "max_abs_e_ss": 1e-4}, CONTRADICTED),
    ("exp_worse", "SMC-exp", {"cases": ("a",), "max_abs_e": 1e-4, "max_abs_e_ss": 1e-4}, HOLDS_IN_PART),
    ("fsmc_best", "FSMC", {"max_abs_e": 1.0, "max_abs_e_ss": 1.0}, CONTRADICTED),
    ("less_effort", "FSMC", {"peak_abs_u": 200.0}, HOLDS_IN_PART),  # energy still lower
    ("less_effort", "FSMC", {"peak_abs_u": 200.0, "control_energy": 2e3}, CONTRADICTED),
    ("less_effort", "FSMC", {"peak_abs_u": 100.4, "control_energy": 1e3}, NOT_TESTABLE),  # all within 1 %
    ("chattering_removed", "FSMC", {"hf_power_fraction": 0.3}, HOLDS_IN_PART),  # SMC-exp still fine
    ("smc_chatters", "SMC", {"hf_power_fraction": 0.1}, HOLDS_IN_PART),  # the TV slope still says switching
    ("lyapunov", "FSMC", {"starts": (OFFSET,), "lyapunov_fraction": (1.0, 1.0, 0.6, 1.0)}, HOLDS_IN_PART),
    ("lyapunov", "FSMC", {"starts": (OFFSET,), "lyapunov_fraction": 0.9}, FAILS),
])
def test_moving_a_metric_across_a_threshold_changes_the_verdict(key, controller, kw, status):
    assert verdicts(change(good_evidence(), controller, **kw))[key].status == status


def test_half_a_decade_is_the_threshold():
    inside = change(good_evidence(), "FSMC", max_abs_e=(10 ** -4.55, 1e-5, 1e-4, 1e-5))
    outside = change(good_evidence(), "FSMC", max_abs_e=(10 ** -4.45, 1e-5, 1e-4, 1e-5))
    assert verdicts(inside)["position_order"].status == HOLDS
    assert verdicts(outside)["position_order"].status == HOLDS_IN_PART


def test_one_percent_is_the_tie_threshold():
    # FSMC 0.5 % below SMC-exp on every joint: no longer "better" there, but still better than SMC
    ev = change(good_evidence(), "SMC-exp", max_abs_e=(1e-5 / 0.995, 1e-5 / 0.995, 1e-4 / 0.995, 1e-5 / 0.995),
                max_abs_e_ss=(1e-5 / 0.995, 1e-5 / 0.995, 1e-4 / 0.995, 1e-5 / 0.995))
    v = verdicts(ev)["fsmc_best"]
    assert v.status == HOLDS_IN_PART
    assert {o.result for o in v.outcomes if "SMC-exp" in o.where} == {TIE}
    assert "indistinguishable" in v.explanation


def test_indistinguishable_everywhere_is_not_testable():
    same = {"max_abs_e": (1e-3,) * 4, "max_abs_e_ss": (1e-3,) * 4}
    ev = change(change(good_evidence(), "FSMC", **same), "SMC-exp", **same)
    assert verdicts(ev)["fsmc_best"].status == NOT_TESTABLE


def test_no_data_is_not_testable():
    v = verdicts(Evidence({}, {}))
    assert {x.status for x in v.values()} == {NOT_TESTABLE}


def test_chattering_is_judged_on_period_independent_measures():
    ev = good_evidence()
    # FSMC's TV now grows as 1/control_dt, as a switching torque's: the opposite, on the slope checks
    switching = [(c, metrics(hf_power_fraction=1e-4, tv=10.0 / c)) for c in PERIODS]
    v = verdicts(change(ev, "FSMC", sens=switching))["chattering_removed"]
    assert v.status == HOLDS_IN_PART
    assert {o.result for o in v.outcomes if "FSMC TV slope" in o.where} == {OPPOSITE}
    # HF fraction above 0.5 at every period and both starts, for both laws: contradicted
    loud = [(c, metrics(hf_power_fraction=0.9, tv=10.0 / c)) for c in PERIODS]
    ev2 = change(change(ev, "FSMC", hf_power_fraction=0.9, sens=loud), "SMC-exp", hf_power_fraction=0.9, sens=loud)
    assert verdicts(ev2)["chattering_removed"].status == CONTRADICTED
    # a sampled period's HF fraction enters the verdict
    late = [(1e-4, metrics(hf_power_fraction=1e-4, tv=10.0)), (1e-3, metrics(hf_power_fraction=0.2, tv=10.0)),
            (1e-5, metrics(hf_power_fraction=1e-4, tv=10.0))]
    v3 = verdicts(change(ev, "FSMC", sens=late))["chattering_removed"]
    assert v3.status == HOLDS_IN_PART and any(o.where == "FSMC control_dt=0.001 HF q1" and o.result == NO
                                              for o in v3.outcomes)


def test_finite_time_reaching_fails_on_exponential_decay():
    ev = good_evidence()
    constant = np.tile([0.019, 0.019, 0.0191, 0.019], (4, 1))  # ln(10)/120 per decade: exponential
    assert verdicts(Evidence(ev.cases, {"FSMC": constant}))["finite_time"].status == FAILS
    mixed = constant.copy()
    mixed[2] = [1e-2, 1e-3, 1e-4, np.nan]
    assert verdicts(Evidence(ev.cases, {"FSMC": mixed}))["finite_time"].status == HOLDS_IN_PART
    too_short = np.full((4, 4), np.nan)
    too_short[:, 0] = 0.02
    assert verdicts(Evidence(ev.cases, {"FSMC": too_short}))["finite_time"].status == NOT_TESTABLE


def test_breakdown_names_every_case_and_the_better_than_claimed_flag():
    v = verdicts(change(good_evidence(), "FSMC", cases=("b",), max_abs_e=1e-8, max_abs_e_ss=1e-8))["position_order"]
    assert v.status == HOLDS_IN_PART
    assert v.per_case() == {"a": HOLDS, "b": FAILS}
    assert "(a) holds" in v.explanation and "(b) does not hold" in v.explanation
    assert "better than claimed by more than half a decade" in v.explanation
    assert {o.result for o in v.outcomes if o.case == "b"} == {BETTER}
