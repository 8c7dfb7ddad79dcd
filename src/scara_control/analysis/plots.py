"""Figures of simulation results. Every function returns ``matplotlib.figure.Figure`` objects
(created without pyplot, never shown); save them with ``fig.savefig(path)``.

Kinds for :func:`plot_result` (thesis equivalents in brackets, e.g. for SMC):

* ``"overview"``       one figure: per joint, position and reference, error, torque;
* ``"torque"``         two figures, joints 1-2 and joints 3-4 [Figs. 5.1, 5.2];
* ``"sliding"``        one figure, s per joint [5.3];
* ``"position"``       four figures, desired and actual position [5.4, 5.6, 5.8, 5.10];
* ``"position_error"`` four figures [5.5, 5.7, 5.9, 5.11];
* ``"velocity"``       four figures [5.12, 5.14, 5.16, 5.18];
* ``"velocity_error"`` four figures [5.13, 5.15, 5.17, 5.19];
* ``"gain"``           one figure, the proportional reaching gain in use (e.g. the fuzzy k_fuz).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullLocator

from scara_control.model.params import FORCE_UNITS, JOINT_NAMES, JOINT_UNITS

__all__ = ["plot_result", "compare", "envelope", "fixed_layout", "PLOT_KINDS", "FIGSIZE", "MAX_POINTS",
           "CONTROLLER_COLORS", "CONTROLLER_ORDER", "controller_color", "case_title", "FORCE_UNITS",
           "save_figure", "FIGURE_METADATA"]

FIGSIZE = (6.4, 3.6)
CONTROLLER_COLORS = {"SMC": "#0072B2", "SMC-exp": "#E69F00", "FSMC": "#009E73", "BL-SMC": "#CC79A7",
                     "STA-SMC": "#D55E00", "CT": "#56B4E9", "PID": "#444444"}
"""One colour per controller in every figure (Okabe-Ito, colour-blind safe); by the name's first word."""
CONTROLLER_ORDER = {name: i for i, name in enumerate(CONTROLLER_COLORS)}
"""The order in which overlaid controllers are drawn and listed (SMC first, FSMC on top)."""


def controller_color(name: str, fallback: int = 0) -> str:
    """The colour of controller ``name`` (e.g. "FSMC (A4 gains)" is FSMC's), else ``C<fallback>``."""
    base = str(name).split(" ")[0]
    return CONTROLLER_COLORS.get(base, f"C{fallback % 10}")


def case_title(result: Any) -> str:
    """What the run used, generated from its objects (:mod:`scara_control.metrics.cases`)."""
    from scara_control.metrics.cases import case_of_result

    return case_of_result(result).short()


PLOT_KINDS = ("overview", "torque", "sliding", "position", "position_error", "velocity", "velocity_error", "gain")
_FORCE = FORCE_UNITS


