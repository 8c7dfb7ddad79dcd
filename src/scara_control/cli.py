"""The ``scara`` command line: every subcommand, argument parsing, and the one-line error policy.

Each subcommand is two functions here: ``add_<name>_parser(subparsers)`` declares its arguments
(with a description for ``--help``) and sets ``func`` to ``cmd_<name>(args) -> int``, which does
the work. :data:`COMMANDS` lists the ``add_*_parser`` functions in the order ``scara --help``
shows them; registering a new subcommand is writing its two functions and adding one line there.

Bad input of any kind (arguments, config files, parameters, unreachable targets) ends with one
line ``scara: error: ...`` on stderr and exit code 2, never a traceback. Parsing and ``--help``
import nothing heavy: each ``cmd_*`` imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from scara_control.argtypes import positive_float, positive_int
from scara_control.experiments.tune.cli import add_tune_parser

__all__ = ["main", "build_parser", "COMMANDS", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
DEFAULT_INIT_FILE = "experiment.toml"
FIGURE_FORMATS = ("png", "svg", "pdf")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit code 2, as argparse's default)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(EXIT_USAGE)


# ============================================================================ argument types
def _add_set_option(p: argparse.ArgumentParser, example: str) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help=f"change a config value before validation, e.g. {example} (repeatable; values are TOML, or "
                        "bare strings)")


# ============================================================================ reproduce
def add_reproduce_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("reproduce", help="re-run the thesis's experiments; write the checked HTML report",
                       description="Re-run the thesis's chapter 5 experiments on both plant models, check every "
                                   "claim and write one self-contained HTML report with its figures and tables.")
    p.add_argument("--out", default="scara-report", help="output folder (default: %(default)s)")
    p.add_argument("--model", choices=("thesis", "rigid-body", "both"), default="both",
                   help="plant model(s): the thesis's equations, rigid-body physics, or both (default)")
    p.add_argument("--format", choices=FIGURE_FORMATS, default="png", help="figure format")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--animate", action="store_true", help="also write an animation of the FSMC run (GIF)")
    p.add_argument("--t-final", type=positive_float, default=None, metavar="SECONDS",
                   help="shorten every run (quick check; default: the thesis's 4 s)")
    p.add_argument("--save-runs", choices=("all", "main", "none"), default="main",
                   help="runs/*.npz to write: every run of the case matrix, the on-reference runs of the cases "
                        "in the comparison figures (default), or none")
    p.set_defaults(func=cmd_reproduce)
    return p


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Re-run the thesis's experiments and write the checked report."""
    from scara_control.experiments.reproduce import MODELS, reproduce

    models = MODELS if args.model == "both" else (args.model,)
    out = reproduce(args.out, models=models, fmt=args.format, quiet=args.quiet, t_final=args.t_final,
                    animate=args.animate, save_runs=args.save_runs)
    if not args.quiet:
        width = max(len(v["key"]) for v in out.verdicts)
        for v in out.verdicts:
            print(f"  {v['key']:<{width}}  {v['verdict']}")
        print(f"wrote {out.report}")
    return 0


