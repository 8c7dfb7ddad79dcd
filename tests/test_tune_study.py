"""scara tune end to end on a tiny study: the outputs, best.toml reproducing the tuned objective
values (through the config path and through ``scara simulate``), determinism, infeasible trials
and their reasons, and the held-out set sharing no sample with the training set."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import tomli_w

from scara_control.cli import main
from scara_control.experiments.config import apply_overrides, build_experiment, load_config
from scara_control.experiments.tune.problem import load_tuning, load_tuning_text
from scara_control.metrics import compute_metrics
from scara_control.sim.result import Result
from test_tune_common import TINY, write


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tiny")
    path = write(tmp)
    out = tmp / "out"
    assert main(["tune", str(path), "--out", str(out), "--quiet"]) == 0
    return path, out


def _objectives_by_hand(metrics: list[dict[str, np.ndarray]], refs: list[dict[str, np.ndarray]]) -> tuple[float, ...]:
    """TINY's objectives from per-sample metrics: accuracy = p95 over the samples of
    mean_j(max_abs_e_j / ref_j), chattering = the mean of mean_j(tv_per_s_j / ref_j), with ref_j
    the baseline's mean over the samples."""
    out = []
    for name, agg in (("max_abs_e", lambda v: np.percentile(v, 95)), ("tv_per_s", np.mean)):
        r = np.mean([m[name] for m in refs], axis=0)
        v = np.array([np.mean(m[name] / r) for m in metrics])
        out.append(float(agg(v)))
    return tuple(out)


def test_outputs_and_trial_count(tiny_run):
    _, out = tiny_run
    for f in ("trials.parquet", "pareto.csv", "holdout.csv", "best.toml", "tune.json", "report.html",
              "study.journal", "figures/history.png", "figures/pareto.png", "figures/holdout.png"):
        assert (out / f).is_file(), f
    trials = pd.read_parquet(out / "trials.parquet")
    assert (trials["state"] == "COMPLETE").sum() == 6 and len(trials) == 6
    assert trials["baseline_gains"].iloc[0]  # trial 0: the thesis's gains, enqueued
    summary = json.loads((out / "tune.json").read_text())
    # Trial 0 runs the baseline's gains through the trial path: the same values as the baseline's own run.
    np.testing.assert_allclose(trials.loc[0, ["value.accuracy", "value.chattering"]].to_numpy(float),
                               summary["baseline"]["values"], rtol=1e-12)
    pareto = pd.read_csv(out / "pareto.csv")
    assert set(pareto["number"]) <= set(trials["number"]) and len(pareto) >= 1
    holdout = pd.read_csv(out / "holdout.csv")
    assert holdout["candidate"].iloc[0] == "baseline"
    assert np.all(holdout["ci_low"] <= holdout["value"] + 1e-12)
    assert np.all(holdout["value"] <= holdout["ci_high"] + 1e-12)
    html = (out / "report.html").read_text()
    assert "Held-out comparison" in html and "data:image/png;base64" in html and "Verdict" in html


def test_best_toml_reproduces_the_training_objectives_through_the_config_path(tiny_run):
    path, out = tiny_run
    tuning = load_tuning(path)
    trials = pd.read_parquet(out / "trials.parquet")
    best = json.loads((out / "tune.json").read_text())["best"]["trial"]
    row = trials[trials["number"] == best].iloc[0]
    tuned, base = [], []
    for ov in tuning.training_set().overrides:
        # best.toml with the sample's changes, run by simulate() (not the batch), metrics after the run
        exp = load_config(out / "best.toml", overrides=ov)
        tuned.append(compute_metrics(exp.run(), exp.metrics))
        ref = build_experiment(apply_overrides(tuning.base_raw, ov), source="base")
        base.append(compute_metrics(ref.run(), ref.metrics))
    got = _objectives_by_hand(tuned, base)
    np.testing.assert_allclose(got, [row["value.accuracy"], row["value.chattering"]], rtol=1e-9, atol=0)


