"""Running an :class:`~scara_control.experiments.config.Experiment`: every controller, its
metrics, result files, figures and tables, written into one folder.

:func:`run_experiment` writes, into ``out_dir`` (default: the config's ``[output] dir``):

* per controller ``<name>.npz`` / ``<name>.parquet`` (``[output] save``) and the figures
  ``<name>_<kind>.<fmt>`` (``[output] plots``; kinds drawing several figures get ``_1``, ``_2``...),
  with ``<name>`` the controller's name made safe for file systems (:func:`.config.file_stem`);
* ``compare_e.<fmt>`` and ``compare_u.<fmt>`` if ``"compare"`` is asked for;
* ``metrics.csv`` (long format, with each run's status) and ``metrics.md``;
* ``experiment.json``: :meth:`Experiment.describe`, the files written and, per run, status,
  reason, wall time, files.

The folder. It is created only once every run has finished, so a config error or an interrupted
run leaves nothing behind. A folder that holds the results of *another* experiment (its
``experiment.json`` describes a different config) is refused unless ``force``, which first removes
that experiment's files; re-running the same experiment into its folder is allowed. Every file is
written to a temporary name and renamed when complete; if the writing is interrupted (Ctrl-C),
the files of this run are removed again.

Runs are computed with :func:`~scara_control.experiments.interrupt.call_interruptibly`, so Ctrl-C
stops even a long compiled run at once. A run that diverges is reported (a line on stderr, its
status and reason in the tables) and the other controllers still run. Apart from the wall times in
``experiment.json`` (and the metadata stored inside the result files), the outputs of the same
experiment are byte-for-byte identical: no timestamps, fixed SVG ids. Figures (and matplotlib) are
made only if ``[output] plots`` asks for some.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.experiments.config import ConfigError, Experiment, file_stem, plain_data
from scara_control.experiments.interrupt import call_interruptibly
from scara_control.metrics import METRIC_NAMES, Metrics, compute_metrics, metrics_table, table_to_csv
from scara_control.metrics import table_to_markdown as metrics_markdown
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS
from scara_control.sim.result import Result

__all__ = ["run_experiment", "ExperimentOutput", "RunRecord", "TABLE_FILES", "check_output_folder"]

# Plot kinds that show a signal only the sliding-mode laws have.
_SLIDING_KINDS = {"sliding": "s", "gain": "k"}
TABLE_FILES = ("metrics.csv", "metrics.md", "experiment.json")
"""Files written for the whole experiment (``experiment.json`` last: its presence marks a complete output)."""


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


def run_experiment(exp: Experiment, *, out_dir: str | Path | None = None, quiet: bool = False,
                   force: bool = False) -> ExperimentOutput:
    """Run every controller of ``exp`` and write results, figures and tables (module docstring).

    Parameters
    ----------
    exp : Experiment
    out_dir : path, optional
        Output folder (created when the runs are done); default ``exp.output["dir"]`` (relative
        to the current directory).
    quiet : bool
        No progress bar and no summary (a diverged run is still reported on stderr).
    force : bool
        Replace the results of another experiment found in ``out_dir`` (removing its files).

    Raises
    ------
    ConfigError
        If ``out_dir`` is a file, or holds another experiment's results and ``force`` is false.
    KeyboardInterrupt
        On Ctrl-C, with a message saying what was left; no partial file remains.
    """
    out = Path(exp.output["dir"] if out_dir is None else out_dir)
    stale = check_output_folder(out, exp, force=force)
    results, walls = _simulate_all(exp, quiet, out)
    folder = _Folder(out)
    try:
        for name in stale:
            (out / name).unlink(missing_ok=True)
        metrics: dict[str, Metrics] = {}
        records = []
        for ctrl in exp.controllers:
            r = results[ctrl.name]
            metrics[ctrl.name] = _metrics(r, exp)
            files, skipped = _write_run(exp, r, folder, file_stem(ctrl.name))
            records.append(RunRecord(
                name=ctrl.name, stem=file_stem(ctrl.name), status=r.status,
                message=str(r.meta.get("status_message", "")), fail_time=r.meta.get("fail_time"),
                wall_time_s=walls[ctrl.name], samples=len(r), files=tuple(p.name for p in files),
                skipped_plots=skipped,
            ))
        if "compare" in exp.output["plots"]:
            _write_compare(exp, [results[c.name] for c in exp.controllers], folder)
        _write_tables(exp, metrics, records, folder)
    except KeyboardInterrupt:
        folder.discard()
        raise KeyboardInterrupt(f"{exp.name}: stopped while writing; the partial files were removed from "
                                f"{out}") from None
    output = ExperimentOutput(exp, out, results, metrics, tuple(records), tuple(folder.written))
    if not quiet:
        _print_summary(output)
    return output


# ---------------------------------------------------------------------------------------- the folder
def check_output_folder(out: Path, exp: Experiment, *, force: bool) -> tuple[str, ...]:
    """Check that ``exp`` may write into ``out``; return the files of a previous experiment
    there that are to be removed first (``force``), relative to ``out``."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    if not out.is_dir():
        return ()
    mine = plain_data({"name": exp.name, "config": exp.raw})
    marker = out / "experiment.json"
    old: Any = None
    if marker.is_file():
        try:
            old = json.loads(marker.read_text(encoding="utf-8")).get("experiment")
        except (OSError, ValueError, AttributeError):
            old = "unreadable"
    if old is None:  # no experiment here: refuse only to overwrite files of our names
        ours = [*TABLE_FILES, *(f"{file_stem(c.name)}.{ext}" for c in exp.controllers for ext in exp.output["save"])]
        clash = [n for n in ours if (out / n).exists()]
        if clash and not force:
            raise ConfigError(f"{out} already has {', '.join(clash[:3])}{' ...' if len(clash) > 3 else ''} (not "
                              "written by scara simulate); use --force to overwrite, or choose another --out")
        return ()
    same = isinstance(old, dict) and json.loads(json.dumps({"name": old.get("name"), "config": old.get("config")})) \
        == json.loads(json.dumps(mine))
    if same:
        return ()
    if not force:
        what = (f"the results of another experiment ({old.get('name')!r} from {old.get('source')})"
                if isinstance(old, dict) else "an experiment.json that cannot be read")
        raise ConfigError(f"{out} holds {what}; use --force to replace them, or choose another --out")
    return _files_of(marker)


