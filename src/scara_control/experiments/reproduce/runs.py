"""The simulations of ``scara reproduce``: jobs, running them on two threads, and what is measured
beyond the metrics (how much the robust terms act; how |s| approaches 0 under a reaching law).

The compiled simulator releases the GIL, so the runs of one process share its compiled kernels
and run two at a time on two threads (:func:`run_jobs`); nothing is pickled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.control.controllers import SMC, ExponentialSMC, FuzzySMC
from scara_control.experiments.config import Experiment
from scara_control.metrics import Metrics, compute_metrics
from scara_control.metrics.cases import Case
from scara_control.sim.result import Result
from scara_control.sim.simulate import simulate

__all__ = ["Job", "Run", "run_jobs", "robust_activity", "reaching_decades", "law_decades", "DECADE_LEVELS",
           "period_options", "BASE_DT"]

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


def period_options(exp: Experiment, control_dt: float):
    """The experiment's options at another control period: the plant step stays :data:`BASE_DT`
    where the period is a whole multiple of it, else equals the period."""
    n_sub = round(control_dt / BASE_DT)
    dt = BASE_DT if n_sub >= 1 and abs(n_sub * BASE_DT - control_dt) <= 1e-12 else control_dt
    return exp.options.replace(dt=dt, control_dt=control_dt)


def _run(job: Job) -> Run:
    exp, ctrl = job.exp, job.exp.controllers[job.index]
    options = exp.options if job.options is None else job.options
    r = simulate(exp.plant, ctrl, exp.reference, exp.t_final, options=options, q0=exp.q0, qd0=exp.qd0,
                 perturbations=exp.perturbations, label=ctrl.name)
    case = Case.of(exp.plant, ctrl, q0=exp.q0, qd0=exp.qd0, q_ref0=r.q_ref[0], qd_ref0=r.qd_ref[0],
                   perturbations=exp.perturbations, reference=exp.reference)
    r.meta["case"] = case.to_dict()
    m = compute_metrics(r, exp.metrics)
    act = robust_activity(r, ctrl) if job.keep else None
    return Run(job.tag, ctrl.name, case, r if job.keep else None, m, act)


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
    ok = np.all(np.isfinite(result.s), axis=1) & np.all(np.isfinite(result.u), axis=1)
    s, k, u, q = result.s[ok], result.k[ok], result.u[ok], result.q[ok]
    Q = np.asarray(controller.Q, dtype=float)
    if isinstance(controller, SMC):
        phi = np.sign(s)
    else:
        a = np.abs(s)
        with np.errstate(divide="ignore", over="ignore", under="ignore"):
            phi = np.where(a > 0.0, np.exp(-float(controller.alpha) / np.where(a > 0, a, 1.0)), 0.0) * np.sign(s)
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
