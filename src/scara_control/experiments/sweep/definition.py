"""A validated sweep: the base experiment, the ``[sweep]`` spec, the layout of its runs and the
computation of one chunk of them.

Every controller of the experiment runs every parameter set ("sample"); run
``controller * n_samples + sample`` is ``run_id``. A :class:`Chunk` is consecutive runs of one
controller. :func:`load_sweep` / :func:`load_sweep_text` read and validate a sweep config (one
experiment is built per distinct parameter set, so a path that does not apply or a value out of
range fails before anything runs).
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from scara_control.experiments.config.experiment import Experiment, build_experiment, plain_data
from scara_control.experiments.config.loading import read_config_file
from scara_control.experiments.config.overrides import apply_overrides
from scara_control.experiments.config.schema import ConfigError, Context, is_number, parse_toml, show
from scara_control.experiments.sweep.sampling import Sampler, noise_seed
from scara_control.experiments.sweep.spec import TABLE_METRICS, Parameter, SweepSpec, read_spec
from scara_control.model.params import JOINT_NAMES

__all__ = ["MANIFEST_FORMAT", "Chunk", "Sweep", "load_sweep", "load_sweep_text"]

MANIFEST_FORMAT = "scara-sweep/2"
"""Version of ``sweep.json`` (2: with the sampler; the samples of /1 sweeps were i.i.d. draws)."""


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
        The config text, and ``overrides`` the ``--set`` changes: what a chunk's worker is given.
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
    @functools.cached_property
    def sampler(self) -> Sampler:
        """The parameter values of every sample (:mod:`.sampling`)."""
        return Sampler(self.spec)

    def sample_values(self, sample: int) -> dict[str, Any]:
        """The swept values of parameter set ``sample`` (as in the tables), by key."""
        return self.sampler.values(sample)

    def noise_seed(self, sample: int) -> int:
        """``perturbations.seed`` of sample ``sample`` (:func:`.sampling.noise_seed`)."""
        return noise_seed(self.spec.seed, sample)

    def sample_overrides(self, sample: int) -> dict[str, Any]:
        """The config changes of parameter set ``sample`` (:func:`~.config.apply_overrides` paths)."""
        values = self.sample_values(sample)
        out = {p.key: p.config_value(values[p.key]) for p in self.spec.parameters}
        if self.has_perturbations and "perturbations.seed" not in out:
            out["perturbations.seed"] = self.noise_seed(sample)
        return out

    @property
    def has_perturbations(self) -> bool:
        return "perturbations" in self.config or any(k.startswith("perturbations.") for k in self.spec.keys)

    def experiment_for(self, sample: int) -> Experiment:
        """The experiment of parameter set ``sample`` (every controller)."""
        return build_experiment(apply_overrides(self.base_config(), self.sample_overrides(sample)),
                                source=self.source, default_name=self.experiment.name)

    def base_config(self) -> dict[str, Any]:
        """The parsed config without its ``[sweep]`` table."""
        return {k: v for k, v in self.config.items() if k != "sweep"}

    # ------------------------------------------------------------------ tables
    def columns(self) -> list[str]:
        """Columns of every chunk and of ``runs.parquet``, in order."""
        metrics = [f"{m}.{jn}" for m in TABLE_METRICS for jn in JOINT_NAMES]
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
            for j, jn in enumerate(JOINT_NAMES):
                data[f"{name}.{jn}"] = metrics[:, m, j]
        return pd.DataFrame(data, columns=self.columns())

    # ------------------------------------------------------------------ manifest
    def manifest(self) -> dict[str, Any]:
        """What ``OUT/sweep.json`` records; a resumed sweep is compared with it first."""
        config = plain_data(self.config)
        return {
            "format": MANIFEST_FORMAT,
            "name": self.name,
            "source": self.source,
            "config_sha256": hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest(),
            "config_text_sha256": hashlib.sha256(self.text.encode()).hexdigest(),
            "overrides": plain_data(self.overrides),
            "mode": self.spec.mode,
            "sampler": self.spec.sampler,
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


def _column(values: list[Any], p: Parameter) -> Any:
    import pandas as pd

    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if all(is_number(v) for v in values):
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
    distinct parameter set is built once, so that a value that does not apply fails here; a
    chunk's worker skips that (the client has done it).
    """
    ctx = Context(source)
    raw = parse_toml(text, source)
    overrides = dict(overrides or {})
    if overrides:
        raw = apply_overrides(raw, overrides)
    spec = read_spec(ctx, raw.get("sweep"))
    base = {k: v for k, v in raw.items() if k != "sweep"}
    default_name = Path(source).stem if source and not source.startswith("<") else "sweep"
    experiment = build_experiment(base, source=source, default_name=default_name)
    if experiment.options.integrator == "adaptive":
        raise ctx.error("simulation.integrator", 'a sweep needs a fixed-step integrator ("rk4" or "euler"), '
                                                 'got "adaptive"')
    sweep = Sweep(source=source, text=text, overrides=overrides, config=raw, spec=spec, experiment=experiment)
    if check_samples:
        _check_parameters(ctx, sweep, base)
        _check_samples(ctx, sweep)
    return sweep


def load_sweep(path: str | Path, *, overrides: Mapping[str, Any] | None = None) -> Sweep:
    """Read and validate the sweep config in the TOML file ``path`` (see :func:`load_sweep_text`)."""
    return load_sweep_text(read_config_file(path), str(path), overrides=overrides)


def _check_parameters(ctx: Context, sweep: Sweep, base: dict[str, Any]) -> None:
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
        raise ctx.error(f"sweep.parameters[{i}].{field}", f"{show(v)} does not apply: {message}")


def _check_samples(ctx: Context, sweep: Sweep) -> None:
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
            shown = ", ".join(f"{k} = {show(v)}" for k, v in values.items())
            raise ctx.error(f"sweep sample {s} ({shown})", _strip_source(str(exc), sweep.source)) from None