# ============================================================================ simulate
def add_simulate_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "simulate", help="run the experiments of a TOML config",
        description="Run every controller of an experiment file (write one with 'scara init') and write result "
                    "files, figures, metrics.csv, metrics.md and experiment.json into DIR, then name them. DIR is "
                    "created when the runs are done; a DIR holding another experiment is refused without --force.",
    )
    p.add_argument("config", metavar="CONFIG", help="experiment file (TOML)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: the config's [output] dir, relative to the current directory)")
    p.add_argument("--force", action="store_true",
                   help="replace the results of another experiment in DIR (its files are removed first)")
    p.add_argument("--no-plots", action="store_true", help="draw no figures (the same as --set output.plots=[])")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    _add_set_option(p, "--set simulation.t_final=0.5, --set plant.model=rigid-body, "
                       "--set 'controllers[*].gravity=true'")
    p.set_defaults(func=cmd_simulate)
    return p


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run every controller of an experiment file; write results, figures and tables."""
    from scara_control.experiments.config import load_config, parse_overrides
    from scara_control.experiments.run import run_experiment

    overrides = parse_overrides(args.overrides)
    if args.no_plots:
        overrides["output.plots"] = []
    exp = load_config(args.config, overrides=overrides)
    run_experiment(exp, out_dir=args.out, quiet=args.quiet, force=args.force)
    return 0


# ============================================================================ init
def add_init_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("init", help="write a commented example experiment file",
                       description="Write the thesis FSMC experiment with every key commented.")
    p.add_argument("--out", metavar="FILE", default=DEFAULT_INIT_FILE, help="file to write (default: %(default)s)")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_init)
    return p


def cmd_init(args: argparse.Namespace) -> int:
    """Write the commented example experiment."""
    from scara_control.experiments.config import EXAMPLE_CONFIG, ConfigError

    out = Path(args.out)
    if out.exists() and not args.force:
        raise ConfigError(f"{out} already exists; use --force to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(EXAMPLE_CONFIG, encoding="utf-8")
    print(f"wrote {out}; run it with: scara simulate {out}")
    return 0


# ============================================================================ sweep
def add_sweep_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "sweep", help="run a Monte Carlo or grid sweep of an experiment (on Dask)",
        description="Run every controller of an experiment file on every parameter set of its [sweep] table "
                    "(docs/study_payload_and_disturbance.md). Chunks are written to DIR/chunks as they finish; "
                    "at the end runs.parquet, summary.csv, summary.md, figures/ and report.html.",
    )
    p.add_argument("config", metavar="CONFIG", help="sweep config (TOML): an experiment plus a [sweep] table")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: the config's [output] dir, relative to the current directory)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a local "
                            "cluster on this machine). Dask pickles: that scheduler and its workers run the code they "
                            "are sent and are trusted; use only a cluster of your own")
    where.add_argument("--local", action="store_true", help="run in this process, without Dask (small sweeps, tests)")
    p.add_argument("--workers", metavar="N", type=positive_int, default=None,
                   help="worker processes of the local Dask cluster (default: one per CPU)")
    p.add_argument("--dashboard", action="store_true",
                   help="serve the local cluster's Dask dashboard (on 127.0.0.1; default: none)")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="continue the sweep in DIR: keep its valid chunks, run the others")
    again.add_argument("--force", action="store_true", help="delete the chunks already in DIR and start over")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    _add_set_option(p, "--set sweep.samples=20, --set simulation.t_final=1.0 ([sweep] included)")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a Monte Carlo or grid sweep; write chunks as they finish, then tables, figures and a report."""
    from scara_control.experiments.config import parse_overrides
    from scara_control.experiments.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.config, overrides=parse_overrides(args.overrides))
    run_sweep(sweep, args.out, scheduler=args.scheduler, workers=args.workers, local=args.local, resume=args.resume,
              force=args.force, quiet=args.quiet, dashboard=args.dashboard)
    return 0


# ============================================================================ animate
def add_animate_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("animate", help="animate a saved run (.npz or .parquet) as GIF or MP4",
                       description="Write an animation of a saved run: the arm from above and from the side, "
                                   "with the reference and the path the tool took.")
    p.add_argument("result", metavar="RESULT", help="a result file written by scara simulate/reproduce")
    p.add_argument("--out", default=None, metavar="FILE", help="output .gif or .mp4 (default: RESULT.gif)")
    p.add_argument("--fps", type=positive_float, default=25.0, help="frames per second (default: 25)")
    p.set_defaults(func=cmd_animate)
    return p


def cmd_animate(args: argparse.Namespace) -> int:
    """Animate a saved run (top and side views)."""
    from scara_control.analysis.animation import animate
    from scara_control.sim.result import Result

    result = Result.load(args.result)
    out = Path(args.out) if args.out else Path(args.result).with_suffix(".gif")
    path = animate(result, out, fps=args.fps)
    print(f"wrote {path}")
    return 0


# ============================================================================ plot
_FIGURE_SUFFIXES = tuple(f".{f}" for f in FIGURE_FORMATS)
_OTHER_IMAGE_SUFFIXES = (".bmp", ".jpg", ".jpeg", ".gif", ".tif", ".tiff", ".webp", ".eps", ".ps", ".svgz")
"""Image files we do not write: ``--out fig.jpg`` is refused rather than made a folder named so."""


