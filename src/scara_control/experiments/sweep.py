"""Monte Carlo and grid sweeps of an experiment: many runs, in chunks, resumable, on Dask.

A sweep config is an experiment config (:mod:`.config`) plus a ``[sweep]`` table that names the
parameters to vary (any dotted override path, e.g. ``robot.payload``,
``controllers[*].model_error.m2``) and how: random draws (``mode = "monte-carlo"``) or the
Cartesian product of value lists (``mode = "grid"``). Every controller of the experiment runs
every parameter set ("sample"); run ``controller * n_samples + sample`` is ``run_id``.

* :func:`load_sweep` / :func:`load_sweep_text` read and validate it (one-line
  :class:`~.config.ConfigError` naming the key; one experiment is built per distinct parameter
  set, so a path that does not apply or a value out of range fails before anything runs).
* The parameter values of a sample come from ``numpy.random.default_rng([seed, sample, 0])``
  and its noise seed (``perturbations.seed``) from ``SeedSequence([seed, sample, 1])``: the sweep
  is a function of (config, seed) alone, independent of chunking, scheduling and the number
  of samples (sample 7 is the same in a sweep of 10 or of 10 000).
* :func:`run_chunk` is the unit of work: a pure function (config text, ``--set`` overrides,
  run ids of one controller) -> a :class:`pandas.DataFrame` of one row per run (one
  :func:`~scara_control.sim.batch.simulate_batch` call per control law and timing).
* :func:`run_sweep` runs the chunks (on a Dask cluster, or in this process), writes each one
  atomically as it finishes (``OUT/chunks/chunk-<index>.parquet``, by the client only), and
  at the end ``runs.parquet``, ``summary.csv``/``.md``, figures and ``report.html``
  (:mod:`.sweep_report`). ``resume=True`` keeps the valid chunks already written, so an
  interrupted sweep continues without losing or repeating runs; ``OUT/sweep.json`` (the
  manifest) refuses to resume a different sweep.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import sys
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from scara_control.experiments.config import (
    ConfigError,
    Experiment,
    _Ctx,
    _parse,
    _Section,
    _show,
    apply_overrides,
    build_experiment,
    plain_data,
    read_config_file,
)
from scara_control.metrics import streaming as MK

__all__ = [
    "DEFAULT_METRICS",
    "DISTRIBUTIONS",
    "SWEEP_MODES",
    "Chunk",
    "Parameter",
    "Sweep",
    "SweepOutput",
    "SweepSpec",
    "load_sweep",
    "load_sweep_text",
    "run_chunk",
    "run_sweep",
]

SWEEP_MODES = ("monte-carlo", "grid")
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
DEFAULT_METRICS = ("max_abs_e", "rmse", "tv_per_s", "peak_abs_u", "control_energy")
TABLE_METRICS: tuple[str, ...] = MK.METRIC_NAMES[:MK.N_STREAMING]
"""Metrics in every row: all that the batch simulator computes in its loop (docs/metrics.md)."""
DEFAULT_CHUNK_SIZE = 25
MANIFEST_FORMAT = "scara-sweep/1"
MANIFEST_FILE = "sweep.json"
CHUNK_DIR = "chunks"

_SWEEP_KEYS = ("mode", "samples", "seed", "chunk_size", "metrics", "parameters")
_DIST_KEYS = {
    "uniform": ("low", "high", "scale"),
    "loguniform": ("low", "high", "scale"),
    "normal": ("mean", "std", "scale"),
    "choice": ("values",),
}
_GRID_KEYS = ("key", "values", "scale")
_NOT_SWEPT = {"sweep": "the [sweep] table itself", "name": "the sweep's label", "output": "the output options"}
_MAX_SEED = 2**63


# ============================================================================ the [sweep] table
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
        return all(_is_number(v) for v in self.values)

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (Monte Carlo); exactly one draw from ``rng`` per call."""
        if self.distribution == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.distribution == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        if self.distribution == "normal":
            return float(rng.normal(self.mean, self.std))
        if self.distribution == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        raise ValueError(f"{self.key}: a grid parameter is not drawn")  # pragma: no cover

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
            text = f"{self.distribution}[{', '.join(_show(v) for v in self.values or ())}]"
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
    size of the Cartesian product)."""

    mode: str
    samples: int
    seed: int
    chunk_size: int
    metrics: tuple[str, ...]
    parameters: tuple[Parameter, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.parameters)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(p.values or ()) for p in self.parameters)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _finite(ctx: _Ctx, sec: _Section, key: str) -> float:
    v = sec.number(key)
    if not math.isfinite(v):
        raise ctx.error(sec.key(key), f"must be finite, got {_show(v)}")
    return v


def _values(ctx: _Ctx, sec: _Section, *, grid: bool) -> tuple[Any, ...]:
    path = sec.key("values")
    v = sec.data.get("values")
    if v is None:
        raise ctx.error(path, "missing required key (a list of values)")
    if not isinstance(v, list) or not v:
        raise ctx.error(path, f"expected a non-empty list of values, got {_show(v)}")
    kinds = set()
    for i, x in enumerate(v):
        if _is_number(x):
            if isinstance(x, float) and not math.isfinite(x):
                raise ctx.error(f"{path}[{i}]", f"must be finite, got {_show(x)}")
            kinds.add("number")
        elif isinstance(x, bool):
            kinds.add("boolean")
        elif isinstance(x, str):
            kinds.add("string")
        else:
            raise ctx.error(f"{path}[{i}]", f"expected a number, string or boolean, got {_show(x)}")
    if len(kinds) > 1:
        raise ctx.error(path, f"values must all be of one type (numbers, strings or booleans), got {_show(v)}")
    for i, x in enumerate(v):
        if any(type(x) is type(y) and x == y for y in v[:i]) or (_is_number(x) and any(
                _is_number(y) and x == y for y in v[:i])):
            what = "a grid point would run twice" if grid else "list each value once"
            raise ctx.error(f"{path}[{i}]", f"{_show(x)} is listed twice ({what})")
    if kinds == {"number"} and any(isinstance(x, float) for x in v):
        v = [float(x) for x in v]  # one column type
    return tuple(v)


def _read_parameter(ctx: _Ctx, data: Any, path: str, mode: str) -> Parameter:
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a table, got {_show(data)}")
    if "key" not in data:
        raise ctx.error(f"{path}.key", "missing required key (a dotted config path, e.g. \"robot.payload\")")
    if mode == "grid":
        if "distribution" in data:
            raise ctx.error(f"{path}.distribution", 'a grid parameter takes values = [...], not a distribution '
                                                    '(or use mode = "monte-carlo")')
        sec = _Section(ctx, data, path, _GRID_KEYS, where=' for mode = "grid"')
        dist = "grid"
    else:
        if "distribution" not in data:
            listed = ", ".join(json.dumps(d) for d in DISTRIBUTIONS)
            hint = " (values = [...] is for mode = \"grid\", or distribution = \"choice\")" if "values" in data else ""
            raise ctx.error(f"{path}.distribution", f"missing required key (one of {listed}){hint}")
        head = _Section(ctx, {k: data[k] for k in ("key", "distribution")}, path, ("key", "distribution"))
        dist = head.string("distribution", choices=DISTRIBUTIONS)
        sec = _Section(ctx, data, path, ("key", "distribution", *_DIST_KEYS[dist]),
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
            raise ctx.error(sec.key("high"), f"must be greater than low = {_show(kw['low'])}, got {_show(kw['high'])}")
        if dist == "loguniform" and kw["low"] <= 0:
            raise ctx.error(sec.key("low"), f"must be positive for a log-uniform distribution, got {_show(kw['low'])}")
        kw["low"], kw["high"] = float(kw["low"]), float(kw["high"])
    elif dist == "normal":
        kw["mean"], kw["std"] = float(_finite(ctx, sec, "mean")), float(_finite(ctx, sec, "std"))
        if kw["std"] <= 0:
            raise ctx.error(sec.key("std"), f"must be positive, got {_show(kw['std'])}")
    else:
        kw["values"] = _values(ctx, sec, grid=dist == "grid")
    if "scale" in sec:
        kw["scale"] = tuple(float(x) for x in sec.vector("scale", broadcast=False))
        if any(not math.isfinite(x) for x in kw["scale"]):
            raise ctx.error(sec.key("scale"), f"must be finite, got {_show(sec.data['scale'])}")
        if kw.get("values") is not None and not all(_is_number(x) for x in kw["values"]):
            raise ctx.error(sec.key("scale"), "scale multiplies numbers; the values are not numbers")
    return Parameter(**kw)


def _read_spec(ctx: _Ctx, data: Any) -> SweepSpec:
    if data is None:
        raise ctx.error("sweep", "missing required table [sweep] (a sweep config is an experiment config plus "
                                 "[sweep]; see studies/payload_and_disturbance.toml)")
    sec = _Section(ctx, data, "sweep", _SWEEP_KEYS)
    mode = sec.string("mode", "monte-carlo", SWEEP_MODES)
    if mode == "grid" and "samples" in sec:
        raise ctx.error(sec.key("samples"), 'only for mode = "monte-carlo" (a grid runs every point of the '
                                            'Cartesian product of the values)')
    tables = sec.tables("parameters") or []
    params = tuple(_read_parameter(ctx, t, f"sweep.parameters[{i}]", mode) for i, t in enumerate(tables))
    for i, p in enumerate(params):
        for j in range(i):
            if params[j].key == p.key:
                raise ctx.error(f"sweep.parameters[{i}].key", f"{json.dumps(p.key)} is already swept by "
                                                              f"sweep.parameters[{j}]")
    if mode == "grid":
        if not params:
            raise ctx.error(sec.key("parameters"), "a grid needs at least one [[sweep.parameters]] table")
        samples = math.prod(len(p.values or ()) for p in params)
    else:
        samples = sec.integer("samples")
        if samples < 1:
            raise ctx.error(sec.key("samples"), f"must be at least 1, got {samples}")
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
                     parameters=params)


# ============================================================================ the sweep
class Chunk(NamedTuple):
    """A unit of work: consecutive runs of one controller."""

    index: int
    controller: int
    run_ids: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: the base experiment, the ``[sweep]`` spec and how runs are laid out.

    Attributes
    ----------
    source : str
        File it came from (error messages).
    text : str
        The config text, and ``overrides`` the ``--set`` changes: what :func:`run_chunk` is given.
    config : dict
        The parsed config after ``overrides``, ``[sweep]`` included.
    spec : SweepSpec
    experiment : Experiment
        The experiment without any swept value.
    """

    source: str
    text: str
    overrides: dict[str, Any]
    config: dict[str, Any]
    spec: SweepSpec
    experiment: Experiment

    # ------------------------------------------------------------------ layout
    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def controller_names(self) -> tuple[str, ...]:
        return self.experiment.controller_names

    @property
    def n_samples(self) -> int:
        return self.spec.samples

    @property
    def n_runs(self) -> int:
        return self.n_samples * len(self.experiment.controllers)

    def locate(self, run_id: int) -> tuple[int, int]:
        """``(controller index, sample)`` of a run."""
        if not 0 <= run_id < self.n_runs:
            raise ValueError(f"run_id must be in 0..{self.n_runs - 1}, got {run_id}")
        return divmod(int(run_id), self.n_samples)

    def chunks(self) -> tuple[Chunk, ...]:
        """Chunks of at most ``chunk_size`` consecutive runs of one controller, in run-id order."""
        out = []
        size = self.spec.chunk_size
        for c in range(len(self.experiment.controllers)):
            for start in range(0, self.n_samples, size):
                ids = tuple(range(c * self.n_samples + start, c * self.n_samples + min(start + size, self.n_samples)))
                out.append(Chunk(len(out), c, ids))
        return tuple(out)

    # ------------------------------------------------------------------ values
    def sample_values(self, sample: int) -> dict[str, Any]:
        """The swept values of parameter set ``sample`` (as in the tables), by key."""
        if not 0 <= sample < self.n_samples:
            raise ValueError(f"sample must be in 0..{self.n_samples - 1}, got {sample}")
        params = self.spec.parameters
        if self.spec.mode == "grid":
            index = np.unravel_index(sample, self.spec.grid_shape)
            return {p.key: p.values[int(i)] for p, i in zip(params, index, strict=True)}
        rng = np.random.default_rng([self.spec.seed, sample, 0])
        return {p.key: p.draw(rng) for p in params}

    def noise_seed(self, sample: int) -> int:
        """``perturbations.seed`` of sample ``sample``: the same for every controller (common random
        numbers), different between samples, a function of (sweep seed, sample) only."""
        return int(np.random.SeedSequence([self.spec.seed, sample, 1]).generate_state(1, np.uint32)[0])

    def sample_overrides(self, sample: int) -> dict[str, Any]:
        """The config changes of parameter set ``sample`` (:func:`~.config.apply_overrides` paths)."""
        values = self.sample_values(sample)
        out = {p.key: p.config_value(values[p.key]) for p in self.spec.parameters}
        if self._has_perturbations() and "perturbations.seed" not in out:
            out["perturbations.seed"] = self.noise_seed(sample)
        return out

    def _has_perturbations(self) -> bool:
        return "perturbations" in self.config or any(k.startswith("perturbations.") for k in self.spec.keys)

    def experiment_for(self, sample: int) -> Experiment:
        """The experiment of parameter set ``sample`` (every controller)."""
        return build_experiment(apply_overrides(self._base_raw(), self.sample_overrides(sample)),
                                source=self.source, default_name=self.experiment.name)

    def _base_raw(self) -> dict[str, Any]:
        return {k: v for k, v in self.config.items() if k != "sweep"}

    # ------------------------------------------------------------------ tables
    def columns(self) -> list[str]:
        """Columns of every chunk and of ``runs.parquet``, in order."""
        metrics = [f"{m}.{jn}" for m in TABLE_METRICS for jn in _joint_names()]
        return ["run_id", "sample", "controller", *self.spec.keys, "noise_seed", "status", "reason", "fail_time",
                *metrics]

    def run_chunk(self, run_ids: Sequence[int], *, n_threads: int | None = None) -> Any:
        """Simulate runs of one controller and return their rows (a :class:`pandas.DataFrame`)."""
        import pandas as pd

        from scara_control.sim.batch import simulate_batch

        run_ids = [int(r) for r in run_ids]
        if not run_ids:
            raise ValueError("run_chunk needs at least one run id")
        where = [self.locate(r) for r in run_ids]
        ctrl_index = where[0][0]
        if any(c != ctrl_index for c, _ in where):
            raise ValueError("a chunk holds runs of one controller (one control law)")
        exps = [self.experiment_for(s) for _, s in where]
        ctrls = [e.controllers[ctrl_index] for e in exps]

        # One simulate_batch call per control law and timing (one, unless they are swept).
        groups: dict[str, list[int]] = {}
        for i, (e, c) in enumerate(zip(exps, ctrls, strict=True)):
            groups.setdefault(_batch_signature(e, c), []).append(i)
        n = len(run_ids)
        status = np.empty(n, dtype=object)
        reason = np.empty(n, dtype=object)
        fail = np.full(n, np.nan)
        metrics = np.full((n, len(TABLE_METRICS), 4), np.nan)
        for idx in groups.values():
            e0 = exps[idx[0]]
            br = simulate_batch([exps[i].plant for i in idx], [ctrls[i] for i in idx], e0.reference, e0.t_final,
                                options=e0.options, metrics=e0.metrics, q0=np.array([exps[i].q0 for i in idx]),
                                qd0=np.array([exps[i].qd0 for i in idx]),
                                perturbations=[exps[i].perturbations for i in idx], n_threads=n_threads)
            cols = br.columns()
            for k, i in enumerate(idx):
                status[i] = str(cols["status"][k])
                reason[i] = "" if status[i] == "ok" else str(cols["reason"][k])
                fail[i] = float(br.fail_time[k])
                for m, name in enumerate(TABLE_METRICS):
                    metrics[i, m] = br.metric(name)[k]

        data: dict[str, Any] = {
            "run_id": np.array(run_ids, dtype=np.int64),
            "sample": np.array([s for _, s in where], dtype=np.int64),
            "controller": pd.array([self.controller_names[ctrl_index]] * n, dtype="string"),
        }
        values = [self.sample_values(s) for _, s in where]
        for p in self.spec.parameters:
            data[p.key] = _column([v[p.key] for v in values], p)
        data["noise_seed"] = np.array([-1 if e.perturbations is None else e.perturbations.seed for e in exps],
                                      dtype=np.int64)
        data["status"] = pd.array(list(status), dtype="string")
        data["reason"] = pd.array(list(reason), dtype="string")
        data["fail_time"] = fail
        for m, name in enumerate(TABLE_METRICS):
            for j, jn in enumerate(_joint_names()):
                data[f"{name}.{jn}"] = metrics[:, m, j]
        return pd.DataFrame(data, columns=self.columns())

    # ------------------------------------------------------------------ manifest
    def manifest(self) -> dict[str, Any]:
        """What ``OUT/sweep.json`` records; :func:`run_sweep` compares it before resuming."""
        config = plain_data(self.config)
        return {
            "format": MANIFEST_FORMAT,
            "name": self.name,
            "source": self.source,
            "config_sha256": hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest(),
            "config_text_sha256": hashlib.sha256(self.text.encode()).hexdigest(),
            "overrides": plain_data(self.overrides),
            "mode": self.spec.mode,
            "seed": self.spec.seed,
            "n_samples": self.n_samples,
            "controllers": list(self.controller_names),
            "n_runs": self.n_runs,
            "n_chunks": len(self.chunks()),
            "chunk_size": self.spec.chunk_size,
            "parameters": [plain_data(p.describe()) for p in self.spec.parameters],
            "columns": self.columns(),
            "config": config,
        }


