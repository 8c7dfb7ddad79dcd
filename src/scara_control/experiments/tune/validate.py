"""After the trials: the trial table, the Pareto set, the best trial, and the honest validation on
the held-out samples with bootstrap confidence intervals.

* :func:`trial_table`: every trial of the study (any state) as a :class:`pandas.DataFrame`.
* :func:`pareto_mask`: the non-dominated rows of a table of objective values.
* :func:`select_best`: with ``r_k`` the ratio of objective k to the baseline's training value
  (``f_k / f_k(baseline)`` minimised, ``f_k(baseline) / f_k`` maximised; < 1 is better), among
  the feasible Pareto trials that are at least as good as the baseline on every objective
  (all ``r_k <= 1``) the one with the largest overall improvement (smallest ``sum_k log r_k``);
  if there is none, the one whose worst ratio is smallest (the baseline itself when it is on the
  front). With one objective, the best value.
* :func:`holdout_validation`: the baseline, the best trial and up to ``validate_pareto`` other
  Pareto trials (spread along the front) re-run on the held-out samples in one batch. Per
  candidate and objective: the value, its 95 % bootstrap confidence interval over the samples
  (:func:`scipy.stats.bootstrap`, BCa; percentile for a worst-case objective, whose BCa is
  degenerate), and the paired difference to the baseline on the same samples with its interval.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.experiments.tune import storage as ST
from scara_control.experiments.tune.objective import Scorer

__all__ = ["BOOTSTRAP_RESAMPLES", "Validation", "bootstrap_interval", "holdout_validation", "pareto_mask",
           "select_best", "trial_table"]

BOOTSTRAP_RESAMPLES = 4000
CONFIDENCE = 0.95


def trial_table(tuning: Any, study: Any) -> Any:
    """Every trial: number, state, feasibility and reason, objective values (``value.<name>``),
    parameters (``param.<name>``), per-sample objective values (``samples.<name>``, lists),
    constraint values, owner, retries, times."""
    import pandas as pd

    from scara_control.experiments.tune.study import (
        BASELINE_TRIAL_ATTR,
        INTERRUPTED_ATTR,
        RESULT_ATTR,
        RETRY_ATTR,
        SURPLUS_ATTR,
    )

    spec = tuning.spec
    trials = study.get_trials(deepcopy=False)
    retried = {t.user_attrs[RETRY_ATTR]: t.number for t in trials if RETRY_ATTR in t.user_attrs}
    rows = []
    for t in trials:
        res = t.user_attrs.get(RESULT_ATTR) or {}
        state = t.state.name
        reason = res.get("reason", "")
        if state == "FAIL":
            if SURPLUS_ATTR in t.user_attrs:
                reason = f"surplus: {t.user_attrs[SURPLUS_ATTR]}"
            elif INTERRUPTED_ATTR in t.user_attrs:
                reason = f"interrupted: {t.user_attrs[INTERRUPTED_ATTR]}"
            else:
                reason = "left running by a process that stopped"
            if t.number in retried:
                reason += f"; run again as trial {retried[t.number]}"
        who = t.user_attrs.get(ST.OWNER_ATTR) or {}
        row: dict[str, Any] = {
            "number": t.number, "state": state,
            "feasible": bool(res.get("feasible", False)) if state == "COMPLETE" else False,
            "reason": reason,
            "baseline_gains": bool(t.user_attrs.get(BASELINE_TRIAL_ATTR, False)),
            "retry_of": int(t.user_attrs[RETRY_ATTR]) if RETRY_ATTR in t.user_attrs else -1,
            "worker": f"{who.get('host', '?')}:{who.get('pid', '?')}" if who else "",
            "datetime_start": t.datetime_start, "datetime_complete": t.datetime_complete,
            "duration_s": (t.duration.total_seconds() if t.duration is not None else math.nan),
            "eval_s": float(res.get("wall_s", math.nan)),
        }
        for k, o in enumerate(spec.objectives):
            row[f"value.{o.name}"] = float(t.values[k]) if t.values is not None else math.nan
        for name in spec.param_names:
            row[f"param.{name}"] = float(t.params[name]) if name in t.params else math.nan
        cons = res.get("constraints") or []
        row["constraints"] = [float(c) for c in cons]
        for k, o in enumerate(spec.objectives):
            per = res.get("per_sample") or []
            row[f"samples.{o.name}"] = [float(v) for v in per[k]] if k < len(per) else []
        rows.append(row)
    return pd.DataFrame(rows)


def pareto_mask(values: np.ndarray, directions: Sequence[str]) -> np.ndarray:
    """Boolean mask of the non-dominated rows of ``values`` (n, k) (ties: both kept)."""
    v = np.asarray(values, dtype=float) * np.array([1.0 if d == "minimize" else -1.0 for d in directions])
    n = v.shape[0]
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        dominated = np.all(v <= v[i], axis=1) & np.any(v < v[i], axis=1)
        keep[i] = not dominated.any()
    return keep


def select_best(values: np.ndarray, baseline: Sequence[float], directions: Sequence[str]) -> int:
    """Index (into ``values``, the feasible Pareto rows) of the best trial (module docstring)."""
    v = np.asarray(values, dtype=float)
    b = np.asarray(baseline, dtype=float)
    minimize = np.array([d == "minimize" for d in directions])
    if v.shape[1] == 1:
        return int(np.argmin(v[:, 0]) if minimize[0] else np.argmax(v[:, 0]))
    if np.all(np.isfinite(b)) and np.all(b > 0) and np.all(v > 0):
        ratio = np.where(minimize, v / b, b / v)  # < 1: better than the baseline
    else:  # no usable baseline: the objectives scaled to [0, 1] over the front
        lo, hi = v.min(axis=0), v.max(axis=0)
        span = np.where(hi > lo, hi - lo, 1.0)
        ratio = 1e-12 + np.where(minimize, (v - lo) / span, (hi - v) / span)
    no_worse = np.all(ratio <= 1.0, axis=1)
    if no_worse.any():  # the largest overall improvement among the trials at least as good everywhere
        score = np.where(no_worse, np.log(ratio).sum(axis=1), np.inf)
        return int(np.argmin(score))
    worst = ratio.max(axis=1)
    return int(np.lexsort((ratio.sum(axis=1), worst))[0])


def bootstrap_interval(objective: Any, values: np.ndarray, reference: np.ndarray | None = None, *,
                       seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the objective over the samples ``values`` or, with
    ``reference`` (the same samples, another controller), of the paired difference
    ``f(values) - f(reference)``."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    data: tuple[np.ndarray, ...] = (x,) if reference is None else (x, np.asarray(reference, dtype=float))
    if reference is None:
        point = float(objective.aggregate(x))

        def stat(a: np.ndarray, axis: int = -1) -> Any:
            return objective.aggregate(a, axis=axis)
    else:
        point = float(objective.aggregate(x) - objective.aggregate(data[1]))

        def stat(a: np.ndarray, b: np.ndarray, axis: int = -1) -> Any:
            return objective.aggregate(a, axis=axis) - objective.aggregate(b, axis=axis)
    spread = np.ptp(x) if reference is None else np.ptp(x - data[1])
    if x.size < 2 or not np.all(np.isfinite(np.concatenate(data))) or spread == 0:
        return point, point
    method = "percentile" if objective.over_samples == "worst" else "BCa"
    for how in (method, "percentile"):
        with warnings.catch_warnings():  # BCa can fail on near-degenerate data: then the percentile interval
            warnings.simplefilter("ignore")
            res = bootstrap(data, stat, n_resamples=BOOTSTRAP_RESAMPLES, vectorized=True, paired=reference is not None,
                            confidence_level=CONFIDENCE, method=how, rng=np.random.default_rng(seed))
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            break
    return lo, hi


@dataclass(frozen=True)
class Validation:
    """The held-out comparison.

    ``table`` (a :class:`pandas.DataFrame`): one row per candidate and objective with columns
    candidate, trial (-1 for the baseline), objective, unit, training (the value on the training
    set), value, ci_low, ci_high (the held-out value and its interval), diff, diff_low, diff_high
    (candidate minus baseline, paired), feasible, reason. ``verdicts``: per objective, the best
    trial against the baseline in words.
    """

    table: Any
    verdicts: tuple[dict[str, Any], ...]
    n_samples: int
    seed: int | None


def _verdict(objective: Any, diff: float, lo: float, hi: float) -> str:
    better_sign = -1.0 if objective.direction == "minimize" else 1.0
    d, a, b = better_sign * diff, better_sign * lo, better_sign * hi
    lo_b, hi_b = min(a, b), max(a, b)
    if lo_b > 0:
        return "better (the 95 % interval of the difference excludes 0)"
    if hi_b < 0:
        return "worse (the 95 % interval of the difference excludes 0)"
    if d >= 0:
        return "as good or better (the difference is within its 95 % interval of 0)"
    return "slightly worse, not significantly (the 95 % interval of the difference includes 0)"


def holdout_validation(tuning: Any, scorer: Scorer, candidates: Sequence[tuple[str, int, dict[str, Any]]],
                       training: dict[str, Sequence[float]], *, n_threads: int | None = None) -> Validation | None:
    """Re-run ``candidates`` (label, trial number or -1, config changes of the gains; the baseline
    first) on the held-out samples; None without an uncertainty set."""
    import pandas as pd

    holdout = tuning.holdout_set()
    if holdout is None:
        return None
    evals = holdout.evaluate([ov for _, _, ov in candidates], n_threads=n_threads)
    scores = [scorer.score(e) for e in evals]
    base = scores[0]
    rows = []
    seed = int(holdout.seed or 0)
    for (label, number, _), ev, sc in zip(candidates, evals, scores, strict=True):
        for k, o in enumerate(tuning.spec.objectives):
            row = {"candidate": label, "trial": number, "objective": o.name, "unit": o.unit(),
                   "training": float(training[label][k]), "feasible": sc.feasible, "reason": sc.reason}
            x = sc.per_sample[k]
            if not ev.error and ev.ok.all() and np.all(np.isfinite(x)):
                row["value"] = float(o.aggregate(x))
                row["ci_low"], row["ci_high"] = bootstrap_interval(o, x, seed=seed + k)
                y = base.per_sample[k]
                if number != -1 and y.size == x.size and np.all(np.isfinite(y)):
                    row["diff"] = float(o.aggregate(x) - o.aggregate(y))
                    row["diff_low"], row["diff_high"] = bootstrap_interval(o, x, y, seed=seed + 100 + k)
            rows.append(row)
    table = pd.DataFrame(rows, columns=["candidate", "trial", "objective", "unit", "training", "value", "ci_low",
                                        "ci_high", "diff", "diff_low", "diff_high", "feasible", "reason"])
    verdicts = []
    best_label = candidates[1][0] if len(candidates) > 1 else None
    for o in tuning.spec.objectives:
        if best_label is None:
            break
        r = table[(table["candidate"] == best_label) & (table["objective"] == o.name)].iloc[0]
        b = table[(table["candidate"] == candidates[0][0]) & (table["objective"] == o.name)].iloc[0]
        if not np.isfinite(r["diff"]):
            verdicts.append({"objective": o.name, "verdict": "not comparable (a run diverged)", "at_least_as_good":
                             False})
            continue
        at_least = bool(r["value"] <= b["value"]) if o.direction == "minimize" else bool(r["value"] >= b["value"])
        verdicts.append({"objective": o.name, "baseline": float(b["value"]), "tuned": float(r["value"]),
                         "diff": float(r["diff"]), "diff_low": float(r["diff_low"]), "diff_high": float(r["diff_high"]),
                         "verdict": _verdict(o, r["diff"], r["diff_low"], r["diff_high"]),
                         "at_least_as_good": at_least})
    return Validation(table, tuple(verdicts), len(holdout), holdout.seed)
