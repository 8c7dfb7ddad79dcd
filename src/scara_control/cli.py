"""The ``scara`` command line: argument parsing, dispatch, and the one-line error policy.

Every command is a function ``cmd_<name>(args) -> int`` registered in :func:`build_parser`.
Bad input of any kind (arguments, config files, parameters, unreachable targets) ends with one
line ``scara: error: ...`` on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main", "build_parser"]

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit code 2, as argparse's default)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(EXIT_USAGE)


def cmd_demo(args: argparse.Namespace) -> int:
    """Print FK/IK and dynamics of the thesis robot and write a plot of the arm."""
    from scara_control.experiments.demo import run_demo

    run_demo(Path(args.out), fmt=args.format)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Write the robot as URDF or MJCF."""
    from scara_control.model.params import Robot

    robot = Robot.thesis()
    out = Path(args.out)
    if args.format == "urdf":
        robot.to_urdf(out)
    else:
        robot.to_mjcf(out)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from scara_control import __version__

    parser = _Parser(prog="scara", description="Simulate and control a 4-DOF SCARA robot arm.")
    parser.add_argument("--version", action="version", version=f"scara-control {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("demo", help="FK/IK and dynamics of the thesis robot, and a plot")
    p.add_argument("--out", default="scara-demo", help="output folder (default: %(default)s)")
    p.add_argument("--format", choices=("png", "svg", "pdf"), default="png", help="figure format")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("export", help="write the thesis robot as URDF or MJCF")
    p.add_argument("--format", choices=("urdf", "mjcf"), required=True)
    p.add_argument("--out", required=True, metavar="FILE", help="file to write")
    p.set_defaults(func=cmd_export)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``scara`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, OSError) as exc:  # bad input: one line, exit 2
        msg = str(exc) if not isinstance(exc, OSError) or not exc.filename else f"{exc.strerror}: {exc.filename}"
        sys.stderr.write(f"scara: error: {msg}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("scara: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