def _joint_names() -> tuple[str, ...]:
    from scara_control.model.params import JOINT_NAMES

    return JOINT_NAMES


def _column(values: list[Any], p: Parameter) -> Any:
    import pandas as pd

    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if all(_is_number(v) for v in values):
        ints = p.values is not None and all(isinstance(v, int) for v in p.values)
        return np.array(values, dtype=np.int64 if ints else np.float64)
    return pd.array([str(v) for v in values], dtype="string")


def _batch_signature(exp: Experiment, ctrl: Any) -> str:
    """Runs with equal signatures can share one ``simulate_batch`` call."""
    law = ctrl.law_signature()
    lo, hi = exp.plant.robot.limits
    return json.dumps(plain_data([exp.t_final, exp.options.to_dict(), exp.raw.get("reference"), exp.metrics.to_dict(),
                                  exp.plant.name, np.asarray(lo).tolist(), np.asarray(hi).tolist(), law]),
                      sort_keys=True)


# ============================================================================ loading
def _strip_source(message: str, source: str) -> str:
    prefix = f"{source}: "
    return message[len(prefix):] if message.startswith(prefix) else message


def load_sweep_text(text: str, source: str = "<string>", *, overrides: Mapping[str, Any] | None = None,
                    check_samples: bool = True) -> Sweep:
    """Read and validate a sweep config from TOML text (``source`` names it in error messages).

    ``overrides`` (``--set``) apply to the whole config, ``[sweep]`` included
    (``{"sweep.samples": 20}``). With ``check_samples`` (the default) the experiment of every
    distinct parameter set is built once, so that a value that does not apply fails here;
    :func:`run_chunk` skips that (the client has done it).
    """
    ctx = _Ctx(source)
    raw = _parse(text, source)
    overrides = dict(overrides or {})
    if overrides:
        raw = apply_overrides(raw, overrides)
    spec = _read_spec(ctx, raw.get("sweep"))
    base = {k: v for k, v in raw.items() if k != "sweep"}
    default_name = Path(source).stem if source and not source.startswith("<") else "sweep"
    experiment = build_experiment(base, source=source, default_name=default_name)
    if experiment.options.integrator == "adaptive":
        raise ctx.error("simulation.integrator", 'a sweep needs a fixed-step integrator ("rk4" or "euler"), '
                                                 'got "adaptive"')
    sweep = Sweep(source=source, text=text, overrides=overrides, config=raw, spec=spec, experiment=experiment)
    if check_samples:
        _check_parameters(ctx, sweep, base)
        _check_samples(ctx, sweep, base)
    return sweep


