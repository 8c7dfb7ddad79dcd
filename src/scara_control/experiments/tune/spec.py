"""The ``[tune]`` and ``[uncertainty]`` tables of a tuning config: reading and validation.

A tuning config is an experiment config (:mod:`scara_control.experiments.config`) with exactly
one ``[[controllers]]`` table - the law to tune; as written it is the *baseline* (the thesis's
gains when its preset is ``"thesis"``) - plus::

    [tune]                      trials, seed, sampler, sampler_options, validate_pareto, threads,
                                enqueue_baseline
    [tune.gains.<name>]         low, high, log, per_joint   (one table per tuned gain)
    [[tune.objectives]]         metric, name, over_samples, weights, normalize, direction
    [[tune.constraints]]        metric, max
    [uncertainty]               samples, seed, holdout_samples, holdout_seed,
                                [[uncertainty.parameters]]  (the syntax of [[sweep.parameters]])

Every problem is one :class:`~scara_control.experiments.config.ConfigError` naming the file and
the key path (``tune.gains.lamda: unknown gain of FSMC (did you mean 'lam'?)``). A gain's bounds
are tried in the experiment (each gain alone at ``low`` and at ``high``), so a bound the
controller refuses fails here, naming the bound.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.control.fuzzy import FuzzyGainScheduler
from scara_control.experiments.config import ConfigError, Experiment, apply_overrides, build_experiment
from scara_control.experiments.config.schema import REQUIRED, Context, Section, is_number, show, suggest
from scara_control.metrics import METRIC_INFO, METRIC_NAMES, metric_unit
from scara_control.model.params import JOINT_NAMES

__all__ = [
    "AGGREGATES",
    "DIRECTIONS",
    "SAMPLERS",
    "SAMPLER_OPTIONS",
    "TUNABLE_METRICS",
    "Constraint",
    "Gain",
    "Objective",
    "TuneSpec",
    "UncertaintySpec",
    "read_spec",
    "tunable_gains",
]

SAMPLERS = ("tpe", "nsga2", "cmaes", "random")
"""Optuna samplers: TPE (default; one or several objectives), NSGA-II (several objectives),
CMA-ES (one objective), random search (a reference)."""
SAMPLER_OPTIONS: dict[str, dict[str, str]] = {
    "tpe": {"n_startup_trials": "count", "n_ei_candidates": "positive-int", "multivariate": "bool"},
    "nsga2": {"population_size": "population", "mutation_prob": "probability", "crossover_prob": "probability"},
    "cmaes": {"n_startup_trials": "count", "popsize": "population"},
    "random": {},
}
"""Keys of ``[tune.sampler_options]`` per sampler (passed to the Optuna sampler of that name)."""
AGGREGATES = ("mean", "p95", "worst")
"""How an objective is aggregated over the uncertainty samples: the mean, the 95th percentile
(the 5th when maximised), or the worst sample."""
DIRECTIONS = ("minimize", "maximize")
TUNABLE_METRICS: tuple[str, ...] = tuple(m for m in METRIC_NAMES if m != "hf_power_fraction")
"""Metrics an objective or constraint can use: every metric of docs/metrics.md the batch
simulator computes in its loop (all but the high-frequency power fraction)."""

_TUNE_KEYS = ("trials", "seed", "sampler", "sampler_options", "gains", "objectives", "constraints",
              "validate_pareto", "threads", "enqueue_baseline")
_GAIN_KEYS = ("low", "high", "log", "per_joint")
_OBJECTIVE_KEYS = ("metric", "name", "over_samples", "weights", "normalize", "direction")
_CONSTRAINT_KEYS = ("metric", "max")
_UNCERTAINTY_KEYS = ("samples", "seed", "holdout_samples", "holdout_seed", "sampler", "parameters")
_MAX_SEED = 2**63
DEFAULT_TRIALS = 100
DEFAULT_VALIDATE_PARETO = 8


# ============================================================================ reading values
class _Table(Section):
    """A table of the tuning config (the config layer's :class:`Section`) with the range checks
    of ``[tune]`` and ``[uncertainty]``."""

    def __init__(self, source: str, data: Any, path: str, allowed: tuple[str, ...]) -> None:
        super().__init__(Context(source), data, path, allowed)

    @property
    def source(self) -> str:
        return self.ctx.source

    def error(self, key: str, message: str) -> ConfigError:
        return self.ctx.error(self.key(key) if key else self.path, message)

    def bounded(self, key: str, default: int, *, low: int, high: int | None = None) -> int:
        """An integer ``>= low`` (and ``< high``)."""
        v = self.integer(key, default)
        if v < low or (high is not None and v >= high):
            bound = f"in [{low}, {'2**63' if high == _MAX_SEED else high})" if high is not None else f">= {low}"
            raise self.error(key, f"must be an integer {bound}, got {v}")
        return v

    def finite(self, key: str) -> float:
        """A required finite number."""
        v = self.number(key)
        if not math.isfinite(v):
            raise self.error(key, f"expected a finite number, got {show(v)}")
        return float(v)

    def joint_vector(self, key: str, default: Any = REQUIRED, *, allow_inf: bool = False) -> tuple[float, ...]:
        """Four finite numbers (q1, q2, d3, q4) or one for all four; with ``allow_inf`` also "inf"."""
        if key not in self.data:
            return tuple(self.vector(key, default))
        values = self.vector(key, inf_string=allow_inf)
        for i, x in enumerate(values):
            if not math.isfinite(x) and not (allow_inf and x == math.inf):
                at = f"{key}[{i}]" if isinstance(self.data[key], list) else key
                extra = ' or "inf"' if allow_inf else ""
                raise self.error(at, f"expected a finite number{extra}, got {show(x)}")
        return tuple(float(x) for x in values)

    def table_list(self, key: str) -> list[Any]:
        """An array of tables, empty if absent."""
        return self.tables(key) or []


# ============================================================================ gains
@dataclass(frozen=True)
class Gain:
    """One tuned gain: its search space and where it goes in the config.

    Parameters
    ----------
    name : str
        The gain's key in the controller table (``lam``, ``Q``, ``alpha``, ``N``, ...).
    path : str
        The :func:`~scara_control.experiments.config.apply_overrides` path of its value
        (``controllers[0].lam``; ``controllers[0].fuzzy.N`` for the FSMC's schedule).
    low, high : tuple of float
        Bounds, in the gain's unit: one number for a scalar or shared gain, four (q1, q2, d3,
        q4) for a per-joint gain.
    log : bool
        Search on a log scale (``low > 0``).
    per_joint : bool
        Four independent values, or one shared by every joint.
    scalar : bool
        The gain is one number in the controller (``alpha``), not a joint vector.
    baseline : float or tuple of float
        Its value in the configured (baseline) controller.
    """

    name: str
    path: str
    low: tuple[float, ...]
    high: tuple[float, ...]
    log: bool
    per_joint: bool
    scalar: bool
    baseline: Any

    def param_names(self) -> tuple[str, ...]:
        """Names of its Optuna parameters: ``lam.q1`` ... ``lam.q4``, or ``lam`` (shared, scalar)."""
        if self.per_joint:
            return tuple(f"{self.name}.{jn}" for jn in JOINT_NAMES)
        return (self.name,)

    def bounds(self) -> tuple[tuple[str, float, float], ...]:
        """``(parameter name, low, high)`` of each of its parameters."""
        return tuple(zip(self.param_names(), self.low, self.high, strict=True))

    def config_value(self, params: Mapping[str, float]) -> Any:
        """The config value (a number, or a list of 4 numbers) for the parameters ``params``."""
        values = [float(params[p]) for p in self.param_names()]
        if self.scalar:
            return values[0]
        return values if self.per_joint else values * 4

    def baseline_params(self) -> dict[str, float] | None:
        """The baseline as parameters of this gain, or None if it has no such point (a shared
        gain whose baseline differs between joints)."""
        base = [float(self.baseline)] if self.scalar else [float(x) for x in self.baseline]
        if self.per_joint:
            return dict(zip(self.param_names(), base, strict=True))
        if len(set(base)) != 1:
            return None
        return {self.name: base[0]}

    def label(self) -> str:
        """``lam: per joint, log-uniform in [10, 100]`` and the like."""
        if len(set(self.low)) == 1 and len(set(self.high)) == 1:
            rng = f"[{self.low[0]:g}, {self.high[0]:g}]"
        else:
            rng = "; ".join(f"{jn} [{lo:g}, {hi:g}]" for jn, lo, hi in zip(JOINT_NAMES, self.low, self.high,
                                                                          strict=True))
        how = "one number" if self.scalar else ("per joint" if self.per_joint else "shared by the joints")
        return f"{self.name}: {how}, {'log-uniform' if self.log else 'uniform'} in {rng}"


def _scheduler_keys() -> tuple[str, ...]:
    """The numeric keys of a ``[controllers.fuzzy]`` table: those of :meth:`FuzzyGainScheduler.thesis`
    that take numbers (the table's keys are that method's arguments)."""
    params = inspect.signature(FuzzyGainScheduler.thesis).parameters
    return tuple(n for n, p in params.items() if not isinstance(p.default, str))


def tunable_gains(ctrl: Any) -> dict[str, tuple[str, bool, Any]]:
    """The gains of a built controller: name -> (config path below the controller table, scalar?,
    value). The numeric fields of the controller (joint vectors or numbers), and for a controller
    with a fuzzy gain schedule the numeric keys of its ``fuzzy`` table."""
    out: dict[str, tuple[str, bool, Any]] = {}
    for f in dataclasses.fields(ctrl):
        if not f.init:
            continue
        v = getattr(ctrl, f.name)
        if is_number(v):
            out[f.name] = (f.name, True, float(v))
        elif isinstance(v, tuple) and len(v) == 4 and all(is_number(x) for x in v):
            out[f.name] = (f.name, False, tuple(float(x) for x in v))
        elif isinstance(v, FuzzyGainScheduler):
            for key in _scheduler_keys():
                value = getattr(v, key, None)
                if value is not None:
                    out[key] = (f"fuzzy.{key}", False, tuple(float(x) for x in np.broadcast_to(value, 4)))
                else:  # s_max is not kept as a field: the centres are s_max * (0, .25, .5, .75, 1)
                    out[key] = (f"fuzzy.{key}", False, tuple(float(x) for x in v.centers[:, -1]))
    return out


def _read_gain(t: _Table, name: str, data: Any, gains: dict[str, tuple[str, bool, Any]], kind: str) -> Gain:
    if name not in gains:
        known = ", ".join(gains)
        raise t.error(name, f"unknown gain of {kind}" + (suggest(name, gains) or f" (its gains: {known})"))
    sub, scalar, baseline = gains[name]
    g = _Table(t.source, data, t.key(name), _GAIN_KEYS)
    for key in ("low", "high"):
        if key not in g:
            raise g.error(key, "missing required key (the bound of the search range, in the gain's unit)")
    per_joint = g.boolean("per_joint", not scalar)
    if scalar and per_joint:
        raise g.error("per_joint", f"{name} is one number in {kind}, not a value per joint")
    if per_joint:
        low, high = g.joint_vector("low"), g.joint_vector("high")
    else:
        low, high = (g.finite("low"),), (g.finite("high"),)
    for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
        at = f"high[{i}]" if isinstance(g.data["high"], list) else "high"
        if not lo < hi:
            raise g.error(at, f"must be greater than low = {lo:g}, got {hi:g} (inverted or empty bounds)")
    log = g.boolean("log", False)
    if log and min(low) <= 0:
        at = "low" if not isinstance(g.data["low"], list) else f"low[{int(np.argmin(low))}]"
        raise g.error(at, f"must be positive for a log-scale search, got {min(low):g}")
    return Gain(name=name, path=f"controllers[0].{sub}", low=low, high=high, log=log, per_joint=per_joint,
                scalar=scalar, baseline=baseline)


def _check_bounds(t: _Table, gain: Gain, base_raw: dict[str, Any], source: str, name: str) -> None:
    """The experiment builds with the gain alone at its lower and at its upper bounds."""
    for key, values in (("low", gain.low), ("high", gain.high)):
        params = dict(zip(gain.param_names(), values, strict=True))
        value = gain.config_value(params)
        try:
            build_experiment(apply_overrides(base_raw, {gain.path: value}), source=source, default_name=name)
        except ConfigError as exc:
            message = str(exc).removeprefix(f"{source}: ")
            raise t.error(f"{gain.name}.{key}", f"{show(value)} does not apply: {message}") from None


# ============================================================================ objectives
@dataclass(frozen=True)
class Objective:
    """One objective: a metric of docs/metrics.md reduced over the joints, then over the samples.

    Per sample ``i`` the joints are combined as ``v_i = sum_j w_j m_ij / r_j`` with ``m_ij`` the
    metric of joint ``j``; ``r_j`` is the baseline's mean over the training samples when
    ``normalize`` (then ``w`` is scaled to sum to 1, so the baseline scores about 1: the value is
    a fraction of the baseline's) and 1 otherwise (``v`` in the metric's units). The objective is
    the mean, the 95th percentile or the worst of ``v_i`` over the samples (for a maximised
    metric: the 5th percentile and the smallest).
    """

    name: str
    metric: str
    over_samples: str = "mean"
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    normalize: bool = True
    direction: str = "minimize"

    def per_sample(self, metrics: np.ndarray, ref: np.ndarray | None) -> np.ndarray:
        """``v_i`` for ``metrics`` of shape (n_samples, 4) and the baseline's means ``ref`` (4,)."""
        w = np.asarray(self.weights, dtype=float)
        m = np.asarray(metrics, dtype=float)
        if self.normalize:
            if ref is None:
                raise ValueError(f"objective {self.name!r} is normalised by the baseline, which is not known yet")
            w = w / w.sum()
            used = w != 0
            return (m[:, used] / np.asarray(ref, dtype=float)[used]) @ w[used]
        used = w != 0
        return m[:, used] @ w[used]

    def aggregate(self, values: np.ndarray, axis: int = -1) -> Any:
        """The objective over the samples (last axis); vectorised for :func:`scipy.stats.bootstrap`."""
        minimize = self.direction == "minimize"
        if self.over_samples == "mean":
            return np.mean(values, axis=axis)
        if self.over_samples == "p95":
            return np.percentile(values, 95 if minimize else 5, axis=axis)
        return np.max(values, axis=axis) if minimize else np.min(values, axis=axis)

    def unit(self) -> str:
        """The objective's unit: ``-`` (a fraction of the baseline) when normalised, else the
        metric's unit over the weighted joints (``mixed units`` if they differ)."""
        if self.normalize:
            return "- (baseline = 1)"
        units = {metric_unit(self.metric, j) for j, w in enumerate(self.weights) if w != 0}
        return units.pop() if len(units) == 1 else "mixed units"

    def axis_label(self) -> str:
        return f"{self.name} [{self.unit()}]"

    def describe(self) -> str:
        """One sentence, generated from the fields."""
        w = ", ".join(f"{jn} {x:g}" for jn, x in zip(JOINT_NAMES, self.weights, strict=True))
        over = {"mean": "the mean", "p95": "the 95th percentile" if self.direction == "minimize" else "the 5th "
                "percentile", "worst": "the worst case"}[self.over_samples]
        if self.normalize:
            joints = f"each joint's value divided by the baseline's training mean, weighted ({w}) and summed"
        else:
            joints = f"the weighted sum over the joints ({w}), in {self.unit()}"
        return (f"{self.name} ({self.direction}): {self.metric} ({METRIC_INFO[self.metric][1]}); {joints}; "
                f"{over} over the uncertainty samples.")


@dataclass(frozen=True)
class Constraint:
    """``metric_ij <= max_j`` for every sample ``i`` and joint ``j`` (e.g. peak |u| within the
    actuator limits: ``metric = "peak_abs_u"``, ``max`` in N m, N m, N, N m)."""

    metric: str
    max: tuple[float, ...]

    def check(self, metrics: np.ndarray) -> tuple[float, str]:
        """``(violation, reason)``: the largest relative excess ``max_ij (m_ij - max_j) / max_j``
        (<= 0 when satisfied; a NaN value counts as violated) and a sentence naming the worst."""
        m = np.asarray(metrics, dtype=float)
        limit = np.asarray(self.max, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            excess = np.where(np.isfinite(limit), (m - limit) / limit, -np.inf)
        excess = np.where(np.isnan(m), np.inf, excess)
        i, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
        worst = float(excess[i, j])
        if worst <= 0:
            return max(worst, -1.0), ""
        unit = metric_unit(self.metric, int(j))
        value = "NaN" if np.isnan(m[i, j]) else f"{m[i, j]:.4g} {unit}"
        n_bad = int(np.sum(np.any(excess > 0, axis=1)))
        return (1e6 if not math.isfinite(worst) else worst,
                f"{self.metric} {JOINT_NAMES[j]} = {value} exceeds {limit[j]:.4g} {unit} on sample {i} "
                f"({n_bad} of {m.shape[0]} samples over a limit)")

    def describe(self) -> str:
        limits = ", ".join(f"{jn} {x:g} {metric_unit(self.metric, j)}" for j, (jn, x) in
                           enumerate(zip(JOINT_NAMES, self.max, strict=True)) if math.isfinite(x))
        return f"{self.metric} <= ({limits}) on every sample"


def _metric(t: _Table, key: str) -> str:
    if key not in t:
        raise t.error(key, "missing required key (a metric of docs/metrics.md, e.g. \"max_abs_e\")")
    v = t.data[key]
    if v == "hf_power_fraction":
        raise t.error(key, '"hf_power_fraction" needs the whole torque series, which a tuning run does not keep')
    if not isinstance(v, str) or v not in TUNABLE_METRICS:
        hint = suggest(v, TUNABLE_METRICS) if isinstance(v, str) else ""
        raise t.error(key, f"unknown metric {show(v)}" + (hint or f" (one of: {', '.join(TUNABLE_METRICS)})"))
    return v


def _read_objective(source: str, data: Any, path: str) -> Objective:
    t = _Table(source, data, path, _OBJECTIVE_KEYS)
    metric = _metric(t, "metric")
    name = t.data.get("name", metric)
    if not isinstance(name, str) or not name.strip():
        raise t.error("name", f"expected a non-empty string, got {show(name)}")
    weights = t.joint_vector("weights", (1.0, 1.0, 1.0, 1.0))
    if any(w < 0 for w in weights) or not any(w > 0 for w in weights):
        raise t.error("weights", f"must be non-negative with at least one positive, got {show(list(weights))}")
    return Objective(name=name.strip(), metric=metric, over_samples=t.string("over_samples", "mean", AGGREGATES),
                     weights=weights, normalize=t.boolean("normalize", True),
                     direction=t.string("direction", "minimize", DIRECTIONS))


def _read_constraint(source: str, data: Any, path: str) -> Constraint:
    t = _Table(source, data, path, _CONSTRAINT_KEYS)
    metric = _metric(t, "metric")
    limit = t.joint_vector("max", allow_inf=True)
    for j, x in enumerate(limit):
        if not x > 0:
            raise t.error("max" if not isinstance(t.data["max"], list) else f"max[{j}]",
                          f"must be positive, got {x:g}")
    return Constraint(metric=metric, max=limit)


# ============================================================================ uncertainty
@dataclass(frozen=True)
class UncertaintySpec:
    """The uncertainty set: ``samples`` training samples drawn with ``seed`` and
    ``holdout_samples`` held-out samples drawn with ``holdout_seed`` (never seen in tuning), by
    the sweep's Monte Carlo sampler (``sampler``, as ``[sweep] sampler``) from the same
    ``parameters`` (``[[sweep.parameters]]`` syntax)."""

    samples: int
    seed: int
    holdout_samples: int
    holdout_seed: int
    parameters: tuple[dict[str, Any], ...]
    sampler: str | None = None
    """``[sweep] sampler`` of both sets (checked by the sweep); None: the sweep's default."""


def _read_uncertainty(source: str, data: Any) -> UncertaintySpec | None:
    if data is None:
        return None
    t = _Table(source, data, "uncertainty", _UNCERTAINTY_KEYS)
    samples = t.bounded("samples", 32, low=1)
    seed = t.bounded("seed", 0, low=0, high=_MAX_SEED)
    holdout_seed = t.bounded("holdout_seed", seed + 1, low=0, high=_MAX_SEED)
    if holdout_seed == seed:
        raise t.error("holdout_seed", f"must differ from seed = {seed}: the held-out samples must not be the "
                                      "training samples")
    params = t.table_list("parameters")
    for i, p in enumerate(params):
        if "distribution" not in p:
            raise t.error(f"parameters[{i}].distribution", "missing required key (one of \"uniform\", \"normal\", "
                                                            "\"loguniform\", \"choice\"; as in [[sweep.parameters]])")
    if not params:
        raise t.error("parameters", "expected at least one [[uncertainty.parameters]] table (or leave out "
                                    "[uncertainty] to tune on the nominal case alone)")
    sampler = t.data.get("sampler")
    if sampler is not None and not isinstance(sampler, str):
        raise t.error("sampler", f"expected a string (a sampler of [sweep]), got {show(sampler)}")
    return UncertaintySpec(samples=samples, seed=seed, holdout_samples=t.bounded("holdout_samples", samples, low=1),
                           holdout_seed=holdout_seed, parameters=tuple(params), sampler=sampler)


# ============================================================================ the [tune] table
@dataclass(frozen=True)
class TuneSpec:
    """The validated ``[tune]`` and ``[uncertainty]`` tables (module docstring)."""

    gains: tuple[Gain, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    sampler: str
    sampler_options: dict[str, Any]
    trials: int
    seed: int
    validate_pareto: int
    threads: int | None
    enqueue_baseline: bool
    uncertainty: UncertaintySpec | None

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p for g in self.gains for p in g.param_names())

    @property
    def directions(self) -> tuple[str, ...]:
        return tuple(o.direction for o in self.objectives)

    def overrides(self, params: Mapping[str, float]) -> dict[str, Any]:
        """The config changes (:func:`~scara_control.experiments.config.apply_overrides` paths) of
        the gains ``params`` (Optuna parameter name -> value)."""
        return {g.path: g.config_value(params) for g in self.gains}

    def baseline_params(self) -> dict[str, float] | None:
        """The baseline's gains as parameters, or None if they are outside the search space."""
        out: dict[str, float] = {}
        for g in self.gains:
            p = g.baseline_params()
            if p is None:
                return None
            for (name, lo, hi), v in zip(g.bounds(), p.values(), strict=True):
                if not lo <= v <= hi:
                    return None
                out[name] = v
        return out


def _read_sampler_options(t: _Table, sampler: str, n_params: int) -> dict[str, Any]:
    data = t.data.get("sampler_options")
    if data is None:
        return {}
    spec = SAMPLER_OPTIONS[sampler]
    if not spec and isinstance(data, dict) and data:
        raise t.error(f"sampler_options.{next(iter(data))}", f'the "{sampler}" sampler takes no options')
    o = _Table(t.source, data, t.key("sampler_options"), tuple(spec))
    out: dict[str, Any] = {}
    for key, kind in spec.items():
        if key not in o:
            continue
        if kind == "bool":
            out[key] = o.boolean(key, False)
        elif kind in ("count", "positive-int", "population"):
            out[key] = o.bounded(key, 0, low={"count": 0, "positive-int": 1, "population": 2}[kind])
        else:
            v = o.finite(key)
            if kind == "probability" and not 0.0 <= v <= 1.0:
                raise o.error(key, f"must be in [0, 1], got {v:g}")
            if kind == "positive" and v <= 0:
                raise o.error(key, f"must be positive, got {v:g}")
            out[key] = v
    if sampler == "cmaes" and n_params < 2:
        raise t.error("sampler", "CMA-ES needs at least two tuned parameters (Optuna falls back to random search "
                                 "for one); use \"tpe\"")
    return out


def read_spec(source: str, raw: Mapping[str, Any], nominal: Experiment) -> TuneSpec:
    """Validate the ``[tune]`` and ``[uncertainty]`` tables of the parsed config ``raw`` against the
    built nominal experiment (its one controller)."""
    if "tune" not in raw:
        raise ConfigError(f"{source}: tune: missing required table [tune] (a tuning config is an experiment config "
                          "plus [tune]; see studies/tune_fsmc.toml)")
    t = _Table(source, raw["tune"], "tune", _TUNE_KEYS)
    kind = str(nominal.raw["controllers"][0].get("type"))
    gains_data = t.data.get("gains")
    if not isinstance(gains_data, dict) or not gains_data:
        raise t.error("gains", "expected at least one [tune.gains.<name>] table (the gains to tune, e.g. "
                               "[tune.gains.lam] with low and high)")
    known = tunable_gains(nominal.controllers[0])
    g_table = _Table(source, gains_data, t.key("gains"), tuple(gains_data))
    gains = tuple(_read_gain(g_table, name, data, known, kind) for name, data in gains_data.items())
    base_raw = {k: v for k, v in raw.items() if k not in ("tune", "uncertainty")}
    for g in gains:
        _check_bounds(g_table, g, base_raw, source, nominal.name)

    objectives_data = t.table_list("objectives")
    if not objectives_data:
        raise t.error("objectives", "expected at least one [[tune.objectives]] table (e.g. metric = \"max_abs_e\")")
    objectives = tuple(_read_objective(source, d, f"tune.objectives[{i}]") for i, d in enumerate(objectives_data))
    for i, o in enumerate(objectives):
        for j in range(i):
            if objectives[j].name == o.name:
                raise t.error(f"objectives[{i}].name", f"{o.name!r} is already the name of tune.objectives[{j}]; "
                                                       "give each objective its own name")
    constraints = tuple(_read_constraint(source, d, f"tune.constraints[{i}]")
                        for i, d in enumerate(t.table_list("constraints")))

    sampler = t.string("sampler", "tpe", SAMPLERS)
    if sampler == "cmaes" and len(objectives) > 1:
        raise t.error("sampler", f'CMA-ES optimises one objective and this study has {len(objectives)} '
                                 '(tune.objectives); use "tpe" or "nsga2"')
    n_params = sum(len(g.param_names()) for g in gains)
    options = _read_sampler_options(t, sampler, n_params)
    threads = t.data.get("threads")
    if threads is not None:
        threads = t.bounded("threads", 1, low=1)
    return TuneSpec(
        gains=gains, objectives=objectives, constraints=constraints, sampler=sampler, sampler_options=options,
        trials=t.bounded("trials", DEFAULT_TRIALS, low=1), seed=t.bounded("seed", 0, low=0, high=_MAX_SEED),
        validate_pareto=t.bounded("validate_pareto", DEFAULT_VALIDATE_PARETO, low=0), threads=threads,
        enqueue_baseline=t.boolean("enqueue_baseline", True),
        uncertainty=_read_uncertainty(source, raw.get("uncertainty")),
    )
