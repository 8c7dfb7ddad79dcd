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

Where the time goes, and how it overlaps on two cores: a forked worker draws the figures that need
no run (the fuzzy sets), after loading (on a fresh machine: compiling) the post-processing's
kernels, while this process loads (compiles) the simulator. The metrics-only runs (the
control-period sweep first, then the variants) go to two forked worker processes while this
process runs the case matrix, whose whole series it keeps for the figures and ``runs/``. As soon
as the case matrix is done, two more workers draw its figures while this process writes
``runs/``; the sweep's figures are drawn as soon as the sweep is done. The claims and tables are
computed while the last figures are drawn.
"""

from __future__ import annotations

import contextlib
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
    heap_for_large_arrays,
    law_decades,
    paused_gc,
    period_options,
    reaching_decades,
    warm_aux,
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


def _sensitivity(runs: Sequence[Run], keys: Sequence[str] | None, periods: Sequence[float]
                 ) -> dict[str, dict[str, list[tuple[float, Metrics]]]]:
    """The period sweep's metrics ``{case key: {controller: [(control_dt, metrics), ...]}}`` from
    its runs (tag ``("sens", key, control_dt)``), in the order of ``periods``; only the cases
    ``keys`` if given."""
    sens: dict[str, dict[str, list[tuple[float, Metrics]]]] = {}
    for r in runs:
        if r.tag[0] == "sens" and (keys is None or r.tag[1] in keys):
            sens.setdefault(r.tag[1], {}).setdefault(r.controller, []).append((r.tag[2], r.metrics))
    for per in sens.values():
        for items in per.values():
            items.sort(key=lambda x: periods.index(x[0]))
    return sens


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
    renderings: list[F.Rendering] = []
    progress: _Progress | None = None

    def fig_done(name: str) -> None:
        if progress is not None:
            progress.step(name)

    try:
        for spec in cases:
            first = build(spec, STARTS[0], t_final=t_final)
            if first.plant.name not in models:
                continue
            if not specs:
                # the fuzzy sets' figures need no run: a worker draws them now, beside the build, after
                # loading (or compiling) the post-processing's kernels, while this process goes on to
                # load (or compile) the simulator's
                fsmc = next((c for c in first.controllers if c.name == "FSMC"), None)
                static = F.FigureState(scheduler=getattr(fsmc, "scheduler", None))
                renderings.append(F.Rendering(static, F.figure_tasks(static, thesis_case="", compare_cases=()),
                                              figdir, fmt, workers=min(workers, 1), on_done=fig_done,
                                              prepare=lambda: warm_aux([build(c, STARTS[0], t_final=t_final)
                                                                        for c in cases])))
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
        all_exps = [j.exp for j in local + remote]
        timings["build"] = time.perf_counter() - t0

        compare = tuple(s.key for s in specs if s.role == "claims" and s.figures)
        saves = {(key, start, exp.controllers[i].name): rundir / (run_name(key, start, exp.controllers[i].name)
                                                                    .replace("/", "_") + ".npz")
                 for (key, start), exp in exps.items() for i in range(len(exp.controllers))
                 if save_runs == "all" or (save_runs == "main" and key in compare and start == ON_REF)}
        progress = _Progress(quiet, len(local) + len(remote) + len(saves) + 4 + len(renderings[0].tasks))
        ref_exp = exps[(specs[0].key, ON_REF)]
        by_name = {c.name: c for c in ref_exp.controllers}
        scheduler = getattr(by_name.get("FSMC"), "scheduler", None)
        thesis_case = claim_keys[0]

        def render(state: F.FigureState, n_workers: int) -> None:
            """Start drawing the figures that ``state`` has the data for, in worker processes."""
            tasks_ = F.figure_tasks(state, thesis_case=thesis_case, compare_cases=compare)
            progress.add(len(tasks_))
            renderings.append(F.Rendering(state, tasks_, figdir, fmt, thesis_case=thesis_case, workers=n_workers,
                                          on_done=progress.step))

        def drain() -> None:
            for rendering in renderings:
                rendering.drain()
    except BaseException:  # the fuzzy sets' worker stopped on an error before the pipeline's own cleanup
        for rendering in renderings:
            rendering.close()
        raise

    with contextlib.ExitStack() as cleanup:
        cleanup.enter_context(heap_for_large_arrays())  # the runs allocate and free many arrays of a few MB
        cleanup.callback(progress.close)
        cleanup.callback(lambda: [rendering.close() for rendering in renderings])  # workers stopped on an error
        # -------------------------------------------------------------- simulate (figures as their data come)
        t1 = time.perf_counter()

        def done(run: Run) -> None:
            progress.step(f"{run.tag[0]} {'/'.join(str(x) for x in run.tag[1:])} {run.controller}")

        warm_up(all_exps)  # kernels loaded once, before the workers fork
        with JobPool(workers) as pool:
            sens_futures = pool.submit([j for j in remote if j.tag[0] == "sens"], done)  # first: for their figures
            pool.submit([j for j in remote if j.tag[0] != "sens"], done)
            results: list[Run] = []
            with paused_gc():
                for j in local:
                    results.append(pool.run_here(j, done))
                    drain()
            main = {(r.tag[1], r.tag[2], r.controller): r for r in results}
            labels = {s.key: main[(s.key, ON_REF, exps[(s.key, ON_REF)].controllers[0].name)].case.without_start()
                      .label() for s in specs}
            if workers > 1:
                F.warm_matplotlib()  # the figure workers inherit the loaded fonts
            render(F.FigureState(runs=main, labels=labels), workers)
            sens_drawn = False

            def idle() -> None:
                """Report finished figures; draw the sweep's once it is done."""
                nonlocal sens_drawn
                drain()
                if not sens_drawn and sens_futures and all(f.done() for f in sens_futures):
                    sens_drawn = True
                    render(F.FigureState(labels=labels, sensitivity=_sensitivity(
                        [f.result() for f in sens_futures], claim_keys, sensitivity)), min(workers, 1))

            decay = {law: law_decades(by_name[law]) for law in ("FSMC", "SMC") if law in by_name}
            progress.step("reaching laws: approach to s = 0")
            # while the workers finish: runs/*.npz (deflate, ~0.15 s of CPU per 4 s run)
            t_save = time.perf_counter()
            for k, path in saves.items():
                main[k].result.save(path)
                progress.step(f"runs/{path.name}")
                idle()
            timings["runs"] = time.perf_counter() - t_save
            results += pool.results(idle=idle)
        sens = _sensitivity(results, None, sensitivity)
        if not sens_drawn:
            render(F.FigureState(labels=labels, sensitivity={k: sens[k] for k in claim_keys if k in sens}),
                   min(workers, 1))
        variants: dict[str, dict[tuple[str, str], dict[str, Metrics]]] = {}
        for r in results:
            if r.tag[0] == "variant":
                variants.setdefault(r.tag[1], {}).setdefault((r.tag[2], r.tag[3]), {})[r.controller] = r.metrics
        t_sim = time.perf_counter()
        timings["simulate"] = t_sim - t1
        timings["simulate_cpu"] = sum(r.cpu for r in results)

        # -------------------------------------------------------------- claims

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

        # -------------------------------------------------------------- figures (the rest of them)
        rendered: dict[str, tuple[Path, float]] = {}
        for rendering in renderings:
            rendered.update(rendering.wait())
        timings["figures"] = max(0.0, time.perf_counter() - t_sim)
        timings["figures_cpu"] = sum(rendering.cpu for rendering in renderings)
        timings["n_figures"] = len(rendered)
        state = F.FigureState(runs=main, labels=labels, sensitivity={k: sens[k] for k in claim_keys if k in sens},
                              scheduler=scheduler)
        figs = F.figure_refs(F.figure_tasks(state, thesis_case=thesis_case, compare_cases=compare), rendered)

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
    timings["total"] = time.perf_counter() - t0
    return ReproduceOutput(path, verdict_data["claims"], flat, timings)