def load_sweep(path: str | Path, *, overrides: Mapping[str, Any] | None = None) -> Sweep:
    """Read and validate the sweep config in the TOML file ``path`` (see :func:`load_sweep_text`)."""
    return load_sweep_text(read_config_file(path), str(path), overrides=overrides)


def _check_parameters(ctx: _Ctx, sweep: Sweep, base: dict[str, Any]) -> None:
    """Each parameter alone at its bounds (or each of its values). If every value fails, the key
    is at fault (``robot.paylod``) and the error names it; otherwise it names the failing value."""
    for i, p in enumerate(sweep.spec.parameters):
        failed = []
        for field, v in p.extremes():
            try:
                build_experiment(apply_overrides(base, {p.key: p.config_value(v)}), source=sweep.source,
                                 default_name=sweep.name)
            except ConfigError as exc:
                failed.append((field, v, _strip_source(str(exc), sweep.source)))
        if not failed:
            continue
        field, v, message = failed[0]
        if len(failed) == len(p.extremes()):
            raise ctx.error(f"sweep.parameters[{i}].key", f"{json.dumps(p.key)} does not apply: {message}")
        raise ctx.error(f"sweep.parameters[{i}].{field}", f"{_show(v)} does not apply: {message}")


def _check_samples(ctx: _Ctx, sweep: Sweep, base: dict[str, Any]) -> None:
    """The experiment of every distinct parameter set builds (one build per set)."""
    seen: set[str] = set()
    for s in range(sweep.n_samples):
        values = sweep.sample_values(s)
        token = json.dumps(plain_data(values), sort_keys=True)
        if token in seen:
            continue
        seen.add(token)
        try:
            sweep.experiment_for(s)
        except ConfigError as exc:
            shown = ", ".join(f"{k} = {_show(v)}" for k, v in values.items())
            raise ctx.error(f"sweep sample {s} ({shown})", _strip_source(str(exc), sweep.source)) from None


