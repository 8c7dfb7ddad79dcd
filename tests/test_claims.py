"""The report's verdicts follow from the metrics: change a metric, the verdict changes."""

from __future__ import annotations

import numpy as np
import pytest

from scara_control.analysis.claims import CLAIMS, DEPENDS, FAILS, HOLDS, Evidence, evaluate_claims
from scara_control.metrics import Metrics
from scara_control.metrics.streaming import METRIC_NAMES

NAMES = (*METRIC_NAMES, "hf_power_fraction")


def metrics(**values) -> Metrics:
    base = {n: np.full(4, 1.0) for n in NAMES}
    for k, v in values.items():
        base[k] = np.broadcast_to(np.asarray(v, float), (4,)).copy()
    return Metrics(base, {"dt": 1e-4, "control_dt": 1e-4})


def good_evidence() -> Evidence:
    """Numbers for which every claim of the thesis holds."""
    smc = metrics(hf_power_fraction=0.9, tv=1e6, max_abs_e=(5e-5, 5e-5, 5e-4, 5e-5), peak_abs_u=100.0,
                  control_energy=1e3)
    exp = metrics(hf_power_fraction=1e-4, tv=10.0, max_abs_e=(8e-5, 8e-5, 8e-4, 8e-5), peak_abs_u=50.0,
                  control_energy=5e2)
    fsmc = metrics(hf_power_fraction=1e-4, tv=10.0, max_abs_e=(1e-5, 1e-5, 1e-4, 1e-5), max_abs_ed=0.01,
                   peak_abs_u=50.0, control_energy=5e2, lyapunov_fraction=1.0)
    runs = {"thesis": {"thesis": {"SMC": smc, "SMC-exp": exp, "FSMC": fsmc},
                       "thesis-offset": {"SMC": smc, "SMC-exp": exp, "FSMC": fsmc}}}
    # decade times shrinking tenfold: a finite-time approach
    decay = {"thesis": {"FSMC": np.tile([1e-2, 1e-3, 1e-4, 1e-5], (4, 1))}}
    return Evidence(runs=runs, decay=decay)


def verdicts(ev):
    return {c.key: v for c, v in evaluate_claims(ev)}


def test_every_claim_holds_on_good_numbers():
    v = verdicts(good_evidence())
    assert {k: x.status for k, x in v.items()} == {c.key: HOLDS for c in CLAIMS}


def _with(ev: Evidence, controller: str, scenario: str = "thesis", **values) -> Evidence:
    runs = {m: {s: dict(per) for s, per in sc.items()} for m, sc in ev.runs.items()}
    old = runs["thesis"][scenario][controller]
    new = {n: old[n].copy() for n in old}
    for k, val in values.items():
        new[k] = np.broadcast_to(np.asarray(val, float), (4,)).copy()
    runs["thesis"][scenario][controller] = Metrics(new, old.conditions)
    return Evidence(runs=runs, sensitivity=ev.sensitivity, decay=ev.decay)


@pytest.mark.parametrize(
    ("key", "controller", "values", "status"),
    [
        ("position_order", "FSMC", {"max_abs_e": (1e-5, 1e-5, 5e-3, 1e-5)}, DEPENDS),  # joint 3 at 5e-3 m
        ("position_order", "FSMC", {"max_abs_e": 1.0}, FAILS),
        ("velocity_band", "FSMC", {"max_abs_ed": (0.01, 0.01, 0.09, 0.01)}, DEPENDS),
        ("chattering_removed", "FSMC", {"hf_power_fraction": 0.3}, DEPENDS),  # SMC-exp still fine
        ("chattering_removed", "SMC", {"tv": 11.0}, FAILS),  # no TV reduction left
        ("smc_chatters", "SMC", {"hf_power_fraction": 0.1}, FAILS),
        ("less_effort", "FSMC", {"peak_abs_u": 200.0}, DEPENDS),  # energy still lower
        ("fsmc_best", "FSMC", {"max_abs_e": 1.0}, FAILS),
        ("exp_worse", "SMC-exp", {"max_abs_e": 1e-6}, FAILS),
    ],
)
def test_changing_a_metric_changes_the_verdict(key, controller, values, status):
    assert verdicts(_with(good_evidence(), controller, **values))[key].status == status


def test_lyapunov_uses_the_offset_scenario():
    ev = _with(good_evidence(), "FSMC", scenario="thesis-offset", lyapunov_fraction=(1.0, 1.0, 0.6, 1.0))
    v = verdicts(ev)["lyapunov"]
    assert v.status == DEPENDS and "thesis d3" in v.explanation.split("Not for:")[1]


def test_finite_time_reaching_fails_on_exponential_decay():
    ev = good_evidence()
    constant = np.tile([0.019, 0.019, 0.0191, 0.019], (4, 1))  # ln(10)/120 per decade: exponential
    ev = Evidence(runs=ev.runs, decay={"thesis": {"FSMC": constant}})
    assert verdicts(ev)["finite_time"].status == FAILS
    mixed = constant.copy()
    mixed[2] = [1e-2, 1e-3, 1e-4, np.nan]
    assert verdicts(Evidence(runs=ev.runs, decay={"thesis": {"FSMC": mixed}}))["finite_time"].status == DEPENDS
    too_short = np.full((4, 4), np.nan)
    too_short[:, 0] = 0.02
    v = verdicts(Evidence(runs=ev.runs, decay={"thesis": {"FSMC": too_short}}))["finite_time"]
    assert v.status == DEPENDS and v.explanation.startswith("no data")


def test_sensitivity_cases_enter_the_chattering_verdict():
    ev = good_evidence()
    sens = {"thesis": {"FSMC": [(1e-4, metrics(hf_power_fraction=1e-4)), (1e-3, metrics(hf_power_fraction=0.2))],
                       "SMC-exp": []}}
    v = verdicts(Evidence(runs=ev.runs, sensitivity=sens, decay=ev.decay))["chattering_removed"]
    assert v.status == DEPENDS
    assert "control_dt=0.001" in v.explanation.split("Not for:")[1]
