"""The figures of ``scara reproduce``: fewer, denser figures (one per controller and kind for the
thesis's Figs. 5.1-5.56, one per case for the comparisons), rendered in forked worker processes
while the pipeline goes on (:class:`Rendering`), with progress per figure.

Every figure's title and caption are generated from the runs' objects (the case label of
:mod:`scara_control.metrics.cases`); every axis carries its unit; each controller keeps its colour
(:data:`~scara_control.analysis.plots.CONTROLLER_COLORS`) in every figure.

Speed. Most of matplotlib's time goes into building axes and their ticks, not into drawing the
(decimated) lines. Figures of one layout (the six thesis figures, the nine comparisons, the three
period sweeps) therefore reuse one :class:`~matplotlib.figure.Figure` per worker process
(:func:`layout`): its lines, bands and labels are removed and the next figure's drawn on the same
axes, so that the axes, their tick objects and fonts are built once.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from scara_control.analysis import plots
from scara_control.analysis.claims import OFFSET, ON_REF, loglog_slope
from scara_control.analysis.report import FigureRef, fmt_number
from scara_control.experiments.reproduce.runs import can_fork, forked_pool, paused_gc
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS

__all__ = ["FigureTask", "FigureState", "figure_tasks", "Rendering", "figure_refs", "warm_matplotlib", "save_figure",
           "layout", "PNG_DPI", "THESIS_FIGURES", "torque_overlap", "TORQUE_OVERLAP_REL"]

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
BAND_NOTE = (" A signal that oscillates faster than the figure resolves (sign-SMC's chattering) is drawn as its "
             "min-max band, shaded, with its mean over each bin (the equivalent control) as its line.")


@dataclass(frozen=True)
class FigureTask:
    """One figure to render: ``name`` (file stem), a builder reading the shared state, its caption;
    ``layout``: the key of the reusable figure it draws on (tasks of one layout are rendered one
    after the other in a worker)."""

    name: str
    build: Callable[[dict[str, Any]], Figure]
    caption: str
    section: str
    wide: bool = True
    layout: str = ""


@dataclass
class FigureState:
    """What the builders read (set before the workers fork; they inherit it)."""

    runs: dict[tuple, Any] = field(default_factory=dict)
    """(case key, start, controller) -> Run"""
    labels: dict[str, str] = field(default_factory=dict)
    sensitivity: dict[str, dict[str, list]] = field(default_factory=dict)
    scheduler: Any = None


class _Drawing(NamedTuple):
    state: FigureState
    tasks: list[FigureTask]
    thesis_case: str
    prepare: Callable[[], None] | None


_STATE: dict[int, _Drawing] = {}
"""What each rendering under way draws, by its key (inherited by its workers)."""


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

        if fig.get_dpi() != PNG_DPI:
            fig.set_dpi(PNG_DPI)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        w, h = canvas.get_width_height(physical=True)
        rgba = Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        # 64 colours: line art loses nothing visible and the file shrinks 4x (the report stays < 10 MB);
        # the pixels go to Pillow directly (no PNG encoded and decoded on the way)
        rgba.quantize(colors=64, method=Image.Quantize.FASTOCTREE).save(
            path, format="PNG", dpi=(PNG_DPI, PNG_DPI), compress_level=3)
    return path


# ============================================================================ builders
LAYOUT = {"left": 0.85, "right": 0.2, "top": 0.8, "bottom": 0.55, "hspace": 0.45, "wspace": 0.3}
"""Fixed margins (inches) of the report's figures: constrained layout would draw each twice.
tests/test_figures.py checks that no text leaves the canvas."""
LABEL_PT, TICK_PT, TITLE_PT = 9.5, 9.0, 10.0
"""Font sizes, points: a figure is shown at its natural width (96 CSS px per inch), so 9 pt is 12
screen pixels, the smallest that reads comfortably."""

_FIGS: dict[str, tuple[Figure, np.ndarray]] = {}
"""The reusable figures of this process, by layout key."""


def layout(key: str, figsize: tuple[float, float], nrows: int, ncols: int, **kw: Any) -> tuple[Figure, np.ndarray]:
    """A figure of ``nrows`` x ``ncols`` axes for layout ``key``: the one this process drew last
    with that key, emptied (lines, bands, texts, legends, titles and labels removed; autoscaling
    on), or a new one. ``kw`` goes to :meth:`~matplotlib.figure.Figure.subplots` (e.g. ``sharex``);
    one key must always come with the same shape and options."""
    have = _FIGS.get(key)
    if have is not None:
        fig, axes = have
        for ax in axes.flat:
            for artist in [*ax.lines, *ax.collections, *ax.texts, *ax.patches]:
                artist.remove()
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            for loc in ("left", "center", "right"):
                ax.set_title("", loc=loc)
            ax.set_xlabel("")
            ax.set_ylabel("")
            ax.set_visible(True)
            ax.relim()
            ax.set_autoscale_on(True)
        for leg in list(fig.legends):
            leg.remove()
        fig.suptitle("")
        return fig, axes
    fig = Figure(figsize=figsize, dpi=PNG_DPI)
    axes = np.asarray(fig.subplots(nrows, ncols, squeeze=False, **kw))
    for ax in axes.flat:
        ax.tick_params(labelsize=TICK_PT)
        # at most 6 ticks on round steps (0, 1, 2, 3, 4 s): fewer labels to lay out, and none at 0.8 s
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    _FIGS[key] = (fig, axes)
    return fig, axes


def _legend_below(fig: Figure, ax: Any, ncols: int, by_controller: bool = False) -> None:
    """One legend for the whole figure, under the axes (it then covers no data); ``ax``'s own
    legend, if any, is removed. ``by_controller``: entries ordered so that each column holds one
    controller (labels start with its name)."""
    handles, labels = ax.get_legend_handles_labels()
    if by_controller:
        order = sorted(range(len(labels)), key=lambda i: (plots.CONTROLLER_ORDER.get(labels[i].split(" ")[0], 99), i))
        handles, labels = [handles[i] for i in order], [labels[i] for i in order]
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    fig.legend(handles, labels, loc="lower center", ncols=min(len(labels), ncols), fontsize=8.5, frameon=False)


def _fixed(fig: Figure, **kw: float) -> Figure:
    fig.set_layout_engine(None)
    return plots.fixed_layout(fig, **{**LAYOUT, **kw})


def _sci_y(ax: Any) -> None:
    """Linear y tick labels as a mantissa with a common power of ten when the values are small or
    large (5e-5 reads '0.5' with '1e-4' above the axis, not '0.00005')."""
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useMathText=False)


def _thesis_kind(controller: str, kind: str) -> Callable[[dict[str, Any]], Figure]:
    """Two rows by four joints: u and s (``effort``), or e and ed (``errors``)."""
    def build(st: dict[str, Any]) -> Figure:
        run = st["state"].runs[(st["thesis_case"], ON_REF, controller)]
        r = run.result
        color = plots.controller_color(controller)
        rows = (("u", r.u, plots.FORCE_UNITS), ("s", r.s, [f"{u}/s" for u in JOINT_UNITS])) if kind == "effort" \
            else (("e", r.e, JOINT_UNITS), ("ed", r.ed, [f"{u}/s" for u in JOINT_UNITS]))
        fig, axes = layout("thesis", (12, 5.2), 2, 4, sharex=True)
        for i, (sym, data, units) in enumerate(rows):
            for j in range(4):
                ax = axes[i, j]
                plots._line(ax, r.t, data[:, j], lw=0.8, color=color)
                ax.set_ylabel(f"{sym}{j + 1} [{units[j]}]", fontsize=LABEL_PT)
                ax.grid(True, alpha=0.3)
                _sci_y(ax)
                if i == 0:
                    ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=TITLE_PT, loc="right")
        for ax in axes[-1]:
            ax.set_xlabel("t [s]", fontsize=LABEL_PT)
            ax.set_xlim(float(r.t[0]), float(r.t[-1]))
        fig.suptitle(f"{controller}: {_KIND_WORDS[kind]}\n{run.case.short()}", fontsize=TITLE_PT + 1)
        return _fixed(fig, wspace=0.5, hspace=0.35, top=0.9)
    return build


_KIND_WORDS = {"effort": "control effort u (top) and sliding variables s (bottom)",
               "errors": "position errors e (top) and velocity errors ed (bottom)"}


def _compare(case: str, start: str, signal: str) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        runs = [v for k, v in st["state"].runs.items() if k[0] == case and k[1] == start and v.result is not None]
        runs.sort(key=lambda r: plots.CONTROLLER_ORDER.get(r.controller, 99))
        what = {"e": "|e|, position error", "u": "u, control effort", "s": "s, sliding variable"}[signal]
        title = f"{what}: {', '.join(r.controller for r in runs)}\n{runs[0].case.short()}"
        fig, axes = layout(f"compare-{'log' if signal == 'e' else 'lin'}", (10, 5.2), 2, 2, sharex=True)
        plots.compare([r.result for r in runs], signal, logy=signal == "e", title=title, axes=axes.ravel(),
                      fontsize=LABEL_PT)
        for ax in axes[0]:  # the shared time axis is labelled once, under the bottom row
            ax.set_xlabel("")
        _legend_below(fig, axes[0, 0], ncols=len(runs))
        return _fixed(fig, top=0.85, bottom=0.95)
    return build


def _sensitivity(metric: str, label: str) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        from matplotlib.ticker import LogLocator, NullFormatter, NullLocator

        sens = st["state"].sensitivity
        fig, axes = layout("sensitivity", (10, 6.2), 2, 2, sharex=True)
        axes = axes.ravel()
        styles = ("-", "--", ":")
        for j, ax in enumerate(axes):
            ax.set_xscale("log")
            ax.set_yscale("log")
            for ci, (case, per) in enumerate(sens.items()):
                for name, items in per.items():
                    items = sorted(items, key=lambda x: x[0])
                    x = np.array([c for c, _ in items])
                    y = np.array([m[metric][j] for _, m in items])
                    lab = f"{name} ({case})"
                    if metric == "tv":
                        lab += f", p = {loglog_slope(x, y):.2f}"
                    # one colour per controller; the case by line style; SMC-exp's hollow markers
                    # ring FSMC's filled ones where the two coincide
                    hollow = name == "SMC-exp"
                    ax.plot(x, np.where(y > 0, y, np.nan), ls=styles[ci % 3], marker="os^"[ci % 3],
                            color=plots.controller_color(name), ms=7 if hollow else 4,
                            mfc="none" if hollow else plots.controller_color(name), mew=1.2, lw=0.9, label=lab)
            unit = _metric_unit(metric, j)
            ax.set_ylabel(f"{label} [{unit if unit != '-' else '-'}]", fontsize=LABEL_PT)
            if j >= 2:
                ax.set_xlabel("control_dt [s]", fontsize=LABEL_PT)
            ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=TITLE_PT, loc="right")
            ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))  # marks at the sampled 2e-5, 5e-5, ...
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.yaxis.set_major_locator(LogLocator(numticks=6))
            ax.yaxis.set_minor_locator(NullLocator())
            ax.grid(True, which="major", alpha=0.3)
        _legend_below(fig, axes[0], ncols=6 if metric != "tv" else 3, by_controller=True)
        cases = ", ".join(f"({k})" for k in sens)
        fig.suptitle(f"{label} against the control period\ncases {cases} (line styles), on-reference start",
                     fontsize=TITLE_PT + 1)
        return _fixed(fig, hspace=0.55, top=0.85, bottom=1.15 if metric != "tv" else 1.35)
    return build


def _metric_unit(metric: str, j: int) -> str:
    from scara_control.metrics import metric_unit

    return metric_unit(metric, j)


def _gain_history(cases: tuple[str, ...]) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        fig, axes = layout("gain", (10, 5.4), 2, 2, sharex=True)
        axes = axes.ravel()
        styles = ("-", "--", ":", "-.")
        t_end = 0.0
        for ci, case in enumerate(cases):
            run = st["state"].runs.get((case, ON_REF, "FSMC"))
            if run is None or run.result is None:
                continue
            t_end = max(t_end, float(run.result.t[-1]))
            for j, ax in enumerate(axes):
                plots._line(ax, run.result.t, run.result.k[:, j], lw=1.0, ls=styles[ci % 4],
                            color=plots.controller_color("FSMC"), label=f"({case})")
        for j, ax in enumerate(axes):
            ax.set_ylabel(f"k_fuz,{j + 1} [1/s]", fontsize=LABEL_PT)
            ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})", fontsize=TITLE_PT, loc="right")
            ax.grid(True, alpha=0.3)
            ax.set_xlim(0.0, t_end)
        for ax in axes[2:]:
            ax.set_xlabel("t [s]", fontsize=LABEL_PT)
        axes[0].legend(fontsize=8)
        fig.suptitle("FSMC's fuzzy gain k_fuz over the run (line style: case)\non-reference start, cases " +
                     ", ".join(f"({c})" for c in cases), fontsize=TITLE_PT + 1)
        return _fixed(fig, top=0.85)
    return build


def _gravity(pairs: tuple[tuple[str, str], ...]) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        fig, axes = layout(f"gravity-{len(pairs)}", (10, 4.0), 1, len(pairs))
        axes = axes[0]
        for ax, pair in zip(axes, pairs, strict=True):
            t_end = 0.0
            for ls, case in zip(("-", "--"), pair, strict=True):
                run = st["state"].runs.get((case, ON_REF, "FSMC"))
                if run is None:
                    continue
                t_end = max(t_end, float(run.result.t[-1]))
                peak = float(np.nanmax(np.abs(run.result.e[:, 2])))
                plots._line(ax, run.result.t, run.result.e[:, 2], log=True, lw=1.0, ls=ls,
                            color=plots.controller_color("FSMC"),
                            label=f"({case}) {run.case.gravity_words}, max {peak:.1e} m")
            ax.set_ylabel("|e3| [m]", fontsize=LABEL_PT)
            ax.set_xlabel("t [s]", fontsize=LABEL_PT)
            ax.set_xlim(0.0, t_end)
            run = st["state"].runs.get((pair[0], ON_REF, "FSMC"))
            ax.set_title(f"{run.case.plant_model} plant, {run.case.controller_model} model" if run else "",
                         fontsize=TITLE_PT)
            ax.grid(True, which="major", alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        fig.suptitle("FSMC, quill error |e3| with and without the gravity term\non-reference start",
                     fontsize=TITLE_PT + 1)
        return _fixed(fig, top=0.85)
    return build


def _membership(index: int) -> Callable[[dict[str, Any]], Figure]:
    def build(st: dict[str, Any]) -> Figure:
        from scara_control.control.fuzzy import LABELS, plot_membership_functions

        fig = plot_membership_functions(st["state"].scheduler, combined=True, gain_curves=index == 1)[index]
        if index == 0:  # the fuzzy sets in greys: the report's colours belong to the controllers
            shades = dict(zip(LABELS, ("0.0", "0.25", "0.45", "0.62", "0.78"), strict=True))
            styles = dict(zip(LABELS, ("-", "--", "-", "--", "-"), strict=True))
            for ax in fig.axes:
                for line in ax.lines:
                    if line.get_label() in shades:
                        line.set_color(shades[line.get_label()])
                        line.set_linestyle(styles[line.get_label()])
            spare = [ax for ax in fig.axes if not ax.get_visible()]
            shown = [ax for ax in fig.axes if ax.get_visible()]
            if spare and shown:  # the legend in the empty panel, where it covers no curve
                handles, labels = shown[0].get_legend_handles_labels()
                if shown[0].get_legend() is not None:
                    shown[0].get_legend().remove()
                fig.set_layout_engine(None)
                plots.fixed_layout(fig, **{**LAYOUT, "hspace": 0.5, "wspace": 0.35, "top": 0.6})
                box = spare[0].get_position()
                middle = (box.x0 + box.width / 2, box.y0 + box.height / 2)
                fig.legend(handles, labels, loc="center", bbox_to_anchor=middle, title="fuzzy sets", fontsize=9)
        if index == 1:  # both curves are FSMC's (two defuzzifiers): FSMC's colour, the style tells them apart
            for ax in fig.axes:
                for line in ax.lines:
                    if line.get_label() in ("weighted-average", "centroid"):
                        line.set_color(plots.controller_color("FSMC"))
                        line.set_linestyle("-" if line.get_label() == "weighted-average" else "--")
                if ax.get_legend() is not None:
                    ax.legend(fontsize="small")
        return _fixed(fig, hspace=0.5, wspace=0.35, top=0.6)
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
                         ", ".join(f"{JOINT_NAMES[j]} {fmt_number(e[j], 2)} {JOINT_UNITS[j]}" for j in range(4)) +
                         ", far below a line width at the scale of the motion.")
            if name == "SMC":
                extra += BAND_NOTE
            tasks.append(FigureTask(f"thesis_{name}_{kind}", _thesis_kind(name, kind),
                                    f"{name}, {_KIND_WORDS[kind]} (thesis Figs. {THESIS_FIGURES[name][kind]}); "
                                    f"case ({thesis_case}): {run.case.label()}.{extra}", "thesis", layout="thesis"))
    for case in compare_cases:
        for start, signals in ((ON_REF, ("e", "u")), (OFFSET, ("e",))):
            some = [v for k, v in th.items() if k[0] == case and k[1] == start]
            if not some:
                continue
            for sig in signals:
                what = {"e": "|e| (log scale)", "u": "u"}[sig]
                note = _torque_note(state, case, start) + BAND_NOTE if sig == "u" else ""
                names = sorted((r.controller for r in some), key=lambda n: plots.CONTROLLER_ORDER.get(n, 99))
                tasks.append(FigureTask(f"compare_{case}_{start}_{sig}", _compare(case, start, sig),
                                        f"{what} of {', '.join(names)}; case ({case}): {some[0].case.label()}.{note}",
                                        "compare", layout=f"compare-{sig}"))
    if state.sensitivity:
        cases = ", ".join(f"({k}) {state.labels.get(k, '')}" for k in state.sensitivity)
        for metric, label in (("max_abs_e", "max |e|"), ("tv", "total variation of u"),
                              ("hf_power_fraction", "HF power fraction of u")):
            extra = " The legend gives the fitted slope p of log TV against log control_dt." if metric == "tv" else ""
            tasks.append(FigureTask(f"sensitivity_{metric}", _sensitivity(metric, label),
                                    f"{label} against the control period, on-reference start; line style and marker: "
                                    f"case {cases}; colour: controller (SMC-exp's hollow markers ring FSMC's where "
                                    f"the two coincide).{extra}", "sensitivity", layout="sensitivity"))
    gain_cases = tuple(c for c in ("a", "b", "u") if (c, ON_REF, "FSMC") in th)
    if gain_cases:
        tasks.append(FigureTask("fsmc_gain", _gain_history(gain_cases),
                                "FSMC's fuzzy gain k_fuz over the run (line style: case): " + "; ".join(
                                    f"({c}) {th[(c, ON_REF, 'FSMC')].case.label()}" for c in gain_cases) + ".",
                                "robust", layout="gain"))
    pairs = tuple(p for p in (("a", "d1"), ("c", "d2")) if all((k, ON_REF, "FSMC") in th for k in p))
    if pairs:
        low = [k for p in pairs for k in p if th[(k, ON_REF, "FSMC")].result is not None and
               float(np.nanmax(np.abs(th[(k, ON_REF, "FSMC")].result.e[:, 2]))) < 100 * plots.LOG_FLOOR]
        note = (f" The gravity-compensated error of {', '.join(f'({k})' for k in low)} stays at the rounding level "
                f"(below {100 * plots.LOG_FLOOR:g} m; the axis shows values from {plots.LOG_FLOOR:g} m), so its "
                "curve is drawn only where it rises above that floor." if low else "")
        tasks.append(FigureTask("gravity_d3", _gravity(pairs),
                                "FSMC's quill error with and without gravity compensation: " + "; ".join(
                                    f"({k}) {th[(k, ON_REF, 'FSMC')].case.label()}" for p in pairs for k in p) + "."
                                + note, "why", layout="gravity"))
    if state.scheduler is not None:
        tasks.append(FigureTask("membership", _membership(0),
                                "Membership functions of FSMC's fuzzy gain (our choice, docs/fuzzy.md; cf. thesis "
                                "Figs. 4.2-4.6): input sets VS..VL on |s1|..|s4| and the output sets on k_f.",
                                "fuzzy", layout="membership"))
        tasks.append(FigureTask("fuzzy_gain", _membership(1),
                                "The resulting gain k_fuz(|s|) = clamp(N k_f(|s|), K1, K2) per joint, for both "
                                "defuzzifiers of FSMC (solid: weighted average, the thesis's eq. 4.10; dashed: "
                                "centroid; not in the thesis).", "fuzzy", layout="fuzzy"))
    return tasks


def _render(key: int, i: int, folder: str, fmt: str) -> tuple[int, Path, float, float]:
    """Draw task ``i`` of rendering ``key`` into ``folder``: its index, path, width (inches) and CPU seconds."""
    cpu = time.process_time()
    job = _STATE[key]
    task = job.tasks[i]
    fig = task.build({"state": job.state, "thesis_case": job.thesis_case})
    path = save_figure(fig, Path(folder) / task.name, fmt)
    return i, path, float(fig.get_size_inches()[0]), time.process_time() - cpu


_WEIGHT = {"thesis": 1.3, "sensitivity": 1.3}
"""Relative drawing cost of a figure by layout (8 axes, or log-log with markers), 1 otherwise."""


def _chunk(items: list[tuple[int, str, float]], n: int) -> list[list[int]]:
    """Split ``(task index, group, cost)`` items into ``n`` lists of about equal cost, keeping each
    group (a figure layout) in one list where the balance allows: whole groups, largest first, go
    to the lightest list."""
    groups: dict[str, list[tuple[int, str, float]]] = {}
    for it in items:
        groups.setdefault(it[1], []).append(it)
    chunks: list[list[int]] = [[] for _ in range(n)]
    load = [0.0] * n
    share = sum(x[2] for x in items) / n
    for g in sorted(groups.values(), key=lambda g: -sum(x[2] for x in g)):
        total = sum(x[2] for x in g)
        k = load.index(min(load))
        if load[k] + total > share * 1.15 and len(g) > 1:  # would unbalance the lists: deal it out
            for it in g:
                k = load.index(min(load))
                chunks[k].append(it[0])
                load[k] += it[2]
            continue
        chunks[k] += [it[0] for it in g]
        load[k] += total
    return [c for c in chunks if c]


def _work(key: int, chunk: list[int], folder: str, fmt: str, first: bool) -> list[tuple[int, Path, float, float]]:
    """One worker's share of the figures, drawn layout by layout (each layout on one reused
    figure), after the rendering's ``prepare()`` in its ``first`` worker; each finished figure is
    also put on the inherited progress queue of the rendering, if any."""
    queue = _QUEUES.get(key)
    prepare = _STATE[key].prepare
    out = []
    with paused_gc():
        if first and prepare is not None:
            prepare()
        for i in chunk:
            out.append(_render(key, i, folder, fmt))
            if queue is not None:
                queue.put(out[-1])
    return out


def warm_matplotlib() -> None:
    """Import the PNG path and draw a small figure with text here, so that forked workers inherit
    the loaded modules, fonts and glyph caches instead of each loading them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image  # noqa: F401 - imported for the workers

    fig = Figure(figsize=(2, 1.5))
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1e-5])
    ax.semilogy([1, 2], [1e-3, 1e-1])
    ax.set_title("warm 0.1 |e1| [rad]", fontsize=TITLE_PT)
    ax.set_xlabel("t [s]", fontsize=LABEL_PT)
    ax.tick_params(labelsize=TICK_PT)
    FigureCanvasAgg(fig).draw()


