"""Running an :class:`~scara_control.experiments.config.Experiment`: every controller, its
metrics, result files, figures and tables, written into one folder.

:func:`run_experiment` writes, into ``out_dir`` (default: the config's ``[output] dir``):

* per controller ``<name>.npz`` / ``<name>.parquet`` (``[output] save``) and the figures
  ``<name>_<kind>.<fmt>`` (``[output] plots``; kinds drawing several figures get ``_1``, ``_2``...),
  with ``<name>`` the controller's name made safe for file systems (:func:`.config.file_stem`);
* ``compare_e.<fmt>`` and ``compare_u.<fmt>`` if ``"compare"`` is asked for;
* ``metrics.csv`` (long format, with each run's status) and ``metrics.md``;
* ``experiment.json``: :meth:`Experiment.describe` and, per run, status, reason, wall time, files.

A run that diverges is reported (a line on stderr, its status and reason in the tables) and the
other controllers still run. Apart from the wall times in ``experiment.json`` (and the metadata
stored inside the result files), the outputs of the same experiment are byte-for-byte identical:
no timestamps, fixed SVG ids.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from scara_control.analysis import plots
from scara_control.experiments.config import Experiment, file_stem
from scara_control.metrics import METRIC_NAMES, Metrics, compute_metrics, metrics_table, table_to_csv
from scara_control.metrics import table_to_markdown as metrics_markdown
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS
from scara_control.sim.result import Result

__all__ = ["run_experiment", "ExperimentOutput", "RunRecord"]

# Figure metadata without dates, so that the files are reproducible.
_FIGURE_METADATA = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}
# Plot kinds that show a signal only the sliding-mode laws have.
_SLIDING_KINDS = {"sliding": "s", "gain": "k"}


@dataclass(frozen=True)
class RunRecord:
    """What happened to one controller's run."""

    name: str
    stem: str
    status: str
    """``"ok"`` or ``"diverged"``."""
    message: str
    """The simulator's status message (why it diverged)."""
    fail_time: float | None
    wall_time_s: float
    samples: int
    files: tuple[str, ...]
    """Files written for this run, relative to the output folder."""
    skipped_plots: tuple[str, ...] = ()
    """Plot kinds not drawn because the law has no such signal (e.g. ``sliding`` for CT)."""

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "status": self.status, "message": self.message, "fail_time": self.fail_time,
                "wall_time_s": self.wall_time_s, "samples": self.samples, "files": list(self.files),
                "skipped_plots": list(self.skipped_plots)}


@dataclass(frozen=True)
class ExperimentOutput:
    """Results, metrics and written files of :func:`run_experiment`, keyed by controller name."""

    experiment: Experiment
    out_dir: Path
    results: dict[str, Result]
    metrics: dict[str, Metrics]
    runs: tuple[RunRecord, ...]
    paths: tuple[Path, ...]
    """Every file written, in order."""

    @property
    def ok(self) -> bool:
        """True if no run diverged."""
        return all(r.status == "ok" for r in self.runs)


def run_experiment(exp: Experiment, *, out_dir: str | Path | None = None, quiet: bool = False) -> ExperimentOutput:
    """Run every controller of ``exp`` and write results, figures and tables (module docstring).

    Parameters
    ----------
    exp : Experiment
    out_dir : path, optional
        Output folder (created); default ``exp.output["dir"]`` (relative to the current directory).
    quiet : bool
        No progress bar and no summary (a diverged run is still reported on stderr).
    """
    out = Path(exp.output["dir"] if out_dir is None else out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results, walls = _simulate_all(exp, quiet)
    written: list[Path] = []
    metrics: dict[str, Metrics] = {}
    records = []
    for ctrl in exp.controllers:
        r = results[ctrl.name]
        metrics[ctrl.name] = _metrics(r, exp)
        files, skipped = _write_run(exp, r, out, file_stem(ctrl.name))
        written += files
        records.append(RunRecord(
            name=ctrl.name, stem=file_stem(ctrl.name), status=r.status, message=str(r.meta.get("status_message", "")),
            fail_time=r.meta.get("fail_time"), wall_time_s=walls[ctrl.name], samples=len(r),
            files=tuple(p.name for p in files), skipped_plots=skipped,
        ))
    if "compare" in exp.output["plots"]:
        written += _write_compare(exp, [results[c.name] for c in exp.controllers], out)
    written += _write_tables(exp, metrics, records, out)
    output = ExperimentOutput(exp, out, results, metrics, tuple(records), tuple(written))
    if not quiet:
        _print_summary(output)
    return output


# ---------------------------------------------------------------------------------------- running
def _simulate_all(exp: Experiment, quiet: bool) -> tuple[dict[str, Result], dict[str, float]]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    results: dict[str, Result] = {}
    walls: dict[str, float] = {}
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, disable=quiet) as progress:
        task = progress.add_task(exp.name, total=len(exp.controllers))
        for i, ctrl in enumerate(exp.controllers):
            progress.update(task, description=f"{exp.name}: {ctrl.name}")
            start = time.perf_counter()
            results[ctrl.name] = exp.run(i)
            walls[ctrl.name] = time.perf_counter() - start
            progress.advance(task)
        progress.update(task, description=exp.name)
    for name, r in results.items():
        if not r.ok:
            sys.stderr.write(f"scara: warning: {exp.name}: {name} diverged at t = {r.meta.get('fail_time'):.6g} s "
                             f"({r.meta.get('status_message')}); the other runs are unaffected\n")
    return results, walls


