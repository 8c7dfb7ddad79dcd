"""``scara reproduce``: the thesis's chapter 5 re-run, every claim checked, one HTML report.

Runs the shipped thesis configs (SMC, SMC-exp, FSMC; on the reference and with an initial error)
on the chosen plant models, a sweep of the controller sample period, and the diagnostic runs the
verdicts need; computes the metrics, evaluates the claims (:mod:`scara_control.analysis.claims`),
draws the thesis-equivalent figures, and writes:

``report.html`` (self-contained), ``claims.json``, ``metrics.csv``, ``metrics.md``,
``sensitivity.csv``, ``figures/`` and ``runs/`` (one ``.npz`` result per main run).
"""

from __future__ import annotations

import json
import math
import platform
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.analysis import plots
from scara_control.analysis.claims import DEPENDS, FAILS, HOLDS, Evidence, evaluate_claims
from scara_control.analysis.report import FigureRef, Report
from scara_control.control.fuzzy import plot_membership_functions
from scara_control.experiments.config import load_preset
from scara_control.metrics import Metrics, compute_metrics, metrics_table, table_to_csv, table_to_markdown
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS
from scara_control.sim.result import Result
from scara_control.sim.simulate import simulate

__all__ = ["reproduce", "MODELS", "SENSITIVITY_CONTROL_DT", "ReproduceOutput"]

MODELS = ("thesis", "rigid-body")
SCENARIOS = ("thesis", "thesis-offset")
CONTROLLERS = ("SMC", "SMC-exp", "FSMC")
SENSITIVITY_CONTROL_DT = (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3)
BASE_DT = 1e-4

# Thesis figure numbers of each (controller, plot kind): torque pairs, sliding, then per joint.
THESIS_FIGURES = {
    "SMC": {"torque": ("5.1", "5.2"), "sliding": ("5.3",), "position": ("5.4", "5.6", "5.8", "5.10"),
            "position_error": ("5.5", "5.7", "5.9", "5.11"), "velocity": ("5.12", "5.14", "5.16", "5.18"),
            "velocity_error": ("5.13", "5.15", "5.17", "5.19")},
    "SMC-exp": {"torque": ("5.20", "5.21"), "sliding": ("-",), "position": ("5.22", "5.24", "5.26", "5.28"),
                "position_error": ("5.23", "5.25", "5.27", "5.29"), "velocity": ("5.30", "5.32", "5.34", "5.36"),
                "velocity_error": ("5.31", "5.33", "5.35", "5.37")},
    "FSMC": {"torque": ("5.38", "5.39"), "sliding": ("5.40",), "position": ("5.41", "5.43", "5.45", "5.47"),
             "position_error": ("5.42", "5.44", "5.46", "5.48"), "velocity": ("5.49", "5.51", "5.53", "5.55"),
             "velocity_error": ("5.50", "5.52", "5.54", "5.56")},
}
KEY_METRICS = ("max_abs_e", "max_abs_e_ss", "rmse", "max_abs_ed", "peak_abs_u", "control_energy", "tv_per_s",
               "hf_power_fraction", "s_switches_per_s", "reaching_time", "lyapunov_fraction")


@dataclass
class ReproduceOutput:
    report: Path
    verdicts: list[dict[str, Any]]
    metrics: dict[str, Metrics]


