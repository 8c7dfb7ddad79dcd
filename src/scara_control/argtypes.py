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
    return _integer(text, 1, None, "a positive integer")


def seed(text: str) -> int:
    """An integer in ``[0, 2**63)`` (a NumPy/Optuna seed)."""
    return _integer(text, 0, 2**63, "an integer in [0, 2**63)")


def _integer(text: str, low: int, high: int | None, expected: str) -> int:
    """``int(text)`` in ``[low, high)`` (no upper bound if ``high`` is None), else an error naming ``expected``."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if v < low or (high is not None and v >= high):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return v