def _figure_targets(out: str | None, default_dir: Path, stem: str, fmt: str | None) -> tuple[Path, str, str]:
    """``(folder, file stem, format)`` of figures asked for with ``--out`` (a folder, or a file
    whose suffix gives the format) and ``--format``."""
    from scara_control.experiments.config import ConfigError

    if out is not None and Path(out).suffix.lower() in _OTHER_IMAGE_SUFFIXES:
        raise ConfigError(f"unsupported figure format {Path(out).suffix!r} in --out {out}: name the file "
                          f"{', '.join(_FIGURE_SUFFIXES)}, or give a folder")
    if out is not None and Path(out).suffix.lower() in _FIGURE_SUFFIXES:
        path = Path(out)
        implied = path.suffix.lower()[1:]
        if fmt is not None and fmt != implied:
            raise ConfigError(f"--format {fmt} does not match the file name {path.name!r}; rename the file or leave "
                              "out --format")
        return path.parent, path.stem, implied
    return (default_dir if out is None else Path(out)), stem, fmt or "png"


def _save_figures(figures: list[tuple[str, Any]], folder: Path, fmt: str) -> list[Path]:
    """Write ``(name, figure)`` pairs as ``folder/name.fmt`` (each file whole, then renamed)."""
    import os

    from scara_control.analysis.plots import save_figure

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures:
        path = folder / f"{name}.{fmt}"
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
        try:
            save_figure(fig, tmp, fmt)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        paths.append(path)
    return paths


def add_plot_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("plot", help="draw figures of a saved run (.npz or .parquet)",
                       description="Draw figures of a run saved by scara simulate or reproduce: KIND is one of "
                                   "overview, torque, sliding, position, position_error, velocity, velocity_error, "
                                   "gain (repeatable; default overview). Figures are written as "
                                   "<RESULT stem>_<kind>[_<n>].<format> beside RESULT, into --out DIR, or, with "
                                   "--out FILE.png|svg|pdf, under that name.")
    p.add_argument("result", metavar="RESULT", help="a result file written by scara simulate/reproduce")
    p.add_argument("--kind", action="append", default=None, metavar="KIND",
                   help="what to draw (repeatable; default: overview)")
    p.add_argument("--out", default=None, metavar="DIR|FILE", help="output folder, or figure file")
    p.add_argument("--format", choices=FIGURE_FORMATS, default=None, help="figure format (default: png, or FILE's)")
    p.set_defaults(func=cmd_plot)
    return p


def cmd_plot(args: argparse.Namespace) -> int:
    """Figures of one saved run."""
    from scara_control.analysis.plots import PLOT_KINDS
    from scara_control.experiments.config import ConfigError
    from scara_control.experiments.config.schema import suggest
    from scara_control.sim.result import Result

    kinds = tuple(dict.fromkeys(args.kind or ["overview"]))
    for kind in kinds:
        if kind not in PLOT_KINDS:
            raise ConfigError(f"--kind {kind!r} is not a plot kind{suggest(kind, PLOT_KINDS)}; choose from "
                              f"{', '.join(PLOT_KINDS)}")
    result = Result.load(args.result)
    if len(result) < 2:
        raise ConfigError(f"{args.result} holds {len(result)} sample(s): nothing to plot")
    source = Path(args.result)
    folder, stem, fmt = _figure_targets(args.out, source.parent, source.stem, args.format)
    named_file = args.out is not None and Path(args.out).suffix.lower() in _FIGURE_SUFFIXES
    figures = []
    for kind in kinds:
        figs = result.plot(kind)
        figs = figs if isinstance(figs, list) else [figs]
        base = stem if named_file and len(kinds) == 1 else f"{stem}_{kind}"
        figures += [(base if len(figs) == 1 else f"{base}_{k}", f) for k, f in enumerate(figs, 1)]
    paths = _save_figures(figures, folder, fmt)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


# ============================================================================ compare
COMPARE_SIGNALS = {"e": "position error e", "u": "control effort u", "ed": "velocity error ed",
                   "s": "sliding variable s", "q": "position q", "k": "reaching gain k"}
COMPARE_METRICS = ("rmse", "max_abs_e", "peak_abs_u", "tv_per_s")
"""The metrics ``scara compare`` prints (its CSV and Markdown files hold every metric)."""


