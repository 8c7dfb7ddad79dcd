"""The simulations of ``scara reproduce``: jobs, running them in this process and in forked worker
processes at once, and what is measured beyond the metrics (how much the robust terms act; how
|s| approaches 0 under a reaching law).

A run is mostly Python around a short compiled loop (preparing the reference, the metrics, the
Welch spectrum of the torque, the robust-term shares): threads share one GIL and barely overlap,
so :class:`JobPool` runs the metrics-only jobs (the control-period sweep, the variants) in forked
worker processes, which inherit the loaded kernels and return only small :class:`Run` objects,
while this process runs the jobs whose whole series it keeps (their results would otherwise be
pickled back, 10 MB each). :func:`run_jobs` runs a list of jobs on threads (tests, small lists).
"""

from __future__ import annotations

import contextlib
import gc
import math
import multiprocessing as mp
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.control.controllers import SMC, ExponentialSMC, FuzzySMC
from scara_control.experiments.config import Experiment
from scara_control.metrics import Metrics, compute_metrics
from scara_control.metrics.cases import Case
from scara_control.sim.result import Result
from scara_control.sim.simulate import simulate

__all__ = ["Job", "Run", "run_jobs", "JobPool", "forked_pool", "paused_gc", "can_fork", "job_cost", "warm_up",
           "warm_aux", "heap_for_large_arrays", "robust_activity", "reaching_decades", "law_decades",
           "DECADE_LEVELS", "period_options", "BASE_DT"]

BASE_DT = 1e-4
"""Plant step of the main runs, s (and of the period sweep where the period is a multiple of it)."""


@dataclass(frozen=True)
class Job:
    """One simulation: controller ``index`` of ``exp``, with ``options`` (default: the experiment's)."""

    tag: tuple
    exp: Experiment
    index: int
    options: Any = None
    keep: bool = True
    """Keep the whole Result (for figures and runs/*.npz); else only the metrics."""


@dataclass
class Run:
    """A finished job: its case (from the objects), result (or None), metrics and robust-term activity."""

    tag: tuple
    controller: str
    case: Case
    result: Result | None
    metrics: Metrics
    activity: dict[str, np.ndarray] | None
    cpu: float = 0.0
    """CPU seconds of the job (simulation, metrics, robust terms) in the process that ran it."""


def period_options(exp: Experiment, control_dt: float):
    """The experiment's options at another control period: the plant step stays :data:`BASE_DT`
    where the period is a whole multiple of it, else equals the period."""
    n_sub = round(control_dt / BASE_DT)
    dt = BASE_DT if n_sub >= 1 and abs(n_sub * BASE_DT - control_dt) <= 1e-12 else control_dt
    return exp.options.replace(dt=dt, control_dt=control_dt)


def _run(job: Job) -> Run:
    cpu = time.process_time()
    exp, ctrl = job.exp, job.exp.controllers[job.index]
    options = exp.options if job.options is None else job.options
    r = simulate(exp.plant, ctrl, exp.reference, exp.t_final, options=options, q0=exp.q0, qd0=exp.qd0,
                 perturbations=exp.perturbations, label=ctrl.name)
    case = Case.of(exp.plant, ctrl, q0=exp.q0, qd0=exp.qd0, q_ref0=r.q_ref[0], qd_ref0=r.qd_ref[0],
                   perturbations=exp.perturbations, reference=exp.reference)
    r.meta["case"] = case.to_dict()
    m = compute_metrics(r, exp.metrics)
    act = robust_activity(r, ctrl) if job.keep else None
    return Run(job.tag, ctrl.name, case, r if job.keep else None, m, act, time.process_time() - cpu)


def job_cost(job: Job) -> float:
    """A relative cost estimate of a job: its number of control steps, times 25 for a centroid-
    defuzzified FSMC (Mamdani inference on a grid at every step; measured 20-30x the weighted average)."""
    exp = job.exp
    options = exp.options if job.options is None else job.options
    steps = exp.t_final / options.dt
    sched = getattr(exp.controllers[job.index], "scheduler", None)
    return steps * (25.0 if getattr(sched, "defuzzifier", "") == "centroid" else 1.0)


