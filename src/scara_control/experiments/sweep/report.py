"""The outputs of a sweep (:mod:`.sweep`): summary tables, figures and the HTML report.

:func:`write_outputs` writes, into the sweep's folder:

* ``summary.csv`` and ``summary.md``: per controller, metric (``[sweep] metrics``) and joint the
  number of completed runs and the mean, std, p5, p50, p95 over them; per controller the
  failure rate and the failure reasons. Diverged runs count only in the failure rate: their
  metrics cover a shortened run;
* ``figures/box_<metric>.<fmt>``: a box plot per controller and joint;
* ``figures/vs_<parameter>.<fmt>``: every summary metric against each numeric parameter, per
  controller: the median and the p5-p95 band (Monte Carlo values binned in equal bins, grid
  values as they are; the other parameters vary inside each bin);
* ``figures/heatmap_<metric>.<fmt>`` for a grid of two parameters: the median per grid point;
* ``report.html``: all of it in one self-contained file (:class:`~scara_control.analysis.report.Report`).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import LogLocator, NullLocator

from scara_control.analysis.plots import controller_color, fixed_layout, save_figure
from scara_control.analysis.report import FigureRef, Report
from scara_control.analysis.statistics import parameter_unit, sweep_statistics
from scara_control.experiments.config import file_stem
from scara_control.metrics import METRIC_INFO, metric_unit
from scara_control.model.params import JOINT_NAMES

__all__ = ["summarize", "failures", "write_outputs", "print_summary", "plot_box", "plot_vs_parameter",
           "plot_heatmap", "SUMMARY_STATS"]

SUMMARY_STATS = ("mean", "std", "p5", "p50", "p95")
_DPI = 90


# ============================================================================ tables
def _ok(runs: Any, controller: str) -> Any:
    return runs[(runs["controller"] == controller) & (runs["status"] == "ok")]


def _stats(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return dict.fromkeys(SUMMARY_STATS, math.nan)
    p5, p50, p95 = np.percentile(x, [5, 50, 95])
    return {"mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if x.size > 1 else math.nan,
            "p5": float(p5), "p50": float(p50), "p95": float(p95)}


def failures(runs: Any, controllers: tuple[str, ...]) -> list[dict[str, Any]]:
    """Per controller: runs, failed, failure rate, ``reasons`` (reason -> count, most frequent
    first) and the median time of failure."""
    out = []
    for c in controllers:
        sub = runs[runs["controller"] == c]
        bad = sub[sub["status"] != "ok"]
        counts = Counter(str(r) for r in bad["reason"])
        reasons = dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
        n = len(sub)
        out.append({"controller": c, "runs": n, "failed": len(bad), "failure_rate": len(bad) / n if n else math.nan,
                    "reasons": reasons,
                    "median_fail_time": float(np.median(bad["fail_time"])) if len(bad) else math.nan})
    return out


def _reasons_text(reasons: dict[str, int]) -> str:
    return "; ".join(f"{r} ({k})" for r, k in reasons.items())


def summarize(runs: Any, controllers: tuple[str, ...], metrics: tuple[str, ...]) -> Any:
    """The summary table (a long :class:`pandas.DataFrame`: one row per controller, metric, joint)."""
    import pandas as pd

    fails = {f["controller"]: f for f in failures(runs, controllers)}
    rows = []
    for c in controllers:
        ok = _ok(runs, c)
        f = fails[c]
        for m in metrics:
            for j, jn in enumerate(JOINT_NAMES):
                rows.append({"controller": c, "metric": m, "joint": jn, "unit": metric_unit(m, j), "runs": f["runs"],
                             "failed": f["failed"], "failure_rate": f["failure_rate"],
                             "n": int(np.isfinite(ok[f"{m}.{jn}"].to_numpy(float)).sum()),
                             **_stats(ok[f"{m}.{jn}"].to_numpy(float)),
                             "failure_reasons": _reasons_text(f["reasons"])})
    return pd.DataFrame(rows)


def _g(v: Any) -> str:
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _md(text: str) -> str:
    return str(text).replace("|", "\\|")


def _overview(sweep: Any) -> list[str]:
    exp = sweep.experiment
    opts = exp.options
    return [
        f"Source `{sweep.source}`; {sweep.n_runs} runs = {sweep.n_samples} parameter sets x "
        f"{len(sweep.controller_names)} controllers ({', '.join(sweep.controller_names)}); mode "
        f"`{sweep.spec.mode}`{'' if sweep.spec.sampler is None else f' ({sweep.spec.sampler} sampling)'}, "
        f"seed {sweep.spec.seed}, {len(sweep.chunks())} chunks of up to "
        f"{sweep.spec.chunk_size} runs.",
        f"Plant `{exp.plant.name}` (robot `{exp.robot.name}`); t_final = {exp.t_final:g} s, dt = {opts.dt:g} s, "
        f"control_dt = {opts.sample_period:g} s, integrator `{opts.integrator}`.",
        "Statistics are over the runs that completed; a diverged run counts only in the failure rate.",
    ]


def _markdown(sweep: Any, summary: Any, fails: list[dict[str, Any]]) -> str:
    lines = [f"# Sweep `{sweep.name}`", "", *(" ".join(_overview(sweep)).split("\n")), "", "## Parameters", "",
             "| key | values |", "|---|---|"]
    lines += [f"| `{_md(p.key)}` | {_md(p.label())} |" for p in sweep.spec.parameters] or ["| (none) | |"]
    lines += ["", "## Failures", "",
              "| controller | runs | failed | failure rate | reasons (count) | median t_fail [s] |", "|---" * 6 + "|"]
    for f in fails:
        lines.append(f"| {_md(f['controller'])} | {f['runs']} | {f['failed']} | {f['failure_rate']:.1%} | "
                     f"{_md(_reasons_text(f['reasons'])) or '-'} | {_g(f['median_fail_time'])} |")
    for m in sweep.spec.metrics:
        lines += ["", f"## `{m}`: {METRIC_INFO[m][1]}", "",
                  "| controller | joint | unit | n | mean | std | p5 | p50 | p95 |", "|---" * 9 + "|"]
        sub = summary[summary["metric"] == m]
        for r in sub.itertuples(index=False):
            lines.append(f"| {_md(r.controller)} | {r.joint} | {r.unit} | {r.n} | "
                         + " | ".join(_g(getattr(r, s)) for s in SUMMARY_STATS) + " |")
    return "\n".join(lines) + "\n"


# ============================================================================ figures
def _log_axis(values: list[np.ndarray]) -> bool:
    x = np.concatenate([v[np.isfinite(v)] for v in values]) if values else np.empty(0)
    return bool(x.size and np.all(x > 0) and x.max() / x.min() > 100)


def _log_y(ax: Any) -> None:
    """A log y axis with few ticks (minor ticks cost most of the rendering time of a large grid)."""
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(numticks=5))
    ax.yaxis.set_minor_locator(NullLocator())


def _ylabel(metric: str, j: int) -> str:
    return f"{metric} {JOINT_NAMES[j]} [{metric_unit(metric, j)}]"


def plot_box(runs: Any, metric: str, controllers: tuple[str, ...]) -> Figure:
    """One panel per joint; a box per controller over its completed runs (whiskers p5-p95)."""
    fig = fixed_layout(Figure(figsize=(12, 3.4)), wspace=0.45, bottom=0.9, top=0.45)
    axes = fig.subplots(1, 4)
    for j, ax in enumerate(axes):
        data = [_ok(runs, c)[f"{metric}.{JOINT_NAMES[j]}"].to_numpy(float) for c in controllers]
        data = [d[np.isfinite(d)] for d in data]
        shown = [d if d.size else np.array([np.nan]) for d in data]
        ax.boxplot(shown, whis=(5, 95), showfliers=True, flierprops={"markersize": 2, "alpha": 0.4})
        ax.set_xticks(range(1, len(controllers) + 1), controllers, rotation=35, ha="right", fontsize=8)
        if _log_axis(data):
            _log_y(ax)
        ax.set_ylabel(_ylabel(metric, j), fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{metric}: {METRIC_INFO[metric][1]} (completed runs; whiskers p5-p95)", fontsize=10)
    return fig


def _bins(param: Any, x: np.ndarray, mode: str, n_samples: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Bin centres and, per bin, a boolean mask over ``x``."""
    if mode == "grid" or param.values is not None:
        centers = np.array(sorted(set(x.tolist())), dtype=float)
        return centers, [x == v for v in centers]
    n_bins = int(np.clip(n_samples // 25, 3, 10))
    lo, hi = float(np.min(x)), float(np.max(x))
    if hi <= lo:
        return np.array([lo]), [np.ones_like(x, dtype=bool)]
    if param.distribution == "loguniform":
        edges = np.geomspace(lo, hi, n_bins + 1)
        centers = np.sqrt(edges[:-1] * edges[1:])
    else:
        edges = np.linspace(lo, hi, n_bins + 1)
        centers = 0.5 * (edges[:-1] + edges[1:])
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, n_bins - 1)
    return centers, [index == b for b in range(n_bins)]


def plot_vs_parameter(runs: Any, param: Any, metrics: tuple[str, ...], controllers: tuple[str, ...], *,
                      mode: str, n_samples: int) -> Figure:
    """Each metric (rows) per joint (columns) against one numeric parameter: per controller the
    median over its completed runs in each bin and the p5-p95 band."""
    rows = len(metrics)
    fig = fixed_layout(Figure(figsize=(12, 2.2 * rows + 1.2)), hspace=0.35, wspace=0.4, top=0.75, bottom=0.5)
    axes = fig.subplots(rows, 4, squeeze=False)
    # stats[c][m, j] = (centres, (n_bins, 3) percentiles), binned once per controller
    stats: dict[str, Any] = {}
    for c in controllers:
        ok = _ok(runs, c)
        x = ok[param.key].to_numpy(float)
        if not x.size:
            continue
        centers, masks = _bins(param, x, mode, n_samples)
        per = {}
        for m in metrics:
            for jn in JOINT_NAMES:
                y = ok[f"{m}.{jn}"].to_numpy(float)
                st = np.full((len(centers), 3), np.nan)
                for b, mask in enumerate(masks):
                    yy = y[mask & np.isfinite(y)]
                    if yy.size:
                        st[b] = np.percentile(yy, [5, 50, 95])
                per[m, jn] = st
        stats[c] = (centers, per)
    for i, m in enumerate(metrics):
        for j, jn in enumerate(JOINT_NAMES):
            ax = axes[i, j]
            bands = []
            for k, c in enumerate(controllers):
                if c not in stats:
                    continue
                centers, per = stats[c]
                st = per[m, jn]
                ax.fill_between(centers, st[:, 0], st[:, 2], color=controller_color(c, k), alpha=0.18, lw=0)
                ax.plot(centers, st[:, 1], color=controller_color(c, k), lw=1.2, label=c)
                bands.append(st.ravel())
            if _log_axis(bands):
                _log_y(ax)
            if param.distribution == "loguniform":
                ax.set_xscale("log")
            ax.set_ylabel(_ylabel(m, j), fontsize=7)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(f"{param.key} [{parameter_unit(param.key, scaled=param.scale is not None)}]", fontsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    height = fig.get_size_inches()[1]
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.06, 1 - 0.3 / height), ncol=len(controllers),
               fontsize=8, frameon=False)
    how = "values" if mode == "grid" or param.values is not None else "equal bins"
    scaled = "" if param.scale is None else f"; the config value is the level x {list(param.scale)}"
    fig.suptitle(f"Metrics against {param.key} ({how}{scaled}): median and p5-p95 band of completed runs",
                 fontsize=10, x=0.02, y=1 - 0.08 / height, ha="left", va="top")
    return fig