class _Progress:
    """A rich progress bar, or nothing when quiet."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet = quiet
        if not quiet:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("{task.description:<38}"), BarColumn(), TextColumn("{task.completed}/"
                                "{task.total}"), TimeElapsedColumn(), transient=False)
            self.task = self.bar.add_task("scara reproduce", total=total)
            self.bar.start()

    def step(self, what: str, n: int = 1) -> None:
        if not self.quiet:
            self.bar.update(self.task, advance=n, description=what)

    def close(self) -> None:
        if not self.quiet:
            self.bar.stop()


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
    first = [te[0] if te.size else np.nan for te in sol.t_events]
    return np.diff(first)


def law_decades(controller) -> np.ndarray:
    """:func:`reaching_decades` per joint for the reaching law of an SMC or FSMC (its own gains,
    :meth:`~scara_control.control.controllers.CompiledController.reaching_rate`), i.e. the closed
    loop on the nominal model in continuous time - the setting of Theorem 1."""
    return np.array([reaching_decades(lambda x, j=j: controller.reaching_rate(x, j)) for j in range(4)])


def _save(fig, path: Path, dpi: int = 90) -> Path:
    fig.savefig(path, dpi=dpi)
    return path


def reproduce(
    out_dir: str | Path = "scara-report",
    *,
    models: tuple[str, ...] = MODELS,
    fmt: str = "png",
    quiet: bool = False,
    sensitivity: tuple[float, ...] = SENSITIVITY_CONTROL_DT,
    t_final: float | None = None,
    animate: bool = False,
) -> ReproduceOutput:
    """Run the thesis experiments and write the report into ``out_dir`` (see module docstring).

    ``t_final`` shortens every run (for quick checks; the verdicts then describe that horizon).
    """
    for m in models:
        if m not in MODELS:
            raise ValueError(f"unknown plant model {m!r}; choose from {', '.join(MODELS)} (or 'both')")
    if fmt not in ("png", "svg", "pdf"):
        raise ValueError(f"figure format must be png, svg or pdf, got {fmt!r}")
    for cdt in sensitivity:
        if not (cdt > 0 and math.isfinite(cdt)):
            raise ValueError(f"sensitivity control periods must be positive, got {cdt!r}")
    out = Path(out_dir)
    figdir = out / "figures"
    rundir = out / "runs"
    figdir.mkdir(parents=True, exist_ok=True)
    rundir.mkdir(parents=True, exist_ok=True)
    overrides_t = {} if t_final is None else {"simulation.t_final": float(t_final)}

    n_main = len(models) * len(SCENARIOS) * len(CONTROLLERS)
    n_sens = len(models) * len(CONTROLLERS) * len(sensitivity)
    progress = _Progress(quiet, n_main + n_sens + len(models) + 5)
    try:
        # ---------------------------------------------------------------- main runs
        runs: dict[str, dict[str, dict[str, Result]]] = {}
        experiments = {}
        for model in models:
            runs[model] = {}
            for scen in SCENARIOS:
                exp = load_preset(scen, overrides={"plant.model": model, **overrides_t})
                experiments[(model, scen)] = exp
                runs[model][scen] = {}
                for i, ctl in enumerate(exp.controllers):
                    r = exp.run(i)
                    runs[model][scen][ctl.name] = r
                    r.save(rundir / f"{model}_{scen}_{ctl.name}.npz")
                    progress.step(f"{model} / {scen} / {ctl.name}")
        metrics_cfg = experiments[(models[0], "thesis")].metrics
        mets: dict[str, dict[str, dict[str, Metrics]]] = {
            model: {scen: {c: compute_metrics(r, metrics_cfg) for c, r in per.items()} for scen, per in sc.items()}
            for model, sc in runs.items()
        }

        # ---------------------------------------------------------------- diagnostic runs
        # (a) Theorem 1's setting: the reaching laws of FSMC and SMC (their gains) as exact ODEs - how
        #     |s| approaches 0 (the sampled closed loop cannot show it below its discretisation level)
        # (b) FSMC with gravity compensation on the thesis scenario: what the dropped gravity costs
        decay, gravity_fix = {}, {}
        exp0 = experiments[(models[0], "thesis")]
        by_name = {c.name: c for c in exp0.controllers}
        decay["reaching law"] = {"FSMC": law_decades(by_name["FSMC"]), "SMC": law_decades(by_name["SMC"])}
        progress.step("reaching laws: approach to s = 0")
        for model in models:
            fsmc = [i for i, c in enumerate(experiments[(model, "thesis")].controllers) if c.name == "FSMC"][0]
            exp = load_preset("thesis", overrides={"plant.model": model, "controllers[*].gravity": True,
                                                   **overrides_t})
            gravity_fix[model] = compute_metrics(exp.run(fsmc), metrics_cfg)
            progress.step(f"{model} / FSMC with gravity term")

        # ---------------------------------------------------------------- sensitivity to control_dt
        sens: dict[str, dict[str, list[tuple[float, Metrics]]]] = {m: {c: [] for c in CONTROLLERS} for m in models}
        jobs = []
        for model in models:
            exp = experiments[(model, "thesis")]
            for i, ctl in enumerate(exp.controllers):
                for cdt in sensitivity:
                    jobs.append((model, exp, i, ctl, cdt))

        def run_sens(job):
            model, exp, i, ctl, cdt = job
            n_sub = round(cdt / BASE_DT)
            dt = BASE_DT if n_sub >= 1 and abs(n_sub * BASE_DT - cdt) <= 1e-12 else cdt
            r = simulate(exp.plant, ctl, exp.reference, exp.t_final, options=exp.options.replace(dt=dt, control_dt=cdt),
                         q0=exp.q0, qd0=exp.qd0, perturbations=exp.perturbations, label=ctl.name)
            return model, ctl.name, cdt, compute_metrics(r, metrics_cfg)

        with ThreadPoolExecutor(max_workers=2) as pool:
            for model, name, cdt, m in pool.map(run_sens, jobs):
                sens[model][name].append((cdt, m))
                progress.step(f"sensitivity {model} / {name} / {cdt:g} s")

        # ---------------------------------------------------------------- claims
        evidence = Evidence(runs=mets, sensitivity=sens, decay=decay)
        verdicts = evaluate_claims(evidence)
        progress.step("claims")

        # ---------------------------------------------------------------- tables
        flat = {f"{model}/{scen}/{c}": m for model, sc in mets.items() for scen, per in sc.items()
                for c, m in per.items()}
        (out / "metrics.csv").write_text(table_to_csv(metrics_table(flat)))
        (out / "metrics.md").write_text(table_to_markdown(flat, names=KEY_METRICS))
        sens_rows = ["model,controller,control_dt,dt,metric,joint,value"]
        for model, per in sens.items():
            for name, items in per.items():
                for cdt, m in sorted(items, key=lambda x: x[0]):
                    for metric in ("max_abs_e", "max_abs_ed", "tv_per_s", "hf_power_fraction", "peak_abs_u"):
                        for j, jn in enumerate(JOINT_NAMES):
                            sens_rows.append(f"{model},{name},{cdt:g},{m.conditions['dt']:g},{metric},{jn},"
                                             f"{m[metric][j]:.6g}")
        (out / "sensitivity.csv").write_text("\n".join(sens_rows) + "\n")
        verdict_data = [{"key": c.key, "claim": c.text, "source": c.source, "rule": c.rule, "verdict": v.status,
                         "measured": v.measured, "explanation": v.explanation,
                         "cases": [{"case": label, "holds": ok} for label, ok in v.cases]} for c, v in verdicts]
        (out / "claims.json").write_text(json.dumps(verdict_data, indent=2))
        progress.step("tables")

        # ---------------------------------------------------------------- figures
        figs = _figures(runs, sens, experiments, models, figdir, fmt)
        progress.step("figures")

        # ---------------------------------------------------------------- report
        anim = None
        if animate:
            from scara_control.analysis.animation import animate as make_animation

            anim = make_animation(runs[models[0]]["thesis"]["FSMC"], out / "fsmc.gif")
        report = _report(runs, mets, sens, gravity_fix, decay, verdicts, experiments, figs, models, anim)
        path = report.write(out / "report.html")
        progress.step("report")
    finally:
        progress.close()
    return ReproduceOutput(path, verdict_data, flat)


# ------------------------------------------------------------------------------------ figures
_FIG_STATE: dict[str, Any] = {}
"""What the figure tasks read; set before the worker processes fork (they inherit it)."""


def _figure_tasks(models) -> list[tuple]:
    tasks: list[tuple] = [("mf",)]
    tasks += [("thesis", name, kind) for name, per in THESIS_FIGURES.items() for kind in per]
    tasks += [("compare", m, scen, signal) for m in models for scen in SCENARIOS for signal in ("e", "u", "s")]
    tasks += [("sensitivity", m, metric) for m in models for metric in ("max_abs_e", "tv_per_s", "hf_power_fraction")]
    if len(models) > 1:
        tasks += [("models", name) for name in CONTROLLERS]
    return tasks


def _render(task: tuple) -> tuple[str, list[FigureRef]]:
    st = _FIG_STATE
    runs, sens, models, figdir, fmt = st["runs"], st["sens"], st["models"], st["figdir"], st["fmt"]
    kind = task[0]
    if kind == "mf":
        labels = ["Fig. 4.2: membership functions of |s1|", "Fig. 4.3: |s2|", "Fig. 4.4: |s3|", "Fig. 4.5: |s4|",
                  "Fig. 4.6: output K_f", "k_fuz(|s|) per joint, both defuzzifiers (not in the thesis)"]
        out = []
        for i, fig in enumerate(plot_membership_functions(st["scheduler"])):
            out.append(FigureRef(_save(fig, figdir / f"mf_{i + 1}.{fmt}"), labels[i] if i < len(labels) else ""))
        return "mf", out
    if kind == "thesis":
        _, name, plot_kind = task
        model = models[0]
        numbers = THESIS_FIGURES[name][plot_kind]
        figs = runs[model]["thesis"][name].plot(plot_kind)
        figs = figs if isinstance(figs, list) else [figs]
        out = []
        for k, fig in enumerate(figs):
            num = numbers[k] if k < len(numbers) else "-"
            what = plot_kind.replace("_", " ")
            if plot_kind in ("position", "position_error", "velocity", "velocity_error"):
                what += f", joint {k + 1}"
            elif plot_kind == "torque":
                what += ", joints 1-2" if k == 0 else ", joints 3-4"
            cap = f"{name}: {what} (thesis Fig. {num})" if num != "-" else f"{name}: {what}"
            out.append(FigureRef(_save(fig, figdir / f"{model}_{name}_{plot_kind}_{k + 1}.{fmt}"), cap))
        return "thesis", out
    if kind == "compare":
        _, m, scen, signal = task
        logy = signal == "e"
        rs = [runs[m][scen][c] for c in CONTROLLERS]
        fig = plots.compare(rs, signal, logy=logy, title=f"{signal} - {m} plant, {scen}")
        label = f"{'|' + signal + '|' if logy else signal}: SMC, SMC-exp, FSMC on the {m} plant, {scen}"
        return "compare", [FigureRef(_save(fig, figdir / f"compare_{m}_{scen}_{signal}.{fmt}"), label, wide=True)]
    if kind == "sensitivity":
        _, m, metric = task
        label = {"max_abs_e": "max |e|", "tv_per_s": "TV of u per second",
                 "hf_power_fraction": "HF power fraction of u"}[metric]
        fig = _sensitivity_figure(sens[m], metric, label, m)
        return "sensitivity", [FigureRef(_save(fig, figdir / f"sensitivity_{m}_{metric}.{fmt}"),
                                         f"{label} against the control period, {m} plant", wide=True)]
    _, name = task  # "models"
    relabeled = []
    for m in models:
        r = runs[m]["thesis"][name]
        fields = {f: getattr(r, f) for f in ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "u", "s", "k")}
        relabeled.append(Result(**fields, meta={**r.meta, "label": f"{name}, {m} plant"}))
    fig = plots.compare(relabeled, "e", logy=True, title=f"{name}: thesis model vs rigid-body plant")
    return "models", [FigureRef(_save(fig, figdir / f"models_{name}_e.{fmt}"), f"|e| of {name} on both plant models",
                                wide=True)]


def _figures(runs, sens, experiments, models, figdir: Path, fmt: str) -> dict[str, list[FigureRef]]:
    """Render every figure, in two worker processes where the platform forks (Linux), else serially."""
    import multiprocessing as mp

    fsmc = [c for c in experiments[(models[0], "thesis")].controllers if c.name == "FSMC"][0]
    _FIG_STATE.update(runs=runs, sens=sens, models=models, figdir=figdir, fmt=fmt, scheduler=fsmc.scheduler)
    tasks = _figure_tasks(models)
    figs: dict[str, list[FigureRef]] = {"mf": [], "thesis": [], "compare": [], "sensitivity": [], "models": []}
    try:
        if "fork" in mp.get_all_start_methods():
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("fork")) as pool:
                rendered = list(pool.map(_render, tasks))
        else:  # pragma: no cover - platform dependent
            rendered = [_render(t) for t in tasks]
    finally:
        _FIG_STATE.clear()
    for category, refs in rendered:
        figs[category].extend(refs)
    return figs


def _sensitivity_figure(per: dict[str, list[tuple[float, Metrics]]], metric: str, label: str, model: str):
    from matplotlib.figure import Figure

    fig = plots.fixed_layout(Figure(figsize=(10, 5.2)), hspace=0.5, top=0.45)
    axes = fig.subplots(2, 2).ravel()
    for j, ax in enumerate(axes):
        for i, (name, items) in enumerate(per.items()):
            items = sorted(items, key=lambda x: x[0])
            x = [c for c, _ in items]
            y = [m[metric][j] for _, m in items]
            ax.loglog(x, np.maximum(y, 1e-300), "o-", color=f"C{i}", label=name)
        ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=9)
        ax.set_xlabel("control_dt [s]", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{label} vs control period — {model} plant", fontsize=10)
    return fig


# ------------------------------------------------------------------------------------ report
def _verdict_class(status: str) -> str:
    return {HOLDS: "holds", FAILS: "fails", DEPENDS: "depends"}[status]


def _report(runs, mets, sens, gravity_fix, decay, verdicts, experiments, figs, models, anim) -> Report:
    import numba
    import scipy

    from scara_control import __version__

    exp = experiments[(models[0], "thesis")]
    opts = exp.options
    rep = Report("scara-control: the thesis's claims, reproduced and checked")
    rep.paragraph(
        "This report re-runs the experiments of chapter 5 of the thesis <i>Trajectory Tracking Control Simulation "
        "of a 4-DOF SCARA Robot Manipulator Using Fuzzy Sliding Mode Controller with PID Sliding Surface</i> "
        "with scara-control, and checks each of its claims against the measured metrics. Every verdict below is "
        "computed from the metrics by a stated rule; nothing is typed in.", raw=True)
    rep.paragraph(
        f"Conditions of the main runs: plant models {', '.join(models)}; dt = {opts.dt:g} s (RK4), control_dt = "
        f"{opts.sample_period:g} s (zero-order hold), t_final = {exp.t_final:g} s; reference: the "
        "thesis scenario (quintic 0 to 1 rad over 1.5 s on joints 1, 2, 4; d3 = 0.05 + 0.05 t m); controllers with "
        "the thesis's gains (ch. 5), the thesis's own equations as their model and the gravity term dropped, as in "
        "the thesis's code (appendix A2, A4). Scenario 'thesis' starts on the reference, 'thesis-offset' at rest "
        "with errors (0.05, -0.05 rad, 0.01 m, 0.05 rad). Where the thesis is silent, our choices are documented "
        "in docs/choices.md, docs/fuzzy.md and docs/model.md of the repository.", cls="note")

    rep.heading("Verdicts", anchor="verdicts")
    rows, classes = [], []
    for claim, v in verdicts:
        rows.append([claim.text, claim.source, v.measured, v.status, v.explanation])
        classes.append(["", "", "", _verdict_class(v.status), ""])
    rep.table(["Claim", "Where", "Measured", "Verdict", "Rule and breakdown"], rows, classes=classes)

    rep.heading("Why some claims do not reproduce", anchor="why")
    fix_rows = []
    for model in models:
        base = mets[model]["thesis"]["FSMC"]["max_abs_e"]
        fixed = gravity_fix[model]["max_abs_e"]
        fix_rows.append([f"{model}: FSMC as in the thesis (gravity dropped)"] + [float(x) for x in base])
        fix_rows.append([f"{model}: FSMC with its model's gravity term"] + [float(x) for x in fixed])
    rep.paragraph(
        "Joint 3 (the quill). The thesis's controllers multiply the gravity vector by zero (appendix A2, A4), while "
        "its plant keeps it (+45 N on the quill; the rigid-body plant has -60 N). The reaching law and the integral "
        "of the PID surface must then absorb a constant acceleration disturbance of about 12 m/s^2 (10 m/s^2 on the "
        "rigid-body plant): with the exponential law the switching term vanishes near s = 0, so s settles where "
        "k s balances the disturbance and the integral slowly removes the error. Putting the gravity term back "
        "removes the error on joint 3. Max |e| per joint (rad, rad, m, rad):")
    rep.table(["run", *JOINT_NAMES], fix_rows)
    rate_rows = []
    for law in ("FSMC", "SMC"):
        times = decay["reaching law"][law]
        rate_rows.append([law] + [" ".join("-" if not np.isfinite(x) else f"{x * 1e3:.3g}" for x in times[j])
                                  for j in range(4)])
    rep.paragraph(
        "Theorem 1 (finite-time reaching). With the exp(-alpha/|s|) reaching law, exp(-alpha/|s|) vanishes faster "
        "than any power of |s| as s -> 0, so near the surface s dot ~ -k s: s decays exponentially and never "
        "reaches 0 in finite time (V dot < 0 holds, but is not enough). The reaching laws with the thesis's gains, "
        "integrated exactly (the closed loop on the nominal model in continuous time, the setting of the theorem), "
        "from |s| = 1.5: time in ms to fall through each decade from 1 to 1e-8. FSMC's decade times settle to a "
        "constant ln(10)/k_fuz (exponential approach); sign-SMC's shrink tenfold per decade (it reaches s = 0 in "
        "finite time, eq. 3.15):")
    rep.table(["law", *[f"{jn}: ms per decade" for jn in JOINT_NAMES]], rate_rows)

    rep.heading("Main metrics", anchor="metrics")
    for model in models:
        for scen in SCENARIOS:
            rep.heading(f"{model} plant, scenario {scen}", level=3)
            header = ["controller", "metric", *[f"{jn} [{u}]" for jn, u in zip(JOINT_NAMES, JOINT_UNITS, strict=True)]]
            rows = []
            for name in CONTROLLERS:
                m = mets[model][scen][name]
                for metric in KEY_METRICS:
                    rows.append([name, metric, *[float(x) for x in m[metric]]])
            rep.table(header, rows)
    rep.figures(figs["compare"])

    rep.heading("Sensitivity to the controller sample period", anchor="sensitivity")
    rep.paragraph(
        "First-order sliding-mode chattering and its error scale with the sample period: the thesis's claims are "
        "checked again at control_dt from "
        f"{min(c for per in sens.values() for items in per.values() for c, _ in items):g} to "
        f"{max(c for per in sens.values() for items in per.values() for c, _ in items):g} s (plant step "
        f"min(control_dt, {BASE_DT:g} s)).")
    for model in models:
        header = ["controller", "control_dt [s]", *[f"max|e| {jn}" for jn in JOINT_NAMES], "TV/s q1", "HF q1"]
        rows = []
        for name, items in sens[model].items():
            for cdt, m in sorted(items, key=lambda x: x[0]):
                rows.append([name, f"{cdt:g}", *[float(x) for x in m["max_abs_e"]], float(m["tv_per_s"][0]),
                             float(m["hf_power_fraction"][0])])
        rep.heading(f"{model} plant", level=3)
        rep.table(header, rows)
    rep.figures(figs["sensitivity"])

    if figs["models"]:
        rep.heading("Thesis equations vs rigid-body physics", anchor="models")
        rep.paragraph(
            "The thesis's published dynamics (appendix A1) depart from rigid-body physics in ten ways listed in "
            "docs/model.md (they depend on the base angle q1, count m2 a1^2 twice, use 0.25 m3 + m4 for the quill "
            "mass, +45 N gravity instead of -60 N, ...). The same controllers on the physically correct plant "
            "(each controller using that plant's equations as its model):")
        rep.figures(figs["models"])

    rep.heading("Thesis figure equivalents", anchor="figures")
    rep.paragraph("Membership functions (our choice; the thesis gives them only as figures, docs/fuzzy.md):")
    rep.figures(figs["mf"])
    rep.paragraph(f"Chapter 5 figures, {models[0]} plant, scenario 'thesis' (figure numbers of the thesis):")
    rep.figures(figs["thesis"])
    if anim is not None:
        rep.paragraph("Animation of the FSMC run:")
        rep.figures([FigureRef(anim, "FSMC, top and side views", wide=True)])

    rep.heading("Reproducibility", anchor="repro")
    rep.paragraph(
        f"scara-control {__version__}, numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}, "
        f"Python {platform.python_version()}. Command: <code>scara reproduce</code>. Configs: the package presets "
        "<code>thesis.toml</code> and <code>thesis-offset.toml</code> (<code>scara init</code> writes an editable "
        "copy). Raw data: metrics.csv, sensitivity.csv, claims.json and runs/*.npz next to this file.", raw=True)
    return rep
