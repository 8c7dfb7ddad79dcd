"""The override language of ``--set``: dotted key paths into the raw config, set before validation.

``plant.model``, ``controllers[1].Q``, ``controllers[*].gravity`` (every entry of an array),
``perturbations.friction.viscous`` (missing tables on the way are created). :func:`parse_overrides`
reads the command line's ``KEY=VALUE`` items (values are TOML, or bare strings) and
:func:`apply_overrides` applies them to a copy of the parsed TOML. The result is validated when
it is built, like a file, so a misspelt key is reported with a did-you-mean there.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Mapping
from typing import Any

from scara_control.experiments.config.schema import ConfigError

__all__ = ["apply_overrides", "parse_overrides", "parse_path", "toml_value"]

_SEGMENT = re.compile(r"([A-Za-z_][\w-]*)((?:\[(?:\d+|\*)\])*)")


def parse_path(path: str) -> list[str | int]:
    """``"controllers[1].Q"`` -> ``["controllers", 1, "Q"]`` (``"*"`` for ``[*]``)."""
    if not isinstance(path, str) or not path:
        raise ConfigError(f"override {path!r}: expected a dotted key path such as 'simulation.dt'")
    parts: list[str | int] = []
    for segment in path.split("."):
        m = _SEGMENT.fullmatch(segment.strip())
        if not m:
            raise ConfigError(
                f"override {path!r}: invalid path segment {segment!r} (use e.g. 'plant.model', "
                "'controllers[1].Q', 'controllers[*].gravity')"
            )
        parts.append(m.group(1))
        for idx in re.findall(r"\[(\d+|\*)\]", m.group(2)):
            parts.append("*" if idx == "*" else int(idx))
    return parts


def _is_key(part: str | int) -> bool:
    """A table key (as opposed to an array index or ``*``)."""
    return isinstance(part, str) and part != "*"


def _set_path(node: Any, parts: list[str | int], value: Any, path: str, done: str) -> None:
    head, rest = parts[0], parts[1:]
    if _is_key(head):
        here = f"{done}.{head}" if done else str(head)
        if not isinstance(node, dict):
            raise ConfigError(f"override {path!r}: {done} is not a table")
        if not rest:
            node[head] = copy.deepcopy(value)
            return
        if head not in node:
            if not _is_key(rest[0]):
                raise ConfigError(f"override {path!r}: {here} does not exist")
            node[head] = {}
        _set_path(node[head], rest, value, path, here)
        return
    if not isinstance(node, list):
        raise ConfigError(f"override {path!r}: {done} is not an array")
    if head == "*":
        indices = range(len(node))
        if not node:
            raise ConfigError(f"override {path!r}: {done} is empty")
    else:
        if head >= len(node):
            n = len(node)
            size = "is empty" if n == 0 else f"has {n} entr{'y' if n == 1 else 'ies'} (indices 0..{n - 1})"
            raise ConfigError(f"override {path!r}: {done} {size}")
        indices = range(head, head + 1)
    for i in indices:
        if not rest:
            node[i] = copy.deepcopy(value)
        else:
            _set_path(node[i], rest, value, path, f"{done}[{i}]")


def apply_overrides(raw: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of the raw config with dotted paths set, e.g. ``{"plant.model": "rigid-body",
    "controllers[1].Q": [30, 30, 30, 10], "controllers[*].gravity": True}``.

    Missing tables on the way are created (``"perturbations.friction.viscous"``); array entries
    must exist. The result is validated when it is built, like a file. Raises
    :class:`ConfigError` naming an invalid path.
    """
    if not isinstance(raw, dict):
        raise ConfigError(f"apply_overrides needs the raw config dict, got {type(raw).__name__}")
    out = copy.deepcopy(raw)
    for path, value in overrides.items():
        _set_path(out, parse_path(path), value, path, "")
    return out


def toml_value(text: str) -> Any:
    """``text`` read as a TOML value (``0.5``, ``true``, ``[1, 2]``, ``'"x"'``), else the bare string."""
    if "\n" in text:
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["plant.model=rigid-body", "simulation.t_final=0.5"]`` -> ``{"plant.model": "rigid-body", ...}``.

    Each value is read as a TOML value (:func:`toml_value`); a value that is not valid TOML is
    taken as a bare string.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects KEY=VALUE (e.g. simulation.t_final=0.5), got {item!r}")
        out[key.strip()] = toml_value(text.strip())
    return out