def plot_heatmap(runs: Any, params: tuple[Any, Any], metric: str, controllers: tuple[str, ...]) -> Figure:
    """A 2-D grid: the median of ``metric`` at each grid point, a row per controller and a column
    per joint (one colour scale per joint; grey: no completed run)."""
    p1, p2 = params
    v1, v2 = list(p1.values), list(p2.values)
    n = len(controllers)
    fig = fixed_layout(Figure(figsize=(12, 2.3 * n + 1.2)), hspace=0.45, wspace=0.35, top=0.5, bottom=0.45)
    axes = fig.subplots(n, 4, squeeze=False)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.8")
    for j, jn in enumerate(JOINT_NAMES):
        grids = []
        for c in controllers:
            ok = _ok(runs, c)
            grid = np.full((len(v2), len(v1)), np.nan)
            for a, x in enumerate(v1):
                for b, y in enumerate(v2):
                    vals = ok.loc[(ok[p1.key] == x) & (ok[p2.key] == y), f"{metric}.{jn}"].to_numpy(float)
                    vals = vals[np.isfinite(vals)]
                    if vals.size:
                        grid[b, a] = np.median(vals)
            grids.append(grid)
        finite = np.concatenate([g[np.isfinite(g)] for g in grids])
        if finite.size and np.all(finite > 0) and finite.max() / finite.min() > 100:
            norm: Normalize = LogNorm(finite.min(), finite.max())
        elif finite.size:
            norm = Normalize(finite.min(), finite.max())
        else:
            norm = Normalize(0, 1)
        for i, (c, grid) in enumerate(zip(controllers, grids, strict=True)):
            ax = axes[i, j]
            im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap, norm=norm)
            ax.set_xticks(range(len(v1)), [_g(x) for x in v1], fontsize=6)
            ax.set_yticks(range(len(v2)), [_g(y) for y in v2], fontsize=6)
            ax.set_title(f"{c}, {jn}", fontsize=8)
            if i == n - 1:
                ax.set_xlabel(p1.key, fontsize=7)
                bar = fig.colorbar(im, ax=axes[:, j].tolist(), orientation="horizontal", location="bottom",
                                   fraction=0.05, pad=0.12, aspect=30)
                bar.set_label(f"{metric} [{metric_unit(metric, j)}]", fontsize=7)
                bar.ax.tick_params(labelsize=6)
            if j == 0:
                ax.set_ylabel(p2.key, fontsize=7)
    fig.suptitle(f"{metric}: median per grid point", fontsize=10)
    return fig


