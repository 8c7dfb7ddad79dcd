"""Statistics of a sweep: medians with confidence intervals, paired comparisons, sensitivities,
warnings for small samples, and a computed paragraph of conclusions.

Input: the sweep's table of runs (a :class:`pandas.DataFrame`, one row per run: ``sample``,
``controller``, ``status``, the swept parameters by key, and ``<metric>.<joint>`` columns). Every
metric here is "lower is better" (errors, effort, chattering).

* :func:`medians` - per controller, metric and joint: the median over the completed runs and its
  bootstrap 95 % confidence interval (:func:`scipy.stats.bootstrap`, BCa, seeded);
* :func:`paired` - every pair of controllers on the *same* samples (common random numbers):
  Wilcoxon signed-rank test (:func:`scipy.stats.wilcoxon`) of the differences, p-values corrected
  for the number of comparisons (Benjamini-Hochberg, :func:`scipy.stats.false_discovery_control`),
  and the verdict "significantly better", "significantly worse" or "no detectable difference"
  at :data:`ALPHA`;
* :func:`sensitivity` - Spearman's rank correlation (:func:`scipy.stats.spearmanr`) of each
  metric with each numeric parameter, per controller; and of the parameters with each other, which
  shows confounding (parameters that happened to be drawn correlated cannot be told apart);
* :func:`warnings_for` - where n is too small for what is claimed;
* :func:`conclusions` - a paragraph computed from the above, saying where the sweep contradicts
  the thesis's ranking (:data:`THESIS_RANKING`).

:func:`sweep_statistics` runs them all; :meth:`SweepStatistics.add_to_report` writes the section of
the sweep report and :meth:`SweepStatistics.write_csv` the tables.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.metrics import metric_unit
from scara_control.model.params import JOINT_NAMES

__all__ = ["ALPHA", "THESIS_RANKING", "MIN_N", "medians", "paired", "sensitivity", "parameter_correlations",
           "warnings_for", "conclusions", "sweep_statistics", "SweepStatistics", "parameter_unit",
           "critical_rho", "BETTER", "WORSE", "NO_DIFFERENCE"]

ALPHA = 0.05
"""Significance level of the corrected paired tests and of the correlations."""
BETTER, WORSE, NO_DIFFERENCE = "significantly better", "significantly worse", "no detectable difference"
THESIS_RANKING = ("FSMC", "SMC-exp", "SMC")
"""The thesis's ranking, best first: FSMC's errors and effort lowest (ch. 5, ch. 6)."""
CONFOUNDING_RHO = 0.3
"""Sampled parameters correlated this much (or significantly, after correction) are flagged as confounded."""
MIN_N = 10
"""Below this many completed runs a confidence interval or a correlation is flagged as unreliable."""

_UNITS = {"payload": "kg", "payload_inertia": "kg m^2", "g": "m/s^2", "dt": "s", "control_dt": "s", "t_final": "s",
          "t0": "s", "frequency": "Hz", "v_s": "rad/s", "delay": "samples", "alpha": "-",
          **{f"m{i}": "kg" for i in range(1, 5)}, **{f"I{i}": "kg m^2" for i in range(1, 5)},
          **{k: "m" for k in ("a1", "a2", "r1", "r2")}}


def parameter_unit(key: str, *, scaled: bool = False) -> str:
    """The unit of a swept config key, from its last segment (``robot.payload`` -> ``kg``;
    ``controllers[*].model_error.m2`` -> ``-``, a relative error; unknown -> ``-``). A scaled
    parameter (``scale`` in its ``[[sweep.parameters]]``: the config gets ``value x scale``) is a
    dimensionless level whatever the key: ``- (level)``."""
    if scaled:
        return "- (level)"
    if "model_error" in key:
        return "- (relative)"
    last = key.split(".")[-1].split("[")[0]
    if last == "amplitude":
        return "N m (N on d3)"
    return _UNITS.get(last, "-")


def _ok(runs: Any, controller: str) -> Any:
    return runs[(runs["controller"] == controller) & (runs["status"] == "ok")]


# ============================================================================ medians
def bootstrap_median(x: np.ndarray, *, confidence: float = 0.95, n_resamples: int = 2000,
                     seed: int = 0) -> tuple[float, float, float]:
    """``(median, low, high)``: the median of the finite values and its bootstrap confidence
    interval (BCa; percentile when BCa is degenerate, e.g. all values equal). NaN for no data; the
    interval is NaN with fewer than 3 values."""
    from scipy.stats import bootstrap

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    med = float(np.median(x))
    if x.size < 3 or np.all(x == x[0]):
        return (med, med, med) if x.size >= 3 else (med, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    for method in ("BCa", "percentile"):
        with np.errstate(all="ignore"):
            try:
                res = bootstrap((x,), np.median, confidence_level=confidence, n_resamples=n_resamples,
                                method=method, random_state=rng, vectorized=True)
            except Exception:  # noqa: BLE001 - scipy raises several kinds for degenerate samples
                continue
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            return med, lo, hi
    return med, math.nan, math.nan


def medians(runs: Any, controllers: Sequence[str], metrics: Sequence[str], *, seed: int = 0) -> list[dict]:
    """Rows ``{controller, metric, joint, unit, n, median, ci_low, ci_high}``."""
    rows = []
    for c in controllers:
        ok = _ok(runs, c)
        for m in metrics:
            for j, jn in enumerate(JOINT_NAMES):
                x = ok[f"{m}.{jn}"].to_numpy(float)
                med, lo, hi = bootstrap_median(x, seed=seed)
                rows.append({"controller": c, "metric": m, "joint": jn, "unit": metric_unit(m, j),
                             "n": int(np.isfinite(x).sum()), "median": med, "ci_low": lo, "ci_high": hi})
    return rows


# ============================================================================ paired tests
def paired(runs: Any, controllers: Sequence[str], metrics: Sequence[str], *, alpha: float = ALPHA) -> list[dict]:
    """Every pair (a, b) of controllers, metric and joint, on the samples where both completed:
    rows ``{a, b, metric, joint, n, median_diff, p, p_adj, verdict}`` where ``median_diff`` is the
    median of ``a - b`` and the verdict says whether ``a`` is significantly better (lower) or worse
    than ``b`` after the Benjamini-Hochberg correction over all rows."""
    from scipy.stats import wilcoxon

    by = {c: _ok(runs, c).set_index("sample") for c in controllers}
    rows = []
    for i, a in enumerate(controllers):
        for b in controllers[i + 1:]:
            common = by[a].index.intersection(by[b].index)
            for m in metrics:
                for jn in JOINT_NAMES:
                    col = f"{m}.{jn}"
                    xa = by[a].loc[common, col].to_numpy(float)
                    xb = by[b].loc[common, col].to_numpy(float)
                    keep = np.isfinite(xa) & np.isfinite(xb)
                    d = xa[keep] - xb[keep]
                    p = math.nan
                    if d.size and np.any(d != 0):
                        with np.errstate(all="ignore"):
                            p = float(wilcoxon(d, zero_method="zsplit").pvalue)
                    rows.append({"a": a, "b": b, "metric": m, "joint": jn, "n": int(d.size),
                                 "median_diff": float(np.median(d)) if d.size else math.nan, "p": p})
    _bh(rows)
    for r in rows:
        pa = r["p_adj"]
        if math.isfinite(pa) and pa < alpha:
            r["verdict"] = BETTER if r["median_diff"] < 0 else WORSE
        else:
            r["verdict"] = NO_DIFFERENCE
    return rows


# ============================================================================ sensitivity
def critical_rho(n: int, alpha: float = ALPHA) -> float:
    """The smallest |Spearman rho| significant at ``alpha`` (two-sided) with ``n`` samples (the
    t approximation ``rho = t / sqrt(n - 2 + t^2)``, ``t`` the ``1 - alpha/2`` quantile of t(n-2))."""
    from scipy.stats import t as t_dist

    if n < 4:
        return math.nan
    t = float(t_dist.ppf(1 - alpha / 2, n - 2))
    return t / math.sqrt(n - 2 + t * t)


def sensitivity(runs: Any, parameters: Sequence[str], controllers: Sequence[str], metrics: Sequence[str]
                ) -> list[dict]:
    """Rows ``{parameter, controller, metric, joint, n, rho, p, p_adj}``: Spearman's rank
    correlation of the metric with the parameter over the completed runs of the controller
    (``p_adj``: Benjamini-Hochberg over all rows)."""
    from scipy.stats import spearmanr

    rows = []
    for c in controllers:
        ok = _ok(runs, c)
        for key in parameters:
            x = ok[key].to_numpy(float)
            for m in metrics:
                for jn in JOINT_NAMES:
                    y = ok[f"{m}.{jn}"].to_numpy(float)
                    keep = np.isfinite(x) & np.isfinite(y)
                    rho = p = math.nan
                    if keep.sum() >= 4 and np.ptp(x[keep]) > 0 and np.ptp(y[keep]) > 0:
                        res = spearmanr(x[keep], y[keep])
                        rho, p = float(res.statistic), float(res.pvalue)
                    rows.append({"parameter": key, "controller": c, "metric": m, "joint": jn,
                                 "n": int(keep.sum()), "rho": rho, "p": p})
    _bh(rows)
    return rows


def parameter_correlations(runs: Any, parameters: Sequence[str]) -> list[dict]:
    """Spearman's rho between every pair of swept parameters over the samples: in a Monte Carlo
    sweep they are independent by design, so a significant rho is chance, and the two parameters'
    effects are confounded at this n. ``p_adj`` is corrected over the pairs (Benjamini-Hochberg)."""
    from scipy.stats import spearmanr

    samples = runs.drop_duplicates("sample")
    rows = []
    for i, a in enumerate(parameters):
        for b in parameters[i + 1:]:
            x, y = samples[a].to_numpy(float), samples[b].to_numpy(float)
            keep = np.isfinite(x) & np.isfinite(y)
            rho = p = math.nan
            if keep.sum() >= 4 and np.ptp(x[keep]) > 0 and np.ptp(y[keep]) > 0:
                res = spearmanr(x[keep], y[keep])
                rho, p = float(res.statistic), float(res.pvalue)
            rows.append({"a": a, "b": b, "n": int(keep.sum()), "rho": rho, "p": p})
    _bh(rows)
    return rows


def _bh(rows: list[dict]) -> None:
    """Add ``p_adj``: Benjamini-Hochberg over the rows' finite ``p``."""
    from scipy.stats import false_discovery_control

    ps = np.array([r["p"] for r in rows], dtype=float)
    adj = np.full(ps.shape, math.nan)
    ok = np.isfinite(ps)
    if ok.any():
        adj[ok] = false_discovery_control(ps[ok], method="bh")
    for r, pa in zip(rows, adj, strict=True):
        r["p_adj"] = float(pa)


