"""``scara reproduce``: the thesis's chapter 5 re-run on a case matrix, every claim checked, one HTML report.

Runs the case matrix (:mod:`.cases`: the thesis as published, its controllers on the rigid-body
robot, matched models, the gravity diagnostic, an uncertainty scenario; each from both starts), a
sweep of the controller sample period, FSMC with other membership functions and every controller
on a second reference; computes the metrics, evaluates the claims
(:mod:`scara_control.analysis.claims`), draws the figures (:mod:`.figures`) and writes
(:mod:`.report`):

``report.html`` (self-contained), ``claims.json``, ``metrics.csv``, ``metrics.md``,
``sensitivity.csv``, ``alternatives.csv``, ``robust_terms.csv``, ``figures/`` and ``runs/`` (one
``.npz`` result per run: by default those of the cases drawn in the comparison figures,
:data:`SAVE_RUNS`).

Where the time goes: the metrics-only runs (the control-period sweep, the variants) go to two
forked worker processes while this process runs the case matrix, whose whole series it keeps for
the figures and ``runs/`` (written while the workers finish); the figures are then drawn in two
forked workers.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara_control.experiments.reproduce.cases import (
    CASE_MATRIX,
    FSMC_VARIANTS,
    SINUSOID_REFERENCE,
    STARTS,
    CaseSpec,
    build,
    controller_index,
)
from scara_control.experiments.reproduce.runs import (
    Job,
    JobPool,
    Run,
    law_decades,
    paused_gc,
    period_options,
    reaching_decades,
    warm_up,
)
from scara_control.metrics import Metrics

__all__ = ["reproduce", "MODELS", "SENSITIVITY_CONTROL_DT", "SENSITIVITY_T_FINAL", "SAVE_RUNS", "ReproduceOutput",
           "CASE_MATRIX", "CaseSpec", "reaching_decades", "law_decades"]

MODELS = ("thesis", "rigid-body")
SENSITIVITY_CONTROL_DT = (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3)
SENSITIVITY_T_FINAL = 2.0
"""Horizon of the control-period sweep, s: the thesis reference's whole motion (the quintic ends at
1.5 s) and 0.5 s at rest. The sweep asks how the chattering measures (HF power fraction, total
variation) and the peak error scale with the period; the peak error of the on-reference runs lies
in the motion, and the switching that makes sign-SMC's TV grow as 1/control_dt is there from the
first step. The finest periods cost 10x and 5x a nominal run, so the sweep does not repeat the
2 s at rest that the main runs already cover (docs/choices.md)."""
SAVE_RUNS = ("all", "main", "none")
"""``runs/*.npz`` written: every run of the case matrix (36, about 165 MB); the on-reference runs of
the cases with comparison figures (``main``: the claims cases (a), (b), (u), 9 runs, about 41 MB:
the thesis's figures, the real robot, the uncertainty scenario, for ``scara plot``/``compare``);
or none. Every metric of every run is in metrics.csv either way."""


@dataclass
class ReproduceOutput:
    report: Path
    verdicts: list[dict[str, Any]]
    metrics: dict[str, Metrics]
    timings: dict[str, float]


class _Progress:
    """A rich progress bar, or nothing when quiet."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet = quiet
        if not quiet:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            # no refresh thread (auto_refresh=False): worker processes fork from this one
            self.bar = Progress(TextColumn("{task.description:<46}"), BarColumn(), TextColumn("{task.completed}/"
                                "{task.total}"), TimeElapsedColumn(), transient=False, auto_refresh=False)
            self.task = self.bar.add_task("scara reproduce", total=total)
            self.bar.start()

    def add(self, n: int) -> None:
        if not self.quiet:
            self.bar.update(self.task, total=self.bar.tasks[0].total + n, refresh=True)

    def step(self, what: str, n: int = 1) -> None:
        if not self.quiet:
            self.bar.update(self.task, advance=n, description=what, refresh=True)

    def close(self) -> None:
        if not self.quiet:
            self.bar.stop()


def _cpu() -> float:
    """CPU seconds (user + system) of this process and its finished children (the figure workers)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run_name(key: str, start: str, controller: str) -> str:
    """The ``run`` column of metrics.csv and the stem of runs/*.npz: case key, start, controller."""
    return f"{key}/{start}/{controller}"


def reproduce(
    out_dir: str | Path = "scara-report",
    *,
    models: tuple[str, ...] = MODELS,
    fmt: str = "png",
    quiet: bool = False,
    sensitivity: tuple[float, ...] = SENSITIVITY_CONTROL_DT,
    t_final: float | None = None,
    animate: bool = False,
    cases: Sequence[CaseSpec] = CASE_MATRIX,
    alternatives: bool = True,
    save_runs: str | bool = "main",
    workers: int = 2,
) -> ReproduceOutput:
    """Run the case matrix and write the report into ``out_dir`` (see module docstring).

    ``models`` keeps the cases whose plant is one of them; ``t_final`` shortens every run (for
    quick checks; the verdicts then describe that horizon); ``cases`` replaces the case matrix
    (each spec is built from a preset with overrides, and labelled from the built objects);
    ``alternatives`` runs the membership-function and reference variants; ``save_runs`` is one of
    :data:`SAVE_RUNS` (``True``/``False``: "all"/"none"); ``workers``: worker processes for the
    metrics-only runs and for the figures (0: everything in this process).
    """
    from scara_control.analysis.claims import ON_REF, CaseEvidence, Evidence, evaluate_claims
    from scara_control.experiments.reproduce import figures as F
    from scara_control.experiments.reproduce import report as R

    for m in models:
        if m not in MODELS:
            raise ValueError(f"unknown plant model {m!r}; choose from {', '.join(MODELS)} (or 'both')")
    if fmt not in ("png", "svg", "pdf"):
        raise ValueError(f"figure format must be png, svg or pdf, got {fmt!r}")
    for cdt in sensitivity:
        if not (cdt > 0 and math.isfinite(cdt)):
            raise ValueError(f"sensitivity control periods must be positive, got {cdt!r}")
    save_runs = {True: "all", False: "none"}.get(save_runs, save_runs)  # type: ignore[call-overload]
    if save_runs not in SAVE_RUNS:
        raise ValueError(f"save_runs must be one of {', '.join(SAVE_RUNS)}, got {save_runs!r}")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    out = Path(out_dir)
    figdir, rundir = out / "figures", out / "runs"
    figdir.mkdir(parents=True, exist_ok=True)
    rundir.mkdir(parents=True, exist_ok=True)
    for old in list(figdir.glob("*")) + list(rundir.glob("*.npz")):
        old.unlink()

    # ------------------------------------------------------------------ build the cases
    exps: dict[tuple[str, str], Any] = {}
    specs: list[CaseSpec] = []
    for spec in cases:
        first = build(spec, STARTS[0], t_final=t_final)
        if first.plant.name not in models:
            continue
        specs.append(spec)
        exps[(spec.key, STARTS[0])] = first
        for start in STARTS[1:]:
            exps[(spec.key, start)] = build(spec, start, t_final=t_final)
    if not specs:
        raise ValueError(f"no case of the matrix has a plant among {models}")
    claim_keys = [s.key for s in specs if s.role == "claims"]

    local: list[Job] = []  # the case matrix: whole series kept, run in this process
    for (key, start), exp in exps.items():
        local += [Job(("main", key, start), exp, i) for i in range(len(exp.controllers))]
    remote: list[Job] = []  # metrics only: the worker processes
    sweep_t = SENSITIVITY_T_FINAL if t_final is None else min(SENSITIVITY_T_FINAL, float(t_final))
    for spec in specs:
        if spec.sensitivity:
            exp = build(spec, ON_REF, t_final=sweep_t)
            remote += [Job(("sens", spec.key, cdt), exp, i, period_options(exp, cdt), keep=False)
                       for i in range(len(exp.controllers)) for cdt in sensitivity]
    if alternatives:
        for spec in specs:
            if spec.role != "claims":
                continue
            for start in STARTS:
                base = exps[(spec.key, start)]
                fi = controller_index(base, "FSMC")
                for vname, (ov, _) in FSMC_VARIANTS.items():
                    extra = {f"controllers[{fi}].{k}": v for k, v in ov.items()}
                    exp = build(spec, start, t_final=t_final, extra=extra)
                    remote.append(Job(("variant", vname, spec.key, start), exp, fi, keep=False))
                exp = build(spec, start, t_final=t_final, extra={"reference": SINUSOID_REFERENCE})
                remote += [Job(("variant", "sinusoid reference", spec.key, start), exp, i, keep=False)
                           for i in range(len(exp.controllers))]
    timings["build"] = time.perf_counter() - t0

    compare = tuple(s.key for s in specs if s.role == "claims" and s.figures)
    saves = {(key, start, exp.controllers[i].name): rundir / (run_name(key, start, exp.controllers[i].name)
                                                                .replace("/", "_") + ".npz")
             for (key, start), exp in exps.items() for i in range(len(exp.controllers))
             if save_runs == "all" or (save_runs == "main" and key in compare and start == ON_REF)}
    progress = _Progress(quiet, len(local) + len(remote) + len(saves) + 4)
    try:
        # -------------------------------------------------------------- simulate
        t1, c1 = time.perf_counter(), _cpu()

        def done(run: Run) -> None:
            progress.step(f"{run.tag[0]} {'/'.join(str(x) for x in run.tag[1:])} {run.controller}")

        warm_up([j.exp for j in local + remote])  # kernels loaded once, before the workers fork
        with JobPool(workers) as pool:
            pool.submit(remote, done)
            with paused_gc():
                results = [pool.run_here(j, done) for j in local]
            ref_exp = exps[(specs[0].key, ON_REF)]
            by_name = {c.name: c for c in ref_exp.controllers}
            decay = {law: law_decades(by_name[law]) for law in ("FSMC", "SMC") if law in by_name}
            progress.step("reaching laws: approach to s = 0")
            # while the workers finish: runs/*.npz (deflate, ~0.15 s of CPU per 4 s run)
            t_save = time.perf_counter()
            kept = {(r.tag[1], r.tag[2], r.controller): r for r in results}
            for k, path in saves.items():
                kept[k].result.save(path)
                progress.step(f"runs/{path.name}")
            timings["runs"] = time.perf_counter() - t_save
            results += pool.results()
        main: dict[tuple[str, str, str], Run] = {}
        sens: dict[str, dict[str, list[tuple[float, Metrics]]]] = {}
        variants: dict[str, dict[tuple[str, str], dict[str, Metrics]]] = {}
        for r in results:
            kind = r.tag[0]
            if kind == "main":
                main[(r.tag[1], r.tag[2], r.controller)] = r
            elif kind == "sens":
                sens.setdefault(r.tag[1], {}).setdefault(r.controller, []).append((r.tag[2], r.metrics))
            else:
                variants.setdefault(r.tag[1], {}).setdefault((r.tag[2], r.tag[3]), {})[r.controller] = r.metrics
        for per in sens.values():  # in the order of the periods given
            for items in per.values():
                items.sort(key=lambda x: sensitivity.index(x[0]))
        timings["simulate"] = time.perf_counter() - t1
        timings["simulate_cpu"] = _cpu() - c1

        # -------------------------------------------------------------- claims
        labels = {s.key: main[(s.key, ON_REF, exps[(s.key, ON_REF)].controllers[0].name)].case.without_start().label()
                  for s in specs}

        def evidence(replace: dict[tuple[str, str], dict[str, Metrics]] | None = None, with_sens: bool = True):
            cases_ev = {}
            for key in claim_keys:
                runs_ = {start: {c: main[(key, start, c)].metrics for (k, s_, c) in main if k == key and s_ == start}
                         for start in STARTS}
                if replace is not None:
                    for start in STARTS:
                        runs_[start] = {**runs_[start], **replace.get((key, start), {})}
                cases_ev[key] = CaseEvidence(labels[key], runs_, sens.get(key, {}) if with_sens else {})
            return Evidence(cases_ev, decay)

        verdicts = evaluate_claims(evidence())
        alt_verdicts = {"as run (nominal period only)": evaluate_claims(evidence(with_sens=False))}
        for vname, rep in variants.items():
            alt_verdicts[vname] = evaluate_claims(evidence(rep, with_sens=False))
        progress.step("claims")

        # -------------------------------------------------------------- tables and runs
        t2 = time.perf_counter()
        flat = {run_name(*k): r.metrics for k, r in main.items()}
        R.write_tables(out, flat, sens, variants, main, labels)
        verdict_data = R.claims_json(verdicts, labels, alt_verdicts)
        (out / "claims.json").write_text(json.dumps(verdict_data, indent=2))
        timings["tables"] = time.perf_counter() - t2
        progress.step("tables")

        # -------------------------------------------------------------- figures
        t3, c3 = time.perf_counter(), _cpu()
        fsmc = by_name.get("FSMC")
        state = F.FigureState(runs=main, labels=labels, sensitivity={k: sens[k] for k in claim_keys if k in sens},
                              scheduler=getattr(fsmc, "scheduler", None))
        thesis_case = claim_keys[0]
        tasks = F.figure_tasks(state, thesis_case=thesis_case, compare_cases=compare)
        progress.add(len(tasks))
        figs = F.render_all(state, tasks, figdir, fmt, thesis_case=thesis_case, workers=workers,
                            on_done=lambda name: progress.step(name))
        timings["figures"] = time.perf_counter() - t3
        timings["figures_cpu"] = _cpu() - c3

        anim = None
        if animate:
            from scara_control.analysis.animation import animate as make_animation

            anim = make_animation(main[(thesis_case, ON_REF, "FSMC")].result, out / "fsmc.gif")
        # -------------------------------------------------------------- report
        t4 = time.perf_counter()
        report = R.build_report(verdicts=verdicts, alt_verdicts=alt_verdicts, main=main, sens=sens, specs=specs,
                                exps=exps, labels=labels, decay=decay, figs=figs, state=state, anim=anim,
                                timings=timings, sweep_t=sweep_t, saved=len(saves))
        path = report.write(out / "report.html")
        timings["report"] = time.perf_counter() - t4
        progress.step("report")
    finally:
        progress.close()
    timings["total"] = time.perf_counter() - t0
    return ReproduceOutput(path, verdict_data["claims"], flat, timings)
