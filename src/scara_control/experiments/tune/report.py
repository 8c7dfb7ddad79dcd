"""The outputs of a tuning run: tables, ``best.toml``, figures and the HTML report.

:func:`write_outputs` writes, into the output folder:

* ``trials.parquet``: every trial of the study (:func:`.validate.trial_table`);
* ``pareto.csv``: the feasible Pareto trials (training values, gains, and the held-out values
  with their 95 % bootstrap intervals of the trials that were re-run there);
* ``holdout.csv``: the held-out comparison (:func:`.validate.holdout_validation`);
* ``best.toml``: the experiment with the best trial's gains: a complete config, runnable by
  ``scara simulate best.toml``;
* ``tune.json``: the summary (best trial, its gains and values, the verdicts, timing);
* ``figures/history.<fmt>``, ``pareto.<fmt>`` (two or more objectives), ``importance.<fmt>``
  (Optuna's PED-ANOVA importance of each parameter per objective), ``holdout.<fmt>``;
* ``report.html``: all of it in one self-contained file
  (:class:`~scara_control.analysis.report.Report`).

Every sentence that says what was tuned, on what, against what, is generated from the objects.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from matplotlib.figure import Figure

from scara_control.analysis.plots import fixed_layout, save_figure
from scara_control.analysis.report import FigureRef, Report
from scara_control.experiments.config import apply_overrides, build_experiment, plain_data
from scara_control.experiments.tune.spec import tunable_gains
from scara_control.experiments.tune.study import FORMAT, scorer_of
from scara_control.experiments.tune.validate import (
    Validation,
    holdout_validation,
    pareto_mask,
    select_best,
    trial_table,
)

__all__ = ["Results", "best_config", "describe_problem", "print_summary", "write_outputs", "BEST_FILE"]

BEST_FILE = "best.toml"
_DPI = 90


@dataclass(frozen=True)
class Results:
    """What :func:`write_outputs` computed.

    ``trials``: :func:`.validate.trial_table`; ``pareto``: numbers of the feasible Pareto trials
    (sorted by the first objective); ``best``: the best trial's number (None if no trial was
    feasible); ``best_gains``: its config changes; ``baseline``: the baseline on the training set
    (``values``, ``feasible``, ``reason``, ``refs``); ``validation``: the held-out comparison (None
    without an uncertainty set); ``importance``: per objective, parameter -> importance.
    """

    trials: Any
    pareto: tuple[int, ...]
    best: int | None
    best_gains: dict[str, Any]
    baseline: dict[str, Any]
    validation: Validation | None
    importance: dict[str, dict[str, float]]


# ============================================================================ sentences
def _vec(v: Any) -> str:
    if isinstance(v, int | float):
        return f"{v:.4g}"
    return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"


def _is_numeric(v: Any) -> bool:
    return not isinstance(v, bool) and (isinstance(v, int | float) or (isinstance(v, tuple) and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in v)))


def _controller_sentence(ctrl: Any) -> str:
    model = getattr(ctrl, "model", None)
    parts = [f"{ctrl.name} ({type(ctrl).__name__})"]
    if model is not None:
        parts.append(f"with its own {model.name} model of the robot {model.robot.name!r} (m4 = {model.robot.m4:g} kg)")
    if hasattr(ctrl, "gravity"):
        parts.append(f"gravity compensation {'on' if ctrl.gravity else 'off'}")
    return ", ".join(parts)


def _perturbation_sentence(exp: Any) -> str:
    p = exp.perturbations
    if p is None or p.is_neutral:
        return "no perturbation"
    d = p.describe()
    parts = []
    for name in ("friction", "disturbance", "sensor", "actuator"):
        if name in d:
            fields = ", ".join(f"{k} = {_vec(v) if _is_numeric(v) else v}" for k, v in d[name].items())
            parts.append(f"{name} ({fields})")
    return "; ".join(parts)


def _gains_text(values: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {_vec(v)}" for k, v in values.items())


def tuned_values(tuning: Any, overrides: dict[str, Any]) -> dict[str, Any]:
    """The tuned gains of ``overrides`` by gain name (as in the controller)."""
    ctrl = tuning.nominal.with_overrides(overrides).controllers[0] if overrides else tuning.controller
    known = tunable_gains(ctrl)
    return {g.name: known[g.name][2] for g in tuning.spec.gains}


def baseline_label(tuning: Any) -> str:
    """What the baseline is, from the controller's table: a preset's gains, the class defaults, or
    gains given in the config."""
    table = tuning.nominal.raw["controllers"][0]
    known = tunable_gains(tuning.controller)
    given = [k for k in table if k in known] + (["fuzzy"] if "fuzzy" in table else [])
    preset = table.get("preset")
    if preset is not None:
        return f"the {preset!r} preset's gains" + (" with changes" if given else "")
    return "the configured gains" if given else f"the {table.get('type')} defaults"


def describe_problem(tuning: Any) -> list[str]:
    """Sentences saying what is tuned, on what, and how (generated from the objects)."""
    spec, exp = tuning.spec, tuning.nominal
    train = tuning.training_set()
    opts = exp.options
    ref = (exp.raw.get("reference") or {}).get("type", "thesis")
    out = [
        f"Tuned: {len(spec.param_names)} parameters of {_controller_sentence(tuning.controller)}: "
        + "; ".join(g.label() for g in spec.gains) + ".",
        f"Plant: {exp.plant.name} model of the robot {exp.robot.name!r} (m4 = {exp.robot.m4:g} kg with the payload, "
        f"nominal case), reference {ref!r}, t_final = {exp.t_final:g} s, dt = {opts.dt:g} s, control_dt = "
        f"{opts.sample_period:g} s, integrator {opts.integrator}; nominal perturbations: "
        f"{_perturbation_sentence(exp)}.",
        f"Baseline ({baseline_label(tuning)}, the controller as configured): {_gains_text(tuned_values(tuning, {}))}.",
    ]
    if spec.uncertainty is None:
        out.append("No uncertainty set: the gains are tuned on the nominal case alone, and there is no held-out set.")
    else:
        u = spec.uncertainty
        out.append(f"Uncertainty set: {'; '.join(train.labels)}. Training: {u.samples} samples (seed {u.seed}); "
                   f"held-out: {u.holdout_samples} samples (seed {u.holdout_seed}), never seen in tuning; both drawn "
                   f"by the sweep's {train.sampler!r} sampler.")
    out += [f"Objective {o.describe()}" for o in spec.objectives]
    if spec.constraints:
        out.append("Constraints: " + "; ".join(c.describe() for c in spec.constraints)
                   + "; and every run must complete (a diverged run makes the trial infeasible).")
    else:
        out.append("Constraint: every run must complete (a diverged run makes the trial infeasible).")
    opts_text = ", ".join(f"{k} = {v}" for k, v in spec.sampler_options.items())
    out.append(f"Sampler: Optuna {spec.sampler}{f' ({opts_text})' if opts_text else ''}, seed {spec.seed}, "
               f"{spec.trials} trials; each trial runs its gains on the {len(train)} training samples in one "
               "simulate_batch call.")
    return out


# ============================================================================ files
def best_config(tuning: Any, overrides: dict[str, Any], *, header: str = "") -> str:
    """A complete experiment config (TOML text) with the gains ``overrides``: the tuning config's
    experiment part, the controller renamed ``<name> (tuned)``; checked by building it."""
    name = tuning.controller.name
    raw = apply_overrides(tuning.base_raw, {**overrides, "name": f"{tuning.name}-best",
                                            "controllers[0].name": f"{name} (tuned)"})
    build_experiment(raw, source=BEST_FILE)
    lines = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return lines + tomli_w.dumps(raw)


def _spread(items: list[int], k: int) -> list[int]:
    if k <= 0 or not items:
        return []
    if len(items) <= k:
        return list(items)
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, k)).astype(int))
    return [items[i] for i in idx]


def _importance(tuning: Any, feasible: Any) -> dict[str, dict[str, float]]:
    """Optuna's PED-ANOVA importance of each parameter, per objective, over the feasible trials."""
    import optuna

    spec = tuning.spec
    out: dict[str, dict[str, float]] = {}
    if len(feasible) < 4:
        return out
    dists = {name: optuna.distributions.FloatDistribution(lo, hi, log=g.log)
             for g in spec.gains for name, lo, hi in g.bounds()}
    for o in spec.objectives:
        study = optuna.create_study(direction=o.direction)
        study.add_trials([optuna.trial.create_trial(params={p: float(r[f"param.{p}"]) for p in spec.param_names},
                                                    distributions=dists, value=float(r[f"value.{o.name}"]))
                          for _, r in feasible.iterrows()])
        try:
            imp = optuna.importance.get_param_importances(
                study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
        except (RuntimeError, ValueError):  # too few distinct trials
            continue
        out[o.name] = {k: float(v) for k, v in imp.items()}
    return out


def write_outputs(tuning: Any, study: Any, out: Path, *, storage: str, wall_time_s: float,
                  n_threads: int | None = None) -> tuple[Results, list[Path]]:
    """Compute the Pareto set, the best trial and the held-out comparison; write every output."""
    spec = tuning.spec
    attrs = study.user_attrs["scara_tune"]
    baseline = attrs["baseline"]
    scorer = scorer_of(tuning, baseline)
    df = trial_table(tuning, study)
    names = [o.name for o in spec.objectives]
    ok = df[(df["state"] == "COMPLETE") & df["feasible"]] if len(df) else df
    pareto: list[int] = []
    best = None
    if len(ok):
        values = ok[[f"value.{n}" for n in names]].to_numpy(float)
        mask = pareto_mask(values, spec.directions)
        front = ok[mask].sort_values(f"value.{names[0]}", kind="stable")
        pareto = front["number"].astype(int).tolist()
        b = [float(v) for v in baseline["values"]]
        pick = select_best(front[[f"value.{n}" for n in names]].to_numpy(float), b, spec.directions)
        best = int(front["number"].iloc[pick])
    by_number = {int(r["number"]): r for _, r in df.iterrows()}
    gains_of = {n: spec.overrides({p: by_number[n][f"param.{p}"] for p in spec.param_names}) for n in pareto}
    best_gains = gains_of.get(best, {}) if best is not None else {}

    candidates = [("baseline", -1, {})]
    training = {"baseline": [float(v) for v in baseline["values"]]}
    if best is not None:
        label = f"best (trial {best})"
        candidates.append((label, best, best_gains))
        training[label] = [float(by_number[best][f"value.{n}"]) for n in names]
        others = _spread([n for n in pareto if n != best], spec.validate_pareto)
        for n in others:
            label = f"Pareto trial {n}"
            candidates.append((label, n, gains_of[n]))
            training[label] = [float(by_number[n][f"value.{m}"]) for m in names]
    validation = holdout_validation(tuning, scorer, candidates, training, n_threads=n_threads)
    importance = _importance(tuning, ok)
    results = Results(df, tuple(pareto), best, best_gains, baseline, validation, importance)

    paths: list[Path] = []
    trials_path = out / "trials.parquet"
    df.to_parquet(trials_path, index=False)
    paths.append(trials_path)
    paths.append(_write_pareto(out / "pareto.csv", tuning, df, pareto, validation))
    if validation is not None:
        hp = out / "holdout.csv"
        validation.table.to_csv(hp, index=False, float_format="%.10g")
        paths.append(hp)
    if best is not None:
        header = (f"Tuned by scara tune from {tuning.source}: trial {best} of the study {tuning.name!r}.\n"
                  + "Objectives on the training set: " + ", ".join(
                      f"{n} = {by_number[best][f'value.{n}']:.10g}" for n in names)
                  + ".\nRun it with: scara simulate best.toml")
        bp = out / BEST_FILE
        bp.write_text(best_config(tuning, best_gains, header=header), encoding="utf-8")
        paths.append(bp)
    fmt = tuning.nominal.output["format"]
    refs = _figures(tuning, results, out, fmt)
    summary = _summary(tuning, results, storage, wall_time_s)
    jp = out / "tune.json"
    jp.write_text(json.dumps(plain_data(summary), indent=2) + "\n", encoding="utf-8")
    paths.append(jp)
    paths += [r.path for r in refs]
    paths.append(_html(tuning, results, refs, storage, wall_time_s, out / "report.html"))
    return results, paths


def _write_pareto(path: Path, tuning: Any, df: Any, pareto: list[int], validation: Validation | None) -> Path:
    import pandas as pd

    spec = tuning.spec
    cols = ["number", *(f"value.{o.name}" for o in spec.objectives), *(f"param.{p}" for p in spec.param_names)]
    front = df[df["number"].isin(pareto)][cols].copy() if len(df) else pd.DataFrame(columns=cols)
    front = front.set_index("number").loc[pareto].reset_index() if pareto else front
    if validation is not None:
        t = validation.table
        for o in spec.objectives:
            sub = t[(t["objective"] == o.name) & (t["trial"] >= 0)].set_index("trial")
            for c in ("value", "ci_low", "ci_high"):
                front[f"holdout.{o.name}.{c}"] = [float(sub[c].get(n, math.nan)) if n in sub.index else math.nan
                                                  for n in front["number"]]
    front.to_csv(path, index=False, float_format="%.10g")
    return path


def _summary(tuning: Any, r: Results, storage: str, wall: float) -> dict[str, Any]:
    df = r.trials
    states = df["state"].value_counts().to_dict() if len(df) else {}
    complete = df[df["state"] == "COMPLETE"] if len(df) else df
    out: dict[str, Any] = {
        "format": FORMAT, "name": tuning.name, "source": tuning.source, "storage": storage,
        "trials": {"requested": tuning.spec.trials, "states": states,
                   "feasible": int(complete["feasible"].sum()) if len(complete) else 0},
        "baseline": {"values": r.baseline["values"], "feasible": r.baseline["feasible"],
                     "reason": r.baseline["reason"], "gains": tuned_values(tuning, {})},
        "best": None if r.best is None else {
            "trial": r.best, "gains": tuned_values(tuning, r.best_gains), "overrides": r.best_gains,
            "values": {o.name: float(df.loc[df["number"] == r.best, f"value.{o.name}"].iloc[0])
                       for o in tuning.spec.objectives}},
        "best_is_baseline": best_is_baseline(tuning, r),
        "pareto": list(r.pareto),
        "verdicts": [] if r.validation is None else list(r.validation.verdicts),
        "importance": r.importance,
        "wall_time_s": wall,
    }
    return out


# ============================================================================ figures
def _save(fig: Figure, path: Path, fmt: str) -> Path:
    return save_figure(fig, path, fmt, dpi=_DPI)


def _log_if_wide(ax: Any, values: np.ndarray, axis: str = "y") -> None:
    v = values[np.isfinite(values)]
    if v.size and np.all(v > 0) and v.max() / v.min() > 10:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")


def plot_history(tuning: Any, r: Results) -> Figure:
    """Objective per trial (feasible dots, constraint violations as crosses), the best so far and
    the baseline's training value."""
    objs = tuning.spec.objectives
    fig = fixed_layout(Figure(figsize=(5.2 * len(objs), 3.6)), wspace=0.35, bottom=0.6, top=0.5)
    axes = np.atleast_1d(fig.subplots(1, len(objs)))
    df = r.trials[r.trials["state"] == "COMPLETE"] if len(r.trials) else r.trials
    for k, (ax, o) in enumerate(zip(axes, objs, strict=True)):
        col = f"value.{o.name}"
        feas = df[df["feasible"]]
        viol = df[~df["feasible"] & (df[col].abs() < 1e29)]
        ax.plot(feas["number"], feas[col], "o", ms=3, color="C0", label="feasible trial")
        if len(viol):
            ax.plot(viol["number"], viol[col], "x", ms=4, color="C3", label="infeasible (a constraint)")
        if len(feas):
            order = feas.sort_values("number")
            run = (np.minimum if o.direction == "minimize" else np.maximum).accumulate(order[col].to_numpy(float))
            ax.step(order["number"], run, where="post", color="k", lw=1.2, label="best so far")
        ax.axhline(float(r.baseline["values"][k]), color="C2", ls="--", lw=1,
                   label=f"baseline: {baseline_label(tuning)} (training)")
        _log_if_wide(ax, np.concatenate([feas[col].to_numpy(float), [float(r.baseline["values"][k])]]))
        ax.set_xlabel("trial number [-]")
        ax.set_ylabel(o.axis_label())
        ax.grid(True, alpha=0.3)
        n_div = int((df[col].abs() >= 1e29).sum())
        ax.set_title(f"{o.name} ({o.over_samples} over the training samples)"
                     + (f"; {n_div} diverged trials not shown" if n_div else ""), fontsize=9)
    axes[0].legend(fontsize=7)
    return fig


def plot_pareto(tuning: Any, r: Results) -> Figure | None:
    """Every feasible trial, the Pareto front, the best trial and the baseline (training set),
    for each pair of objectives (at most three pairs)."""
    objs = tuning.spec.objectives
    if len(objs) < 2:
        return None
    pairs = [(i, j) for i in range(len(objs)) for j in range(i + 1, len(objs))][:3]
    fig = fixed_layout(Figure(figsize=(5.4 * len(pairs), 4.2)), wspace=0.35, bottom=0.6, top=0.5)
    axes = np.atleast_1d(fig.subplots(1, len(pairs)))
    df = r.trials
    feas = df[(df["state"] == "COMPLETE") & df["feasible"]]
    front = feas.set_index("number").loc[list(r.pareto)] if r.pareto else feas.iloc[:0]
    for ax, (i, j) in zip(axes, pairs, strict=True):
        xi, yj = f"value.{objs[i].name}", f"value.{objs[j].name}"
        ax.plot(feas[xi], feas[yj], "o", ms=3, color="0.7", label="feasible trials")
        if len(front):
            f2 = front.sort_values(xi)
            ax.plot(f2[xi], f2[yj], "o-", ms=4, color="C0", lw=1, label="Pareto front")
        if r.best is not None:
            b = feas[feas["number"] == r.best]
            ax.plot(b[xi], b[yj], "o", ms=11, mfc="none", mec="C3", mew=1.6, label=f"best (trial {r.best})")
        base = r.baseline["values"]
        ax.plot([base[i]], [base[j]], "*", ms=13, color="C2", mec="k", label=f"baseline: {baseline_label(tuning)}")
        _log_if_wide(ax, np.append(feas[xi].to_numpy(float), base[i]), "x")
        _log_if_wide(ax, np.append(feas[yj].to_numpy(float), base[j]), "y")
        ax.set_xlabel(objs[i].axis_label())
        ax.set_ylabel(objs[j].axis_label())
        ax.grid(True, alpha=0.3)
        ax.set_title("training set", fontsize=9)
    axes[0].legend(fontsize=7)
    return fig


def plot_importance(tuning: Any, r: Results) -> Figure | None:
    """Optuna's PED-ANOVA importance of each parameter, one panel per objective."""
    if not r.importance:
        return None
    names = list(tuning.spec.param_names)
    objs = [o for o in tuning.spec.objectives if o.name in r.importance]
    fig = fixed_layout(Figure(figsize=(4.6 * len(objs), 0.28 * len(names) + 1.5)), left=1.0, wspace=0.5,
                       bottom=0.6, top=0.45)
    axes = np.atleast_1d(fig.subplots(1, len(objs)))
    for ax, o in zip(axes, objs, strict=True):
        imp = r.importance[o.name]
        vals = [imp.get(n, 0.0) for n in names]
        ax.barh(range(len(names)), vals, color="C0")
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel("importance (PED-ANOVA, normalised) [-]")
        ax.set_title(o.name, fontsize=9)
        ax.grid(True, axis="x", alpha=0.3)
    return fig


def plot_holdout(tuning: Any, r: Results) -> Figure | None:
    """Each candidate on the held-out samples (value and 95 % bootstrap interval) beside its
    training value, one panel per objective."""
    if r.validation is None:
        return None
    t = r.validation.table
    objs = tuning.spec.objectives
    labels = list(dict.fromkeys(t["candidate"]))
    fig = fixed_layout(Figure(figsize=(max(5.0, 0.55 * len(labels) + 2.5) * len(objs) / 1.3, 4.0)), wspace=0.35,
                       bottom=1.3, top=0.5)
    axes = np.atleast_1d(fig.subplots(1, len(objs)))
    for ax, o in zip(axes, objs, strict=True):
        sub = t[t["objective"] == o.name].set_index("candidate").loc[labels]
        x = np.arange(len(labels))
        v = sub["value"].to_numpy(float)
        err = np.abs(np.vstack([v - sub["ci_low"].to_numpy(float), sub["ci_high"].to_numpy(float) - v]))
        colors = ["C2" if i == 0 else ("C3" if i == 1 else "C0") for i in range(len(labels))]
        ax.errorbar(x, v, yerr=err, fmt="none", ecolor="k", capsize=3, lw=1)
        ax.scatter(x, v, c=colors, s=30, zorder=3, label="held-out (95 % bootstrap interval)")
        ax.plot(x, sub["training"].to_numpy(float), "_", ms=14, color="0.4", label="training")
        ax.axhline(v[0], color="C2", ls="--", lw=1)
        ax.set_xticks(x, labels, rotation=35, ha="right", fontsize=7)
        ax.set_ylabel(o.axis_label())
        ax.set_title(f"{o.name}: {o.over_samples} over {r.validation.n_samples} held-out samples", fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    return fig


def _figures(tuning: Any, r: Results, out: Path, fmt: str) -> list[FigureRef]:
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    refs = []
    for name, fn, caption in (
        ("history", plot_history, "Optimisation history: objective per trial on the training set"),
        ("pareto", plot_pareto, "Pareto front on the training set, with the baseline gains (star) and the best trial"),
        ("importance", plot_importance, "Parameter importance (Optuna's PED-ANOVA) over the feasible trials"),
        ("holdout", plot_holdout, "Held-out comparison: value and 95 % bootstrap interval per candidate"),
    ):
        fig = fn(tuning, r)
        if fig is None:
            continue
        refs.append(FigureRef(_save(fig, folder / f"{name}.{fmt}", fmt), caption, wide=True))
    return refs


# ============================================================================ the report
def _g(v: Any) -> str:
    return "n/a" if not isinstance(v, int | float) or not math.isfinite(v) else f"{v:.4g}"


def _reason_counts(df: Any) -> list[list[Any]]:
    bad = df[(df["state"] == "COMPLETE") & ~df["feasible"]]
    kinds: dict[str, int] = {}
    for reason in bad["reason"]:
        head = str(reason).split(";")[0]
        head = head.split(" on sample")[0].split(": first")[0]
        kinds[head] = kinds.get(head, 0) + 1
    return [[k, v] for k, v in sorted(kinds.items(), key=lambda kv: -kv[1])]


def best_is_baseline(tuning: Any, r: Results) -> bool:
    """Whether the best trial's gains are the baseline's (then nothing beat the baseline uniformly)."""
    if r.best is None:
        return False
    return tuned_values(tuning, r.best_gains) == tuned_values(tuning, {})


def _html(tuning: Any, r: Results, refs: list[FigureRef], storage: str, wall: float, path: Path) -> Path:
    spec = tuning.spec
    rep = Report(f"Tuning {tuning.name}")
    for text in describe_problem(tuning):
        rep.paragraph(text)
    df = r.trials
    complete = df[df["state"] == "COMPLETE"] if len(df) else df
    n_feas = int(complete["feasible"].sum()) if len(complete) else 0
    other = df[df["state"] != "COMPLETE"] if len(df) else df
    span = ""
    if len(complete):
        start, end = complete["datetime_start"].min(), complete["datetime_complete"].max()
        took = (end - start).total_seconds()
        span = (f" The trials ran from {start:%Y-%m-%d %H:%M:%S} to {end:%H:%M:%S} ({took:.0f} s; "
                f"median {complete['eval_s'].median():.3g} s to evaluate one trial).")
    rep.paragraph(f"Study in {storage}: {len(complete)} complete trials ({n_feas} feasible, {len(complete) - n_feas} "
                  f"infeasible), {len(other)} other (failed, surplus or waiting).{span} This process took {wall:.1f} s "
                  "up to the report.", cls="note")

    rep.heading("Verdict")
    if r.best is None:
        rep.paragraph("No trial was feasible: there are no tuned gains. See the infeasible trials below.")
    elif r.validation is None:
        rep.paragraph(f"Best trial {r.best}; no held-out set (no [uncertainty] table), so it is not validated.")
    elif best_is_baseline(tuning, r):
        rep.paragraph(f"No trial dominates the baseline on the training set: the best trial ({r.best}) has the "
                      "baseline's own gains, so there are no tuned gains that are at least as good on every "
                      "objective. The baseline lies on the Pareto front; the other Pareto trials below trade one "
                      "objective for another (their held-out values are in the table and the figure).",
                      cls="note")
    else:
        v = r.validation
        rep.paragraph(f"The best trial ({r.best}) against the baseline on the {v.n_samples} held-out samples "
                      f"(seed {v.seed}), paired differences with 95 % bootstrap intervals:")
        rows = [[x["objective"], _g(x.get("baseline")), _g(x.get("tuned")),
                 f"{_g(x.get('diff'))} [{_g(x.get('diff_low'))}, {_g(x.get('diff_high'))}]", x["verdict"]]
                for x in v.verdicts]
        classes = [["", "", "", "", "holds" if x["at_least_as_good"] else "fails"] for x in v.verdicts]
        rep.table(["objective", "baseline", "tuned", "difference [95 % CI]", "verdict"], rows, classes=classes)
        good = all(x["at_least_as_good"] for x in v.verdicts)
        rep.paragraph("The tuned gains are at least as good as the baseline on every objective on the held-out set."
                      if good else "The tuned gains are NOT at least as good as the baseline on every objective on "
                      "the held-out set: see the rows marked in red.", cls="note")

    rep.heading("Gains")
    base = tuned_values(tuning, {})
    tuned = tuned_values(tuning, r.best_gains) if r.best is not None else {}
    rows = []
    for g in spec.gains:
        b = base[g.name]
        t = tuned.get(g.name)
        rows.append([g.name, g.label().split(": ", 1)[1], _vec(b), _vec(t) if t is not None else "-"])
    rep.table(["gain", "search space", "baseline", f"best (trial {r.best})"], rows)

    if r.validation is not None:
        rep.heading("Held-out comparison")
        t = r.validation.table
        rep.table(["candidate", "objective", "unit", "training", "held-out", "95 % CI", "minus baseline [95 % CI]",
                   "feasible"],
                  [[x.candidate, x.objective, x.unit, float(x.training), float(x.value),
                    f"[{_g(x.ci_low)}, {_g(x.ci_high)}]",
                    "" if x.trial < 0 else f"{_g(x.diff)} [{_g(x.diff_low)}, {_g(x.diff_high)}]",
                    "yes" if x.feasible else f"no: {x.reason}"] for x in t.itertuples(index=False)])

    rep.heading("Pareto set (training)")
    names = [o.name for o in spec.objectives]
    front = df[df["number"].isin(r.pareto)].set_index("number").loc[list(r.pareto)] if r.pareto else df.iloc[:0]
    rep.table(["trial", *names, *spec.param_names],
              [[int(n), *(float(row[f"value.{m}"]) for m in names), *(float(row[f"param.{p}"])
                                                                      for p in spec.param_names)]
               for n, row in front.iterrows()])

    counts = _reason_counts(df) if len(df) else []
    rep.heading("Infeasible trials")
    if counts:
        rep.table(["reason (first clause)", "trials"], counts)
        ex = df[(df["state"] == "COMPLETE") & ~df["feasible"]].head(5)
        rep.table(["trial", "reason"], [[int(x.number), x.reason] for x in ex.itertuples(index=False)])
    else:
        rep.paragraph("None.")
    rep.heading("Figures")
    if refs:
        rep.figures(refs)
    return rep.write(path)


def print_summary(output: Any) -> None:
    """The best trial and the verdicts on the console."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    r, tuning = output.results, output.tuning
    console = Console()
    if r.best is None:
        console.print("[red]no feasible trial[/red]: see report.html")
    elif best_is_baseline(tuning, r):
        console.print(f"no trial dominates the baseline on the training set: the best trial ({r.best}) has the "
                      "baseline's gains; see the Pareto set in report.html")
    elif r.validation is not None:
        table = Table(title=f"tune {tuning.name}: best trial {r.best} vs the baseline on "
                            f"{r.validation.n_samples} held-out samples", title_justify="left")
        for col in ("objective", "baseline", "tuned", "difference [95 % CI]", "verdict"):
            table.add_column(col)
        for x in r.validation.verdicts:
            table.add_row(escape(x["objective"]), _g(x.get("baseline")), _g(x.get("tuned")),
                          f"{_g(x.get('diff'))} [{_g(x.get('diff_low'))}, {_g(x.get('diff_high'))}]",
                          escape(x["verdict"]))
        console.print(table)
    files = ([BEST_FILE] if r.best is not None else []) + ["trials.parquet", "pareto.csv", "figures"]
    console.print(f"wrote {', '.join(files)} and report.html to {output.out_dir} in {output.wall_time_s:.1f} s "
                  f"({output.trials_run} trials run here, {output.trials_before} before)")