# ============================================================================ words
def warnings_for(med: list[dict], pairs: list[dict], corr: list[dict], n_samples: int) -> list[str]:
    """Where n is too small for what the tables claim."""
    out = []
    small = sorted({r["controller"] for r in med if r["n"] < MIN_N})
    if small:
        out.append(f"Fewer than {MIN_N} completed runs for {', '.join(small)}: the confidence intervals of their "
                   "medians are unreliable.")
    n_pairs = max((r["n"] for r in pairs), default=0)
    if pairs and n_pairs < 6:
        out.append(f"Only {n_pairs} paired samples: the Wilcoxon signed-rank test cannot reach p < 0.05 with fewer "
                   "than 6 (its smallest two-sided p is 2 / 2^n), so 'no detectable difference' says nothing.")
    n_tests = sum(math.isfinite(r["p"]) for r in pairs)
    if n_tests > 1:
        out.append(f"{n_tests} paired tests: p-values are corrected for their number (Benjamini-Hochberg); "
                   "uncorrected, about one in twenty would come out 'significant' by chance.")
    rc = critical_rho(n_samples)
    if math.isfinite(rc):
        out.append(f"With n = {n_samples} samples a rank correlation below |rho| = {rc:.2f} is not distinguishable "
                   "from zero at 5 %: weaker sensitivities are not shown to exist.")
    for r in corr:
        strong = math.isfinite(r["rho"]) and abs(r["rho"]) >= CONFOUNDING_RHO
        if (math.isfinite(r["p_adj"]) and r["p_adj"] < ALPHA) or strong:
            out.append(f"The sampled {r['a']} and {r['b']} are correlated by chance (rho = {r['rho']:.2f}, corrected "
                       f"p = {r['p_adj']:.2g}, n = {r['n']}): their effects are confounded; a trend against one may be "
                       "the other's. More samples (or a space-filling design) separate them.")
    return out