def add_compare_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("compare", help="overlay saved runs and tabulate their metrics",
                       description="Overlay two or more saved runs (.npz or .parquet): one figure per signal "
                                   "(default: the position error e and the torque u), one panel per joint; print "
                                   "their RMS and peak errors, peak torque and total variation, and write "
                                   "compare_metrics.csv and compare_metrics.md with every metric (docs/metrics.md).")
    p.add_argument("results", metavar="RESULT", nargs="+", help="result files written by scara simulate/reproduce")
    p.add_argument("--signal", action="append", choices=tuple(COMPARE_SIGNALS), default=None,
                   help="signal to overlay (repeatable; default: e and u)")
    p.add_argument("--logy", action="store_true", help="plot |signal| on a log scale")
    p.add_argument("--out", default=".", metavar="DIR", help="output folder (default: the current directory)")
    p.add_argument("--format", choices=FIGURE_FORMATS, default="png", help="figure format")
    p.set_defaults(func=cmd_compare)
    return p


def cmd_compare(args: argparse.Namespace) -> int:
    """Overlays of saved runs, with a metric table."""
    import dataclasses

    from scara_control.analysis.plots import compare
    from scara_control.experiments.config import ConfigError
    from scara_control.metrics import compute_metrics, metrics_table, table_to_csv, table_to_markdown
    from scara_control.model.params import JOINT_NAMES
    from scara_control.sim.result import Result

    if len(args.results) < 2:
        raise ConfigError("compare needs at least two result files (to see one run, use scara plot)")
    results = [Result.load(path) for path in args.results]
    for path, r in zip(args.results, results, strict=True):
        if len(r) < 2:
            raise ConfigError(f"{path} holds {len(r)} sample(s): nothing to compare")
    labels = [r.label for r in results]
    if len(set(labels)) < len(labels):  # the same controller from two experiments: name the files too
        results = [dataclasses.replace(r, meta={**r.meta, "label": f"{r.label} ({path})"})
                   for path, r in zip(args.results, results, strict=True)]
    signals = tuple(dict.fromkeys(args.signal or ["e", "u"]))
    plants = sorted({str(r.meta.get("plant_model", "?")) for r in results})
    where = f"{plants[0]} plant" if len(plants) == 1 else f"plants: {', '.join(plants)}"
    runs = ", ".join(r.label for r in results)
    figures = [(f"compare_{sig}", compare(results, sig, logy=args.logy,
                                          title=f"{COMPARE_SIGNALS[sig]} of {runs} ({where})"))
               for sig in signals]
    folder = Path(args.out)
    paths = _save_figures(figures, folder, args.format)
    metrics = {r.label: compute_metrics(r) for r in results}
    rows = metrics_table(metrics)
    for name, text in (("compare_metrics.csv", table_to_csv(rows)), ("compare_metrics.md", table_to_markdown(metrics))):
        (folder / name).write_text(text, encoding="utf-8")
        paths.append(folder / name)

    width = max(len(label) for label in metrics)
    print(f"{'run':<{width}}  {'metric':<11}" + "".join(f"{jn:>11}" for jn in JOINT_NAMES))
    for m in COMPARE_METRICS:
        for label, met in metrics.items():
            print(f"{label:<{width}}  {m:<11}" + "".join(f"{v:>11.4g}" for v in met[m]))
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


# ============================================================================ presets
def add_presets_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("presets", help="list the robot, controller, start and experiment presets with their values",
                       description="Print what each preset name of a config stands for, as config tables you can "
                                   "copy: the robots ([robot] preset), the controllers' gains ([[controllers]] "
                                   "preset), the start modes ([initial] start) and the experiment presets that "
                                   "scara reproduce runs.")
    p.add_argument("sections", metavar="SECTION", nargs="*", default=[],
                   help="robots, controllers, starts or experiments (default: all)")
    p.add_argument("--json", action="store_true", help="print JSON instead of TOML")
    p.set_defaults(func=cmd_presets)
    return p


