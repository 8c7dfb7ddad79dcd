"""The ``scara simulate`` and ``scara init`` commands: argument parsers and their functions.

``scara simulate CONFIG [--out DIR] [--quiet] [--set KEY=VALUE ...]`` runs an experiment file
(:mod:`.config`, :mod:`.run`); ``scara init [--out FILE] [--force]`` writes the commented example.
Each ``cmd_*`` returns the exit code; bad input raises :class:`~.config.ConfigError` (a
``ValueError``), which ``scara``'s main turns into one line ``scara: error: ...`` and exit code 2.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["add_init_parser", "add_simulate_parser", "cmd_init", "cmd_simulate", "parse_overrides",
           "DEFAULT_INIT_FILE"]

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