MAX_POINTS = 2000
"""Lines with more samples are drawn decimated over ``MAX_POINTS // 2`` bins: each bin's min-max
band filled in the line's colour, and the bin's mean as the line (for a smooth signal both coincide
with it; for a chattering torque the band is the chattering and the mean its average over the bin,
the equivalent control - the min-max centre would sit at 0 for a +-Q switching of any duty cycle).
A torque of 40 000 samples otherwise dominates rendering time and the size of an SVG."""


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to the min and max of ``y`` in ``max_points // 2`` consecutive bins."""
    n = t.shape[0]
    if n <= max_points:
        return t, y
    bins = max_points // 2
    k = -(-n // bins)
    pad = bins * k - n
    Y = np.concatenate([y, np.full(pad, y[-1])]).reshape(bins, k)
    T = np.concatenate([t, np.full(pad, t[-1])]).reshape(bins, k)
    with np.errstate(invalid="ignore"):
        lo, hi = np.nanmin(Y, axis=1), np.nanmax(Y, axis=1)
    tt = np.column_stack([T[:, 0], T[:, k // 2]]).ravel()
    yy = np.column_stack([lo, hi]).ravel()
    return tt, yy


_LOG_LABELS = FuncFormatter(lambda v, _: f"{v:.0e}".replace("e-0", "e-").replace("e+0", "e") if v > 0 else "")

LOG_FLOOR = 1e-15
"""Smallest magnitude drawn on log axes (rounding level of the signals); exact zeros are gaps."""


def _bins(t: np.ndarray, y: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per bin of ``ceil(n / bins)`` samples: its first time, mean, min and max (NaN samples, such as
    the padding of the last bin, are left out)."""
    n = t.shape[0]
    k = -(-n // bins)
    pad = bins * k - n
    Y = np.concatenate([y, np.full(pad, np.nan)]).reshape(bins, k)
    T = np.concatenate([t, np.full(pad, t[-1])]).reshape(bins, k)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN bins (a diverged run's tail)
        lo, hi, mean = np.nanmin(Y, axis=1), np.nanmax(Y, axis=1), np.nanmean(Y, axis=1)
    return T[:, 0], mean, lo, hi


def _line(ax: Any, t: np.ndarray, y: np.ndarray, *args: Any, log: bool = False, **kw: Any) -> None:
    y = np.asarray(y, dtype=float)
    n = t.shape[0]
    if log:
        # the upper envelope of |y|: the min of a bin would drag a log axis down to the zeros
        a = np.abs(y)
        if n > MAX_POINTS:
            t, _, _, a = _bins(t, a, MAX_POINTS // 2)
        ax.semilogy(t, np.where(a >= LOG_FLOOR, a, np.nan), *args, **kw)
        ax.yaxis.set_major_formatter(_LOG_LABELS)  # "1e-07": no mathtext to lay out for every tick
        lo, hi = ax.get_ylim()
        if hi / max(lo, 1e-300) > 1e6:  # many decades: minor ticks only cost (and clutter)
            ax.yaxis.set_minor_locator(NullLocator())
        return
    if n <= MAX_POINTS:
        ax.plot(t, y, *args, **kw)
        return
    tb, mean, lo, hi = _bins(t, y, MAX_POINTS // 2)
    (line,) = ax.plot(tb, mean, *args, **kw)
    # fill_between's collection draws ~1.5x faster than an equivalent Polygon patch (measured)
    ax.fill_between(tb, lo, hi, color=line.get_color(), alpha=0.45, lw=0)


def fixed_layout(fig: Figure, *, left: float = 0.8, right: float = 0.25, bottom: float = 0.55, top: float = 0.45,
                 hspace: float = 0.45, wspace: float = 0.3) -> Figure:
    """Fixed margins in inches (constrained layout draws a figure twice). Only for figures whose
    labels are known to fit; the figures of this module use constrained layout, so that no text
    leaves the canvas whatever the label (tests/test_figures.py)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=hspace, wspace=wspace)
    return fig


FIGURE_METADATA = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}
"""``savefig`` metadata per format: no dates, so that the files are reproducible."""


def save_figure(fig: Figure, path: Any, fmt: str, *, dpi: float | None = None) -> Any:
    """``fig.savefig(path)`` in format ``fmt`` (at ``dpi``, default matplotlib's) without dates or
    random SVG ids: the same figure gives the same file. Returns ``path``."""
    import matplotlib

    with matplotlib.rc_context({"svg.hashsalt": "scara-control"}):
        fig.savefig(path, format=fmt, metadata=FIGURE_METADATA[fmt], **({} if dpi is None else {"dpi": dpi}))
    return path


def _title(result: Any, what: str) -> str:
    return f"{what} — {result.label}\n{case_title(result)}"


def _single(result: Any, series: list[tuple[np.ndarray, str, dict]], ylabel: str, title: str) -> Figure:
    fig = Figure(figsize=FIGSIZE, layout="constrained")
    ax = fig.add_subplot()
    for y, label, style in series:
        _line(ax, result.t, y, label=label, **style)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    if len(series) > 1:
        ax.legend(fontsize=8)
    return fig


def _per_joint_figures(result: Any, kind: str, joints: Sequence[int]) -> list[Figure]:
    figs = []
    color = {"color": controller_color(result.label)}
    for j in joints:
        jn, unit = JOINT_NAMES[j], JOINT_UNITS[j]
        if kind == "position":
            series = [(result.q_ref[:, j], "desired", {"ls": "--", "color": "k"}),
                      (result.q[:, j], "actual", color)]
            figs.append(_single(result, series, f"{jn} [{unit}]", _title(result, f"Position tracking, joint {j + 1}")))
        elif kind == "position_error":
            figs.append(_single(result, [(result.e[:, j], "e", color)], f"e_{j + 1} [{unit}]",
                                _title(result, f"Position error, joint {j + 1}")))
        elif kind == "velocity":
            series = [(result.qd_ref[:, j], "desired", {"ls": "--", "color": "k"}),
                      (result.qd[:, j], "actual", color)]
            figs.append(_single(result, series, f"d{jn}/dt [{unit}/s]",
                                _title(result, f"Velocity tracking, joint {j + 1}")))
        else:  # velocity_error
            figs.append(_single(result, [(result.ed[:, j], "ed", color)], f"ed_{j + 1} [{unit}/s]",
                                _title(result, f"Velocity error, joint {j + 1}")))
    return figs


def _grid(result: Any, data: np.ndarray, joints: Sequence[int], ylabel: str, what: str) -> Figure:
    fig = Figure(figsize=(6.4, 1.9 * len(joints) + 0.8), layout="constrained")
    axes = fig.subplots(len(joints), 1, sharex=True, squeeze=False)[:, 0]
    for ax, j in zip(axes, joints, strict=True):
        _line(ax, result.t, data[:, j], lw=0.8, color=controller_color(result.label))
        ax.set_ylabel(ylabel.format(j=j + 1, f=_FORCE[j], u=JOINT_UNITS[j]), fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(_title(result, what), fontsize=9)
    return fig


def plot_result(result: Any, kind: str = "overview", *, joints: Sequence[int] = (0, 1, 2, 3)) -> Figure | list[Figure]:
    """Figures of one run; see the module docstring for ``kind``."""
    if kind not in PLOT_KINDS:
        raise ValueError(f"unknown plot kind {kind!r}; choose one of {', '.join(PLOT_KINDS)}")
    joints = tuple(joints)
    if not joints or any(j not in (0, 1, 2, 3) for j in joints):
        raise ValueError(f"joints must be a non-empty subset of 0..3, got {joints}")
    if kind == "overview":
        fig = Figure(figsize=(11, 2.2 * len(joints) + 0.8), layout="constrained")
        axes = fig.subplots(len(joints), 3, sharex=True, squeeze=False)
        for row, j in enumerate(joints):
            a0, a1, a2 = axes[row]
            _line(a0, result.t, result.q_ref[:, j], "k--", lw=1, label="desired")
            _line(a0, result.t, result.q[:, j], lw=1, label="actual")
            a0.set_ylabel(f"{JOINT_NAMES[j]} [{JOINT_UNITS[j]}]")
            _line(a1, result.t, result.e[:, j], color="C3", lw=0.8)
            a1.set_ylabel(f"e [{JOINT_UNITS[j]}]")
            _line(a2, result.t, result.u[:, j], color="C2", lw=0.6)
            a2.set_ylabel(f"u [{_FORCE[j]}]")
            for ax in axes[row]:
                ax.grid(True, alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        fig.suptitle(_title(result, "Overview"), fontsize=10)
        return fig
    if kind == "torque":
        return [_grid(result, result.u, pair, "u{j} [{f}]", "Control effort")
                for pair in ((0, 1), (2, 3)) if any(j in joints for j in pair)]
    if kind == "sliding":
        return _grid(result, result.s, joints, "s{j} [{u}/s]", "Sliding surfaces")
    if kind == "gain":
        return _grid(result, result.k, joints, "k{j} [1/s]", "Proportional reaching gain")
    return _per_joint_figures(result, kind, joints)


_STYLES = ("-", "--", "-.", ":")
"""Line styles of overlaid runs (so that a curve hidden under another still shows at its ends)."""

_SIGNALS = {
    "u": ("u{j} [{f}]", lambda r: r.u),
    "e": ("e{j} [{u}]", lambda r: r.e),
    "ed": ("ed{j} [{u}/s]", lambda r: r.ed),
    "s": ("s{j} [{u}/s]", lambda r: r.s),
    "q": ("{jn} [{u}]", lambda r: r.q),
    "k": ("k{j} [1/s]", lambda r: r.k),
}


def compare(results: Sequence[Any], signal: str = "e", *, joints: Sequence[int] = (0, 1, 2, 3),
            logy: bool = False, title: str | None = None, axes: Sequence[Any] | None = None,
            fontsize: float = 8.0) -> Figure:
    """Overlay one signal of several runs (e.g. SMC, SMC-exp, FSMC) on one axis per joint.

    ``signal`` is one of ``u, e, ed, s, q, k``; ``logy`` plots ``|signal|`` on a log scale.
    ``axes``: draw on these (one per joint, all of one figure, which is returned) instead of a new
    figure; ``fontsize``: of the axis labels, points.
    """
    if signal not in _SIGNALS:
        raise ValueError(f"unknown signal {signal!r}; choose one of {', '.join(_SIGNALS)}")
    if not results:
        raise ValueError("compare needs at least one result")
    ylabel, get = _SIGNALS[signal]
    joints = tuple(joints)
    if axes is None:
        fig = Figure(figsize=(10, 2.1 * ((len(joints) + 1) // 2) + 1.0), layout="constrained")
        axes = np.atleast_1d(fig.subplots((len(joints) + 1) // 2, min(2, len(joints)), squeeze=False).ravel())
    else:
        axes = list(axes)
        fig = axes[0].figure
        if len(axes) < len(joints):
            raise ValueError(f"compare needs {len(joints)} axes, got {len(axes)}")
    for ax, j in zip(axes, joints, strict=False):
        for i, r in enumerate(results):
            y = get(r)[:, j]
            _line(ax, r.t, y, log=logy, lw=0.9, color=controller_color(r.label, i), label=r.label,
                  ls=_STYLES[i % len(_STYLES)])
        lab = ylabel.format(j=j + 1, f=_FORCE[j], u=JOINT_UNITS[j], jn=JOINT_NAMES[j])
        if logy:  # |e1| [rad]: the bars around the symbol, not the unit
            sym, _, unit = lab.partition(" [")
            lab = f"|{sym}| [{unit}"
        ax.set_ylabel(lab, fontsize=fontsize)
        ax.set_xlabel("t [s]", fontsize=fontsize)
        ax.set_xlim(min(float(r.t[0]) for r in results), max(float(r.t[-1]) for r in results))
        ax.grid(True, alpha=0.3)
    for ax in axes[len(joints):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7.5)
    fig.suptitle(title or f"Comparison of {signal}", fontsize=10)
    return fig