# ============================================================================ the unit of work
def run_chunk(text: str, run_ids: Sequence[int], *, source: str = "<string>",
              overrides: Mapping[str, Any] | None = None, n_threads: int | None = None) -> Any:
    """Rows of the runs ``run_ids`` (one controller) of the sweep in ``text``: a pure function.

    This is what a Dask worker runs: it needs only the config text and ``overrides``, builds
    each run's experiment, runs one :func:`~scara_control.sim.batch.simulate_batch` per control
    law and returns a :class:`pandas.DataFrame` with the columns of :meth:`Sweep.columns`.
    ``n_threads``: threads of ``simulate_batch`` (1 inside a Dask worker).
    """
    sweep = load_sweep_text(text, source, overrides=overrides, check_samples=False)
    return sweep.run_chunk(run_ids, n_threads=n_threads)


# ============================================================================ the output folder
def _chunk_path(out: Path, index: int) -> Path:
    return out / CHUNK_DIR / f"chunk-{index}.parquet"


def _existing_chunks(out: Path) -> list[Path]:
    folder = out / CHUNK_DIR
    return sorted(folder.glob("chunk-*.parquet")) if folder.is_dir() else []


def _atomic_write_bytes(path: Path, write: Callable[[Any], None]) -> Path:
    """Write through ``write(file)`` into a temporary file beside ``path``, then rename it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _write_frame(path: Path, df: Any) -> Path:
    return _atomic_write_bytes(path, lambda fh: df.to_parquet(fh, index=False))


def _write_json(path: Path, data: Any) -> Path:
    text = json.dumps(data, indent=2) + "\n"
    return _atomic_write_bytes(path, lambda fh: fh.write(text.encode("utf-8")))


def _read_chunk(path: Path, chunk: Chunk, columns: list[str]) -> Any | None:
    """The chunk's rows if ``path`` is a complete chunk file of exactly its runs, else None."""
    import pandas as pd

    try:
        df = pd.read_parquet(path)
    except Exception:  # noqa: BLE001 - any unreadable file is simply recomputed
        return None
    if list(df.columns) != columns or df["run_id"].tolist() != list(chunk.run_ids):
        return None
    return df


