"""The figures of ``scara reproduce``: fewer, denser figures (one per controller and kind for the
thesis's Figs. 5.1-5.56, one per case for the comparisons), rendered in two forked worker
processes, with progress per figure.

Every figure's title and caption are generated from the runs' objects (the case label of
:mod:`scara_control.metrics.cases`); every axis carries its unit; each controller keeps its colour
(:data:`~scara_control.analysis.plots.CONTROLLER_COLORS`) in every figure.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from scara_control.analysis import plots
from scara_control.analysis.claims import OFFSET, ON_REF, loglog_slope
from scara_control.analysis.report import FigureRef
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS

__all__ = ["FigureTask", "figure_tasks", "render_all", "save_figure", "PNG_DPI", "THESIS_FIGURES",
           "torque_overlap", "TORQUE_OVERLAP_REL"]

PNG_DPI = 150
"""PNG resolution; the report never shows a figure wider than its natural size (``width_in`` x 96
CSS px), so it keeps >= 150 px per displayed inch (enlarged on click, it may be upscaled)."""
THESIS_FIGURES = {
    "SMC": {"effort": "5.1-5.3", "errors": "5.5, 5.7, 5.9, 5.11 and 5.13, 5.15, 5.17, 5.19"},
    "SMC-exp": {"effort": "5.20-5.21", "errors": "5.23, 5.25, 5.27, 5.29 and 5.31, 5.33, 5.35, 5.37"},
    "FSMC": {"effort": "5.38-5.40", "errors": "5.42, 5.44, 5.46, 5.48 and 5.50, 5.52, 5.54, 5.56"},
}
"""Thesis figure numbers that each (controller, kind) of figure stands for: ``effort`` = torque and
sliding variables, ``errors`` = position and velocity errors. The thesis's desired-vs-actual
tracking figures (5.4, 5.6, ...) are not redrawn: the curves coincide within a line width (the
caption gives the largest error)."""
TORQUE_OVERLAP_REL = 0.02
"""Two torque curves closer than 2 % of the peak coincide at figure resolution."""


@dataclass(frozen=True)
class FigureTask:
    """One figure to render: ``name`` (file stem), a builder reading the shared state, its caption."""

    name: str
    build: Callable[[dict[str, Any]], Figure]
    caption: str
    section: str
    wide: bool = True


@dataclass
class FigureState:
    """What the builders read (set before the workers fork; they inherit it)."""

    runs: dict[tuple, Any] = field(default_factory=dict)
    """(case key, start, controller) -> Run"""
    labels: dict[str, str] = field(default_factory=dict)
    sensitivity: dict[str, dict[str, list]] = field(default_factory=dict)
    scheduler: Any = None


_STATE: dict[str, FigureState] = {}


def save_figure(fig: Figure, path: Path, fmt: str) -> Path:
    """Save with deterministic metadata: SVG keeps text as text (small, searchable); PNG at
    :data:`PNG_DPI`, quantised to 64 colours (Pillow, a matplotlib dependency)."""
    import matplotlib

    path = path.with_suffix(f".{fmt}")
    if fmt == "svg":
        with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": path.stem}):
            fig.savefig(path, format="svg", metadata={"Date": None})
    elif fmt == "pdf":
        fig.savefig(path, format="pdf", metadata={"CreationDate": None})
    else:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from PIL import Image

        fig.set_dpi(PNG_DPI)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        w, h = canvas.get_width_height(physical=True)
        rgba = Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        # 64 colours: line art loses nothing visible and the file shrinks 4x (the report stays < 10 MB);
        # the pixels go to Pillow directly (no PNG encoded and decoded on the way)
        rgba.convert("RGB").quantize(colors=64, method=Image.Quantize.FASTOCTREE).save(
            path, format="PNG", dpi=(PNG_DPI, PNG_DPI))
    return path


# ============================================================================ builders
LAYOUT = {"left": 0.85, "right": 0.2, "top": 0.8, "bottom": 0.55, "hspace": 0.45, "wspace": 0.3}
"""Fixed margins (inches) of the report's figures: constrained layout would draw each twice.
tests/test_figures.py checks that no text leaves the canvas."""


def _fixed(fig: Figure, **kw: float) -> Figure:
    fig.set_layout_engine(None)
    return plots.fixed_layout(fig, **{**LAYOUT, **kw})


def _thesis_kind(controller: str, kind: str) -> Callable[[dict[str, Any]], Figure]:
    """Two rows by four joints: u and s (``effort``), or e and ed (``errors``)."""
    def build(st: dict[str, Any]) -> Figure:
        run = st["state"].runs[(st["thesis_case"], ON_REF, controller)]
        r = run.result
        color = plots.controller_color(controller)
        rows = (("u", r.u, plots.FORCE_UNITS), ("s", r.s, [f"{u}/s" for u in JOINT_UNITS])) if kind == "effort" \
            else (("e", r.e, JOINT_UNITS), ("ed", r.ed, [f"{u}/s" for u in JOINT_UNITS]))
        fig = Figure(figsize=(12, 5.4))
        axes = fig.subplots(2, 4, sharex=True)
        for i, (sym, data, units) in enumerate(rows):
            for j in range(4):
                ax = axes[i, j]
                plots._line(ax, r.t, data[:, j], lw=0.8, color=color)
                ax.set_ylabel(f"{sym}{j + 1} [{units[j]}]", fontsize=8)
                ax.tick_params(labelsize=7)
                ax.grid(True, alpha=0.3)
                if i == 0:
                    ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=9, loc="right")
        for ax in axes[-1]:
            ax.set_xlabel("t [s]", fontsize=8)
        fig.suptitle(f"{controller}: {_KIND_WORDS[kind]}\n{run.case.short()}", fontsize=10)
        return _fixed(fig, wspace=0.45)
    return build


_KIND_WORDS = {"effort": "control effort u (top) and sliding variables s (bottom)",
               "errors": "position errors e (top) and velocity errors ed (bottom)"}


def _compare(case: str, start: str, signal: str) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        runs = [v for k, v in st["state"].runs.items() if k[0] == case and k[1] == start and v.result is not None]
        what = {"e": "|e|, position error", "u": "u, control effort", "s": "s, sliding variable"}[signal]
        title = f"{what}: {', '.join(r.controller for r in runs)}\n{runs[0].case.short()}"
        return _fixed(plots.compare([r.result for r in runs], signal, logy=signal == "e", title=title))
    return build


def _sensitivity(metric: str, label: str) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        sens = st["state"].sensitivity
        fig = Figure(figsize=(10, 6.0))
        axes = fig.subplots(2, 2).ravel()
        styles = ("o-", "s--", "^:")
        for j, ax in enumerate(axes):
            for ci, (case, per) in enumerate(sens.items()):
                for name, items in per.items():
                    items = sorted(items, key=lambda x: x[0])
                    x = np.array([c for c, _ in items])
                    y = np.array([m[metric][j] for _, m in items])
                    lab = f"{name} ({case})"
                    if metric == "tv":
                        lab += f", p = {loglog_slope(x, y):.2f}"
                    ax.loglog(x, np.where(y > 0, y, np.nan), styles[ci % 3], color=plots.controller_color(name),
                              ms=3.5, lw=0.9, label=lab)
            unit = _metric_unit(metric, j)
            ax.set_ylabel(f"{label}{' [' + unit + ']' if unit != '-' else ' [-]'}", fontsize=8)
            ax.set_xlabel("control_dt [s]", fontsize=8)
            ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=9, loc="right")
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=6, ncols=2)
        cases = ", ".join(f"({k})" for k in sens)
        fig.suptitle(f"{label} against the control period\ncases {cases} (markers), on-reference start", fontsize=10)
        return _fixed(fig, hspace=0.5)
    return build


def _metric_unit(metric: str, j: int) -> str:
    from scara_control.metrics import metric_unit

    return metric_unit(metric, j)


def _gain_history(cases: tuple[str, ...]) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        fig = Figure(figsize=(10, 5.2))
        axes = fig.subplots(2, 2, sharex=True).ravel()
        styles = ("-", "--", ":", "-.")
        for ci, case in enumerate(cases):
            run = st["state"].runs.get((case, ON_REF, "FSMC"))
            if run is None or run.result is None:
                continue
            for j, ax in enumerate(axes):
                plots._line(ax, run.result.t, run.result.k[:, j], lw=0.9, ls=styles[ci % 4],
                            color=plots.controller_color("FSMC"), label=f"({case})")
        for j, ax in enumerate(axes):
            ax.set_ylabel(f"k_fuz,{j + 1} [1/s]", fontsize=8)
            ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=9, loc="right")
            ax.grid(True, alpha=0.3)
        for ax in axes[2:]:
            ax.set_xlabel("t [s]")
        axes[0].legend(fontsize=7)
        fig.suptitle("FSMC's fuzzy gain k_fuz over the run\non-reference start, cases " +
                     ", ".join(f"({c})" for c in cases), fontsize=10)
        return _fixed(fig)
    return build


def _gravity(pairs: tuple[tuple[str, str], ...]) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        fig = Figure(figsize=(10, 3.8))
        axes = fig.subplots(1, len(pairs), squeeze=False)[0]
        for ax, pair in zip(axes, pairs, strict=True):
            for ls, case in zip(("-", "--"), pair, strict=True):
                run = st["state"].runs.get((case, ON_REF, "FSMC"))
                if run is None:
                    continue
                plots._line(ax, run.result.t, run.result.e[:, 2], log=True, lw=0.9, ls=ls,
                            color=plots.controller_color("FSMC"), label=f"({case}) {run.case.gravity_words}")
            ax.set_ylabel("|e3| [m]")
            ax.set_xlabel("t [s]")
            run = st["state"].runs.get((pair[0], ON_REF, "FSMC"))
            ax.set_title(f"{run.case.plant_model} plant, {run.case.controller_model} model" if run else "", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle("FSMC, quill error |e3| with and without the gravity term\non-reference start", fontsize=10)
        return _fixed(fig)
    return build


def _membership(index: int) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        from scara_control.control.fuzzy import plot_membership_functions

        return _fixed(plot_membership_functions(st["state"].scheduler, combined=True)[index], hspace=0.5,
                      wspace=0.35, top=0.6)
    return build


# ============================================================================ the list
def torque_overlap(state: FigureState, case: str, start: str = ON_REF) -> np.ndarray | None:
    """max_k |u_SMC-exp - u_FSMC| / max_k |u_FSMC| per joint in one case (None if a run is missing)."""
    a, b = state.runs.get((case, start, "SMC-exp")), state.runs.get((case, start, "FSMC"))
    if a is None or b is None or a.result is None or b.result is None:
        return None
    n = min(len(a.result.t), len(b.result.t))
    ua, ub = a.result.u[:n], b.result.u[:n]
    return np.nanmax(np.abs(ua - ub), axis=0) / np.maximum(np.nanmax(np.abs(ub), axis=0), 1e-300)


def _torque_note(state: FigureState, case: str, start: str) -> str:
    rel = torque_overlap(state, case, start)
    if rel is None:
        return ""
    close = [JOINT_NAMES[j] for j in range(4) if rel[j] < TORQUE_OVERLAP_REL]
    if not close:
        return ""
    idx = [JOINT_NAMES.index(c) for c in close]
    shares = []
    for name in ("SMC-exp", "FSMC"):
        act = state.runs[(case, start, name)].activity
        if act is not None:
            part = act["switching_share"][idx] + act["proportional_share"][idx]
            shares.append(f"{name} {100 * float(np.max(part)):.2g} %")
    return (f" SMC-exp's torque lies under FSMC's on {', '.join(close)}: the two differ by at most "
            f"{100 * float(np.max(rel[idx])):.2g} % of FSMC's peak there, because both torques are the same model "
            "feedforward M^(qdd_d + lam ed + (lam/2)^2 e) + C^ qd, and the reaching terms (switching and "
            f"proportional) give at most {', '.join(shares)} of |u| on those joints.")


def figure_tasks(state: FigureState, *, thesis_case: str, compare_cases: tuple[str, ...]) -> list[FigureTask]:
    """Every figure of the report, in report order."""
    tasks: list[FigureTask] = []
    th = state.runs
    for name in ("SMC", "SMC-exp", "FSMC"):
        run = th.get((thesis_case, ON_REF, name))
        if run is None or run.result is None:
            continue
        e = run.metrics["max_abs_e"]
        for kind in ("effort", "errors"):
            extra = ""
            if kind == "errors":
                extra = (" The desired-vs-actual tracking figures are not redrawn: the largest error is " +
                         ", ".join(f"{JOINT_NAMES[j]} {e[j]:.2g} {JOINT_UNITS[j]}" for j in range(4)) +
                         ", far below a line width at the scale of the motion.")
            tasks.append(FigureTask(f"thesis_{name}_{kind}", _thesis_kind(name, kind),
                                    f"{name}, {_KIND_WORDS[kind]} (thesis Figs. {THESIS_FIGURES[name][kind]}); "
                                    f"case ({thesis_case}): {run.case.label()}.{extra}", "thesis"))
    for case in compare_cases:
        for start, signals in ((ON_REF, ("e", "u")), (OFFSET, ("e",))):
            some = [v for k, v in th.items() if k[0] == case and k[1] == start]
            if not some:
                continue
            for sig in signals:
                what = {"e": "|e| (log scale)", "u": "u"}[sig]
                note = _torque_note(state, case, start) if sig == "u" else ""
                tasks.append(FigureTask(f"compare_{case}_{start}_{sig}", _compare(case, start, sig),
                                        f"{what} of {', '.join(r.controller for r in some)}; case ({case}): "
                                        f"{some[0].case.label()}.{note}", "compare"))
    if state.sensitivity:
        cases = ", ".join(f"({k}) {state.labels.get(k, '')}" for k in state.sensitivity)
        for metric, label in (("max_abs_e", "max |e|"), ("tv", "total variation of u"),
                              ("hf_power_fraction", "HF power fraction of u")):
            extra = " The legend gives the fitted slope p of log TV against log control_dt." if metric == "tv" else ""
            tasks.append(FigureTask(f"sensitivity_{metric}", _sensitivity(metric, label),
                                    f"{label} against the control period; markers: case {cases}; on-reference "
                                    f"start.{extra}", "sensitivity"))
    gain_cases = tuple(c for c in ("a", "b", "u") if (c, ON_REF, "FSMC") in th)
    if gain_cases:
        tasks.append(FigureTask("fsmc_gain", _gain_history(gain_cases),
                                "FSMC's fuzzy gain k_fuz over the run: " + "; ".join(
                                    f"({c}) {th[(c, ON_REF, 'FSMC')].case.label()}" for c in gain_cases) + ".",
                                "robust"))
    pairs = tuple(p for p in (("a", "d1"), ("c", "d2")) if all((k, ON_REF, "FSMC") in th for k in p))
    if pairs:
        tasks.append(FigureTask("gravity_d3", _gravity(pairs),
                                "FSMC's quill error with and without gravity compensation: " + "; ".join(
                                    f"({k}) {th[(k, ON_REF, 'FSMC')].case.label()}" for p in pairs for k in p) + ".",
                                "why"))
    if state.scheduler is not None:
        tasks.append(FigureTask("membership", _membership(0),
                                "Membership functions of FSMC's fuzzy gain (our choice, docs/fuzzy.md; cf. thesis "
                                "Figs. 4.2-4.6): input sets VS..VL on |s1|..|s4| and the output sets on k_f.",
                                "fuzzy"))
        tasks.append(FigureTask("fuzzy_gain", _membership(1),
                                "The resulting gain k_fuz(|s|) = clamp(N k_f(|s|), K1, K2) per joint, for both "
                                "defuzzifiers (not in the thesis).", "fuzzy"))
    return tasks


def _render(args: tuple[int, str, str]) -> tuple[int, Path, float]:
    i, folder, fmt = args
    st = _STATE["current"]
    task = st.tasks[i]  # type: ignore[attr-defined]
    fig = task.build({"state": st, "thesis_case": st.thesis_case})  # type: ignore[attr-defined]
    return i, save_figure(fig, Path(folder) / task.name, fmt), float(fig.get_size_inches()[0])


def render_all(state: FigureState, tasks: list[FigureTask], folder: Path, fmt: str, *, thesis_case: str,
               on_done: Callable[[str], None] | None = None, workers: int = 2) -> dict[str, list[FigureRef]]:
    """Render every task into ``folder`` (two forked processes where the platform forks, else in
    this process), calling ``on_done(name)`` per figure; the figure refs by section, in order."""
    state.tasks = tasks  # type: ignore[attr-defined]
    state.thesis_case = thesis_case  # type: ignore[attr-defined]
    _STATE["current"] = state
    paths: dict[int, Path] = {}
    widths: dict[int, float] = {}
    jobs = [(i, str(folder), fmt) for i in range(len(tasks))]
    try:
        if workers > 1 and "fork" in mp.get_all_start_methods() and len(tasks) > 1:
            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
                futures = [pool.submit(_render, j) for j in jobs]
                for f in as_completed(futures):
                    i, p, widths[i] = f.result()
                    paths[i] = p
                    if on_done:
                        on_done(tasks[i].name)
        else:
            for j in jobs:
                i, p, widths[i] = _render(j)
                paths[i] = p
                if on_done:
                    on_done(tasks[i].name)
    finally:
        _STATE.clear()
    out: dict[str, list[FigureRef]] = {}
    for i, t in enumerate(tasks):
        out.setdefault(t.section, []).append(FigureRef(paths[i], t.caption, wide=t.wide, width_in=widths.get(i)))
    return out
