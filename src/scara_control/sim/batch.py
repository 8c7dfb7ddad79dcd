"""``simulate_batch``: many closed-loop runs at once, reduced to per-run metrics in the loop.

The runs differ in any per-run quantity - plant parameters (same model kind), controller gains
and internal model (same control law), perturbations, initial state - and share the reference,
the timing and the control law. The batch kernel (:func:`scara_control.sim._kernels.run_block`)
advances them in blocks of ``LANES`` runs in lock-step, vectorised across runs, with recording off
and only the streaming metrics of docs/metrics.md, so memory does not grow with the horizon; a run
that diverges stops (and reports why and when) while the others of its block go on. Blocks are
spread over threads: the kernels release the GIL. ``kernel="scalar"`` runs the single-run kernel
on each run instead (the same numbers). ``keep_series=True`` records every run and returns full
:class:`Result` objects as well.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scara_control.control.controllers import CompiledController, pack_row, stack_packs
from scara_control.metrics import streaming as MK
from scara_control.metrics.compute import MetricOptions, check_steady_window
from scara_control.model.dynamics import DynamicsModel
from scara_control.model.params import JOINT_NAMES
from scara_control.sim import _kernels as SK
from scara_control.sim.options import SimOptions
from scara_control.sim.perturbations import Perturbations
from scara_control.sim.result import Result
from scara_control.sim.simulate import (
    SimulationError,
    check_friction_stiffness,
    initial_state,
    prepare,
    simulate,
)

__all__ = ["simulate_batch", "BatchResult", "KERNELS"]

KERNELS = ("soa", "scalar")
"""Batch kernels: the structure-of-arrays kernel vectorised across runs, and the single-run one."""


@dataclass(frozen=True)
class BatchResult:
    """Per-run metrics (``metrics[i, m, j]``: run i, metric m of ``names``, joint j) and status."""

    metrics: np.ndarray
    status: np.ndarray
    fail_time: np.ndarray
    names: tuple[str, ...] = MK.METRIC_NAMES
    meta: dict[str, Any] = field(default_factory=dict)
    results: list[Result] | None = None

    def __len__(self) -> int:
        return int(self.metrics.shape[0])

    @property
    def ok(self) -> np.ndarray:
        """Boolean per run: completed without divergence."""
        return self.status == SK.STATUS_OK

    def metric(self, name: str) -> np.ndarray:
        """Values of one metric, shape (n_runs, 4)."""
        try:
            return self.metrics[:, self.names.index(name), :]
        except ValueError:
            raise KeyError(f"unknown metric {name!r}; known: {', '.join(self.names)}") from None

    def status_messages(self) -> list[str]:
        return [SK.STATUS_MESSAGES[int(c)] for c in self.status]

    def columns(self) -> dict[str, np.ndarray]:
        """Flat columns: ``run``, ``status``, ``fail_time``, then ``<metric>.<joint>``."""
        cols: dict[str, np.ndarray] = {
            "run": np.arange(len(self)),
            "status": np.array(["ok" if c == SK.STATUS_OK else "diverged" for c in self.status]),
            "reason": np.array(self.status_messages()),
            "fail_time": self.fail_time,
        }
        for m, name in enumerate(self.names):
            for j, jn in enumerate(JOINT_NAMES):
                cols[f"{name}.{jn}"] = self.metrics[:, m, j]
        return cols

    def to_dataframe(self):  # noqa: ANN201 - pandas optional
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover
            raise ValueError("to_dataframe needs pandas: pip install 'scara-control[io]'") from None
        return pd.DataFrame(self.columns())


def _per_run(name: str, value: Any, n: int | None) -> list[Any]:
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    if n is not None and len(items) not in (1, n):
        raise SimulationError(f"{name} has {len(items)} entries but the batch has {n} runs")
    return items


def _stack(items: list[Any], n: int) -> list[Any]:
    return items * n if len(items) == 1 else items


def simulate_batch(
    plant: DynamicsModel | Sequence[DynamicsModel],
    controller: CompiledController | Sequence[CompiledController],
    reference: Any,
    t_final: float,
    *,
    options: SimOptions | None = None,
    metrics: MetricOptions | None = None,
    q0: Any = None,
    qd0: Any = None,
    perturbations: Perturbations | Sequence[Perturbations] | None = None,
    keep_series: bool = False,
    n_threads: int | None = None,
    kernel: str = "soa",
) -> BatchResult:
    """Run ``n`` simulations and return their metrics (:class:`BatchResult`).

    Each of ``plant``, ``controller``, ``perturbations`` may be one object (shared) or a sequence
    of ``n``; ``q0`` and ``qd0`` may be (4,) or (n, 4). All plants must be the same model kind
    and all controllers the same control law (same class, surface, reaching law and fuzzy
    membership functions; gains, N, K1, K2 and internal-model parameters may differ).
    ``options`` as :func:`~scara_control.sim.simulate.simulate` (a fixed-step integrator);
    ``metrics`` as :func:`~scara_control.metrics.compute_metrics` (the high-frequency power
    fraction needs series: it is NaN unless ``keep_series``). ``n_threads``: worker threads
    (default: the number of CPUs).

    ``kernel``: ``"soa"`` (default) advances the runs in blocks of ``LANES`` in lock-step, vectorised
    across runs, each thread taking a contiguous share of the blocks; ``"scalar"`` runs the
    single-run kernel on each run (one run per thread at a time), the path before the vectorised
    kernel, kept for comparison and as a cross-check (both give the same numbers).
    """
    options = SimOptions() if options is None else options
    mopts = MetricOptions() if metrics is None else metrics
    if not isinstance(mopts, MetricOptions):
        raise SimulationError(f"metrics must be a MetricOptions, got {type(mopts).__name__}")
    plants = _per_run("plant", plant, None)
    ctrls = _per_run("controller", controller, None)
    perts = _per_run("perturbations", perturbations, None)
    Q0 = None if q0 is None else np.atleast_2d(np.asarray(q0, dtype=float))
    QD0 = None if qd0 is None else np.atleast_2d(np.asarray(qd0, dtype=float))
    sizes = {len(plants), len(ctrls), len(perts)} | {a.shape[0] for a in (Q0, QD0) if a is not None}
    n = max(sizes)
    for name, items in (("plant", plants), ("controller", ctrls), ("perturbations", perts)):
        _per_run(name, items, n)
    for name, arr in (("q0", Q0), ("qd0", QD0)):
        if arr is not None and (arr.ndim != 2 or arr.shape[1] != 4 or arr.shape[0] not in (1, n)):
            raise SimulationError(f"{name} must have shape (4,) or ({n}, 4), got {arr.shape}")
    plants, ctrls, perts = _stack(plants, n), _stack(ctrls, n), _stack(perts, n)
    for i, p in enumerate(plants):
        if not isinstance(p, DynamicsModel):
            raise SimulationError(f"plant[{i}] must be a DynamicsModel, got {type(p).__name__}")
        if p.kind != plants[0].kind:
            raise SimulationError(
                f"plant[{i}] is {p.name!r} but plant[0] is {plants[0].name!r}: one model kind per batch"
            )
    for i, c in enumerate(ctrls):
        if not isinstance(c, CompiledController):
            raise SimulationError(f"controller[{i}] must be a built-in controller for the batch path")
    law = ctrls[0].law_signature()
    for i, c in enumerate(ctrls):
        if c.law_signature() != law:
            raise SimulationError(
                f"controller[{i}] ({c.name}) has a different control law or fuzzy rule base than controller[0] "
                f"({ctrls[0].name}); run one batch per control law")
    for i, pt in enumerate(perts):
        if pt is not None and not isinstance(pt, Perturbations):
            raise SimulationError(f"perturbations[{i}] must be a Perturbations object or None")
    if kernel not in KERNELS:
        raise SimulationError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    integrator = options.integrator
    if integrator == "adaptive":
        raise SimulationError("simulate_batch needs a fixed-step integrator ('rk4' or 'euler')")

    pr = prepare(plants[0], reference, t_final, options, record=keep_series)
    X0 = np.empty((n, 8))
    PERT = np.empty((n, SK.N_PERT))
    for i in range(n):
        X0[i] = initial_state(plants[i], pr, None if Q0 is None else Q0[min(i, Q0.shape[0] - 1)],
                              None if QD0 is None else QD0[min(i, QD0.shape[0] - 1)])
        PERT[i] = (perts[i] or Perturbations()).pack()
        check_friction_stiffness(plants[i], PERT[i], X0[i], pr.dt)
        lo, hi = plants[i].robot.limits
        if not np.array_equal(lo, plants[0].robot.limits[0]) or not np.array_equal(hi, plants[0].robot.limits[1]):
            raise SimulationError(f"plant[{i}] has other joint limits than plant[0]; one set of limits per batch")
    t_ss_v = mopts.window_start(pr.t_grid[0], pr.t_grid[-1])
    check_steady_window(t_ss_v, float(pr.t_grid[-1]))
    band_v = mopts.band_vector()

    meta = {"n_runs": n, "dt": pr.dt, "control_dt": pr.Tc, "integrator": integrator, "t0": pr.t0,
            "t_final": float(pr.t_grid[-1]), "plant_model": plants[0].name, "controller": ctrls[0].name,
            "t_ss": t_ss_v, "band": band_v.tolist(), "n_steps": pr.n}
    wall = time.perf_counter()
    if keep_series:
        results = _series_batch(plants, ctrls, perts, reference, t_final, X0, options, n_threads)
        values = np.full((n, MK.N_METRICS, 4), np.nan)
        status = np.array([r.meta["status_code"] for r in results], dtype=np.int64)
        fail = np.array([np.nan if r.ok else r.meta["fail_time"] for r in results])
        for i, r in enumerate(results):
            arrays = [np.ascontiguousarray(a) for a in (r.e, r.ed, r.s, r.u)]
            MK.metrics_from_series(np.ascontiguousarray(r.t), *arrays, t_ss_v, band_v, values[i])
            values[i, MK.M_HF_FRACTION] = MK.hf_power_fraction(r.u, 1.0 / pr.Tc, mopts.hf_cutoff)
        meta["wall_time_s"] = time.perf_counter() - wall
        return BatchResult(values, status, fail, MK.METRIC_NAMES, meta, results)

    plants_pack = SK.Plants(plants[0].kind, np.ascontiguousarray([p.params for p in plants]), PERT, X0)
    ctrl_pack = stack_packs([c.pack() for c in ctrls])
    spec = SK.MetricSpec(True, float(t_ss_v), np.ascontiguousarray(band_v, dtype=np.float64))
    out = np.full((n, MK.N_METRICS, 4), np.nan)
    st = np.zeros((n, 3))
    args = (plants_pack, ctrl_pack, pr.timing(), pr.limits(), pr.reference(), spec, SK.no_record(), out, st)
    workers = max(1, min(int(n_threads or os.cpu_count() or 1), n))
    if kernel == "soa":
        # Contiguous shares of whole blocks, one per thread; the kernel releases the GIL.
        n_blocks = -(-n // SK.LANES)
        edges = [min(n, SK.LANES * (n_blocks * w // workers)) for w in range(workers + 1)]

        def share(w: int) -> None:
            if edges[w] < edges[w + 1]:
                SK.run_block(*args, *SK.scratch(SK.LANES), edges[w], edges[w + 1])

        tasks = range(workers)
    else:
        # The single-run kernel (one lane, scalar code) on each run, with metrics on and recording off.

        def share(i: int) -> None:
            SK.run_metrics(plants_pack._replace(params=plants_pack.params[i:i + 1], pert=PERT[i:i + 1],
                                                x0=X0[i:i + 1]),
                           pack_row(ctrl_pack, i), *args[2:7], out[i:i + 1], st[i:i + 1], *SK.scratch(1))

        tasks = range(n)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(share, tasks))
    meta["wall_time_s"] = time.perf_counter() - wall
    meta["kernel"] = kernel
    return BatchResult(out, st[:, 0].astype(np.int64), np.where(st[:, 0] == 0, np.nan, st[:, 1]),
                       MK.METRIC_NAMES, meta, None)


def _series_batch(plants, ctrls, perts, reference, t_final, X0, options, n_threads) -> list[Result]:
    def one(i: int) -> Result:
        return simulate(plants[i], ctrls[i], reference, t_final, options=options, q0=X0[i, :4], qd0=X0[i, 4:],
                        perturbations=perts[i], backend="compiled")

    workers = n_threads or min(len(plants), 2)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, range(len(plants))))