def warm_up(exps: Sequence[Experiment]) -> None:
    """Load (or compile) every kernel the jobs will call, here, before worker processes fork: a
    two-step run of each controller of ``exps`` with its metrics and robust-term shares. Forked
    workers then inherit the loaded kernels instead of each loading (or compiling) them again."""
    seen = set()
    for exp in exps:
        for ctrl in exp.controllers:
            key = (exp.plant.name, type(ctrl).__name__, getattr(getattr(ctrl, "scheduler", None), "defuzzifier", ""))
            if key in seen:
                continue
            seen.add(key)
            opts = exp.options
            r = simulate(exp.plant, ctrl, exp.reference, 2 * opts.sample_period, options=opts, q0=exp.q0,
                         qd0=exp.qd0, perturbations=exp.perturbations, label=ctrl.name)
            robust_activity(r, ctrl)
            compute_metrics(r, exp.metrics.replace(t_ss=None))


def warm_aux(exps: Sequence[Experiment]) -> None:
    """Load (or compile) the kernels that the runs' post-processing calls, without running a
    simulation: the metrics of a series, the controllers' models' mass matrices (robust-term
    shares) and the reaching rates (:func:`law_decades`). Called in a worker while this process
    loads (or, on a fresh machine, compiles) the simulator in :func:`warm_up`: the two compiles
    overlap, and :func:`warm_up` then finds these in numba's cache."""
    n = 16
    z = np.zeros((n, 4))
    fake = Result(t=np.arange(n) * 1e-4, q=z, qd=z, q_ref=z, qd_ref=z, qdd_ref=z, u=z, s=z, k=z,
                  meta={"dt": 1e-4, "control_dt": 1e-4})
    seen: set[Any] = set()
    for exp in exps:
        key = exp.metrics
        if key not in seen:
            seen.add(key)
            compute_metrics(fake, exp.metrics.replace(t_ss=None))
        for ctrl in exp.controllers:
            model = getattr(ctrl, "model", None)
            if model is not None and type(model) not in seen:
                seen.add(type(model))
                model.mass_matrix(z)
            if isinstance(ctrl, SMC | FuzzySMC) and (type(ctrl), getattr(ctrl, "scheduler", None)) not in seen:
                seen.add((type(ctrl), getattr(ctrl, "scheduler", None)))
                ctrl.reaching_rate(0.5, 0)