def test_best_toml_runs_under_scara_simulate_and_reproduces_a_nominal_study(tmp_path):
    text = TINY.split("[uncertainty]")[0]  # no uncertainty set: the objective is the nominal case
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--quiet", "--trials", "4"]) == 0
    html = (out / "report.html").read_text()
    assert "no held-out set" in html
    sim = tmp_path / "sim"
    assert main(["simulate", str(out / "best.toml"), "--out", str(sim), "--quiet"]) == 0
    tuned = Result.load(next(sim.glob("*.npz")))
    best_exp = load_config(out / "best.toml")
    (tmp_path / "base.toml").write_text(tomli_w.dumps(load_tuning(path).base_raw))
    assert main(["simulate", str(tmp_path / "base.toml"), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    base = Result.load(next((tmp_path / "b").glob("*.npz")))
    got = _objectives_by_hand([compute_metrics(tuned, best_exp.metrics)], [compute_metrics(base, best_exp.metrics)])
    best = json.loads((out / "tune.json").read_text())["best"]
    np.testing.assert_allclose(got, [best["values"]["accuracy"], best["values"]["chattering"]], rtol=1e-9, atol=0)


def test_same_seed_same_trials_other_seed_other_trials(tiny_run, tmp_path):
    path, out = tiny_run
    again = tmp_path / "again"
    other = tmp_path / "other"
    assert main(["tune", str(path), "--out", str(again), "--quiet"]) == 0
    assert main(["tune", str(path), "--out", str(other), "--quiet", "--seed", "4"]) == 0
    cols = lambda df: df[[c for c in df.columns if c.startswith(("param.", "value."))]]  # noqa: E731
    a, b, c = (pd.read_parquet(d / "trials.parquet") for d in (out, again, other))
    pd.testing.assert_frame_equal(cols(a), cols(b))
    assert not cols(a).iloc[1:].equals(cols(c).iloc[1:])  # trial 0 is the enqueued baseline in both


def test_existing_study_needs_resume_and_resume_checks_the_config(tiny_run, capsys):
    path, out = tiny_run
    assert main(["tune", str(path), "--out", str(out), "--quiet"]) == 2
    assert "already holds the study 'tiny' (6 trials); use --resume" in capsys.readouterr().err
    changed = ["--resume", "--set", "tune.gains.alpha.high=3.0"]
    assert main(["tune", str(path), "--out", str(out), "--quiet", *changed]) == 2
    err = capsys.readouterr().err
    assert "holds a different study 'tiny': tune.gains.alpha.high is 2.0 there and 3.0 here" in err
    # resuming a finished study runs nothing and writes the same trials
    before = pd.read_parquet(out / "trials.parquet")
    assert main(["tune", str(path), "--out", str(out), "--quiet", "--resume"]) == 0
    pd.testing.assert_frame_equal(before, pd.read_parquet(out / "trials.parquet"))
    # more trials: the total grows to the new number
    assert main(["tune", str(path), "--out", str(out), "--quiet", "--resume", "--trials", "8"]) == 0
    assert (pd.read_parquet(out / "trials.parquet")["state"] == "COMPLETE").sum() == 8


def test_infeasible_trials_are_recorded_with_their_reason(tmp_path, capsys):
    text = TINY.replace("[tune.gains.alpha]\nlow = 0.1\nhigh = 2.0", "[tune.gains.K1]\nlow = 1.0\nhigh = 64.0\n"
                        "per_joint = false\n[tune.gains.K2]\nlow = 3.0\nhigh = 65.0\nper_joint = false")
    text = text.replace('sampler = "tpe"', 'sampler = "random"').replace("trials = 6", "trials = 12")
    text = text.replace("[tune.sampler_options]\nn_startup_trials = 3\n", "")
    # start off the reference (the thesis's offset): high gains need high torques; a run whose |u| exceeds
    # 400 stops (diverged; the thesis's gains peak at 332 N m on q1), and peak |u| above 250 N m is infeasible
    text = text.replace("[simulation]\n", '[initial]\nstart = "offset"\n[simulation]\nu_bound = 400.0\n')
    text += '[[tune.constraints]]\nmetric = "peak_abs_u"\nmax = [250.0, 80.0, 200.0, 3.0]\n'
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--quiet"]) == 0
    t = pd.read_parquet(out / "trials.parquet")
    assert (t["state"] == "COMPLETE").sum() == 12
    bad = t[~t["feasible"]]
    assert len(bad) and all(bad["reason"].str.len() > 0) and all(t[t["feasible"]]["reason"] == "")
    reasons = " | ".join(bad["reason"])
    # K1 > K2 is refused by the fuzzy scheduler (the config layer's message, with its key path)
    assert "gains refused: controllers[0].fuzzy" in reasons and "K1" in reasons
    assert "runs diverged; first: sample" in reasons and "|u| exceeded the torque bound" in reasons
    assert "peak_abs_u" in reasons and "exceeds" in reasons
    # Optuna holds the constraint values: feasible trials have all <= 0, the others some > 0
    for _, r in t.iterrows():
        assert (max(r["constraints"]) <= 0) == r["feasible"]
    # a diverged or refused trial reports the penalty, never a NaN
    assert np.all(np.isfinite(t["value.accuracy"]))
    html = (out / "report.html").read_text()
    assert "Infeasible trials" in html and "gains refused" in html


def test_no_feasible_trial_means_no_best_toml(tmp_path):
    text = TINY + '[[tune.constraints]]\nmetric = "peak_abs_u"\nmax = 1e-3\n'
    out = tmp_path / "out"
    assert main(["tune", str(write(tmp_path, text)), "--out", str(out), "--quiet", "--trials", "3"]) == 0
    assert not (out / "best.toml").exists()
    assert "No trial was feasible" in (out / "report.html").read_text()
    t = pd.read_parquet(out / "trials.parquet")
    assert not t["feasible"].any() and t["reason"].str.contains("exceeds 0.001 N").all()


def test_the_held_out_set_shares_no_sample_with_the_training_set():
    tuning = load_tuning_text(TINY.replace("samples = 3", "samples = 40").replace("holdout_samples = 4",
                                                                                  "holdout_samples = 60"), "t.toml")
    train, hold = tuning.training_set(), tuning.holdout_set()
    assert len(train) == 40 and len(hold) == 60 and train.seed == 1 and hold.seed == 2
    keys = set(train.overrides[0])
    assert keys == {"robot.payload", "controllers[0].model_error.m2", "perturbations.seed"}
    for key in keys:  # no value of any parameter (nor any noise seed) is shared
        a = {json.dumps(o[key]) for o in train.overrides}
        b = {json.dumps(o[key]) for o in hold.overrides}
        assert len(a) == 40 and len(b) == 60 and not a & b, key
    # and the samples are what the experiments hold: payload on the plant, model error on the controller
    m4 = tuning.nominal.plant.robot.m4
    for ov, e in zip(hold.overrides, hold.experiments, strict=True):
        assert math.isclose(e.plant.robot.m4, m4 + ov["robot.payload"], rel_tol=1e-12)
        m2 = tuning.nominal.controllers[0].model.robot.m2
        assert math.isclose(e.controllers[0].model.robot.m2, m2 * (1 + ov["controllers[0].model_error.m2"]),
                            rel_tol=1e-12)
    assert train.model_only and hold.model_only  # the fast path applies: only the model differs


def test_the_fast_path_equals_the_config_path():
    tuning = load_tuning_text(TINY, "t.toml")
    train = tuning.training_set()
    ov = tuning.spec.overrides(dict.fromkeys(tuning.spec.param_names, 33.0) | {"alpha": 1.3})
    fast = train.controllers(ov)
    for ctrl, e in zip(fast, train.experiments, strict=True):
        slow = e.with_overrides(ov).controllers[0]
        for x, y in zip(ctrl.pack(), slow.pack(), strict=True):
            np.testing.assert_array_equal(x, y)


def test_pareto_set_is_optunas(tiny_run):
    """Our non-dominated filter against Optuna's own (study.best_trials), all trials being feasible."""
    from test_tune_common import load_study

    _, out = tiny_run
    trials = pd.read_parquet(out / "trials.parquet")
    assert trials["feasible"].all()
    ours = set(pd.read_csv(out / "pareto.csv")["number"])
    theirs = {t.number for t in load_study(out / "study.journal").best_trials}
    assert ours == theirs


def test_best_trial_rule_by_hand():
    from scara_control.experiments.tune.validate import pareto_mask, select_best

    v = np.array([[0.5, 1.2], [0.9, 0.95], [0.7, 0.99], [2.0, 0.5]])
    assert pareto_mask(v, ("minimize", "minimize")).tolist() == [True, True, True, True]
    assert pareto_mask(np.vstack([v, [0.95, 1.0]]), ("minimize", "minimize")).tolist()[-1] is False
    # ratios to the baseline (1, 1): rows 1 and 2 are no worse anywhere; log-sums -0.157 and -0.367
    assert select_best(v, [1.0, 1.0], ("minimize", "minimize")) == 2
    # none is no worse than (0.6, 0.9); worst ratios 1.333, 1.5, 1.167, 3.333: row 2
    assert select_best(v, [0.6, 0.9], ("minimize", "minimize")) == 2
    # a maximised objective uses the inverted ratio: row 3 (2.0 vs 1) is best on it
    assert select_best(v[:, :1], [1.0], ("maximize",)) == 3


def test_bootstrap_interval_of_a_mean():
    from scara_control.experiments.tune.spec import Objective
    from scara_control.experiments.tune.validate import bootstrap_interval

    x = np.random.default_rng(0).normal(0.0, 1.0, 400)
    lo, hi = bootstrap_interval(Objective("a", "rmse"), x, seed=1)
    # the normal-theory interval of the mean: mean +- 1.96 s / sqrt(n), half-width about 0.098
    half = 1.96 * np.std(x, ddof=1) / 20
    assert lo < x.mean() < hi
    assert abs((hi - lo) / 2 - half) < 0.15 * half
    assert bootstrap_interval(Objective("a", "rmse"), x, x, seed=1) == (0.0, 0.0)  # paired, identical


def test_an_sqlite_storage_resumed_to_more_trials(tmp_path):
    from test_tune_common import load_study

    path = write(tmp_path)
    db = tmp_path / "studies" / "tiny.db"
    args = ["tune", str(path), "--out", str(tmp_path / "out"), "--quiet", "--storage", str(db)]
    assert main([*args, "--trials", "3"]) == 0
    assert main([*args, "--trials", "5", "--resume"]) == 0
    study = load_study(db)
    assert [t.state.name for t in study.trials] == ["COMPLETE"] * 5
    assert "database sqlite:///" in (tmp_path / "out" / "report.html").read_text()
