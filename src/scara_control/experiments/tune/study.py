"""The Optuna study of a tuning run: samplers, the worker loop, resuming, and :func:`run_tuning`.

Each trial asks Optuna for gains, evaluates them on the whole training set in one
``simulate_batch`` call (:mod:`.objective`) and tells Optuna the objective values; the
constraint values (gains refused, diverged runs, a NaN objective, each ``[[tune.constraints]]``)
go to the samplers that handle constraints (TPE, NSGA-II, random search), and every trial records
whether it is feasible and why not (user attributes ``result``).

Counting (``--trials N`` is the total, whatever the number of workers and interruptions):
a worker stops when the study holds N COMPLETE trials. It asks for a new trial only while
COMPLETE + RUNNING < N, and after asking it checks that fewer than N COMPLETE or RUNNING trials
have smaller numbers than its own (Optuna numbers trials atomically); otherwise its trial is
surplus (two workers asked at once) and is told FAIL unevaluated. So at most N trials complete.
A trial left RUNNING by a process that no longer exists (killed, or a crashed worker; see
:func:`.storage.is_stale`) is told FAIL and its gains are enqueued again (``retry_of``), so none
is lost; a waiting worker does this while it waits, and ``--resume`` before it starts.

Seeds: the process that creates the study runs its first worker with the sampler seed
``[tune] seed`` (``--seed``), so one worker with the same seed gives the same trials; any other
worker (more local workers, a resumed or joining process) gets a seed derived from it, the number
of trials when it started, its worker index and its process id, so that workers never propose
the same random gains.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.experiments.config import ConfigError, plain_data
from scara_control.experiments.tune import storage as ST
from scara_control.experiments.tune.objective import INFEASIBLE_VALUE, Scorer, baseline_means
from scara_control.experiments.tune.problem import Tuning, load_tuning_text

__all__ = ["FORMAT", "TuneOutput", "make_sampler", "run_tuning", "run_worker", "trial_result", "scorer_of"]

FORMAT = "scara-tune/1"
RESULT_ATTR = "result"
RETRY_ATTR = "retry_of"
SURPLUS_ATTR = "surplus"
INTERRUPTED_ATTR = "interrupted"
BASELINE_TRIAL_ATTR = "baseline"
_POLL_S = 0.25
_CONSTRAINED = ("tpe", "nsga2", "random")


def _quiet_optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def _constraints(trial: Any) -> list[float]:
    return list(trial.user_attrs[RESULT_ATTR]["constraints"])


def _set_constraint_api() -> bool:
    """Optuna >= 5 takes constraints per trial (``Trial.set_constraint``); before, a sampler's
    ``constraints_func``."""
    import optuna

    return hasattr(optuna.trial.Trial, "set_constraint")


def make_sampler(spec: Any, seed: int) -> Any:
    """The Optuna sampler of ``[tune] sampler`` with its options and ``seed``."""
    optuna = _quiet_optuna()
    opts = dict(spec.sampler_options)
    if not _set_constraint_api():
        opts["constraints_func"] = _constraints
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, constant_liar=True, **opts)
    if spec.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed, **opts)
    if spec.sampler == "cmaes":
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise ConfigError("tune.sampler = \"cmaes\" needs the cmaes package: pip install "
                              "'scara-control[tune]'") from None
        return optuna.samplers.CmaEsSampler(seed=seed, **opts)
    return optuna.samplers.RandomSampler(seed=seed)


def distributions(spec: Any) -> dict[str, Any]:
    """The Optuna distribution of every tuned parameter."""
    optuna = _quiet_optuna()
    return {name: optuna.distributions.FloatDistribution(lo, hi, log=g.log)
            for g in spec.gains for name, lo, hi in g.bounds()}


def _finite_list(values: Any) -> list[Any]:
    return plain_data([float(v) for v in np.asarray(values, dtype=float).ravel()])


def _floats(values: Any) -> np.ndarray:
    return np.array([float(v) for v in values], dtype=float)


def _attrs(study: Any) -> dict[str, Any]:
    return study.user_attrs.get("scara_tune") or {}


def scorer_of(tuning: Tuning, baseline: dict[str, Any]) -> Scorer:
    """The scorer with the normalisation stored in the study (``baseline["refs"]``)."""
    refs = tuple(None if r is None else _floats(r) for r in baseline["refs"])
    return Scorer(tuning.spec.objectives, tuning.spec.constraints, refs)


def trial_result(score: Any, overrides: dict[str, Any], wall_s: float) -> dict[str, Any]:
    """What a trial records (user attribute ``result``)."""
    return {"feasible": bool(score.feasible), "reason": score.reason, "constraints": list(score.constraints),
            "gains": plain_data(overrides), "wall_s": wall_s,
            "per_sample": [_finite_list(v) for v in score.per_sample]}


PENALTY_SCALE = 1e3
"""CMA-ES, which has no constraint handling in Optuna, sees an infeasible trial whose runs completed
as ``f + PENALTY_SCALE (1 + |f|) v`` (``v``: the sum of the positive constraint values), so that it
is ranked behind the feasible trials and by how far it is from feasibility."""


def _optuna_values(score: Any, spec: Any) -> list[float]:
    values = list(score.values)
    if spec.sampler in _CONSTRAINED or score.feasible:
        return values
    violation = sum(max(0.0, c) for c in score.constraints)
    sign = [1.0 if o.direction == "minimize" else -1.0 for o in spec.objectives]
    return [v if abs(v) >= INFEASIBLE_VALUE else v + s * PENALTY_SCALE * (1.0 + abs(v)) * violation
            for v, s in zip(values, sign, strict=True)]


# ============================================================================ preparing the study
def _leaves(v: Any, path: str = "") -> dict[str, Any]:
    """A plain-data tree as ``{dotted key path: leaf}`` (lists of tables indexed ``[i]``)."""
    if isinstance(v, dict):
        out: dict[str, Any] = {}
        for k, x in v.items():
            out.update(_leaves(x, f"{path}.{k}" if path else str(k)))
        return out or {path: {}}
    if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
        out = {}
        for i, x in enumerate(v):
            out.update(_leaves(x, f"{path}[{i}]"))
        return out
    return {path: v}


def _check_same_study(study: Any, tuning: Tuning, where: str) -> None:
    old = _attrs(study).get("config")
    if old is None:
        return
    a, b = _leaves(old), _leaves(tuning.fingerprint())
    differ = sorted(k for k in set(a) | set(b) if a.get(k, "<absent>") != b.get(k, "<absent>"))
    if differ:
        key = differ[0]
        was, now = a.get(key, "<absent>"), b.get(key, "<absent>")
        show = lambda v: "absent" if v == "<absent>" else json.dumps(v)[:60]  # noqa: E731
        raise ConfigError(f"{where} holds a different study {study.study_name!r}: {key or 'the config'} is "
                          f"{show(was)} there and {show(now)} here; resume with the same config (and --set, "
                          "--seed), or use another --out or --storage")


def _record_baseline(study: Any, tuning: Tuning, n_threads: int | None) -> dict[str, Any]:
    """Evaluate the baseline on the training set once and store it (with the normalisation)."""
    attrs = _attrs(study)
    if "baseline" in attrs:
        return attrs["baseline"]
    train = tuning.training_set()
    t0 = time.perf_counter()
    ev = train.evaluate([{}], n_threads=n_threads)[0]
    try:
        refs = baseline_means(ev, tuning.spec.objectives)
    except ValueError as exc:
        raise ConfigError(f"{tuning.source}: {exc}") from None
    scorer = Scorer(tuning.spec.objectives, tuning.spec.constraints, tuple(refs))
    score = scorer.score(ev)
    baseline = {"refs": [None if r is None else _finite_list(r) for r in refs], "values": _finite_list(score.values),
                "feasible": score.feasible, "reason": score.reason,
                "per_sample": [_finite_list(v) for v in score.per_sample], "wall_s": time.perf_counter() - t0,
                "controller": plain_data(tuning.controller.describe())}
    study.set_user_attr("scara_tune", {**attrs, "format": FORMAT, "config": tuning.fingerprint(),
                                        "baseline": baseline, "study_name": study.study_name})
    return baseline


def _reclaim(study: Any) -> list[int]:
    """Tell FAIL every RUNNING trial whose owner is gone and enqueue its gains again; return their numbers."""
    optuna = _quiet_optuna()
    done = []
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        if not ST.is_stale(t):
            continue
        try:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
        except Exception:  # noqa: BLE001 - another worker has reclaimed (or finished) it meanwhile
            continue
        if t.params:
            study.enqueue_trial(t.params, user_attrs={RETRY_ATTR: t.number})
        done.append(t.number)
    return done


@dataclass(frozen=True)
class _Opened:
    study: Any
    created: bool
    n_trials_before: int
    baseline: dict[str, Any]
    reclaimed: tuple[int, ...]


def _open_study(tuning: Tuning, store: ST.StorageSpec, *, resume: bool, seed: int, n_threads: int | None) -> _Opened:
    optuna = _quiet_optuna()
    storage = store.open()
    name = tuning.name
    directions = list(tuning.spec.directions)
    created = False
    try:
        study = optuna.load_study(study_name=name, storage=storage, sampler=make_sampler(tuning.spec, seed))
    except KeyError:
        study = None
    if study is not None and not resume:
        n = len(study.get_trials(deepcopy=False))
        raise ConfigError(f"{store.describe()} already holds the study {name!r} ({n} trials); use --resume to "
                          "continue it (or join it from another process), or another --out or --storage")
    if study is None:
        try:
            study = optuna.create_study(study_name=name, storage=storage, directions=directions,
                                        sampler=make_sampler(tuning.spec, seed))
            created = True
        except optuna.exceptions.DuplicatedStudyError:
            if not resume:
                raise ConfigError(f"{store.describe()}: another process has just created the study {name!r}; use "
                                  "--resume to join it") from None
            study = optuna.load_study(study_name=name, storage=storage, sampler=make_sampler(tuning.spec, seed))
    if [d.name.lower() for d in study.directions] != directions:
        raise ConfigError(f"{store.describe()}: the study {name!r} has directions "
                          f"{[d.name.lower() for d in study.directions]}, the config {directions}")
    _check_same_study(study, tuning, store.describe())
    n_before = len(study.get_trials(deepcopy=False))
    baseline = _record_baseline(study, tuning, n_threads)
    if created and tuning.spec.enqueue_baseline:
        params = tuning.spec.baseline_params()
        if params is not None:
            study.enqueue_trial(params, user_attrs={BASELINE_TRIAL_ATTR: True})
    reclaimed = tuple(_reclaim(study)) if resume else ()
    return _Opened(study, created, n_before, baseline, reclaimed)


def worker_seed(seed: int, *, fresh: bool, index: int, n_before: int) -> int:
    """The sampler seed of a worker (module docstring)."""
    if fresh and index == 0:
        return seed
    entropy = [seed, n_before, index] + ([] if fresh else [os.getpid()])
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint32)[0])


# ============================================================================ the worker loop
def run_worker(tuning: Tuning, store: ST.StorageSpec, *, n_trials: int, seed: int, n_threads: int | None,
               on_trial: Callable[[Any], None] | None = None) -> int:
    """Run trials of the study until it holds ``n_trials`` COMPLETE ones; return how many this
    worker completed. ``on_trial(frozen_trial)`` is called after each."""
    optuna = _quiet_optuna()
    TS = optuna.trial.TrialState
    study = optuna.load_study(study_name=tuning.name, storage=store.open(), sampler=make_sampler(tuning.spec, seed))
    baseline = _attrs(study)["baseline"]
    scorer = scorer_of(tuning, baseline)
    train = tuning.training_set()
    dists = distributions(tuning.spec)
    me = ST.owner()
    set_constraints = _set_constraint_api() and tuning.spec.sampler in _CONSTRAINED
    completed = 0
    while True:
        trials = study.get_trials(deepcopy=False)
        n_complete = sum(t.state == TS.COMPLETE for t in trials)
        if n_complete >= n_trials:
            return completed
        n_running = sum(t.state == TS.RUNNING for t in trials)
        if n_complete + n_running >= n_trials:
            _reclaim(study)
            time.sleep(_POLL_S)
            continue
        trial = study.ask(dists)
        told = False
        try:  # from here on, an interruption closes the trial (FAIL) and queues its gains again
            trial.set_user_attr(ST.OWNER_ATTR, me)
            ahead = sum(t.state in (TS.COMPLETE, TS.RUNNING) and t.number < trial.number
                        for t in study.get_trials(deepcopy=False))
            if ahead >= n_trials:
                trial.set_user_attr(SURPLUS_ATTR, f"{ahead} trials were already complete or running when it started")
                study.tell(trial, state=TS.FAIL)
                told = True
                continue
            t0 = time.perf_counter()
            overrides = tuning.spec.overrides(trial.params)
            with ST.Lease(trial):
                ev = train.evaluate([overrides], n_threads=n_threads)[0]
            score = scorer.score(ev)
            trial.set_user_attr(RESULT_ATTR, trial_result(score, overrides, time.perf_counter() - t0))
            if set_constraints:
                for key, value in zip(scorer.constraint_names(), score.constraints, strict=True):
                    trial.set_constraint(key, value)
            frozen = study.tell(trial, _optuna_values(score, tuning.spec))
            told = True
            completed += 1
            if on_trial is not None:
                on_trial(frozen)
        finally:
            if not told:  # interrupted (Ctrl-C) or an error: the gains are run again later
                try:
                    trial.set_user_attr(INTERRUPTED_ATTR, "stopped while running (Ctrl-C or an error)")
                    study.tell(trial, state=TS.FAIL)
                    study.enqueue_trial(trial.params, user_attrs={RETRY_ATTR: trial.number})
                except Exception:  # noqa: BLE001 - best effort; --resume reclaims it otherwise
                    pass


def _worker_main(text: str, source: str, overrides: dict[str, Any], kind: str, url: str, n_trials: int, seed: int,
                 n_threads: int | None) -> None:
    """Entry point of a spawned worker process."""
    try:
        tuning = load_tuning_text(text, source, overrides=overrides)
        run_worker(tuning, ST.StorageSpec(kind, url), n_trials=n_trials, seed=seed, n_threads=n_threads)
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    except (ValueError, OSError) as exc:
        sys.stderr.write(f"scara: error: worker {os.getpid()}: {exc}\n")
        raise SystemExit(2) from None


# ============================================================================ progress
class _Progress:
    """Trials done and the best so far, on a rich progress bar (off when quiet)."""

    def __init__(self, tuning: Tuning, total: int, quiet: bool) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self._tuning, self._total = tuning, total
        self._bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                             TextColumn("trials"), TimeElapsedColumn(), TextColumn("{task.fields[best]}"),
                             disable=quiet)
        self._task = None

    def __enter__(self) -> _Progress:
        self._bar.__enter__()
        self._task = self._bar.add_task(f"tune {self._tuning.name}", total=self._total, best="")
        return self

    def __exit__(self, *exc: Any) -> None:
        self._bar.__exit__(*exc)

    def update(self, study: Any) -> None:
        import optuna

        trials = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        feasible = [t for t in trials if t.user_attrs.get(RESULT_ATTR, {}).get("feasible")]
        objs = self._tuning.spec.objectives
        best = []
        for k, o in enumerate(objs):
            vals = [t.values[k] for t in feasible]
            if vals:
                best.append(f"{o.name} {(min(vals) if o.direction == 'minimize' else max(vals)):.4g}")
        text = f"{len(feasible)} feasible" + (f"; best {', '.join(best)}" if best else "")
        self._bar.update(self._task, completed=min(len(trials), self._total), best=text)


# ============================================================================ running
@dataclass(frozen=True)
class TuneOutput:
    """What :func:`run_tuning` produced."""

    tuning: Tuning
    out_dir: Path
    storage: str
    study: Any
    trials_run: int
    """Trials completed by this process (and its workers)."""
    trials_before: int
    """Trials in the study when this process started."""
    reclaimed: tuple[int, ...]
    """Trials left RUNNING by a stopped process, told FAIL and enqueued again."""
    results: Any
    """The outputs (:class:`.report.Results`)."""
    paths: tuple[Path, ...]
    wall_time_s: float


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_tuning(tuning: Tuning, out_dir: str | Path | None = None, *, workers: int = 1, storage: str | None = None,
               resume: bool = False, quiet: bool = False) -> TuneOutput:
    """Run (or continue) the study of ``tuning`` and write its outputs (:mod:`.report`).

    Parameters
    ----------
    out_dir : path, optional
        Output folder (default: the config's ``[output] dir`` if it has one, else ``scara-tune``).
    workers : int
        Worker processes on this machine (1: in this process).
    storage : str, optional
        Optuna storage (:func:`.storage.parse_storage`); default ``OUT/study.journal``.
    resume : bool
        Continue the study in the storage (or join it from another process); without it an
        existing study is an error.
    quiet : bool
        No progress bar and no summary.
    """
    start = time.perf_counter()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers must be a positive integer, got {workers!r}")
    tuning.training_set()  # build (and check) both uncertainty sets before anything is written
    tuning.holdout_set()
    out = Path(out_dir) if out_dir is not None else Path((tuning.base_raw.get("output") or {}).get("dir",
                                                                                                 "scara-tune"))
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    new_folder = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    spec = tuning.spec
    store = ST.parse_storage(storage, out)
    n_threads = spec.threads or max(1, _cpus() // workers)
    try:
        opened = _open_study(tuning, store, resume=resume, seed=spec.seed, n_threads=n_threads)
    except ConfigError:
        if new_folder and not any(out.iterdir()):  # leave nothing behind for a study that never started
            out.rmdir()
        raise
    study = opened.study
    if not quiet:
        train = tuning.training_set()
        had = f"; {opened.n_trials_before} trials already in the study" if opened.n_trials_before else ""
        again = f"; {len(opened.reclaimed)} left running by a stopped process run again" if opened.reclaimed else ""
        print(f"tune {tuning.name}: {spec.trials} trials x {len(train)} training samples, sampler {spec.sampler}, "
              f"{workers} worker{'s' * (workers > 1)} in {store.describe()}{had}{again}")
    seeds = [worker_seed(spec.seed, fresh=opened.created, index=k, n_before=opened.n_trials_before)
             for k in range(workers)]
    n_before_complete = _n_complete(study)
    try:
        with _Progress(tuning, spec.trials, quiet) as progress:
            progress.update(study)
            if workers == 1:
                run_worker(tuning, store, n_trials=spec.trials, seed=seeds[0], n_threads=n_threads,
                           on_trial=lambda _t: progress.update(study))
            else:
                _run_processes(tuning, store, seeds, n_threads, study, progress)
            progress.update(study)
    except KeyboardInterrupt:
        sys.stderr.write(f"scara: tuning interrupted: {_n_complete(study)} of {spec.trials} trials are in "
                         f"{store.describe()}; continue with --resume\n")
        raise
    from scara_control.experiments.tune import report

    results, paths = report.write_outputs(tuning, study, out, storage=store.describe(),
                                          wall_time_s=time.perf_counter() - start, n_threads=n_threads)
    output = TuneOutput(tuning, out, store.describe(), study, _n_complete(study) - n_before_complete,
                        opened.n_trials_before, opened.reclaimed, results, tuple(paths),
                        time.perf_counter() - start)
    if not quiet:
        report.print_summary(output)
    return output


def _n_complete(study: Any) -> int:
    import optuna

    return len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


def _run_processes(tuning: Tuning, store: ST.StorageSpec, seeds: list[int], n_threads: int, study: Any,
                   progress: _Progress) -> None:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_worker_main, args=(tuning.text, tuning.source, tuning.overrides, store.kind,
                                                    store.url, tuning.spec.trials, s, n_threads), daemon=False)
             for s in seeds]
    for p in procs:
        p.start()
    try:
        while any(p.is_alive() for p in procs):
            progress.update(study)
            time.sleep(0.5)
    except KeyboardInterrupt:
        for p in procs:
            p.terminate()
        for p in procs:
            p.join()
        raise
    bad = [p.exitcode for p in procs if p.exitcode != 0]
    if bad:
        raise ConfigError(f"{len(bad)} of {len(procs)} worker processes failed (exit codes {bad}); the trials done "
                          f"are in {store.describe()}: fix the cause and continue with --resume")
    if _n_complete(study) < tuning.spec.trials:  # pragma: no cover - workers exit only when done
        raise ConfigError(f"the workers stopped with {_n_complete(study)} of {tuning.spec.trials} trials")