def conclusions(med: list[dict], pairs: list[dict], sens: list[dict], *, ranking: Sequence[str] = THESIS_RANKING,
                n_samples: int) -> str:
    """A paragraph computed from the tables: the ranking per metric, where it contradicts the
    thesis's (a controller ranked better by the thesis is significantly worse here), and the
    strongest sensitivities."""
    rank = {c: i for i, c in enumerate(ranking)}
    contradict, agree, unclear = [], [], 0
    for r in pairs:
        a, b = r["a"], r["b"]
        if a not in rank or b not in rank:
            continue
        thesis_says_a_better = rank[a] < rank[b]
        if r["verdict"] == NO_DIFFERENCE:
            unclear += 1
            continue
        a_better = r["verdict"] == BETTER
        (agree if a_better == thesis_says_a_better else contradict).append(r)
    m_of = {(r["controller"], r["metric"], r["joint"]): r for r in med}
    parts = []
    if contradict:
        groups: dict[tuple[str, str, str], list[str]] = {}
        for r in contradict:
            worse, better = (r["a"], r["b"]) if r["verdict"] == WORSE else (r["b"], r["a"])
            mw, mb = m_of.get((worse, r["metric"], r["joint"])), m_of.get((better, r["metric"], r["joint"]))
            detail = r["joint"]
            if mw and mb:
                detail += (f" {mb['median']:.3g} [{mb['ci_low']:.3g}, {mb['ci_high']:.3g}] vs {mw['median']:.3g} "
                           f"[{mw['ci_low']:.3g}, {mw['ci_high']:.3g}] {mw['unit']}")
            groups.setdefault((better, worse, r["metric"]), []).append(detail)
        # the thesis's proposed controller first, then in the order of the metrics
        metric_order = {m: i for i, m in enumerate(dict.fromkeys(r["metric"] for r in med))}
        order = sorted(groups, key=lambda g: (ranking[0] not in g[:2], metric_order.get(g[2], 0)))
        items = [f"{b} beats {w} on {m} ({'; '.join(groups[(b, w, m)])})" for b, w, m in order[:6]]
        more = f"; and {len(order) - 6} more (controller pair, metric)" if len(order) > 6 else ""
        parts.append(f"The sweep contradicts the thesis's ranking ({' < '.join(ranking)}, lower is better) in "
                     f"{len(contradict)} of {len(contradict) + len(agree) + unclear} paired comparisons (medians "
                     "[95 % CI]): " + "; ".join(items) + more + ".")
    elif agree:
        parts.append(f"Where the paired tests detect a difference ({len(agree)} of {len(agree) + unclear}), it agrees "
                     f"with the thesis's ranking ({' < '.join(ranking)}).")
    else:
        parts.append("The paired tests detect no difference between the controllers at this n.")
    if agree and contradict:
        parts.append(f"It agrees in {len(agree)}; {unclear} show no detectable difference.")
    strong = sorted((r for r in sens if math.isfinite(r["rho"]) and math.isfinite(r["p_adj"]) and r["p_adj"] < ALPHA),
                    key=lambda r: -abs(r["rho"]))
    if strong:
        top = "; ".join(f"{r['metric']} {r['joint']} of {r['controller']} with {r['parameter']} (rho = {r['rho']:+.2f})"
                        for r in strong[:5])
        parts.append(f"The strongest significant sensitivities (Spearman, n = {n_samples}, corrected): {top}.")
    else:
        parts.append(f"No metric correlates significantly with a swept parameter at n = {n_samples}.")
    return " ".join(parts)


