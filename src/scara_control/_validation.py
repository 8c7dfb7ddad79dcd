"""Input-checking helpers shared by every layer: one clear ``ValueError`` naming what is wrong.

These never use ``assert`` (which vanishes under ``python -O``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "as_joint_array",
    "check_finite",
    "check_positive",
    "check_nonnegative",
    "check_vector",
    "plain_once",
    "shown",
]


def shown(value: Any, limit: int = 60) -> str:
    """``repr(value)`` on one line and at most ``limit`` characters, for error messages (an
    array's repr spans lines; a message is one line)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def plain_once(obj: Any, attr: str, build: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``build()`` of a frozen dataclass instance, computed on the first call and kept as
    ``obj.<attr>``; every call returns a new (shallow) copy, as ``build()`` itself would.

    For the plain-data summaries (``to_dict``, ``describe``) that every ``simulate()`` call puts in
    its metadata: each walked ``dataclasses.fields`` again (7 us of the call's fixed cost, measured).
    A frozen instance cannot change, so neither can its summary; ``dataclasses.replace`` builds a
    new instance with no kept copy.
    """
    kept = obj.__dict__.get(attr)
    if kept is None:
        kept = build()
        obj.__dict__[attr] = kept  # frozen: not through __setattr__
    return dict(kept)


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise ``ValueError`` if it is not a finite real number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {shown(value)}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {shown(value)}")
    return v


def check_positive(name: str, value: float) -> float:
    """Return ``value`` as float, or raise ``ValueError`` unless it is finite and > 0."""
    v = check_finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {shown(value)}")
    return v


def check_nonnegative(name: str, value: float) -> float:
    """Return ``value`` as float, or raise ``ValueError`` unless it is finite and >= 0."""
    v = check_finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be non-negative, got {shown(value)}")
    return v


def check_vector(
    name: str,
    value: float | Sequence[float] | np.ndarray,
    size: int = 4,
    *,
    positive: bool = False,
    nonnegative: bool = False,
) -> tuple[float, ...]:
    """Return a length-``size`` tuple of finite floats; a scalar is broadcast.

    Raises ``ValueError`` naming ``name`` (and the offending index) if the shape is wrong or an
    entry is not finite (or not positive / non-negative when asked).
    """
    arr = np.asarray(value, dtype=object)
    if arr.ndim == 0:
        items = [arr.item()] * size
    elif arr.ndim == 1 and arr.shape[0] == size:
        items = list(arr)
    else:
        raise ValueError(f"{name} must be a scalar or a sequence of {size} numbers, got shape {arr.shape}")
    out = []
    for i, item in enumerate(items):
        label = f"{name}[{i}]"
        if positive:
            out.append(check_positive(label, item))
        elif nonnegative:
            out.append(check_nonnegative(label, item))
        else:
            out.append(check_finite(label, item))
    return tuple(out)


def as_joint_array(name: str, value: object, *, width: int = 4) -> tuple[np.ndarray, bool]:
    """Convert joint data of shape ``(width,)`` or ``(n, width)`` to a C-contiguous float64 array.

    Returns ``(array_2d, was_single)`` where ``array_2d`` always has shape ``(n, width)``.
    Raises ``ValueError`` naming ``name`` for a wrong shape or non-finite entries.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric with shape ({width},) or (n, {width})") from None
    if arr.ndim == 1 and arr.shape[0] == width:
        single = True
        arr = arr.reshape(1, width)
    elif arr.ndim == 2 and arr.shape[1] == width:
        single = False
    else:
        raise ValueError(f"{name} must have shape ({width},) or (n, {width}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return np.ascontiguousarray(arr), single
