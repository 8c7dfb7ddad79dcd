"""`scara reproduce` end to end on a short horizon; labels from objects; the case matrix; `scara animate`."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from html import escape as html_escape

import numpy as np
import pytest

from scara_control.analysis.claims import CLAIMS, OFFSET, ON_REF, VERDICTS
from scara_control.cli import main
from scara_control.experiments.config import load_preset
from scara_control.experiments.reproduce import CASE_MATRIX, CaseSpec, reproduce
from scara_control.experiments.reproduce.cases import STARTS, build
from scara_control.experiments.reproduce.runs import Job, run_jobs
from scara_control.metrics import METRIC_NAMES, compute_metrics

SPECS = {s.key: s for s in CASE_MATRIX}


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    import contextlib
    import io

    out = tmp_path_factory.mktemp("report")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):  # not --quiet: the progress bar and the verdict summary
        assert main(["reproduce", "--out", str(out), "--t-final", "0.3"]) == 0
    (out / "stdout.txt").write_text(printed.getvalue())
    return out


def test_the_command_prints_every_verdict(report_dir):
    printed = (report_dir / "stdout.txt").read_text()
    claims = json.loads((report_dir / "claims.json").read_text())["claims"]
    for c in claims:
        assert re.search(rf"^  {re.escape(c['key'])} +{re.escape(c['verdict'])}$", printed, re.M), c["key"]
    assert f"wrote {report_dir / 'report.html'}" in printed


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_reproduce_writes_report_tables_and_figures(report_dir):
    html = (report_dir / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "data:image/png;base64," in html
    assert "src=\"figures/" not in html and "http://" not in html.replace("http://www.w3.org", "")  # self-contained
    data = json.loads((report_dir / "claims.json").read_text())
    assert [c["key"] for c in data["claims"]] == [c.key for c in CLAIMS]
    assert all(c["verdict"] in VERDICTS for c in data["claims"])
    for c in data["claims"]:
        assert html_escape(c["claim"]) in html
        assert set(c["per_case"]) <= {*data["cases"], "law"}
    rows = _csv(report_dir / "metrics.csv")
    assert list(rows[0])[:7] == ["run", "metric", "joint", "value", "unit", "dt", "control_dt"]
    assert {"controller_model", "gravity", "perturbations", "start", "case"} <= set(rows[0])
    # 6 cases x 2 starts x 3 controllers x every metric x 4 joints
    assert len(rows) == len(CASE_MATRIX) * 2 * 3 * len(METRIC_NAMES) * 4
    # --save-runs main (the default): the on-reference runs of the cases drawn in the comparison figures
    shown = [s.key for s in CASE_MATRIX if s.role == "claims" and s.figures]
    assert sorted(p.name for p in (report_dir / "runs").glob("*.npz")) == sorted(
        f"{k}_{ON_REF}_{c}.npz" for k in shown for c in ("SMC", "SMC-exp", "FSMC"))
    sens = _csv(report_dir / "sensitivity.csv")
    n_sens = sum(s.sensitivity for s in CASE_MATRIX)
    assert len(sens) == n_sens * 3 * 7 * 6 * 4
    assert (report_dir / "report.html").stat().st_size < 10e6


def test_case_b_is_the_thesis_controllers_on_the_rigid_body_plant(report_dir):
    rows = _csv(report_dir / "metrics.csv")
    b = [r for r in rows if r["run"] == "b/on-reference/FSMC" and r["metric"] == "max_abs_e"]
    assert {r["plant_model"] for r in b} == {"rigid-body"}
    assert {r["controller_model"] for r in b} == {"thesis"}
    assert {r["gravity"] for r in b} == {"False"}
    assert {r["start"] for r in b} == {"on the reference"}


def test_case_b_fsmc_errors_match_the_independent_simulation():
    """Done-when of issue 9: FSMC on the rigid-body plant with the thesis's equations as its model,
    gravity dropped, on-reference start, 4 s, dt = control_dt = 1e-4 s, RK4. The expected values
    were computed independently (a separate NumPy + Pinocchio simulation, issue 9): max |e| =
    1.41e-4 rad (q1), 3.87e-4 rad (q2), 1.40e-2 m (d3); checked to 5 %."""
    exp = build(SPECS["b"], ON_REF)
    assert exp.t_final == 4.0 and exp.options.dt == exp.options.control_dt == 1e-4 and exp.options.integrator == "rk4"
    fsmc = [i for i, c in enumerate(exp.controllers) if c.name == "FSMC"][0]
    assert exp.plant.name == "rigid-body" and exp.controllers[fsmc].model.name == "thesis"
    assert exp.controllers[fsmc].gravity is False
    (run,) = run_jobs([Job(("b",), exp, fsmc, keep=False)], threads=1)
    np.testing.assert_allclose(run.metrics["max_abs_e"][:3], [1.41e-4, 3.87e-4, 1.40e-2], rtol=0.05)
    assert "controller model: thesis equations" in run.case.label()
    assert run.case.label().startswith("rigid-body plant")


@pytest.mark.parametrize(("key", "model"), [("a", "thesis"), ("c", "rigid-body")])
def test_cases_that_existed_give_the_same_metrics(key, model):
    """The former 'thesis' and 'rigid-body' columns (presets thesis / thesis-offset with
    plant.model overridden, default MetricOptions) are cases (a) and (c): same metrics to 1e-12."""
    for start, preset in ((ON_REF, "thesis"), (OFFSET, "thesis-offset")):
        old = load_preset(preset, overrides={"plant.model": model, "simulation.t_final": 0.6})
        new = build(SPECS[key], start, t_final=0.6)
        runs = run_jobs([Job((i,), new, i, keep=False) for i in range(3)], threads=2)
        for i, run in enumerate(runs):
            ref = compute_metrics(old.run(i), old.metrics)
            for name in METRIC_NAMES:
                np.testing.assert_allclose(run.metrics[name], ref[name], rtol=1e-12, atol=1e-300, equal_nan=True,
                                           err_msg=f"{key} {start} {run.controller} {name}")


def test_changing_the_controllers_model_changes_every_label(tmp_path):
    """Labels come from the objects: one case whose controllers use the rigid-body equations on the
    thesis plant; the report text, metrics.csv and the figure titles all say so."""
    base = dict(t_final=0.2, quiet=True, fmt="svg", sensitivity=(1e-4, 2e-4, 5e-4), alternatives=False,
                save_runs=False)
    a = reproduce(tmp_path / "a", cases=(CaseSpec("x", "thesis"),), **base)
    b = reproduce(tmp_path / "b", cases=(CaseSpec("x", "thesis", {"controllers[*].model": "rigid-body"}),), **base)
    for out, words, short in ((a, "controller model: thesis equations", "thesis model"),
                              (b, "controller model: rigid-body equations", "rigid-body model")):
        html = out.report.read_text()
        assert f"thesis plant; {words}" in html
        rows = _csv(out.report.parent / "metrics.csv")
        assert {r["controller_model"] for r in rows} == {short.split()[0]}
        assert all(words in r["case"] for r in rows)
        svg = (out.report.parent / "figures" / "thesis_FSMC_effort.svg").read_text()
        assert f"thesis plant, {short}" in svg  # the figure's title (SVG text)
        assert json.loads((out.report.parent / "claims.json").read_text())["cases"]["x"].startswith(
            f"thesis plant; {words}")
    assert "rigid-body equations" not in a.report.read_text()


def test_every_case_runs_from_both_starts():
    for spec in CASE_MATRIX:
        exps = [build(spec, s, t_final=0.2) for s in STARTS]
        assert not np.allclose(exps[0].q0, exps[1].q0)
        assert exps[0].metrics.t_ss == 0.1


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["reproduce", "--model", "ideal"], "invalid choice: 'ideal'"),
        (["reproduce", "--t-final", "-1"], "expected a positive number"),
        (["reproduce", "--format", "jpg"], "invalid choice: 'jpg'"),
        (["reproduce", "--save-runs", "some"], "invalid choice: 'some'"),
        (["animate", "missing.npz"], "no result file at missing.npz"),
    ],
)
def test_bad_arguments(argv, fragment, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "scara_control.cli", *argv], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 2
    assert fragment in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_an_error_after_the_first_case_stops_the_figure_worker_already_started(tmp_path, monkeypatch):
    """The fuzzy sets' figures start in a worker once the first case is built: a case that does
    not build later on (here the period sweep's) still fails with its own error, and the worker
    is stopped (its rendering closed) before the error leaves ``reproduce``."""
    import scara_control.experiments.reproduce as rp
    from scara_control.experiments.reproduce import figures as F

    build = rp.build

    def failing_build(spec, start, *, t_final=None, extra=None):
        if t_final is not None:  # only the sweep's builds get a horizon here
            raise ValueError("the sweep's case does not build")
        return build(spec, start, t_final=t_final, extra=extra)

    started, closed = [], []
    init, close = F.Rendering.__init__, F.Rendering.close

    def recorded_init(self, *args, **kwargs):
        started.append(self)
        init(self, *args, **kwargs)

    def recorded_close(self):
        closed.append(self)
        close(self)

    monkeypatch.setattr(rp, "build", failing_build)
    monkeypatch.setattr(F.Rendering, "__init__", recorded_init)
    monkeypatch.setattr(F.Rendering, "close", recorded_close)
    with pytest.raises(ValueError, match="the sweep's case does not build"):
        reproduce(tmp_path, models=("thesis",), quiet=True, alternatives=False, sensitivity=(1e-4,))
    assert len(started) == 1 and closed == started


def test_reproduce_is_deterministic(tmp_path):
    kw = dict(t_final=0.2, quiet=True, models=("thesis",), sensitivity=(1e-4, 2e-4, 5e-4), alternatives=False,
              save_runs=False)
    reproduce(tmp_path / "1", **kw)
    # everything in one process (and runs/ written this time): the same numbers and figures
    reproduce(tmp_path / "2", **{**kw, "workers": 0, "save_runs": "main"})
    for f in ("claims.json", "metrics.csv", "sensitivity.csv", "alternatives.csv", "robust_terms.csv"):
        assert (tmp_path / "1" / f).read_text() == (tmp_path / "2" / f).read_text()
    figures = [sorted(p.name for p in (tmp_path / d / "figures").iterdir()) for d in ("1", "2")]
    assert figures[0] == figures[1] and any(n.startswith("sensitivity_") for n in figures[0])
    assert not list((tmp_path / "1" / "runs").glob("*.npz"))  # save_runs=False: none
    assert list((tmp_path / "2" / "runs").glob("*.npz"))


def test_animate_a_saved_run(report_dir, tmp_path):
    run = report_dir / "runs" / "a_on-reference_FSMC.npz"
    out = tmp_path / "fsmc.gif"
    assert main(["animate", str(run), "--out", str(out), "--fps", "10"]) == 0
    assert out.stat().st_size > 10_000


# ---------------------------------------------------------------------------- the computed abstract
def _abstract_inputs(fsmc_b_e=(4.2e-4, 3.9e-4, 1.4e-2, 4.2e-4), fsmc_hf=1e-4, u_share=0.3, nominal_share=0.0):
    """Hand-made runs of four cases (their Case objects decide nominal or not) and their verdicts."""
    from scara_control.analysis.claims import CaseEvidence, Evidence, evaluate_claims
    from scara_control.experiments.reproduce.runs import Run
    from scara_control.metrics import Metrics
    from scara_control.metrics.cases import Case

    def m(**v):
        base = {n: np.full(4, 1.0) for n in METRIC_NAMES}
        base.update({k: np.broadcast_to(np.asarray(x, float), (4,)).copy() for k, x in v.items()})
        return Metrics(base, {"dt": 1e-4, "control_dt": 1e-4})

    cases = {"a": Case("thesis", "thesis", False), "b": Case("rigid-body", "thesis", False),
             "c": Case("rigid-body", "rigid-body", False),
             "u": Case("rigid-body", "rigid-body", False, model_error=(("m4", 3.0, 5.0),),
                       perturbations=("disturbance sine 2 Hz",))}
    fsmc_e = {"a": (2.3e-7, 1.5e-7, 4.9e-3, 2.3e-7), "b": fsmc_b_e, "c": (1.5e-7, 1.6e-7, 3.5e-3, 2.3e-7),
              "u": (3e-4, 3e-4, 3e-3, 3e-4)}
    main, ev = {}, {}
    for key, case in cases.items():
        per_start = {}
        for start in STARTS:
            smc_e = (1e-5, 1e-5, 1e-5, 1e-5)
            runs = {"SMC": m(max_abs_e=smc_e, max_abs_e_ss=smc_e, hf_power_fraction=0.9, peak_abs_u=400.0),
                    "SMC-exp": m(max_abs_e=2e-3, max_abs_e_ss=2e-3, hf_power_fraction=1e-4, peak_abs_u=50.0),
                    "FSMC": m(max_abs_e=fsmc_e[key], max_abs_e_ss=fsmc_e[key], hf_power_fraction=fsmc_hf,
                              peak_abs_u=50.0)}
            per_start[start] = runs
            nominal = key in ("a", "c")
            for name, met in runs.items():
                share = (np.array([nominal_share, 0.0, 0.14, 0.0]) if nominal else np.full(4, u_share))
                k = np.array([118.7, 118.7, 38.0, 64.3])
                act = {"k_min": k if name != "FSMC" or nominal else 0.5 * k, "k_max": k,
                       "switching_share": share, "proportional_share": share}
                main[(key, start, name)] = Run((key, start), name, case, None, met, act)
        ev[key] = CaseEvidence(case.label(), per_start)
    verdicts = evaluate_claims(Evidence(ev))
    return verdicts, main, list(cases), {k: c.short() for k, c in cases.items()}


def test_the_abstract_is_computed_from_verdicts_and_metrics():
    from scara_control.analysis.claims import CLAIMS
    from scara_control.experiments.reproduce.abstract import abstract

    (s1, s2, s3), detail = abstract(*_abstract_inputs())
    assert s1.startswith("Of the thesis's 10 claims, checked on 4 cases")
    assert "the exponential reaching law removes chattering" in s1 and "chattering_removed" not in s1
    assert not any(c.key in s1 for c in CLAIMS)  # titles, never keys
    # FSMC's max |e| per joint group against 1e-5 rad / 1e-4 m: case (b) revolute 4.2e-4 rad is
    # log10(4.2e-4 / 1e-5) = 1.62 decades worse; quill 1.4e-2 m is log10(140) = 2.15 decades worse
    assert "on the real robot (b), 4.2e-4 rad on the revolute joints (1.6 decades worse)" in s2
    assert "1.4e-2 m on the quill (2.1 decades worse)" in s2
    assert "(a), 2.3e-7 rad on the revolute joints (1.6 decades better)" in s2  # log10(2.3e-7 / 1e-5) = -1.64
    # nominal cases found from the objects: (a) and (c); the others are under uncertainty
    assert "In the nominal cases (a) and (c)" in s3 and "under model error or disturbance (b) and (u)" in s3
    assert "the switching term gives up to 30 % of |u|" in s3 and "k_fuz varies by up to 50 %" in s3
    # nominal: the revolute joints' switching share is exactly 0 (exp(-alpha/|s|) underflows)
    assert "(the switching term is exactly zero at every step, k_fuz varies by at most 0 %" in s3
    assert "sign-SMC tracks better than FSMC (16 of 16 max |e| checks)" in s3
    assert "Per case" in detail

    # a metric moved: case (b)'s FSMC within half a decade of the claim -> "as claimed"
    _, s2b, _ = abstract(*_abstract_inputs(fsmc_b_e=(2e-5, 2e-5, 2e-4, 2e-5)))[0]
    assert "on the real robot (b), 2.0e-5 rad on the revolute joints (as claimed)" in s2b
    # a verdict moved: FSMC's torque chatters -> "removes chattering" no longer holds in every case
    s1c = abstract(*_abstract_inputs(fsmc_hf=0.9))[0][0]

    def everywhere(sentence):
        return re.search(r"\d+ holds? in every case \(([^)]*)\)", sentence).group(1).split("; ")

    assert "the exponential reaching law removes chattering" in everywhere(s1)
    assert "the exponential reaching law removes chattering" not in everywhere(s1c)
    assert "the exponential reaching law removes chattering" in s1c  # now in another group
    # the robust terms' activity moved
    s3d = abstract(*_abstract_inputs(u_share=0.05))[0][2]
    assert "the switching term gives up to 5 % of |u|" in s3d
    s3e = abstract(*_abstract_inputs(nominal_share=2e-6))[0][2]
    assert "(the switching term gives at most 0.0002 % of |u|, k_fuz" in s3e


def test_worker_processes_give_the_same_metrics_as_this_process():
    """A metrics-only job run in a forked worker (JobPool.submit) and the same job run here give
    bit-identical metrics: the workers share the code and the kernels, only the process differs."""
    from scara_control.experiments.reproduce.runs import JobPool, period_options

    exp = build(SPECS["u"], OFFSET, t_final=0.2)
    jobs = [Job(("x", i, cdt), exp, i, period_options(exp, cdt), keep=False) for i in range(3) for cdt in (1e-4, 2e-4)]
    here = {j.tag: r for j, r in zip(jobs, run_jobs(jobs, threads=1), strict=True)}
    with JobPool(2) as pool:
        pool.submit(jobs)
        there = {r.tag: r for r in pool.results()}
    assert set(there) == set(here)
    for tag, r in here.items():
        for name in METRIC_NAMES:
            np.testing.assert_array_equal(there[tag].metrics[name], r.metrics[name], err_msg=f"{tag} {name}")
        assert there[tag].case == r.case