@contextlib.contextmanager
def forked_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` processes forked from this one (they inherit its modules, loaded
    kernels and data). The garbage collector's objects are frozen first (:func:`gc.freeze`), so
    that a collection in a worker does not touch, and copy, every page it inherited."""
    gc.collect()
    gc.freeze()
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
            yield pool
    finally:
        gc.unfreeze()


@contextlib.contextmanager
def heap_for_large_arrays() -> Iterator[None]:
    """glibc's allocator told to serve large arrays from the heap and to keep freed memory for
    reuse, for a stretch of work that allocates and frees many arrays of a few MB (a run's record,
    its metrics' and spectrum's temporaries): by default each such array is a fresh ``mmap``,
    whose pages the kernel zeroes and faults in one by one. Measured on the reproduce pipeline's
    runs: 384 000 page faults become 5 000, and the runs take 20 % less CPU. Afterwards the
    thresholds are glibc's defaults (128 kB, fixed) and the kept memory is returned
    (``malloc_trim``). Nothing happens where the C library is not glibc."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        mallopt, trim = libc.mallopt, libc.malloc_trim
    except (OSError, AttributeError):
        yield
        return
    m_trim_threshold, m_mmap_threshold, default = -1, -3, 128 * 1024
    mallopt(m_mmap_threshold, 256 << 20)
    mallopt(m_trim_threshold, 1 << 30)
    try:
        yield
    finally:
        mallopt(m_mmap_threshold, default)
        mallopt(m_trim_threshold, default)
        trim(0)


@contextlib.contextmanager
def paused_gc() -> Iterator[None]:
    """The cyclic garbage collector off for a stretch of work that makes many short-lived objects
    and few cycles (drawing figures: ~10 % faster, measured); it resumes, and collects, after."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _run_in_worker(job: Job) -> Run:
    with paused_gc():
        return _run(job)


def can_fork() -> bool:
    return "fork" in mp.get_all_start_methods()


class JobPool:
    """Jobs run at once in this process (:meth:`run_here`) and in ``workers`` forked processes
    (:meth:`submit`, for jobs that keep no series: their Run crosses the process boundary).

    Use as a context manager; call :meth:`submit` before this process starts any thread (fork
    copies only the calling thread; the pool's own thread, started then, only waits for results
    and calls ``on_done``, so processes forked later, e.g. figure workers, inherit no lock of it
    that they use). Where the platform cannot fork, or ``workers`` is 0, submitted jobs run in
    this process when their results are collected.
    """

    def __init__(self, workers: int = 2) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._stack = contextlib.ExitStack()
        self._futures: list[Future] = []
        self._later: list[tuple[Job, Callable[[Run], None] | None]] = []
        self._lock = threading.Lock()

    def __enter__(self) -> JobPool:
        if self.workers > 0 and can_fork():
            self._pool = self._stack.enter_context(forked_pool(self.workers))
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._pool is not None and exc[0] is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        self._stack.close()

    def submit(self, jobs: Sequence[Job], on_done: Callable[[Run], None] | None = None) -> list[Future]:
        """Queue metrics-only jobs for the workers, costliest first (the pool's load balances),
        after those submitted before; their futures (empty where the jobs run later, here)."""
        for job in jobs:
            if job.keep:
                raise ValueError(f"job {job.tag} keeps its series: run it with run_here")
        order = sorted(range(len(jobs)), key=lambda i: -job_cost(jobs[i]))
        if self._pool is None:
            self._later += [(jobs[i], on_done) for i in order]
            return []
        futures = []
        for i in order:
            fut = self._pool.submit(_run_in_worker, jobs[i])
            if on_done is not None:
                fut.add_done_callback(lambda f: self._report(on_done, f))
            futures.append(fut)
        self._futures += futures
        return futures

    def _report(self, on_done: Callable[[Run], None], fut: Future) -> None:
        if fut.cancelled() or fut.exception() is not None:
            return
        with self._lock:
            on_done(fut.result())

    def run_here(self, job: Job, on_done: Callable[[Run], None] | None = None) -> Run:
        run = _run(job)
        if on_done is not None:
            with self._lock:
                on_done(run)
        return run

    def results(self, idle: Callable[[], None] | None = None) -> list[Run]:
        """The submitted jobs' runs, waiting for them (in the order submitted; each carries its
        tag), calling ``idle()`` every 50 ms and after each finished job while waiting."""
        if self._pool is None:
            runs = [self.run_here(job, done) for job, done in self._later]
            self._later = []
            return runs
        pending = set(self._futures)
        while pending:
            _, pending = wait(pending, timeout=0.05 if idle else None, return_when=FIRST_COMPLETED)
            if idle is not None:
                idle()
        return [f.result() for f in self._futures]


def run_jobs(jobs: Sequence[Job], *, on_done: Callable[[Run], None] | None = None, threads: int = 2) -> list[Run]:
    """Run every job (two at a time on threads), calling ``on_done`` as each finishes; in order."""
    if threads <= 1 or len(jobs) <= 1:
        out = []
        for j in jobs:
            out.append(_run(j))
            if on_done:
                on_done(out[-1])
        return out
    with ThreadPoolExecutor(max_workers=threads) as pool:
        futures = [pool.submit(_run, j) for j in jobs]
        out = []
        for f in futures:
            out.append(f.result())
            if on_done:
                on_done(out[-1])
    return out


# ============================================================================ robust terms
def robust_activity(result: Result, controller: Any) -> dict[str, np.ndarray] | None:
    """How much the reaching law's parts act in a run of an SMC, SMC-exp or FSMC (None otherwise).

    From the recorded signals and the controller's gains, per joint ``j``:

    * ``k_min``, ``k_max``: the range of the proportional gain in use over the run (``k_fuz`` for
      FSMC, the constant K otherwise), 1/s;
    * ``switching_share``: ``sum_k |(M^(q_k) w_k)_j| / sum_k |u_kj|``, the switching term's torque
      relative to the applied torque, where ``w_k = Q exp(-alpha/|s_k|) sgn(s_k)`` (SMC-exp,
      FSMC; ``Q sgn(s_k)`` for SMC) and ``M^`` is the controller's model's mass matrix at the
      recorded position (the controller's measurement, with no sensor noise);
    * ``proportional_share``: the same for the proportional term ``w_k = k_k s_k``.
    """
    if not isinstance(controller, SMC | ExponentialSMC | FuzzySMC):
        return None
    s, k, u, q = result.s, result.k, result.u, result.q
    ok = np.isfinite(s).all(axis=1) & np.isfinite(u).all(axis=1)
    if not ok.all():  # copies only where a sample is not finite (a diverged run)
        s, k, u, q = s[ok], k[ok], u[ok], q[ok]
    Q = np.asarray(controller.Q, dtype=float)
    if isinstance(controller, SMC):
        phi = np.sign(s)
    else:
        a = np.abs(s)
        with np.errstate(over="ignore", under="ignore"):  # at s = 0: sgn(s) = 0 makes the term 0
            phi = np.exp(-float(controller.alpha) / np.where(a > 0, a, 1.0)) * np.sign(s)
    M = controller.model.mass_matrix(np.ascontiguousarray(q))
    total = np.maximum(np.sum(np.abs(u), axis=0), 1e-300)
    sw = np.einsum("nij,nj->ni", M, Q * phi)
    pr = np.einsum("nij,nj->ni", M, k * s)
    return {"k_min": np.min(k, axis=0), "k_max": np.max(k, axis=0),
            "switching_share": np.sum(np.abs(sw), axis=0) / total,
            "proportional_share": np.sum(np.abs(pr), axis=0) / total}


# ============================================================================ reaching laws
DECADE_LEVELS = (1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def reaching_decades(rate, s0: float = 1.5, levels: tuple[float, ...] = DECADE_LEVELS, t_max: float = 5.0):
    """Time the scalar reaching law ``s dot = -rate(s)`` takes to fall through each decade of ``levels``
    (passage times found as events by DOP853, rtol 1e-10). NaN where a level is not reached by
    ``t_max``. Constant decade times mean an exponential approach; shrinking ones, finite-time."""
    from scipy.integrate import solve_ivp

    def make(level):
        def ev(t, y):
            return y[0] - level
        ev.terminal = level == levels[-1]
        ev.direction = -1
        return ev

    events = [make(lev) for lev in levels]
    sol = solve_ivp(lambda t, y: [-rate(y[0])], (0.0, t_max), [s0], method="DOP853", rtol=1e-10, atol=1e-22,
                    events=events)
    first = [te[0] if te.size else math.nan for te in sol.t_events]
    return np.diff(first)


def law_decades(controller) -> np.ndarray:
    """:func:`reaching_decades` per joint for the reaching law of an SMC or FSMC (its own gains,
    :meth:`~scara_control.control.controllers.CompiledController.reaching_rate`), i.e. the closed
    loop on the nominal model in continuous time - the setting of Theorem 1."""
    return np.array([reaching_decades(lambda x, j=j: controller.reaching_rate(x, j)) for j in range(4)])
