"""Reading typed values out of parsed TOML: the one-line :class:`ConfigError` and its key paths.

A :class:`Context` names the file being read; a :class:`Section` is one TOML table at a key path
that rejects unknown keys (with a did-you-mean) and reads numbers, 4-vectors, choices, strings
and sub-tables, each failure one line naming the file and the key::

    config.toml: controllers[0].lamda: unknown key (did you mean 'lam'?)

Values are checked by the objects' own constructors; :func:`building` re-raises their
``ValueError`` as a :class:`ConfigError` at the key the message names (:func:`locate`).
The builders of :mod:`scara_control.experiments.config` and the ``[sweep]`` reader of
:mod:`scara_control.experiments.sweep` use these.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

__all__ = ["ConfigError", "Context", "Section", "REQUIRED", "show", "suggest", "unknown_key", "is_number",
           "number", "vector", "numbers", "choice", "locate", "building", "parse_toml"]


class ConfigError(ValueError):
    """An experiment config is invalid; the message is one line naming the file and the key."""


REQUIRED = object()
"""Default of a :class:`Section` read that makes the key required."""


def show(value: Any, limit: int | None = 60) -> str:
    """A value as TOML would spell it (inline), shortened to ``limit`` characters (for error
    messages; None: in full). A table is shown as ``a table``."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = json.dumps(value)
    elif isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, int | float):
        text = repr(value)
    elif isinstance(value, dict):
        return "a table"
    elif isinstance(value, list):
        text = "[" + ", ".join(show(v, limit) for v in value) + "]"
    else:
        text = str(value)
    return text if limit is None or len(text) <= limit else text[:limit - 3] + "..."