def _metrics(r: Result, exp: Experiment) -> Metrics:
    if len(r) >= 2:
        return compute_metrics(r, exp.metrics)
    # A run that failed at its first sample has nothing to measure: NaN, with its conditions.
    conditions = {"label": r.label, "plant_model": r.meta.get("plant_model"), "dt": r.dt,
                  "control_dt": r.control_dt, "integrator": r.meta.get("integrator"), "status": r.status}
    return Metrics({name: np.full(4, np.nan) for name in METRIC_NAMES}, conditions)


# ---------------------------------------------------------------------------------------- writing
def _save_figure(fig: Any, path: Path, fmt: str) -> Path:
    with matplotlib.rc_context({"svg.hashsalt": "scara-control"}):
        fig.savefig(path, format=fmt, metadata=_FIGURE_METADATA[fmt])
    return path


def _write_run(exp: Experiment, r: Result, out: Path, stem: str) -> tuple[list[Path], tuple[str, ...]]:
    files = [r.save(out / f"{stem}.{ext}") for ext in exp.output["save"]]
    fmt = exp.output["format"]
    skipped = []
    for kind in exp.output["plots"]:
        if kind == "compare":
            continue
        signal = _SLIDING_KINDS.get(kind)
        if len(r) < 2 or (signal is not None and np.all(np.isnan(getattr(r, signal)))):
            skipped.append(kind)
            continue
        figs = r.plot(kind)
        if isinstance(figs, list):
            files += [_save_figure(f, out / f"{stem}_{kind}_{k}.{fmt}", fmt) for k, f in enumerate(figs, 1)]
        else:
            files.append(_save_figure(figs, out / f"{stem}_{kind}.{fmt}", fmt))
    return files, tuple(skipped)


def _write_compare(exp: Experiment, results: list[Result], out: Path) -> list[Path]:
    usable = [r for r in results if len(r) >= 2]
    if not usable:
        return []
    fmt = exp.output["format"]
    titles = {"e": "position error", "u": "control effort"}
    return [_save_figure(plots.compare(usable, sig, title=f"{exp.name}: {titles[sig]} ({exp.plant.name} plant)"),
                         out / f"compare_{sig}.{fmt}", fmt) for sig in ("e", "u")]


def _write_tables(exp: Experiment, metrics: dict[str, Metrics], records: list[RunRecord], out: Path) -> list[Path]:
    status = {rec.name: rec for rec in records}
    rows = metrics_table(metrics)
    for row in rows:
        rec = status[row["run"]]
        row["status"] = rec.status
        row["fail_time"] = "" if rec.fail_time is None else rec.fail_time
    csv_path = out / "metrics.csv"
    csv_path.write_text(table_to_csv(rows))

    lines = [f"# Experiment `{exp.name}`", "", f"Source: `{exp.source}`; plant model `{exp.plant.name}`, "
             f"robot `{exp.robot.name}`, t_final = {exp.t_final:g} s.", "",
             "| run | status | reason | samples |", "|---|---|---|---|"]
    for rec in records:
        reason = "" if rec.status == "ok" else f"{rec.message} at t = {rec.fail_time:.6g} s"
        lines.append(f"| {_md(rec.name)} | {rec.status} | {_md(reason)} | {rec.samples} |")
    md_path = out / "metrics.md"
    md_path.write_text("\n".join(lines) + "\n\n" + metrics_markdown(metrics))

    json_path = out / "experiment.json"
    data = {"experiment": exp.describe(), "runs": [rec.as_dict() for rec in records]}
    json_path.write_text(json.dumps(_finite(data), indent=2) + "\n")
    return [csv_path, md_path, json_path]


def _md(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|")


def _finite(v: Any) -> Any:
    """JSON-safe: non-finite floats as strings."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def _print_summary(output: ExperimentOutput) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=f"{output.experiment.name}: RMS position error", title_justify="left")
    for col in ("run", "status", "wall [s]", *(f"{jn} [{u}]" for jn, u in zip(JOINT_NAMES, JOINT_UNITS, strict=True))):
        table.add_column(escape(col), justify="left" if col in ("run", "status") else "right")
    for rec in output.runs:
        rmse = output.metrics[rec.name]["rmse"]
        table.add_row(escape(rec.name), rec.status if rec.status == "ok" else f"[red]{rec.status}[/red]",
                      f"{rec.wall_time_s:.2f}", *(f"{v:.3g}" for v in rmse))
    console = Console()
    console.print(table)
    skipped: dict[str, list[str]] = {}
    for rec in output.runs:
        for kind in rec.skipped_plots:
            skipped.setdefault(kind, []).append(rec.name)
    for kind, names in skipped.items():
        console.print(escape(f"no {kind} plot for {', '.join(names)} (no such signal, or no samples)"))
    console.print(f"wrote {len(output.paths)} files to {output.out_dir}")