def _files_of(marker: Path) -> tuple[str, ...]:
    """The files an earlier run recorded in its ``experiment.json`` (only plain names inside the folder)."""
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
        names = list(data.get("files") or [])
        for run in data.get("runs") or []:
            names += list(run.get("files") or [])
    except (OSError, ValueError, AttributeError, TypeError):
        names = []
    names = [n for n in names if isinstance(n, str) and n and Path(n).name == n and not n.startswith(".")]
    return tuple(dict.fromkeys([*names, *TABLE_FILES]))


class _Folder:
    """The output folder, created on the first write; each file written whole (temporary name,
    then a rename) and remembered, so that :meth:`discard` can take this run's files back."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.created = False
        self.written: list[Path] = []

    def write(self, name: str, write: Callable[[Path], Any]) -> Path:
        if not self.out.is_dir():
            self.out.mkdir(parents=True)
            self.created = True
        path = self.out / name
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
        try:
            write(tmp)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        self.written.append(path)
        return path

    def discard(self) -> None:
        for path in self.written:
            path.unlink(missing_ok=True)
        if self.created:
            try:
                self.out.rmdir()
            except OSError:
                pass


# ---------------------------------------------------------------------------------------- running
def _simulate_all(exp: Experiment, quiet: bool, out: Path) -> tuple[dict[str, Result], dict[str, float]]:
    from contextlib import nullcontext

    results: dict[str, Result] = {}
    walls: dict[str, float] = {}
    progress: Any = nullcontext()
    if not quiet:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        progress = Progress(*columns)
    with progress:
        task = None if quiet else progress.add_task(exp.name, total=len(exp.controllers))
        for i, ctrl in enumerate(exp.controllers):
            if task is not None:
                progress.update(task, description=f"{exp.name}: {ctrl.name}")
            start = time.perf_counter()
            try:
                results[ctrl.name] = call_interruptibly(exp.run, i)
            except KeyboardInterrupt:
                raise KeyboardInterrupt(f"{exp.name}: stopped while simulating {ctrl.name} (run {i + 1} of "
                                        f"{len(exp.controllers)}); nothing was written to {out}") from None
            walls[ctrl.name] = time.perf_counter() - start
            if task is not None:
                progress.advance(task)
        if task is not None:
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
def _write_run(exp: Experiment, r: Result, folder: _Folder, stem: str) -> tuple[list[Path], tuple[str, ...]]:
    files = [folder.write(f"{stem}.{ext}", r.save) for ext in exp.output["save"]]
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
        from scara_control.analysis.plots import save_figure  # matplotlib: loaded with the first figure

        if isinstance(figs, list):
            files += [folder.write(f"{stem}_{kind}_{k}.{fmt}", lambda p, f=f: save_figure(f, p, fmt))
                      for k, f in enumerate(figs, 1)]
        else:
            files.append(folder.write(f"{stem}_{kind}.{fmt}", lambda p, f=figs: save_figure(f, p, fmt)))
    return files, tuple(skipped)


def _write_compare(exp: Experiment, results: list[Result], folder: _Folder) -> list[Path]:
    from scara_control.analysis import plots
    from scara_control.analysis.plots import save_figure

    usable = [r for r in results if len(r) >= 2]
    if not usable:
        return []
    fmt = exp.output["format"]
    titles = {"e": "position error", "u": "control effort"}
    out = []
    for sig in ("e", "u"):
        fig = plots.compare(usable, sig, title=f"{exp.name}: {titles[sig]} ({exp.plant.name} plant)")
        out.append(folder.write(f"compare_{sig}.{fmt}", lambda p, fig=fig: save_figure(fig, p, fmt)))
    return out


def _write_tables(exp: Experiment, metrics: dict[str, Metrics], records: list[RunRecord], folder: _Folder) -> None:
    status = {rec.name: rec for rec in records}
    rows = metrics_table(metrics)
    for row in rows:
        rec = status[row["run"]]
        row["status"] = rec.status
        row["fail_time"] = "" if rec.fail_time is None else rec.fail_time
    csv_text = table_to_csv(rows)
    folder.write("metrics.csv", lambda p: p.write_text(csv_text))

    lines = [f"# Experiment `{exp.name}`", "", f"Source: `{exp.source}`; plant model `{exp.plant.name}`, "
             f"robot `{exp.robot.name}`, t_final = {exp.t_final:g} s.", "",
             "| run | status | reason | samples |", "|---|---|---|---|"]
    for rec in records:
        reason = "" if rec.status == "ok" else f"{rec.message} at t = {rec.fail_time:.6g} s"
        lines.append(f"| {_md(rec.name)} | {rec.status} | {_md(reason)} | {rec.samples} |")
    md_text = "\n".join(lines) + "\n\n" + metrics_markdown(metrics)
    folder.write("metrics.md", lambda p: p.write_text(md_text))

    files = [*(p.name for p in folder.written), "experiment.json"]
    data = {"experiment": exp.describe(), "files": files, "runs": [rec.as_dict() for rec in records]}
    json_text = json.dumps(plain_data(data), indent=2) + "\n"
    folder.write("experiment.json", lambda p: p.write_text(json_text))


def _md(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|")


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
    names = ", ".join(p.name for p in output.paths)
    console.print(escape(f"wrote {len(output.paths)} files to {output.out_dir}: {names}"))