def suggest(word: str, choices: Any) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(word, [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_key(key: str, allowed: Any, where: str = "") -> str:
    """The message for an unknown key: a did-you-mean, or the allowed keys."""
    hint = suggest(key, allowed)
    return f"unknown key{where}" + (hint or f" (allowed: {', '.join(allowed) or 'none'})")


def is_number(v: Any) -> bool:
    """An int or float, not a bool."""
    return isinstance(v, int | float) and not isinstance(v, bool)


class Context:
    """The file being read: turns (key path, message) into a one-line :class:`ConfigError`."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, path: str, message: str) -> ConfigError:
        text = " ".join(str(message).split())
        return ConfigError(f"{self.source}: {path}: {text}" if path else f"{self.source}: {text}")


def number(ctx: Context, path: str, v: Any) -> int | float:
    """``v`` if it is a number."""
    if not is_number(v):
        raise ctx.error(path, f"expected a number, got {show(v)}")
    return v


def vector(ctx: Context, path: str, v: Any, *, size: int = 4, broadcast: bool = True,
           inf_string: bool = False) -> tuple[Any, ...]:
    """A list of ``size`` numbers, or one number broadcast (when allowed); "inf" strings if allowed."""
    or_inf = ' or "inf"' if inf_string else ""

    def item(p: str, x: Any) -> Any:
        if inf_string and isinstance(x, str) and x.strip().lower() in ("inf", "+inf", "infinity"):
            return math.inf
        if not is_number(x):
            raise ctx.error(p, f"expected a number{or_inf}, got {show(x)}")
        return x

    what = "q1, q2, d3, q4" if size == 4 else "x, y" if size == 2 else ""
    expected = f"{size} numbers" + (f" ({what})" if what else "") + (" or one number" if broadcast else "")
    if isinstance(v, list):
        if len(v) != size:
            raise ctx.error(path, f"expected {expected}, got {len(v)} number{'s' * (len(v) != 1)}")
        return tuple(item(f"{path}[{i}]", x) for i, x in enumerate(v))
    if broadcast and (is_number(v) or (inf_string and isinstance(v, str))):
        return (item(path, v),) * size
    raise ctx.error(path, f"expected {expected}, got {show(v)}")


def numbers(ctx: Context, path: str, v: Any) -> tuple[Any, ...]:
    """A list of numbers of any length."""
    if not isinstance(v, list):
        raise ctx.error(path, f"expected a list of numbers, got {show(v)}")
    return tuple(number(ctx, f"{path}[{i}]", x) for i, x in enumerate(v))


def choice(ctx: Context, path: str, v: Any, choices: Any) -> str:
    """``v`` if it is one of the strings ``choices`` (with a did-you-mean otherwise)."""
    choices = tuple(choices)
    listed = ", ".join(json.dumps(c) for c in choices)
    if not isinstance(v, str):
        raise ctx.error(path, f"expected one of {listed}, got {show(v)}")
    if v not in choices:
        raise ctx.error(path, f"expected one of {listed}, got {show(v)}{suggest(v, choices)}")
    return v


class Section:
    """One TOML table being read: its key path; unknown keys are rejected on construction."""

    def __init__(self, ctx: Context, data: Any, path: str, allowed: Any, *, where: str = "") -> None:
        if not isinstance(data, dict):
            raise ctx.error(path, f"expected a table, got {show(data)}")
        allowed = tuple(allowed)
        for key in data:
            if key not in allowed:
                raise ctx.error(self.join(path, key), unknown_key(key, allowed, where))
        self.ctx, self.data, self.path = ctx, data, path

    @staticmethod
    def join(path: str, key: str) -> str:
        return f"{path}.{key}" if path else key

    def key(self, key: str) -> str:
        """The full key path of ``key`` in this table."""
        return self.join(self.path, key)

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any) -> tuple[Any, bool]:
        """``(value, given)``; a missing key with ``default=REQUIRED`` is an error."""
        if key in self.data:
            return self.data[key], True
        if default is REQUIRED:
            raise self.ctx.error(self.key(key), "missing required key")
        return default, False

    def number(self, key: str, default: Any = REQUIRED) -> Any:
        v, given = self.get(key, default)
        return number(self.ctx, self.key(key), v) if given else v

    def integer(self, key: str, default: Any = REQUIRED) -> Any:
        v, given = self.get(key, default)
        if given and (not isinstance(v, int) or isinstance(v, bool)):
            raise self.ctx.error(self.key(key), f"expected an integer, got {show(v)}")
        return v

    def boolean(self, key: str, default: Any = REQUIRED) -> Any:
        v, given = self.get(key, default)
        if given and not isinstance(v, bool):
            raise self.ctx.error(self.key(key), f"expected true or false, got {show(v)}")
        return v

    def string(self, key: str, default: Any = REQUIRED, choices: Any = None) -> Any:
        v, given = self.get(key, default)
        if not given:
            return v
        if choices is not None:
            return choice(self.ctx, self.key(key), v, choices)
        if not isinstance(v, str):
            raise self.ctx.error(self.key(key), f"expected a string, got {show(v)}")
        return v

    def vector(self, key: str, default: Any = REQUIRED, **kw: Any) -> Any:
        v, given = self.get(key, default)
        return vector(self.ctx, self.key(key), v, **kw) if given else v

    def strings(self, key: str, default: Any, choices: Any) -> tuple[str, ...]:
        """A list of distinct strings, each one of ``choices``."""
        v, given = self.get(key, default)
        if not given:
            return tuple(v)
        if not isinstance(v, list):
            raise self.ctx.error(self.key(key), f"expected a list of strings, got {show(v)}")
        out = tuple(choice(self.ctx, f"{self.key(key)}[{i}]", x, choices) for i, x in enumerate(v))
        for i, x in enumerate(out):
            if x in out[:i]:
                raise self.ctx.error(f"{self.key(key)}[{i}]", f"{show(x)} is listed twice")
        return out

    def table(self, key: str) -> Any:
        """The raw sub-table (a dict) or None; its keys are checked by the caller's Section."""
        v = self.data.get(key)
        if v is not None and not isinstance(v, dict):
            raise self.ctx.error(self.key(key), f"expected a table, got {show(v)}")
        return v

    def tables(self, key: str, *, required: bool = False) -> list[dict[str, Any]] | None:
        """An array of tables (``[[key]]``), or None if absent."""
        if key not in self.data:
            if required:
                raise self.ctx.error(self.key(key), f"missing required key (at least one [[{self.key(key)}]] table)")
            return None
        v = self.data[key]
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.ctx.error(self.key(key), f"expected an array of tables ([[{self.key(key)}]]), got {show(v)}")
        return v


def locate(message: str, keys: Mapping[str, str], default: str, *, search: bool) -> str:
    """The config path of the key a constructor's ``ValueError`` message is about.

    The message names its field first (``"K[3] must be positive"``, ``"Quintic: tf ..."``,
    ``"friction.v_s = ..."``); failing that (with ``search``), the key named earliest in it.
    """
    body = re.sub(r"^[A-Za-z]\w*: ", "", message)
    m = re.match(r"(?:\w+\.)?(\w+)", body)
    if m and m.group(1) in keys:
        return keys[m.group(1)]
    if search:
        hits = [(mm.start(), path) for name, path in keys.items()
                if (mm := re.search(rf"\b{re.escape(name)}\b", body))]
        if hits:
            return min(hits)[1]
    return default


@contextmanager
def building(ctx: Context, default_path: str, keys: Mapping[str, str] | None = None, *,
             search: bool = True) -> Iterator[None]:
    """Re-raise a constructor's ``ValueError`` as a :class:`ConfigError` at the key it names."""
    try:
        yield
    except ConfigError:
        raise
    except ValueError as exc:
        path = locate(str(exc), keys or {}, default_path, search=search)
        raise ctx.error(path, str(exc)) from None


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """``tomllib.loads``, its syntax errors as one :class:`ConfigError` naming ``source`` and the line."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise Context(source).error("", f"invalid TOML: {exc}") from None
