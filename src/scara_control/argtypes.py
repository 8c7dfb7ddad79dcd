"""Argument types of the ``scara`` command line (``type=`` of :mod:`argparse`), shared by every
subcommand: each raises :class:`argparse.ArgumentTypeError` with a message naming the expected
kind, which argparse turns into one ``scara ...: error:`` line and exit code 2."""

from __future__ import annotations

import argparse

__all__ = ["positive_float", "positive_int", "seed"]


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def seed(text: str) -> int:
    """An integer in ``[0, 2**63)`` (a NumPy/Optuna seed)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2**63), got {text!r}") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2**63), got {text!r}")
    return v