_QUEUES: dict[int, Any] = {}
"""The progress queue of each rendering under way, by its key (inherited by its workers)."""


class Rendering:
    """Figures being drawn: ``tasks`` rendered into ``folder`` in up to ``workers`` processes forked
    now (they inherit ``state``), while this process goes on; or, where the platform cannot fork
    or ``workers`` is 0, here and at once. ``prepare``: called first in the first worker (e.g. to
    load kernels into the cache while this process compiles another one).

    Each worker gets whole layouts where the balance allows (:func:`_chunk`), so that it draws the
    figures of a layout on one figure (:func:`layout`). ``on_done(name)`` is called in this process
    per finished figure, from :meth:`drain` (call it when convenient; it does not wait) and
    :meth:`wait`. Several renderings may run at once.
    """

    _keys = 0

    def __init__(self, state: FigureState, tasks: list[FigureTask], folder: Path, fmt: str, *,
                 thesis_case: str = "", workers: int = 2, on_done: Callable[[str], None] | None = None,
                 prepare: Callable[[], None] | None = None) -> None:
        Rendering._keys += 1
        self.key = Rendering._keys
        self.tasks = tasks
        self.on_done = on_done
        self.done: dict[int, tuple[Path, float]] = {}
        self.cpu = 0.0
        self._pool = self._stack = None
        self._futures: list[Any] = []
        _STATE[self.key] = _Drawing(state, tasks, thesis_case, prepare)
        chunks = _chunk([(i, t.layout or t.name, _WEIGHT.get(t.layout, 1.0)) for i, t in enumerate(tasks)],
                        max(1, workers))
        if not tasks:
            _STATE.pop(self.key)
            return
        if workers > 0 and can_fork():
            self._queue = _QUEUES[self.key] = mp.get_context("fork").SimpleQueue()  # inherited by the workers
            self._stack = contextlib.ExitStack()
            self._pool = self._stack.enter_context(forked_pool(len(chunks)))
            self._futures = [self._pool.submit(_work, self.key, c, str(folder), fmt, k == 0)
                             for k, c in enumerate(chunks)]
            # the workers are forked (all at the first submit): their copies of the state stay
            _STATE.pop(self.key)
            _QUEUES.pop(self.key)
            return
        try:
            for k, c in enumerate(chunks):
                for res in _work(self.key, c, str(folder), fmt, k == 0):
                    self._finished(*res)
        finally:
            _STATE.pop(self.key)

    def _finished(self, i: int, path: Path, width: float, cpu: float) -> None:
        self.done[i] = (path, width)
        self.cpu += cpu
        if self.on_done:
            self.on_done(f"figure {self.tasks[i].name}")

    def drain(self) -> None:
        """Report the figures finished so far (does not wait)."""
        if self._pool is not None:
            while not self._queue.empty():
                self._finished(*self._queue.get())

    def wait(self) -> dict[str, tuple[Path, float]]:
        """Wait for every figure; ``{task name: (path, width in inches)}``. A worker's exception is raised here."""
        if self._pool is not None:
            try:
                while True:
                    finished = all(f.done() for f in self._futures)
                    self.drain()
                    if finished:
                        break
                    wait(self._futures, timeout=0.05, return_when=FIRST_COMPLETED)
                for f in self._futures:
                    f.result()
            finally:
                self.close()
        return {self.tasks[i].name: v for i, v in self.done.items()}

    def close(self) -> None:
        """Stop the workers (at once if they are still drawing; after :meth:`wait`, they are done)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._stack.close()
            self._pool = None


def figure_refs(tasks: list[FigureTask], rendered: dict[str, tuple[Path, float]]) -> dict[str, list[FigureRef]]:
    """The report's figure refs by section, in the order of ``tasks``, of the figures ``rendered``
    (:meth:`Rendering.wait` of one or more renderings)."""
    out: dict[str, list[FigureRef]] = {}
    for t in tasks:
        path, width = rendered[t.name]
        out.setdefault(t.section, []).append(FigureRef(path, t.caption, wide=t.wide, width_in=width))
    return out

