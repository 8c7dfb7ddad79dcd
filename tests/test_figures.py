"""Every figure the report draws keeps its text on the canvas and its units on every axis.

"On the canvas": matplotlib's tight bounding box of the drawn figure (every artist, text
included) lies inside the figure's own box. "Units": every visible axis label ends with a unit in
brackets, e.g. "t [s]", "|e1| [rad]", "membership [-]".
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from scara_control.analysis import plots
from scara_control.analysis.claims import ON_REF
from scara_control.control.fuzzy import FuzzyGainScheduler, plot_membership_functions
from scara_control.experiments.reproduce import CASE_MATRIX
from scara_control.experiments.reproduce import figures as F
from scara_control.experiments.reproduce.cases import STARTS, build
from scara_control.experiments.reproduce.runs import Job, period_options, run_jobs

UNIT = re.compile(r"\[[^\]]+\]\s*$")


def check_figure(fig, name: str) -> None:
    FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    tight = fig.get_tightbbox(renderer)  # inches
    w, h = fig.get_size_inches()
    eps = 1e-6
    assert tight.x0 >= -eps and tight.y0 >= -eps and tight.x1 <= w + eps and tight.y1 <= h + eps, (
        f"{name}: text leaves the canvas: tight bbox {tight.bounds} in a {w:g} x {h:g} in figure")
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label:
                assert UNIT.search(label), f"{name}: axis label {label!r} has no unit"


@pytest.fixture(scope="module")
def state():
    """The figures' input for cases a, b, d1, u from both starts (short runs) and a small period sweep."""
    specs = {s.key: s for s in CASE_MATRIX}
    jobs, main = [], {}
    for key in ("a", "b", "d1", "u"):
        for start in STARTS:
            exp = build(specs[key], start, t_final=0.3)
            jobs += [Job((key, start), exp, i) for i in range(3)]
    sens_exp = build(specs["a"], ON_REF, t_final=0.3)
    sens_jobs = [Job(("sens", cdt), sens_exp, i, period_options(sens_exp, cdt), keep=False)
                 for i in range(3) for cdt in (1e-4, 2e-4, 5e-4)]
    for r in run_jobs(jobs):
        main[(r.tag[0], r.tag[1], r.controller)] = r
    sens: dict = {"a": {}}
    for r in run_jobs(sens_jobs):
        sens["a"].setdefault(r.controller, []).append((r.tag[1], r.metrics))
    return F.FigureState(runs=main, labels={k: k for k in ("a", "b", "u")}, sensitivity=sens,
                         scheduler=FuzzyGainScheduler.thesis())


def test_every_report_figure_keeps_its_text_on_the_canvas(state):
    tasks = F.figure_tasks(state, thesis_case="a", compare_cases=("a", "b", "u"))
    names = {t.name for t in tasks}
    assert {"thesis_FSMC_effort", "thesis_SMC_errors", "compare_b_on-reference_u", "sensitivity_tv", "fsmc_gain",
            "membership", "fuzzy_gain"} <= names
    for task in tasks:
        check_figure(task.build({"state": state, "thesis_case": "a"}), task.name)


def test_every_plot_kind_keeps_its_text_on_the_canvas(state):
    result = state.runs[("b", ON_REF, "FSMC")].result
    for kind in plots.PLOT_KINDS:
        figs = plots.plot_result(result, kind)
        for i, fig in enumerate(figs if isinstance(figs, list) else [figs]):
            check_figure(fig, f"{kind}[{i}]")
    runs = [state.runs[("u", ON_REF, n)].result for n in ("SMC", "SMC-exp", "FSMC")]
    for sig in ("u", "e", "ed", "s", "q", "k"):
        check_figure(plots.compare(runs, sig, logy=sig == "e", title="a title\nand a case label"), f"compare {sig}")


def test_membership_functions_have_units():
    fz = FuzzyGainScheduler.thesis()
    for i, fig in enumerate(plot_membership_functions(fz) + plot_membership_functions(fz, combined=True)):
        check_figure(fig, f"membership[{i}]")


def test_a_controller_keeps_its_colour_in_every_figure(state):
    runs = [state.runs[("a", ON_REF, n)].result for n in ("SMC", "SMC-exp", "FSMC")]
    for order in (runs, runs[::-1]):
        fig = plots.compare(order, "u")
        colours = {line.get_label(): line.get_color() for line in fig.axes[0].get_lines()}
        assert colours == {n: plots.CONTROLLER_COLORS[n] for n in ("SMC", "SMC-exp", "FSMC")}


def test_decimated_lines_keep_the_extremes(state):
    r = state.runs[("a", ON_REF, "SMC")].result
    t = np.linspace(0, 4, 40001)
    y = np.sign(np.sin(2 * np.pi * 2500 * t)) * (1 + t)  # a chattering signal whose envelope grows
    fig = plots.compare([r], "u")
    ax = fig.axes[0]
    ax.cla()
    plots._line(ax, t, y, color="k")
    (band,) = ax.collections
    verts = np.concatenate([p.vertices for p in band.get_paths()])
    assert verts[:, 1].max() == pytest.approx(y.max()) and verts[:, 1].min() == pytest.approx(y.min())
    assert len(ax.get_lines()[0].get_xdata()) == plots.MAX_POINTS // 2


def test_torque_caption_explains_when_two_curves_coincide(state):
    rel = F.torque_overlap(state, "a")
    tasks = {t.name: t for t in F.figure_tasks(state, thesis_case="a", compare_cases=("a",))}
    caption = tasks["compare_a_on-reference_u"].caption
    if np.any(rel < F.TORQUE_OVERLAP_REL):
        assert "SMC-exp's torque lies under FSMC's" in caption
    else:
        assert "lies under" not in caption


def test_a_decimated_chattering_line_is_its_mean_not_its_band_centre():
    """A +-1 switching with 80 % duty cycle (4 of every 5 samples at +1): its equivalent control is
    0.6 (= 0.8 - 0.2); the min-max band is [-1, 1], whose centre 0 would hide it."""
    from matplotlib.figure import Figure

    from scara_control.analysis.plots import MAX_POINTS, _line

    n = 50 * MAX_POINTS
    t = np.arange(n) * 1e-4
    y = np.where(np.arange(n) % 5 == 4, -1.0, 1.0)
    ax = Figure().add_subplot()
    _line(ax, t, y)
    (line,) = ax.get_lines()
    np.testing.assert_allclose(line.get_ydata(), 0.6, atol=1e-12)
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == -1.0 and band.max() == 1.0