def _toml_table(header: str, values: dict[str, Any]) -> list[str]:
    """``[header]`` and one ``key = value`` line per entry (values inline); sub-tables after it."""
    from scara_control.experiments.config.schema import show

    lines = [header]
    subs = {k: v for k, v in values.items() if isinstance(v, dict)}
    lines += [f"{k} = {show(v, None)}" for k, v in values.items() if k not in subs]
    for k, v in subs.items():
        lines += _toml_table(f"[{header.strip('[]')}.{k}]", v)
    return lines


def cmd_presets(args: argparse.Namespace) -> int:
    """The presets and their values."""
    import json

    from scara_control.experiments.catalog import SECTIONS, preset_catalog
    from scara_control.experiments.config import ConfigError
    from scara_control.experiments.config.schema import suggest

    for name in args.sections:
        if name not in SECTIONS:
            raise ConfigError(f"no preset section {name!r}{suggest(name, SECTIONS)}; choose from {', '.join(SECTIONS)}")
    sections = tuple(s for s in SECTIONS if s in args.sections) if args.sections else SECTIONS
    data = preset_catalog(sections)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    out: list[str] = []
    if "robots" in data:
        out.append('# Robots: [robot] preset = "NAME"; any key below can be set in [robot] too.')
        for r in data["robots"]:
            values = {k: v for k, v in r.items() if k not in ("preset", "about")}
            out += ["", f"# {r['about']}", *_toml_table("[robot]", {"preset": r["preset"], **values})]
    if "controllers" in data:
        out += ["", '# Controllers: [[controllers]] type = "TYPE", preset = "NAME"; any gain below can be set too.']
        for c in data["controllers"]:
            body = {k: v for k, v in c.items() if k != "name"}
            out += ["", f"# {c['type']} preset {c['preset']!r} (named {c['name']!r})",
                    *_toml_table("[[controllers]]", body)]
    if "starts" in data:
        out += ["", '# Starts: [initial] start = "MODE".']
        for st in data["starts"]:
            extra = f" = {st['offset']}" if "offset" in st else ""
            out.append(f"start = {json.dumps(st['start']):<15} # {st['about']}{extra}")
    if "experiments" in data:
        out += ["", "# Experiments: load_preset(NAME) in Python; scara reproduce runs them."]
        for e in data["experiments"]:
            out.append(f"# {e['name']}: {', '.join(e['controllers'])} on the {e['plant']} plant ({e['robot']} robot); "
                       f"reference {e['reference']}, start {e['start']}, t_final = {e['t_final']:g} s, dt = "
                       f"{e['dt']:g} s, control_dt = {e['control_dt']:g} s. {e['about']}")
    print("\n".join(out))
    return 0


# ============================================================================ export
_EXPORT_SUFFIXES = {".urdf": "urdf", ".mjcf": "mjcf", ".xml": None}
"""File suffix -> export format (``.xml`` is either; then ``--format`` says which)."""


def add_export_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("export", help="write a robot as URDF or MJCF (the thesis robot, or a config's)",
                       description="Write the robot of CONFIG's [robot] table (default: the thesis robot, Table 4.1) "
                                   "as URDF or MJCF (MuJoCo) XML. The format follows FILE's suffix (.urdf, .mjcf; "
                                   ".xml needs --format); a --format that contradicts the suffix is refused. The file "
                                   "states the robot's g in a comment: the thesis uses g = 10 m/s^2, not 9.81.")
    p.add_argument("config", metavar="CONFIG", nargs="?", default=None,
                   help="experiment file (TOML) whose [robot] to export (default: the thesis robot)")
    p.add_argument("--format", choices=("urdf", "mjcf"), default=None, help="urdf or mjcf (default: from FILE)")
    p.add_argument("--out", required=True, metavar="FILE", help="file to write (.urdf, .mjcf or .xml)")
    _add_set_option(p, "--set robot.payload=1.5 (with CONFIG)")
    p.set_defaults(func=cmd_export)
    return p


def export_format(out: Path, fmt: str | None) -> str:
    """The format of ``scara export --out out [--format fmt]`` (see :func:`add_export_parser`)."""
    from scara_control.experiments.config import ConfigError

    suffix = out.suffix.lower()
    implied = _EXPORT_SUFFIXES.get(suffix)
    if fmt is None and implied is None:
        raise ConfigError(f"cannot tell the format from {out.name!r}: name the file .urdf or .mjcf, or give --format")
    if fmt is not None and suffix in _EXPORT_SUFFIXES and implied not in (None, fmt):
        raise ConfigError(f"--format {fmt} does not match the file name {out.name!r} ({implied}); rename the file "
                          "or leave out --format")
    return fmt or implied  # type: ignore[return-value]