def _stem(key: str) -> str:
    return file_stem(re.sub(r"\[\*\]", "", key))


def _save(fig: Figure, path: Path, fmt: str) -> Path:
    return save_figure(fig, path, fmt, dpi=_DPI)


def _figures(sweep: Any, runs: Any, out: Path) -> list[FigureRef]:
    fmt = sweep.experiment.output["format"]
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    names, metrics = sweep.controller_names, sweep.spec.metrics
    refs = []
    for m in metrics:
        path = _save(plot_box(runs, m, names), folder / f"box_{m}.{fmt}", fmt)
        refs.append(FigureRef(path, f"{m} per controller and joint", wide=True))
    for p in sweep.spec.parameters:
        if not p.numeric:
            continue
        fig = plot_vs_parameter(runs, p, metrics, names, mode=sweep.spec.mode, n_samples=sweep.n_samples)
        path = _save(fig, folder / f"vs_{_stem(p.key)}.{fmt}", fmt)
        refs.append(FigureRef(path, f"metrics against {p.key}", wide=True))
    if sweep.spec.mode == "grid" and len(sweep.spec.parameters) == 2:
        for m in metrics:
            fig = plot_heatmap(runs, tuple(sweep.spec.parameters), m, names)
            path = _save(fig, folder / f"heatmap_{m}.{fmt}", fmt)
            refs.append(FigureRef(path, f"{m} on the grid", wide=True))
    return refs