def _first_difference(a: Any, b: Any, path: str = "") -> tuple[str, Any, Any] | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            sub = f"{path}.{k}" if path else k
            if k not in a or k not in b:
                return sub, a.get(k, "<absent>"), b.get(k, "<absent>")
            d = _first_difference(a[k], b[k], sub)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    same = (a == b and type(a) is type(b)) or (_is_number(a) and _is_number(b) and a == b)
    return None if same else (path, a, b)


def _short(v: Any) -> str:
    text = "absent" if v == "<absent>" else json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_manifest(out: Path, sweep: Sweep) -> None:
    path = out / MANIFEST_FILE
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{out}: has chunk files but no {MANIFEST_FILE}, so they cannot be checked against this "
                          "sweep; use --force to start over") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: unreadable manifest ({exc}); use --force to start over") from None
    new = sweep.manifest()
    if not isinstance(old, dict) or old.get("format") != MANIFEST_FORMAT:
        raise ConfigError(f"{path}: not a manifest of this version of scara sweep; use --force to start over")
    tail = "; resume with the same config and --set options, or use --force to start over"
    diff = _first_difference(old.get("config"), new["config"])
    if diff:
        key, was, now = diff
        raise ConfigError(f"{out} holds a different sweep: {key or 'the config'} is {_short(was)} there and "
                          f"{_short(now)} here{tail}")
    for field in ("columns", "n_runs", "n_chunks", "chunk_size", "seed", "parameters", "controllers"):
        if old.get(field) != new[field]:
            raise ConfigError(f"{out} holds a different sweep: {field} differs ({_short(old.get(field))} there, "
                              f"{_short(new[field])} here){tail}")


