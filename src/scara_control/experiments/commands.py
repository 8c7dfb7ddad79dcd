"""The ``scara simulate`` and ``scara init`` commands: argument parsers and their functions.

``scara simulate CONFIG [--out DIR] [--quiet] [--set KEY=VALUE ...]`` runs an experiment file
(:mod:`.config`, :mod:`.run`); ``scara init [--out FILE] [--force]`` writes the commented example;
``scara sweep CONFIG [--out DIR] [--scheduler ADDRESS | --workers N | --local] [--resume | --force]
[--quiet] [--set KEY=VALUE ...]`` runs a Monte Carlo or grid sweep (:mod:`.sweep`).
Each ``cmd_*`` returns the exit code; bad input raises :class:`~.config.ConfigError` (a
``ValueError``), which ``scara``'s main turns into one line ``scara: error: ...`` and exit code 2.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["add_init_parser", "add_simulate_parser", "add_sweep_parser", "cmd_init", "cmd_simulate", "cmd_sweep",
           "parse_overrides", "DEFAULT_INIT_FILE"]

DEFAULT_INIT_FILE = "experiment.toml"


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["plant.model=rigid-body", "simulation.t_final=0.5"]`` -> ``{"plant.model": "rigid-body", ...}``.

    Each value is read as a TOML value (``0.5``, ``true``, ``[1, 2, 3, 4]``, ``'"text"'``); a value
    that is not valid TOML is taken as a bare string.
    """
    from scara_control.experiments.config import ConfigError

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects KEY=VALUE (e.g. simulation.t_final=0.5), got {item!r}")
        out[key.strip()] = _toml_value(text.strip())
    return out


def _toml_value(text: str) -> Any:
    if "\n" in text:
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run every controller of an experiment file; write results, figures and tables."""
    from scara_control.experiments.config import load_config
    from scara_control.experiments.run import run_experiment

    exp = load_config(args.config, overrides=parse_overrides(args.overrides))
    run_experiment(exp, out_dir=args.out, quiet=args.quiet)
    return 0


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


def add_simulate_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``scara simulate`` on the ``add_subparsers()`` object of the ``scara`` parser."""
    p = subparsers.add_parser(
        "simulate", help="run the experiments of a TOML config",
        description="Run every controller of an experiment file (write one with 'scara init') and write result "
                    "files, figures, metrics.csv, metrics.md and experiment.json.",
    )
    p.add_argument("config", metavar="CONFIG", help="experiment file (TOML)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: the config's [output] dir, relative to the current directory)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="change a config value before validation, e.g. --set simulation.t_final=0.5, "
                        "--set plant.model=rigid-body, --set 'controllers[*].gravity=true' (repeatable; "
                        "values are TOML, or bare strings)")
    p.set_defaults(func=cmd_simulate)
    return p


def add_init_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``scara init`` on the ``add_subparsers()`` object of the ``scara`` parser."""
    p = subparsers.add_parser("init", help="write a commented example experiment file",
                              description="Write the thesis FSMC experiment with every key commented.")
    p.add_argument("--out", metavar="FILE", default=DEFAULT_INIT_FILE, help="file to write (default: %(default)s)")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_init)
    return p


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a Monte Carlo or grid sweep; write chunks as they finish, then tables, figures and a report."""
    from scara_control.experiments.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.config, overrides=parse_overrides(args.overrides))
    run_sweep(sweep, args.out, scheduler=args.scheduler, workers=args.workers, local=args.local, resume=args.resume,
              force=args.force, quiet=args.quiet)
    return 0


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``scara sweep`` on the ``add_subparsers()`` object of the ``scara`` parser."""
    p = subparsers.add_parser(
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
                            "cluster on this machine)")
    where.add_argument("--local", action="store_true", help="run in this process, without Dask (small sweeps, tests)")
    p.add_argument("--workers", metavar="N", type=_positive_int, default=None,
                   help="worker processes of the local Dask cluster (default: one per CPU)")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="continue the sweep in DIR: keep its valid chunks, run the others")
    again.add_argument("--force", action="store_true", help="delete the chunks already in DIR and start over")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="change a config value before validation, [sweep] included, e.g. --set sweep.samples=20, "
                        "--set simulation.t_final=1.0 (repeatable; values are TOML, or bare strings)")
    p.set_defaults(func=cmd_sweep)
    return p