# ============================================================================ writing
def write_outputs(sweep: Any, runs: Any, out: Path, *, wall_time_s: float | None = None) -> tuple[Any, list[Path]]:
    """Write the summaries, figures and report (module docstring); return (summary, paths)."""
    names, metrics = sweep.controller_names, sweep.spec.metrics
    summary = summarize(runs, names, metrics)
    fails = failures(runs, names)
    csv_path = out / "summary.csv"
    summary.to_csv(csv_path, index=False, float_format="%.10g")
    md_path = out / "summary.md"
    md_path.write_text(_markdown(sweep, summary, fails), encoding="utf-8")
    refs = _figures(sweep, runs, out)
    stats = sweep_statistics(runs, names, metrics, [p.key for p in sweep.spec.parameters if p.numeric],
                             seed=sweep.spec.seed)

    rep = Report(f"Sweep {sweep.name}")
    rep.abstract(stats.conclusions)
    for text in _overview(sweep):
        rep.paragraph(text)
    if wall_time_s is not None:
        rep.paragraph(f"Wall time up to the report: {wall_time_s:.1f} s.", cls="note")
    stats.add_to_report(rep)
    rep.heading("Parameters")
    rep.table(["key", "values"], [[p.key, p.label()] for p in sweep.spec.parameters] or [["(none)", ""]])
    rep.heading("Failures")
    rep.table(["controller", "runs", "failed", "failure rate", "reasons (count)", "median t_fail [s]"],
              [[f["controller"], f["runs"], f["failed"], f"{f['failure_rate']:.1%}",
                _reasons_text(f["reasons"]) or "-", f["median_fail_time"]] for f in fails])
    rep.heading("Summary statistics")
    for m in metrics:
        rep.heading(f"{m}: {METRIC_INFO[m][1]}", level=3)
        sub = summary[summary["metric"] == m]
        rep.table(["controller", "joint", "unit", "n", *SUMMARY_STATS],
                  [[r.controller, r.joint, r.unit, r.n, *(float(getattr(r, s)) for s in SUMMARY_STATS)]
                   for r in sub.itertuples(index=False)])
    rep.heading("Figures")
    rep.figures(refs)
    html_path = rep.write(out / "report.html")
    return summary, [csv_path, md_path, *stats.write_csv(out), *(r.path for r in refs), html_path]


