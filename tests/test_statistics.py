"""Sweep statistics against hand-computed values and distribution-free results."""

from __future__ import annotations

import math

import numpy as np
import pytest

pd = pytest.importorskip("pandas")

from scara_control.analysis import statistics as S  # noqa: E402
from scara_control.model.params import JOINT_NAMES  # noqa: E402


def runs_table(values: dict[str, np.ndarray], params: dict[str, np.ndarray] | None = None, metric: str = "max_abs_e"):
    """A sweep's runs table: one row per (controller, sample); the metric equal on every joint."""
    rows = []
    n = len(next(iter(values.values())))
    for c, v in values.items():
        for i in range(n):
            row = {"sample": i, "controller": c, "status": "ok"}
            row.update({k: float(p[i]) for k, p in (params or {}).items()})
            row.update({f"{metric}.{jn}": float(v[i]) for jn in JOINT_NAMES})
            rows.append(row)
    return pd.DataFrame(rows)


def test_bootstrap_ci_of_the_median_matches_the_binomial_interval():
    # Distribution-free 95 % CI of the median of n = 100 values: the order statistics of rank
    # n/2 -/+ 1.96 sqrt(n)/2 = 50 -/+ 9.8 (normal approximation of Binomial(100, 1/2)), i.e. the
    # 40th and 61st smallest; the bootstrap interval must be close (within 3 ranks).
    x = np.random.default_rng(3).permutation(np.arange(100.0))
    med, lo, hi = S.bootstrap_median(x, seed=1)
    assert med == 49.5
    assert abs(lo - 39.0) <= 3 and abs(hi - 60.0) <= 3
    assert S.bootstrap_median(np.array([2.0, 2.0, 2.0])) == (2.0, 2.0, 2.0)
    assert all(math.isnan(v) for v in S.bootstrap_median(np.array([np.nan])))


def test_paired_test_p_value_and_verdicts():
    # 10 paired differences all of one sign: the exact two-sided Wilcoxon p is 2 / 2^10 = 0.001953
    base = np.linspace(1.0, 2.0, 10)
    t = runs_table({"FSMC": base + 0.5, "SMC": base})
    rows = [r for r in S.paired(t, ("FSMC", "SMC"), ("max_abs_e",)) if r["joint"] == "q1"]
    assert rows[0]["p"] == pytest.approx(2 / 2 ** 10, rel=1e-9)
    assert rows[0]["verdict"] == S.WORSE and rows[0]["median_diff"] == pytest.approx(0.5)
    t2 = runs_table({"FSMC": base - 0.5, "SMC": base})
    assert {r["verdict"] for r in S.paired(t2, ("FSMC", "SMC"), ("max_abs_e",))} == {S.BETTER}
    # differences of both signs, symmetric: no detectable difference
    d = np.array([0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.4, -0.4])
    t3 = runs_table({"FSMC": 1.0 + d, "SMC": np.ones(8)})
    assert {r["verdict"] for r in S.paired(t3, ("FSMC", "SMC"), ("max_abs_e",))} == {S.NO_DIFFERENCE}


def test_paired_uses_only_samples_where_both_completed():
    t = runs_table({"A": np.arange(8.0), "B": np.arange(8.0) + 1})
    t.loc[(t["controller"] == "A") & (t["sample"] == 3), "status"] = "diverged"
    assert {r["n"] for r in S.paired(t, ("A", "B"), ("max_abs_e",))} == {7}


def test_benjamini_hochberg_correction_by_hand():
    from scipy.stats import false_discovery_control

    # p = 0.01, 0.04, 0.03 -> sorted 0.01, 0.03, 0.04 -> x m/rank: 0.03, 0.045, 0.04 -> monotone: 0.03, 0.04, 0.04
    np.testing.assert_allclose(false_discovery_control([0.01, 0.04, 0.03], method="bh"), [0.03, 0.04, 0.04])


def test_spearman_sensitivity_and_critical_rho():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    y = np.array([5.0, 6.0, 7.0, 9.0, 8.0, 10.0])
    t = runs_table({"A": y}, {"robot.payload": x})
    (r,) = [r for r in S.sensitivity(t, ("robot.payload",), ("A",), ("max_abs_e",)) if r["joint"] == "q1"]
    # by hand: ranks of y are 1, 2, 3, 5, 4, 6; d = 0, 0, 0, 1, -1, 0; rho = 1 - 6 * 2 / (6 * 35) = 0.942857
    assert r["rho"] == pytest.approx(1 - 6 * 2 / (6 * 35))
    assert S.critical_rho(50) == pytest.approx(0.2787, abs=5e-4)  # tables of the critical Pearson r, n = 50


def test_warnings_for_small_n_and_confounded_parameters():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 2, 12)
    b = a + rng.normal(0, 0.05, 12)  # drawn "independently", but correlated: confounded
    t = runs_table({"FSMC": rng.uniform(1, 2, 12), "SMC": rng.uniform(1, 2, 12)}, {"p.a": a, "p.b": b})
    st = S.sweep_statistics(t, ("FSMC", "SMC"), ("max_abs_e",), ("p.a", "p.b"))
    assert any("confounded" in w and "p.a" in w and "p.b" in w for w in st.warnings)
    few = runs_table({"FSMC": np.array([1.0, 2.0, 3.0, 4.0]), "SMC": np.array([2.0, 3.0, 4.0, 5.0])})
    st2 = S.sweep_statistics(few, ("FSMC", "SMC"), ("max_abs_e",), ())
    assert any("cannot reach p < 0.05" in w for w in st2.warnings)
    assert any("Fewer than 10 completed runs" in w for w in st2.warnings)


def test_conclusions_say_where_the_sweep_contradicts_the_thesis():
    base = np.linspace(1e-5, 2e-5, 20)
    t = runs_table({"SMC": base, "SMC-exp": base * 3, "FSMC": base * 30})  # sign-SMC best: against the thesis
    st = S.sweep_statistics(t, ("SMC", "SMC-exp", "FSMC"), ("max_abs_e",), ())
    assert "contradicts the thesis's ranking" in st.conclusions
    assert "SMC beats FSMC on max_abs_e (q1" in st.conclusions
    ok = runs_table({"SMC": base * 30, "SMC-exp": base * 3, "FSMC": base})
    assert "agrees with the thesis's ranking" in S.sweep_statistics(ok, ("SMC", "SMC-exp", "FSMC"), ("max_abs_e",),
                                                                     ()).conclusions


def test_parameter_units():
    assert S.parameter_unit("robot.payload") == "kg"
    assert S.parameter_unit("controllers[*].model_error.m2") == "- (relative)"
    assert S.parameter_unit("simulation.control_dt") == "s"
    assert S.parameter_unit("perturbations.disturbance.amplitude").startswith("N m")
    # with a scale the swept value is a level (the config gets level x scale), whatever the key
    assert S.parameter_unit("perturbations.disturbance.amplitude", scaled=True) == "- (level)"
