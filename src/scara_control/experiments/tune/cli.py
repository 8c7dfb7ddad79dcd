"""The ``scara tune`` command: its argument parser and its function.

``scara tune CONFIG [--out DIR] [--trials N] [--workers N] [--storage URL] [--resume] [--seed S]
[--quiet] [--set KEY=VALUE ...]``. Nothing here imports Optuna: it is imported when the command
runs. Bad input raises :class:`~scara_control.experiments.config.ConfigError` (a ``ValueError``),
which ``scara``'s main turns into one line ``scara: error: ...`` and exit code 2.
"""

from __future__ import annotations

import argparse
from typing import Any

from scara_control.argtypes import positive_int, seed

__all__ = ["add_tune_parser", "cmd_tune"]


def cmd_tune(args: argparse.Namespace) -> int:
    """Tune the gains of the config's controller; write best.toml, tables, figures and report.html."""
    from scara_control.experiments.config import parse_overrides
    from scara_control.experiments.tune.problem import load_tuning
    from scara_control.experiments.tune.study import run_tuning

    overrides = parse_overrides(args.overrides)
    if args.trials is not None:
        overrides["tune.trials"] = args.trials
    if args.seed is not None:
        overrides["tune.seed"] = args.seed
    tuning = load_tuning(args.config, overrides=overrides)
    run_tuning(tuning, args.out, workers=args.workers, storage=args.storage, resume=args.resume, quiet=args.quiet)
    return 0


def add_tune_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``scara tune`` on the ``add_subparsers()`` object of the ``scara`` parser."""
    p = subparsers.add_parser(
        "tune", help="tune a controller's gains on Optuna (robust, multi-objective, resumable, parallel)",
        description="Tune the gains of the one controller of a tuning config (an experiment plus [tune] and "
                    "[uncertainty]; see docs/study_tuning.md) on its training samples, validate the best and the "
                    "Pareto trials on held-out samples, and write best.toml, trials.parquet, pareto.csv, "
                    "holdout.csv, figures/ and report.html.",
    )
    p.add_argument("config", metavar="CONFIG", help="tuning config (TOML)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: the config's [output] dir, else scara-tune)")
    p.add_argument("--trials", metavar="N", type=positive_int, default=None,
                   help="total number of trials of the study (default: [tune] trials)")
    p.add_argument("--workers", metavar="N", type=positive_int, default=1,
                   help="worker processes on this machine (default: 1, in this process; each uses "
                        "CPUs/N threads for its simulations)")
    p.add_argument("--storage", metavar="URL", default=None,
                   help="Optuna storage: journal:PATH, a .db file (SQLite), or any Optuna storage URL "
                        "(postgresql://..., mysql://..., redis://..., grpc://HOST:PORT); default DIR/study.journal")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in the storage (or join it from another process or machine)")
    p.add_argument("--seed", metavar="S", type=seed, default=None, help="sampler seed (default: [tune] seed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="change a config value before validation, [tune] included, e.g. --set tune.trials=20 "
                        "(repeatable; values are TOML, or bare strings)")
    p.set_defaults(func=cmd_tune)
    return p