def print_summary(output: Any) -> None:
    """A short table on the console: failure rate and the median of the first summary metric."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    sweep, runs = output.sweep, output.runs
    m = sweep.spec.metrics[0]
    table = Table(title=f"sweep {sweep.name}: median {m} of completed runs", title_justify="left")
    for col in ("controller", "failed", *(f"{jn} [{metric_unit(m, j)}]" for j, jn in enumerate(JOINT_NAMES))):
        table.add_column(escape(col), justify="left" if col == "controller" else "right")
    for f in failures(runs, sweep.controller_names):
        ok = _ok(runs, f["controller"])
        med = [_stats(ok[f"{m}.{jn}"].to_numpy(float))["p50"] for jn in JOINT_NAMES]
        failed = f"{f['failed']}/{f['runs']}"
        table.add_row(escape(f["controller"]), failed if not f["failed"] else f"[red]{failed}[/red]",
                      *(f"{v:.3g}" for v in med))
    console = Console()
    console.print(table)
    n_figures = sum(p.parent.name == "figures" for p in output.paths)
    console.print(f"wrote {output.out_dir / 'runs.parquet'}, summary.csv/.md, {n_figures} figures and "
                  f"report.html to {output.out_dir} in {output.wall_time_s:.1f} s "
                  f"({output.chunks_run} chunks run, {output.chunks_resumed} resumed)")