# ============================================================================ all of it
@dataclass
class SweepStatistics:
    medians: list[dict]
    pairs: list[dict]
    sensitivity: list[dict]
    parameter_correlations: list[dict]
    warnings: list[str]
    conclusions: str
    n_samples: int
    extra: dict[str, Any] = field(default_factory=dict)

    def write_csv(self, out: Path) -> list[Path]:
        """medians.csv, paired.csv, sensitivity.csv (Spearman) in ``out``."""
        import pandas as pd

        paths = []
        for name, rows in (("medians", self.medians), ("paired", self.pairs), ("spearman", self.sensitivity)):
            path = out / f"{name}.csv"
            pd.DataFrame(rows).to_csv(path, index=False, float_format="%.6g")
            paths.append(path)
        return paths

    def add_to_report(self, rep: Any) -> None:
        """The statistics section of the sweep report: conclusions, warnings, tables."""
        rep.heading("Conclusions", anchor="conclusions")
        rep.paragraph(self.conclusions)
        if self.warnings:
            rep.raw('<div class="note"><b>Warnings on sample size.</b><ul>' + "".join(
                f"<li>{_esc(w)}</li>" for w in self.warnings) + "</ul></div>")
        rep.heading("Medians with bootstrap 95 % confidence intervals", anchor="medians")
        metrics = list(dict.fromkeys(r["metric"] for r in self.medians))
        controllers = list(dict.fromkeys(r["controller"] for r in self.medians))
        by = {(r["controller"], r["metric"], r["joint"]): r for r in self.medians}
        for m in metrics:
            rows = []
            for c in controllers:
                cells = []
                for jn in JOINT_NAMES:
                    r = by[(c, m, jn)]
                    cells.append(f"{r['median']:.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}] {r['unit']}")
                rows.append([c, by[(c, m, JOINT_NAMES[0])]["n"], *cells])
            rep.table(["controller", "n", *JOINT_NAMES], rows, caption=f"{m}: median [95 % CI] over completed runs",
                      classes=[["", "num", "num", "num", "num", "num"]] * len(rows))
        rep.heading("Paired comparisons on the same samples", anchor="paired")
        rows = []
        for r in self.pairs:
            rows.append([f"{r['a']} vs {r['b']}", r["metric"], r["joint"], r["n"], r["median_diff"], r["p"],
                         r["p_adj"], f"{r['a']} {r['verdict']}" if r["verdict"] != NO_DIFFERENCE else r["verdict"]])
        rep.table(["pair", "metric", "joint", "n", "median of a - b", "p (Wilcoxon)", "p (BH-corrected)", "verdict"],
                  rows, caption="Wilcoxon signed-rank test of the paired differences; lower is better.")
        rep.heading("Sensitivity to the swept parameters", anchor="spearman")
        rows = [[r["parameter"], r["controller"], r["metric"], r["joint"], r["n"], r["rho"], r["p"], r["p_adj"]]
                for r in self.sensitivity]
        rep.table(["parameter", "controller", "metric", "joint", "n", "Spearman rho", "p", "p (BH-corrected)"], rows,
                  digits=2)
        if self.parameter_correlations:
            rows = [[r["a"], r["b"], r["n"], r["rho"], r["p"], r["p_adj"]] for r in self.parameter_correlations]
            rep.table(["parameter", "parameter", "n", "rho", "p", "p (BH-corrected)"], rows, digits=2,
                      caption="Rank correlation of the swept parameters with each other over the samples "
                              "(independent by design; a significant rho is chance, and confounds their effects).")


def _esc(text: str) -> str:
    import html

    return html.escape(text)


def sweep_statistics(runs: Any, controllers: Sequence[str], metrics: Sequence[str], parameters: Sequence[str], *,
                     seed: int = 0, ranking: Sequence[str] = THESIS_RANKING) -> SweepStatistics:
    """All the statistics of a sweep's runs (module docstring); ``parameters`` are the numeric
    swept keys."""
    n_samples = int(runs["sample"].nunique()) if len(runs) else 0
    med = medians(runs, controllers, metrics, seed=seed)
    pairs = paired(runs, controllers, metrics)
    sens = sensitivity(runs, parameters, controllers, metrics)
    corr = parameter_correlations(runs, parameters)
    warns = warnings_for(med, pairs, corr, n_samples)
    text = conclusions(med, pairs, sens, ranking=ranking, n_samples=n_samples)
    return SweepStatistics(med, pairs, sens, corr, warns, text, n_samples)
