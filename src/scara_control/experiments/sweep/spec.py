"""The ``[sweep]`` table: what is varied, how, and which metrics are summarised.

:func:`read_spec` validates it into a :class:`SweepSpec` of :class:`Parameter` objects, each
error one line naming the key (``sweep.parameters[0].high: must be greater than low = 0.0``).
How the values are drawn lives in :mod:`.sampling`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from scara_control.experiments.config.schema import Context, Section, is_number, show
from scara_control.metrics.streaming import METRIC_NAMES, N_STREAMING

__all__ = ["SWEEP_MODES", "SAMPLERS", "DISTRIBUTIONS", "DEFAULT_METRICS", "TABLE_METRICS", "DEFAULT_CHUNK_SIZE",
           "Parameter", "SweepSpec", "read_spec"]

SWEEP_MODES = ("monte-carlo", "grid")
SAMPLERS = ("sobol", "lhs", "random")
"""``[sweep] sampler`` of a Monte Carlo sweep: a scrambled Sobol' sequence (the default), a Latin
hypercube (both space-filling, :mod:`scipy.stats.qmc`) or independent draws (see :mod:`.sampling`)."""
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
DEFAULT_METRICS = ("max_abs_e", "rmse", "tv_per_s", "peak_abs_u", "control_energy")
TABLE_METRICS: tuple[str, ...] = METRIC_NAMES[:N_STREAMING]
"""Metrics in every row: all that the batch simulator computes in its loop (docs/metrics.md)."""
DEFAULT_CHUNK_SIZE = 64
"""Runs per chunk unless ``[sweep] chunk_size`` says: a multiple of the batch kernel's 16 lanes
(:data:`scara_control.sim._kernels.LANES`), so that no block of a chunk runs half empty."""

_SWEEP_KEYS = ("mode", "samples", "seed", "sampler", "chunk_size", "metrics", "parameters")
_DIST_KEYS = {
    "uniform": ("low", "high", "scale"),
    "loguniform": ("low", "high", "scale"),
    "normal": ("mean", "std", "scale"),
    "choice": ("values",),
}
_GRID_KEYS = ("key", "values", "scale")
_NOT_SWEPT = {"sweep": "the [sweep] table itself", "name": "the sweep's label", "output": "the output options"}
_MAX_SEED = 2**63


@dataclass(frozen=True)
class Parameter:
    """One swept config value.

    ``distribution`` is ``"uniform"`` (``low``, ``high``), ``"normal"`` (``mean``, ``std``),
    ``"loguniform"`` (``low > 0``, ``high``), ``"choice"`` (``values``, equally likely) or
    ``"grid"`` (``values``, every one). With ``scale`` (4 numbers) the config value is the
    vector ``value * scale`` (e.g. one level for a per-joint disturbance amplitude) and the
    tables hold the scalar ``value``.
    """

    key: str
    distribution: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple[Any, ...] | None = None
    scale: tuple[float, ...] | None = None

    @property
    def numeric(self) -> bool:
        """True if the values are numbers (so they can be binned and plotted on an axis)."""
        if self.values is None:
            return True
        return all(is_number(v) for v in self.values)

    def config_value(self, value: Any) -> Any:
        """What the config gets for the table value ``value``."""
        if self.scale is None:
            return value
        return [value * s for s in self.scale]

    def label(self) -> str:
        """``uniform(0, 5)``, ``grid[0, 1, 2]`` and so on (with ``x [s1, ...]`` if scaled)."""
        if self.distribution in ("uniform", "loguniform"):
            text = f"{self.distribution}({self.low:g}, {self.high:g})"
        elif self.distribution == "normal":
            text = f"normal({self.mean:g}, {self.std:g})"
        else:
            text = f"{self.distribution}[{', '.join(show(v) for v in self.values or ())}]"
        if self.scale is not None:
            text += " x [" + ", ".join(f"{s:g}" for s in self.scale) + "]"
        return text

    def extremes(self) -> tuple[tuple[str, Any], ...]:
        """``(field, value)`` pairs checked on their own when the sweep is loaded: the bounds, the
        mean, or every listed value."""
        if self.values is not None:
            return tuple((f"values[{i}]", v) for i, v in enumerate(self.values))
        if self.distribution == "normal":
            return (("mean", self.mean),)
        return (("low", self.low), ("high", self.high))

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"key": self.key, "distribution": self.distribution}
        for f in ("low", "high", "mean", "std"):
            if getattr(self, f) is not None:
                out[f] = getattr(self, f)
        if self.values is not None:
            out["values"] = list(self.values)
        if self.scale is not None:
            out["scale"] = list(self.scale)
        return out


@dataclass(frozen=True)
class SweepSpec:
    """The validated ``[sweep]`` table. ``samples``: number of parameter sets (for a grid, the
    size of the Cartesian product). ``sampler``: how Monte Carlo values are drawn (None for a grid)."""

    mode: str
    samples: int
    seed: int
    chunk_size: int
    metrics: tuple[str, ...]
    parameters: tuple[Parameter, ...]
    sampler: str | None = None

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.parameters)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(p.values or ()) for p in self.parameters)


def _finite(ctx: Context, sec: Section, key: str) -> float:
    v = sec.number(key)
    if not math.isfinite(v):
        raise ctx.error(sec.key(key), f"must be finite, got {show(v)}")
    return v


def _values(ctx: Context, sec: Section, *, grid: bool) -> tuple[Any, ...]:
    path = sec.key("values")
    v = sec.data.get("values")
    if v is None:
        raise ctx.error(path, "missing required key (a list of values)")
    if not isinstance(v, list) or not v:
        raise ctx.error(path, f"expected a non-empty list of values, got {show(v)}")
    kinds = set()
    for i, x in enumerate(v):
        if is_number(x):
            if isinstance(x, float) and not math.isfinite(x):
                raise ctx.error(f"{path}[{i}]", f"must be finite, got {show(x)}")
            kinds.add("number")
        elif isinstance(x, bool):
            kinds.add("boolean")
        elif isinstance(x, str):
            kinds.add("string")
        else:
            raise ctx.error(f"{path}[{i}]", f"expected a number, string or boolean, got {show(x)}")
    if len(kinds) > 1:
        raise ctx.error(path, f"values must all be of one type (numbers, strings or booleans), got {show(v)}")
    for i, x in enumerate(v):
        if any(type(x) is type(y) and x == y for y in v[:i]) or (is_number(x) and any(
                is_number(y) and x == y for y in v[:i])):
            what = "a grid point would run twice" if grid else "list each value once"
            raise ctx.error(f"{path}[{i}]", f"{show(x)} is listed twice ({what})")
    if kinds == {"number"} and any(isinstance(x, float) for x in v):
        v = [float(x) for x in v]  # one column type
    return tuple(v)


def _read_parameter(ctx: Context, data: Any, path: str, mode: str) -> Parameter:
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a table, got {show(data)}")
    if "key" not in data:
        raise ctx.error(f"{path}.key", "missing required key (a dotted config path, e.g. \"robot.payload\")")
    if mode == "grid":
        if "distribution" in data:
            raise ctx.error(f"{path}.distribution", 'a grid parameter takes values = [...], not a distribution '
                                                    '(or use mode = "monte-carlo")')
        sec = Section(ctx, data, path, _GRID_KEYS, where=' for mode = "grid"')
        dist = "grid"
    else:
        if "distribution" not in data:
            listed = ", ".join(json.dumps(d) for d in DISTRIBUTIONS)
            hint = " (values = [...] is for mode = \"grid\", or distribution = \"choice\")" if "values" in data else ""
            raise ctx.error(f"{path}.distribution", f"missing required key (one of {listed}){hint}")
        head = Section(ctx, {k: data[k] for k in ("key", "distribution")}, path, ("key", "distribution"))
        dist = head.string("distribution", choices=DISTRIBUTIONS)
        sec = Section(ctx, data, path, ("key", "distribution", *_DIST_KEYS[dist]),
                      where=f" for distribution {json.dumps(dist)}")
    key = sec.string("key")
    if not key.strip():
        raise ctx.error(sec.key("key"), "must not be empty")
    key = key.strip()
    root = key.split(".")[0].split("[")[0]
    if root in _NOT_SWEPT:
        raise ctx.error(sec.key("key"), f"{json.dumps(key)}: {_NOT_SWEPT[root]} cannot be swept")
    kw: dict[str, Any] = {"key": key, "distribution": dist}
    if dist in ("uniform", "loguniform"):
        kw["low"], kw["high"] = _finite(ctx, sec, "low"), _finite(ctx, sec, "high")
        if not kw["low"] < kw["high"]:
            raise ctx.error(sec.key("high"), f"must be greater than low = {show(kw['low'])}, got {show(kw['high'])}")
        if dist == "loguniform" and kw["low"] <= 0:
            raise ctx.error(sec.key("low"), f"must be positive for a log-uniform distribution, got {show(kw['low'])}")
        kw["low"], kw["high"] = float(kw["low"]), float(kw["high"])
    elif dist == "normal":
        kw["mean"], kw["std"] = float(_finite(ctx, sec, "mean")), float(_finite(ctx, sec, "std"))
        if kw["std"] <= 0:
            raise ctx.error(sec.key("std"), f"must be positive, got {show(kw['std'])}")
    else:
        kw["values"] = _values(ctx, sec, grid=dist == "grid")
    if "scale" in sec:
        kw["scale"] = tuple(float(x) for x in sec.vector("scale", broadcast=False))
        if any(not math.isfinite(x) for x in kw["scale"]):
            raise ctx.error(sec.key("scale"), f"must be finite, got {show(sec.data['scale'])}")
        if kw.get("values") is not None and not all(is_number(x) for x in kw["values"]):
            raise ctx.error(sec.key("scale"), "scale multiplies numbers; the values are not numbers")
    return Parameter(**kw)


def read_spec(ctx: Context, data: Any) -> SweepSpec:
    """The :class:`SweepSpec` of a ``[sweep]`` table (``data``; None if the config has none)."""
    if data is None:
        raise ctx.error("sweep", "missing required table [sweep] (a sweep config is an experiment config plus "
                                 "[sweep]; see studies/payload_and_disturbance.toml)")
    sec = Section(ctx, data, "sweep", _SWEEP_KEYS)
    mode = sec.string("mode", "monte-carlo", SWEEP_MODES)
    if mode == "grid":
        for key in ("samples", "sampler"):
            if key in sec:
                raise ctx.error(sec.key(key), 'only for mode = "monte-carlo" (a grid runs every point of the '
                                              'Cartesian product of the values)')
    tables = sec.tables("parameters") or []
    params = tuple(_read_parameter(ctx, t, f"sweep.parameters[{i}]", mode) for i, t in enumerate(tables))
    for i, p in enumerate(params):
        for j in range(i):
            if params[j].key == p.key:
                raise ctx.error(f"sweep.parameters[{i}].key", f"{json.dumps(p.key)} is already swept by "
                                                              f"sweep.parameters[{j}]")
    sampler = None
    if mode == "grid":
        if not params:
            raise ctx.error(sec.key("parameters"), "a grid needs at least one [[sweep.parameters]] table")
        samples = math.prod(len(p.values or ()) for p in params)
    else:
        samples = sec.integer("samples")
        if samples < 1:
            raise ctx.error(sec.key("samples"), f"must be at least 1, got {samples}")
        sampler = sec.string("sampler", SAMPLERS[0], SAMPLERS)
    seed = sec.integer("seed", 0)
    if not 0 <= seed < _MAX_SEED:
        raise ctx.error(sec.key("seed"), f"must be an integer in [0, 2**63), got {seed}")
    chunk_size = sec.integer("chunk_size", DEFAULT_CHUNK_SIZE)
    if chunk_size < 1:
        raise ctx.error(sec.key("chunk_size"), f"must be at least 1, got {chunk_size}")
    if "metrics" in sec:
        raw = sec.data["metrics"]
        if isinstance(raw, list):
            for i, m in enumerate(raw):
                if m == "hf_power_fraction":
                    raise ctx.error(f"{sec.key('metrics')}[{i}]", '"hf_power_fraction" needs the whole torque series, '
                                                                  "which a sweep does not keep")
        metrics = sec.strings("metrics", DEFAULT_METRICS, TABLE_METRICS)
        if not metrics:
            raise ctx.error(sec.key("metrics"), "expected at least one metric")
    else:
        metrics = DEFAULT_METRICS
    return SweepSpec(mode=mode, samples=samples, seed=seed, chunk_size=chunk_size, metrics=metrics,
                     parameters=params, sampler=sampler)
