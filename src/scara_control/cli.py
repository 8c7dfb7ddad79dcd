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


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Re-run the thesis's experiments and write the checked report."""
    from scara_control.experiments.reproduce import MODELS, reproduce

    models = MODELS if args.model == "both" else (args.model,)
    out = reproduce(args.out, models=models, fmt=args.format, quiet=args.quiet, t_final=args.t_final,
                    animate=args.animate)
    if not args.quiet:
        width = max(len(v["key"]) for v in out.verdicts)
        for v in out.verdicts:
            print(f"  {v['key']:<{width}}  {v['verdict']}")
        print(f"wrote {out.report}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """Animate a saved run (top and side views)."""
    from scara_control.analysis.animation import animate
    from scara_control.sim.result import Result

    result = Result.load(args.result)
    out = Path(args.out) if args.out else Path(args.result).with_suffix(".gif")
    path = animate(result, out, fps=args.fps)
    print(f"wrote {path}")
    return 0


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


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    from scara_control import __version__

    parser = _Parser(prog="scara", description="Simulate and control a 4-DOF SCARA robot arm.")
    parser.add_argument("--version", action="version", version=f"scara-control {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("reproduce", help="re-run the thesis's experiments; write the checked HTML report")
    p.add_argument("--out", default="scara-report", help="output folder (default: %(default)s)")
    p.add_argument("--model", choices=("thesis", "rigid-body", "both"), default="both",
                   help="plant model(s): the thesis's equations, rigid-body physics, or both (default)")
    p.add_argument("--format", choices=("png", "svg", "pdf"), default="png", help="figure format")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--animate", action="store_true", help="also write an animation of the FSMC run (GIF)")
    p.add_argument("--t-final", type=_positive_float, default=None, metavar="SECONDS",
                   help="shorten every run (quick check; default: the thesis's 4 s)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("animate", help="animate a saved run (.npz or .parquet) as GIF or MP4")
    p.add_argument("result", metavar="RESULT", help="a result file written by scara simulate/reproduce")
    p.add_argument("--out", default=None, metavar="FILE", help="output .gif or .mp4 (default: RESULT.gif)")
    p.add_argument("--fps", type=_positive_float, default=25.0, help="frames per second (default: 25)")
    p.set_defaults(func=cmd_animate)

    p = sub.add_parser("demo", help="FK/IK and dynamics of the thesis robot, and a plot")
    p.add_argument("--out", default="scara-demo", help="output folder (default: %(default)s)")
    p.add_argument("--format", choices=("png", "svg", "pdf"), default="png", help="figure format")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("export", help="write the thesis robot as URDF or MJCF")
    p.add_argument("--format", choices=("urdf", "mjcf"), required=True)
    p.add_argument("--out", required=True, metavar="FILE", help="file to write")
    p.set_defaults(func=cmd_export)

    from scara_control.experiments import commands

    commands.add_simulate_parser(sub)
    commands.add_init_parser(sub)
    commands.add_sweep_parser(sub)
    from scara_control.app import add_app_parser

    add_app_parser(sub)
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