def _prepare_output(out: Path, sweep: Sweep, *, resume: bool, force: bool) -> dict[int, Any]:
    """Check or clear the folder; return the valid chunks already there (resume), by index."""
    if resume and force:
        raise ConfigError("use either --resume (continue the sweep in the folder) or --force (start over), not both")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    existing = _existing_chunks(out)
    folder = out / CHUNK_DIR
    if folder.is_dir():
        for tmp in folder.glob(".chunk-*.tmp"):  # left by a killed client
            tmp.unlink()
    found: dict[int, Any] = {}
    if existing and not resume and not force:
        raise ConfigError(f"{out} already holds {len(existing)} chunk file(s) of a sweep; use --resume to continue "
                          "it or --force to start over")
    if force:
        for p in existing:
            p.unlink()
        existing = []
    if resume and existing:
        _check_manifest(out, sweep)
        columns = sweep.columns()
        chunks = sweep.chunks()
        for p in existing:
            stem = p.name[len("chunk-"):-len(".parquet")]
            index = int(stem) if stem.isdigit() else -1
            df = _read_chunk(p, chunks[index], columns) if 0 <= index < len(chunks) else None
            if df is None:
                sys.stderr.write(f"scara: warning: {p} is incomplete or not part of this sweep; it is run again\n")
                p.unlink()
            else:
                found[index] = df
    folder.mkdir(parents=True, exist_ok=True)
    _write_json(out / MANIFEST_FILE, sweep.manifest())
    return found