def cmd_export(args: argparse.Namespace) -> int:
    """Write a robot as URDF or MJCF."""
    from scara_control.experiments.config import ConfigError, load_config, parse_overrides
    from scara_control.model.params import Robot

    out = Path(args.out)
    fmt = export_format(out, args.format)
    if args.config is None:
        if args.overrides:
            raise ConfigError("--set needs a CONFIG to change")
        robot, timestep, source = Robot.thesis(), None, "the thesis robot"
    else:
        exp = load_config(args.config, overrides=parse_overrides(args.overrides))
        robot, timestep, source = exp.robot, exp.options.dt, f"the [robot] of {args.config}"
    if fmt == "urdf":
        robot.to_urdf(out)
    else:
        robot.to_mjcf(out, **({} if timestep is None else {"timestep": timestep}))
    print(f"wrote {out} ({fmt.upper()} of {source}, g = {robot.g:g} m/s^2)")
    return 0


# ============================================================================ demo
def add_demo_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help="FK/IK and dynamics of the thesis robot, and a plot",
                       description="Print forward and inverse kinematics and both dynamics models of the thesis "
                                   "robot at one configuration, and write a top-view plot of the arm.")
    p.add_argument("--out", default="scara-demo", help="output folder (default: %(default)s)")
    p.add_argument("--format", choices=FIGURE_FORMATS, default="png", help="figure format")
    p.set_defaults(func=cmd_demo)
    return p


def cmd_demo(args: argparse.Namespace) -> int:
    """Print FK/IK and dynamics of the thesis robot and write a plot of the arm."""
    from scara_control.experiments.demo import run_demo

    run_demo(Path(args.out), fmt=args.format)
    return 0


def add_app_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``scara app``: its arguments live with the page (:mod:`scara_control.app.command`, no Panel import)."""
    from scara_control.app.command import add_app_parser as add

    return add(subparsers)


# ============================================================================ the parser
COMMANDS: tuple[Callable[[Any], argparse.ArgumentParser], ...] = (
    add_reproduce_parser,
    add_simulate_parser,
    add_init_parser,
    add_sweep_parser,
    add_tune_parser,
    add_app_parser,
    add_animate_parser,
    add_plot_parser,
    add_compare_parser,
    add_presets_parser,
    add_export_parser,
    add_demo_parser,
)
"""The subcommands, in the order of ``scara --help``: one ``add_<name>_parser`` each."""


def build_parser() -> argparse.ArgumentParser:
    from scara_control import __version__

    parser = _Parser(prog="scara", description="Simulate and control a 4-DOF SCARA robot arm.")
    parser.add_argument("--version", action="version", version=f"scara-control {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``scara`` command; returns the exit code.

    Ctrl-C ends a command with one line saying what was left and exit code 130. Called as the
    process itself (``argv`` None: the ``scara`` script, ``python -m scara_control.cli``), an
    interrupted command ends the process at once with ``os._exit``, not waiting for a computation
    still running in a worker thread (see :mod:`scara_control.experiments.interrupt`), and a
    finished one ends without a last full garbage collection (below).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _run(args, argv)
    finally:
        if argv is None:
            # The process ends next. Python's shutdown collects the garbage of every object once
            # more (numba's and LLVM's included): 0.08 s of a 0.5 s `scara simulate` (measured,
            # benchmarks/bench_latency.py). Frozen objects are still freed, atexit handlers and
            # file flushes still run; only reference cycles are no longer searched for.
            import gc

            gc.freeze()


def _run(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    try:
        return int(args.func(args))
    except (ValueError, OSError) as exc:  # bad input: one line, exit 2
        msg = str(exc) if not isinstance(exc, OSError) or not exc.filename else f"{exc.strerror}: {exc.filename}"
        sys.stderr.write(f"scara: error: {msg}\n")
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        sys.stderr.write(f"scara: interrupted{': ' + str(exc) if str(exc) else ''}\n")
        if argv is None:
            import os
            import threading

            if threading.active_count() > 1:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
