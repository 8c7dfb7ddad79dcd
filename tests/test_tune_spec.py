"""scara tune: the [tune] and [uncertainty] tables - validation (one line, exit 2, the key path
and a did-you-mean), the search space, the objectives' arithmetic, and sentences from objects."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from scara_control.cli import main
from scara_control.experiments.config import ConfigError
from scara_control.experiments.tune.problem import load_tuning_text
from scara_control.experiments.tune.report import describe_problem
from scara_control.experiments.tune.spec import Constraint, Objective
from test_tune_common import TINY, write


def _change(old: str, new: str) -> str:
    if old not in TINY:
        raise AssertionError(f"{old!r} is not in the tiny config")
    return TINY.replace(old, new, 1)


@pytest.mark.parametrize(("text", "fragments"), [
    (_change("[tune.gains.lam]", "[tune.gains.lamda]"),
     ["tiny.toml: tune.gains.lamda: unknown gain of FSMC", "did you mean 'lam'?"]),
    (_change("[tune.gains.alpha]\nlow = 0.1\nhigh = 2.0", "[tune.gains.alpha]\nlow = 2.0\nhigh = 0.1"),
     ["tune.gains.alpha.high: must be greater than low = 2", "inverted"]),
    (_change("low = 10.0\nhigh = 60.0", "low = [10.0, 10.0, 10.0, 10.0]\nhigh = [60.0, 60.0, 5.0, 60.0]"),
     ["tune.gains.lam.high[2]: must be greater than low = 10"]),
    (_change('metric = "tv_per_s"', 'metric = "tv_per_sec"'),
     ["tune.objectives[1].metric: unknown metric \"tv_per_sec\"", "did you mean 'tv_per_s'?"]),
    (_change('metric = "tv_per_s"', 'metric = "hf_power_fraction"'),
     ["tune.objectives[1].metric", "needs the whole torque series"]),
    (_change('sampler = "tpe"', 'sampler = "tpee"'),
     ["tune.sampler: expected one of \"tpe\", \"nsga2\", \"cmaes\", \"random\"", "did you mean 'tpe'?"]),
    (_change('sampler = "tpe"', 'sampler = "cmaes"'),
     ["tune.sampler: CMA-ES optimises one objective and this study has 2"]),
    (_change("trials = 6", "trails = 6"), ["tune.trails: unknown key (did you mean 'trials'?)"]),
    (_change("n_startup_trials = 3", "population_size = 3"),
     ["tune.sampler_options.population_size: unknown key"]),
    (_change("[tune.gains.lam]\nlow = 10.0", "[tune.gains.lam]\nlog = true\nlow = -1.0").replace(
        "log = true\nlow = -1.0\nhigh = 60.0\nlog = true", "low = -1.0\nhigh = 60.0\nlog = true"),
     ["tune.gains.lam.low: must be positive for a log-scale search"]),
    (_change("[tune.gains.N]\nlow = 20.0", "[tune.gains.N]\nlow = 0.0"),
     ["tune.gains.N.low: [0.0, 0.0, 0.0, 0.0] does not apply: controllers[0].fuzzy.N", "positive"]),
    (_change("[tune.gains.alpha]\nlow = 0.1\nhigh = 2.0", "[tune.gains.alpha]\nlow = 0.1\nhigh = 2.0\n"
             "per_joint = true"),
     ["tune.gains.alpha.per_joint: alpha is one number in FSMC"]),
    (_change("seed = 1\n", "seed = 1\nholdout_seed = 1\n"), ["uncertainty.holdout_seed: must differ from seed = 1"]),
    (_change('key = "robot.payload"', 'key = "robot.paylod"'),
     ["uncertainty sample 0 (robot.paylod = ", "robot.paylod: unknown key (did you mean 'payload'?)"]),
    (_change('distribution = "uniform"\nlow = 0.0\nhigh = 5.0', 'distribution = "uniform"\nlow = 5.0\nhigh = 1.0'),
     ["uncertainty.parameters[0].high: must be greater than low"]),
    (_change("[tune]", "[tunes]\n[tune]"), ["tiny.toml: tunes: unknown key (did you mean 'tune'?)"]),
    (_change("seed = 1\n", 'seed = 1\nsampler = "sobl"\n'), ["uncertainty.sampler: expected one of", "'sobol'"]),
    (_change('[[controllers]]', '[[controllers]]\ntype = "SMC"\n[[controllers]]'),
     ["controllers: a tuning config has exactly one [[controllers]] table", "got 2"]),
    (_change('name = "chattering"', 'name = "accuracy"'), ["tune.objectives[1].name: 'accuracy' is already"]),
    (TINY.split("[tune]")[0], ["tune: missing required table [tune]"]),
])
def test_bad_tuning_configs_are_one_line_exit_2(tmp_path, capsys, text, fragments):
    path = write(tmp_path, text)
    assert main(["tune", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("scara: error: ") and len(err.strip().splitlines()) == 1, err
    for f in fragments:
        assert f in err, err
    assert not (tmp_path / "out").exists()  # nothing ran


def test_a_discrete_uncertainty_set_that_repeats_a_training_sample_is_refused():
    text = TINY.replace('distribution = "uniform"\nlow = 0.0\nhigh = 5.0',
                        'distribution = "choice"\nvalues = [0.0, 5.0]')
    text = text.replace('distribution = "uniform"\nlow = -0.2\nhigh = 0.2', 'distribution = "choice"\nvalues = [0.1]')
    text = text.replace('[perturbations.disturbance]\nkind = "sine"\namplitude = [1.0, 1.0, 1.0, 0.05]\n'
                        'frequency = 2.0\n', "")
    tuning = load_tuning_text(text, "d.toml")
    with pytest.raises(ConfigError, match=r"d.toml: uncertainty: held-out sample \d is training sample \d"):
        tuning.holdout_set()


def test_search_space_and_overrides():
    t = load_tuning_text(TINY, "tiny.toml")
    spec = t.spec
    assert spec.param_names == ("lam.q1", "lam.q2", "lam.d3", "lam.q4", "N.q1", "N.q2", "N.d3", "N.q4", "alpha")
    params = dict.fromkeys(spec.param_names, 25.0) | {"alpha": 0.5, "lam.d3": 40.0}
    assert spec.overrides(params) == {"controllers[0].lam": [25.0, 25.0, 40.0, 25.0],
                                      "controllers[0].fuzzy.N": [25.0] * 4, "controllers[0].alpha": 0.5}
    # The thesis's ch. 5 gains (lam = [30, 30, 35, 35], N = [120, 120, 80, 65], alpha = 0.8) lie inside.
    assert spec.baseline_params() == {"lam.q1": 30.0, "lam.q2": 30.0, "lam.d3": 35.0, "lam.q4": 35.0,
                                      "N.q1": 120.0, "N.q2": 120.0, "N.d3": 80.0, "N.q4": 65.0, "alpha": 0.8}
    shared = load_tuning_text(TINY.replace("high = 200.0", "high = 200.0\nper_joint = false"), "s.toml").spec
    assert shared.param_names[4] == "N" and shared.baseline_params() is None  # N differs between joints


def test_objective_arithmetic_by_hand():
    m = np.array([[1.0, 2.0, 3.0, 4.0], [2.0, 2.0, 6.0, 0.0], [4.0, 2.0, 3.0, 8.0]])
    ref = np.array([2.0, 2.0, 3.0, 4.0])
    o = Objective("a", "max_abs_e", over_samples="mean", weights=(1.0, 1.0, 2.0, 0.0))
    # normalised weights (0.25, 0.25, 0.5, 0): sample 0: 0.25*0.5 + 0.25*1 + 0.5*1 = 0.875
    # sample 1: 0.25*1 + 0.25*1 + 0.5*2 = 1.5; sample 2: 0.25*2 + 0.25*1 + 0.5*1 = 1.25
    v = o.per_sample(m, ref)
    np.testing.assert_allclose(v, [0.875, 1.5, 1.25], rtol=1e-15)
    assert o.aggregate(v) == pytest.approx((0.875 + 1.5 + 1.25) / 3, rel=1e-15)
    assert Objective("a", "max_abs_e", over_samples="worst").aggregate(v) == 1.5
    assert Objective("a", "lyapunov_fraction", over_samples="worst", direction="maximize").aggregate(v) == 0.875
    # p95 with linear interpolation over the sorted (0.875, 1.25, 1.5): 1.25 + 0.9 * 0.25 = 1.475
    assert Objective("a", "max_abs_e", over_samples="p95").aggregate(v) == pytest.approx(1.475, rel=1e-15)
    raw = Objective("b", "max_abs_e", weights=(1.0, 0.0, 0.0, 2.0), normalize=False)
    np.testing.assert_allclose(raw.per_sample(m, None), [9.0, 2.0, 20.0])
    assert raw.unit() == "rad" and Objective("c", "max_abs_e", normalize=False).unit() == "mixed units"


def test_constraint_reports_the_worst_excess():
    c = Constraint("peak_abs_u", (100.0, 50.0, float("inf"), 1.0))
    ok, why = c.check(np.array([[90.0, 40.0, 1e6, 0.5]]))
    assert ok <= 0 and why == ""
    bad, why = c.check(np.array([[90.0, 40.0, 0.0, 0.5], [120.0, 40.0, 0.0, 1.5]]))
    assert bad == pytest.approx(0.5)  # q4: (1.5 - 1) / 1 beats q1's (120 - 100) / 100
    assert "peak_abs_u q4 = 1.5 N m exceeds 1 N m on sample 1 (1 of 2 samples over a limit)" in why


def test_sentences_come_from_the_objects():
    a = " ".join(describe_problem(load_tuning_text(TINY, "a.toml")))
    b = " ".join(describe_problem(load_tuning_text(
        TINY.replace('model = "rigid-body"', 'model = "thesis"').replace("gravity = true", "gravity = false")
        .replace("samples = 3", "samples = 2"), "b.toml")))
    assert "Plant: rigid-body model" in a and "Plant: thesis model" in b
    assert "gravity compensation on" in a and "gravity compensation off" in b
    assert "Training: 3 samples (seed 1)" in a and "Training: 2 samples (seed 1)" in b
    assert "the sweep's 'sobol' sampler" in a
    lhs = TINY.replace("seed = 1\n", 'seed = 1\nsampler = "lhs"\n')
    d = " ".join(describe_problem(load_tuning_text(lhs, "d.toml")))
    assert "the sweep's 'lhs' sampler" in d
    assert "robot.payload ~ uniform(0, 5)" in a
    assert "lam = [30, 30, 35, 35]" in a  # the baseline, read from the built controller
    assert "Baseline (the 'thesis' preset's gains," in a
    c = " ".join(describe_problem(load_tuning_text(TINY.replace('preset = "thesis"\ngravity', 'gravity'), "c.toml")))
    assert "Baseline (the FSMC defaults," in c


def test_the_cli_does_not_import_optuna():
    code = ("import sys; from scara_control.cli import build_parser; build_parser().parse_args(['tune', 'x.toml']); "
            "print('optuna' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