# ============================================================================ running
@dataclass(frozen=True)
class SweepOutput:
    """What :func:`run_sweep` produced."""

    sweep: Sweep
    out_dir: Path
    runs: Any
    """All rows (a :class:`pandas.DataFrame`, sorted by run_id)."""
    summary: Any
    """Per controller, metric and joint: n, mean, std, p5, p50, p95 (a DataFrame)."""
    paths: tuple[Path, ...]
    """Files written at the end (runs.parquet, summaries, figures, report)."""
    chunks_run: int
    chunks_resumed: int
    wall_time_s: float

    @property
    def failure_rate(self) -> dict[str, float]:
        """Fraction of diverged runs per controller."""
        runs = self.runs
        return {c: float((runs.loc[runs["controller"] == c, "status"] != "ok").mean())
                for c in self.sweep.controller_names}


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_sweep(sweep: Sweep, out_dir: str | Path | None = None, *, scheduler: str | None = None,
              workers: int | None = None, local: bool = False, resume: bool = False, force: bool = False,
              quiet: bool = False) -> SweepOutput:
    """Run every chunk of ``sweep`` not yet done and write the results (module docstring).

    Parameters
    ----------
    out_dir : path, optional
        Output folder (default: the config's ``[output] dir``).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its workers need
        scara-control installed. Default: a local cluster of ``workers`` processes (default: one
        per CPU), one thread each.
    local : bool
        Run the chunks in this process (threads), without Dask.
    resume : bool
        Keep the chunks already written (checked against ``sweep.json``) and run the rest.
    force : bool
        Delete chunks already written and start over.
    quiet : bool
        No progress bar and no summary.
    """
    start = time.perf_counter()
    if local and scheduler:
        raise ConfigError("--local runs the sweep in this process; it cannot be combined with --scheduler")
    if workers is not None and (local or scheduler):
        raise ConfigError("--workers sets the size of the local Dask cluster; it cannot be combined with "
                          + ("--local" if local else "--scheduler"))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"--workers must be a positive integer, got {workers!r}")
    out = Path(sweep.experiment.output["dir"] if out_dir is None else out_dir)
    done = _prepare_output(out, sweep, resume=resume, force=force)
    chunks = sweep.chunks()
    pending = [c for c in chunks if c.index not in done]
    if not quiet:
        where = ("in this process" if local else f"on the Dask scheduler {scheduler}" if scheduler
                 else f"on a local Dask cluster of {workers or _cpus()} workers")
        resumed = f"; {len(done)} already done" if done else ""
        print(f"sweep {sweep.name}: {sweep.n_runs} runs ({sweep.n_samples} samples x "
              f"{len(sweep.controller_names)} controllers) in {len(chunks)} chunks{resumed}; {where}")
    written = 0
    try:
        with _progress(sweep.name, len(chunks), len(done), quiet) as advance:
            def finished(chunk: Chunk, df: Any) -> None:
                nonlocal written
                _write_frame(_chunk_path(out, chunk.index), df)
                written += 1
                advance()

            if pending and local:
                for chunk in pending:
                    finished(chunk, run_chunk(sweep.text, chunk.run_ids, source=sweep.source,
                                              overrides=sweep.overrides, n_threads=_cpus()))
            elif pending:
                _run_on_dask(sweep, pending, finished, scheduler=scheduler, workers=workers or _cpus())
    except KeyboardInterrupt:
        n = len(done) + written
        sys.stderr.write(f"scara: sweep interrupted: {n} of {len(chunks)} chunks are in {out / CHUNK_DIR}; "
                         f"continue with --resume\n")
        raise

    from scara_control.experiments import sweep_report

    runs = _collect(out, sweep)
    runs_path = _write_frame(out / "runs.parquet", runs)
    summary, paths = sweep_report.write_outputs(sweep, runs, out, wall_time_s=time.perf_counter() - start)
    wall = time.perf_counter() - start
    result = SweepOutput(sweep, out, runs, summary, (runs_path, *paths), written, len(done), wall)
    if not quiet:
        sweep_report.print_summary(result)
    return result


def _collect(out: Path, sweep: Sweep) -> Any:
    """Every chunk file, checked, as one table sorted by run_id."""
    import pandas as pd

    columns = sweep.columns()
    frames = []
    for chunk in sweep.chunks():
        df = _read_chunk(_chunk_path(out, chunk.index), chunk, columns)
        if df is None:
            raise ConfigError(f"{_chunk_path(out, chunk.index)}: missing or invalid after the sweep (was the folder "
                              "changed meanwhile?); run again with --resume")
        frames.append(df)
    runs = pd.concat(frames, ignore_index=True).sort_values("run_id", kind="stable").reset_index(drop=True)
    if runs["run_id"].tolist() != list(range(sweep.n_runs)):
        raise ConfigError(f"{out}: the chunks do not hold every run exactly once")  # pragma: no cover
    return runs


class _progress:
    """A rich progress bar of chunks (disabled when quiet); the context value advances it."""

    def __init__(self, name: str, total: int, completed: int, quiet: bool) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("chunks"), TimeElapsedColumn())
        self._progress = Progress(*columns, disable=quiet)
        self._args = (name, total, completed)

    def __enter__(self) -> Callable[[], None]:
        self._progress.__enter__()
        name, total, completed = self._args
        task = self._progress.add_task(f"sweep {name}", total=total, completed=completed)
        return lambda: self._progress.advance(task)

    def __exit__(self, *exc: Any) -> None:
        self._progress.__exit__(*exc)


def _run_on_dask(sweep: Sweep, pending: list[Chunk], finished: Callable[[Chunk, Any], None], *,
                 scheduler: str | None, workers: int) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover
        raise ConfigError("a Dask sweep needs dask[distributed]: pip install 'scara-control[sweep]' (or use --local)"
                          ) from None
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    token = uuid.uuid4().hex[:8]
    try:
        futures = {}
        for chunk in pending:
            fut = client.submit(run_chunk, sweep.text, chunk.run_ids, source=sweep.source, overrides=sweep.overrides,
                                n_threads=1, pure=False, retries=2, key=f"scara-sweep-{token}-chunk-{chunk.index}")
            futures[fut.key] = (fut, chunk)
        for fut in as_completed([f for f, _ in futures.values()]):
            chunk = futures.pop(fut.key)[1]
            try:
                df = fut.result()
            except ImportError as exc:
                raise ConfigError(f"chunk {chunk.index} failed on a worker: {type(exc).__name__}: {exc} (is "
                                  "scara-control installed where the workers run?)") from None
            finished(chunk, df)
            fut.release()
    finally:
        for fut, _ in futures.values():
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()

