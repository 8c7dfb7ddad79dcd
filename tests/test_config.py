"""Experiment configs (TOML): the example and presets build the Python API's objects, every error
is one line naming the file and key, overrides, model mismatch, and ``scara simulate`` / ``init``
end to end."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from scara_control import (
    SMC,
    ComputedTorque,
    ExponentialSMC,
    FuzzySMC,
    MetricOptions,
    Result,
    RigidBodyDynamics,
    Robot,
    SimOptions,
    ThesisDynamics,
    simulate,
    thesis_reference,
    thesis_scenario,
)
from scara_control.cli import main
from scara_control.experiments.config import (
    EXAMPLE_CONFIG,
    PRESETS,
    ConfigError,
    apply_overrides,
    load_config,
    load_config_text,
    load_preset,
    parse_overrides,
)
from scara_control.experiments.run import run_experiment

SHORT = {"simulation.t_final": 0.05}

# A minimal valid config; the error cases below append to it or replace parts of it.
BASE = """\
[[controllers]]
type = "SMC"
preset = "thesis"

[simulation]
t_final = 0.05
"""

JOINTS = """\
[reference]
type = "joint"
[[reference.joints]]
profile = "quintic"
p0 = 0.0
pf = {pf}
t0 = 0.0
tf = 0.04
[[reference.joints]]
profile = "constant"
p = 0.0
[[reference.joints]]
profile = "constant"
p = 0.1
[[reference.joints]]
profile = "constant"
p = 0.0
"""


def same_controller(a, b) -> bool:
    """Same law, gains, model and fuzzy system: every array the compiled kernel reads is equal."""
    return type(a) is type(b) and all(np.array_equal(x, y) for x, y in zip(a.pack(), b.pack(), strict=True))


# ------------------------------------------------------------------------------ example and presets
def test_example_config_builds_the_python_api_objects():
    exp = load_config_text(EXAMPLE_CONFIG)
    assert exp.name == "thesis-fsmc"
    assert exp.robot == Robot.thesis()
    assert exp.plant == ThesisDynamics(Robot.thesis())
    (ctrl,) = exp.controllers
    expected = FuzzySMC.thesis(ThesisDynamics(Robot.thesis()))
    assert same_controller(ctrl, expected)
    assert ctrl.name == "FSMC" and ctrl.scheduler == expected.scheduler and ctrl.model == expected.model
    assert (ctrl.lam, ctrl.Q, ctrl.alpha, ctrl.gravity) == (expected.lam, expected.Q, expected.alpha, False)
    t = np.linspace(0.0, 4.0, 97)
    for got, want in zip(exp.reference(t), thesis_reference()(t), strict=True):
        np.testing.assert_array_equal(got, want)
    q0, qd0 = thesis_scenario().initial_state()
    np.testing.assert_array_equal(exp.q0, q0)
    np.testing.assert_array_equal(exp.qd0, qd0)
    assert exp.t_final == 4.0
    assert exp.options == SimOptions(dt=1e-4, control_dt=1e-4, integrator="rk4", limit_margin=0.25, u_bound=1e6)
    assert exp.metrics == MetricOptions(t_ss=None, band=0.01, hf_cutoff=25.0)
    assert exp.output["format"] == "png" and exp.output["save"] == ("npz",)
    # Its perturbation tables are all neutral: the run equals the unperturbed Python API run.
    short = load_config_text(EXAMPLE_CONFIG, overrides=SHORT)
    a = short.run(0)
    b = simulate(ThesisDynamics(Robot.thesis()), expected, thesis_reference(), 0.05)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.u, b.u)
    json.dumps(exp.describe(), allow_nan=False)  # plain, strict JSON


def test_thesis_presets_match_the_python_api():
    assert set(PRESETS) >= {"thesis", "thesis-offset"}
    model = ThesisDynamics(Robot.thesis())
    for name, start in (("thesis", "on-reference"), ("thesis-offset", "offset")):
        exp = load_preset(name)
        assert exp.name == name and exp.controller_names == ("SMC", "SMC-exp", "FSMC")
        for got, want in zip(exp.controllers, (SMC.thesis(model), ExponentialSMC.thesis(model),
                                               FuzzySMC.thesis(model)), strict=True):
            assert same_controller(got, want)
        q0, qd0 = thesis_scenario(start).initial_state()
        np.testing.assert_array_equal(exp.q0, q0)
        np.testing.assert_array_equal(exp.qd0, qd0)
        assert exp.t_final == 4.0 and exp.options.control_dt == exp.options.dt == 1e-4
        assert exp.output["plots"] == ("overview",)
    with pytest.raises(ConfigError, match=r"unknown preset 'thesys' \(did you mean 'thesis'\?\)"):
        load_preset("thesys")


def test_run_by_index_or_name_is_the_same_simulation():
    exp = load_preset("thesis-offset", overrides={"simulation.t_final": 0.02})
    a, b = exp.run(2), exp.run("FSMC")
    assert a.label == "FSMC" and a.ok
    np.testing.assert_array_equal(a.u, b.u)
    with pytest.raises(ValueError, match="no controller named 'CT'"):
        exp.run("CT")


# ------------------------------------------------------------------------------ errors
ERRORS = [
    # (what, config text, expected start of the message after "config.toml: ", fragment)
    ("unknown top-level key", 'nmae = "x"\n' + BASE, "nmae: unknown key", "did you mean 'name'?"),
    ("unknown nested key", BASE + "[robot]\nm_1 = 3.0\n", "robot.m_1: unknown key", "did you mean 'm1'?"),
    ("unknown key in a controller", BASE + '[[controllers]]\ntype = "CT"\nKpp = 3\n',
     "controllers[1].Kpp: unknown key", "did you mean 'Kp'?"),
    ("gain of another type", '[[controllers]]\ntype = "SMC"\nalpha = 0.5\n', "controllers[0].alpha: SMC has no gain",
     "its gains: lam, Q, K"),
    ("wrong type", BASE + 'dt = "fast"\n', "simulation.dt: expected a number, got \"fast\"", ""),
    ("bool is not a number", BASE + "[robot]\nm1 = true\n", "robot.m1: expected a number, got true", ""),
    ("wrong shape", '[[controllers]]\ntype = "SMC"\nQ = [1, 2, 3]\n', "controllers[0].Q: expected 4 numbers",
     "got 3 numbers"),
    ("non-positive mass", BASE + "[robot]\nm1 = 0.0\n", "robot.m1: m1 must be positive, got 0.0", ""),
    ("bad choice", BASE + '[plant]\nmodel = "rigid"\n', 'plant.model: expected one of "thesis", "rigid-body"',
     "did you mean 'rigid-body'?"),
    ("bad controller type", '[[controllers]]\ntype = "FMSC"\n', "controllers[0].type: expected one of", "FSMC"),
    ("unreachable Cartesian line", BASE + '[reference]\ntype = "cartesian-line"\nstart = [1.2, 0.0, 0.0, 0.0]\n'
     "end = [0.5, 0.2, -0.1, 0.0]\ntf = 1.0\n", "reference: ", "outside the reachable annulus"),
    ("unreachable Cartesian circle", BASE + '[reference]\ntype = "cartesian-circle"\ncenter = [0.8, 0.0]\n'
     "radius = 0.2\nz = -0.1\nperiod = 2.0\n", "reference: ", "outside the reachable annulus"),
    ("joint reference outside the limits", BASE + JOINTS.format(pf=3.0), "reference: q1 = ",
     "outside its joint limits [-2.5, 2.5] rad"),
    ("bad profile argument", BASE + JOINTS.format(pf=1.0).replace("tf = 0.04", "tf = -1.0"),
     "reference.joints[0].tf: Quintic: tf", "must be greater than t0"),
    ("missing controllers", "[simulation]\nt_final = 0.05\n", "controllers: missing required key", ""),
    ("missing controller type", '[[controllers]]\nname = "x"\n', "controllers[0].type: missing required key", ""),
    ("missing q0", BASE + '[initial]\nstart = "explicit"\n', "initial.q0: missing required key", ""),
    ("q0 outside the limits", BASE + '[initial]\nstart = "explicit"\nq0 = [0.0, 0.0, -0.1, 0.0]\n', "initial.q0: ",
     "d3 = -0.1 is outside its limits"),
    ("control_dt not a multiple of dt", BASE + "control_dt = 1.5e-4\n", "simulation.control_dt: ",
     "integer multiple of dt"),
    ("fuzzy clamp", '[[controllers]]\ntype = "FSMC"\n[controllers.fuzzy]\nK1 = 200\n', "controllers[0].fuzzy.K1: ",
     "K2[0] must be > K1[0]"),
    ("negative friction", BASE + "[perturbations.friction]\nviscous = [0, -1, 0, 0]\n",
     "perturbations.friction.viscous: ", "must be non-negative"),
    ("model error", '[[controllers]]\ntype = "CT"\n[controllers.model_error]\nm2 = -1.0\n',
     "controllers[0].model_error.m2: m2 must be positive", ""),
    ("unknown plot", BASE + '[output]\nplots = ["overveiw"]\n', "output.plots[0]: expected one of",
     "did you mean 'overview'?"),
    ("duplicate names", '[[controllers]]\ntype = "SMC"\n[[controllers]]\ntype = "SMC"\n', "controllers[1].name: ",
     "both named 'SMC'"),
]


@pytest.mark.parametrize(("what", "text", "start", "fragment"), ERRORS, ids=[e[0] for e in ERRORS])
def test_config_errors_are_one_line_naming_file_and_key(what, text, start, fragment):
    with pytest.raises(ConfigError) as info:
        load_config_text(text, "config.toml")
    msg = str(info.value)
    assert msg.startswith("config.toml: " + start), msg
    assert fragment in msg
    assert "\n" not in msg


def test_non_positive_gain_message_is_exact():
    text = ('[[controllers]]\ntype = "SMC"\nname = "a"\n[[controllers]]\ntype = "CT"\n'
            '[[controllers]]\ntype = "SMC"\nK = [1, 2, 3, -1]\n')
    with pytest.raises(ConfigError) as info:
        load_config_text(text, "config.toml")
    assert str(info.value) == "config.toml: controllers[2].K: K[3] must be positive, got -1"


def test_toml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + "x = = 3\n")  # line 7
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: invalid TOML") and "line 7" in msg and "\n" not in msg


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: no such file"):
        load_config(tmp_path / "nope.toml")


# ------------------------------------------------------------------------------ overrides
def test_overrides_change_the_built_objects():
    exp = load_preset("thesis", overrides={**SHORT, "plant.model": "rigid-body", "controllers[*].gravity": True,
                                           "robot.payload": 2.0, "controllers[1].Q": 30})
    assert isinstance(exp.plant, RigidBodyDynamics)
    assert exp.robot.m4 == pytest.approx(Robot.thesis().m4 + 2.0)
    for c in exp.controllers:
        assert c.gravity is True
        # "same" kind as the plant, the plant's robot without the payload (the real robot carries it)
        assert c.model == RigidBodyDynamics(Robot.thesis())
    assert exp.controllers[1].Q == (30,) * 4
    assert exp.raw["plant"]["model"] == "rigid-body"


def test_overrides_do_not_touch_the_input_and_bad_paths_fail():
    raw = {"controllers": [{"type": "SMC"}], "simulation": {"dt": 1e-4}}
    out = apply_overrides(raw, {"controllers[0].K": 5, "perturbations.friction.viscous": 0.1})
    assert raw == {"controllers": [{"type": "SMC"}], "simulation": {"dt": 1e-4}}
    assert out["controllers"][0]["K"] == 5 and out["perturbations"] == {"friction": {"viscous": 0.1}}
    for path, fragment in (("controllers[3].Q", "controllers has 1 entry"), ("simulation.dt.x", "is not a table"),
                           ("controllers.Q", "controllers is not a table"), ("a..b", "invalid path segment")):
        with pytest.raises(ConfigError, match=r"override '.*': .*" + fragment):
            apply_overrides(raw, {path: 1})
    # A path the schema does not know is caught by the validation that follows.
    with pytest.raises(ConfigError, match=r"simulation\.tfinal: unknown key \(did you mean 't_final'\?\)"):
        load_preset("thesis", overrides={"simulation.tfinal": 1.0})


def test_parse_overrides_reads_toml_values_or_bare_strings():
    got = parse_overrides(["simulation.t_final=0.5", "plant.model=rigid-body", 'plant.model2="thesis"',
                           "controllers[0].Q=[1, 2, 3, 4]", "controllers[*].gravity=true"])
    assert got == {"simulation.t_final": 0.5, "plant.model": "rigid-body", "plant.model2": "thesis",
                   "controllers[0].Q": [1, 2, 3, 4], "controllers[*].gravity": True}
    with pytest.raises(ConfigError, match="--set expects KEY=VALUE"):
        parse_overrides(["simulation.t_final"])


# ------------------------------------------------------------------------------ the controller's model
def test_model_error_scales_the_model_robot_only():
    exp = load_config_text(BASE + "[controllers.model_error]\nm2 = 0.2\nI1 = -0.1\n")
    model_robot = exp.controllers[0].model.robot
    assert model_robot.m2 == pytest.approx(1.2 * exp.robot.m2)
    assert model_robot.I1 == pytest.approx(0.9 * exp.robot.I1)
    assert model_robot.m1 == exp.robot.m1 and exp.robot == Robot.thesis()


def test_model_robot_overrides_the_plant_robot():
    exp = load_config_text(BASE + "[controllers.model_robot]\nm3 = 4.0\n[robot]\npayload = 2.0\nm2 = 5.0\n")
    plant, model = exp.robot, exp.controllers[0].model.robot
    assert plant.m4 == pytest.approx(5.0) and plant.m3 == 3.0
    assert model.m4 == pytest.approx(3.0) and model.m3 == 4.0  # knows no payload, its own m3
    assert model.m2 == plant.m2 == 5.0  # the plant's other [robot] keys
    # A model may be told the payload (or a guess of it) in its own table.
    exp = load_config_text(BASE + "[controllers.model_robot]\npayload = 1.5\n[robot]\npayload = 2.0\n")
    assert exp.controllers[0].model.robot.m4 == pytest.approx(4.5)
    assert model.g == plant.g == 10.0
    # With its own preset, the model robot starts from that preset alone.
    exp = load_config_text(BASE + '[controllers.model_robot]\npreset = "default"\n[controllers.model_error]\ng = 0.1\n')
    assert exp.controllers[0].model.robot.g == pytest.approx(9.81 * 1.1)
    assert exp.controllers[0].model.robot.m4 == Robot().m4


def test_controller_types_and_their_defaults():
    text = "".join(f'[[controllers]]\ntype = "{t}"\n' for t in ("SMC", "SMC-exp", "FSMC", "BL-SMC", "STA-SMC", "PID"))
    text += '[[controllers]]\ntype = "CT"\nomega = 25\nmodel = "rigid-body"\n'
    exp = load_config_text(text + "[simulation]\nt_final = 0.05\n")
    assert exp.controller_names == ("SMC", "SMC-exp", "FSMC", "BL-SMC", "STA-SMC", "PID", "CT")
    assert all(c.gravity for c in exp.controllers)  # without a preset, gravity is compensated
    ct = exp.controllers[-1]
    assert same_controller(ct, ComputedTorque.critically_damped(RigidBodyDynamics(Robot.thesis()), 25.0))
    smc = exp.controllers[0]
    assert same_controller(smc, SMC(ThesisDynamics(Robot.thesis())))


# ------------------------------------------------------------------------------ running
DIVERGING = """\
name = "two"
[[controllers]]
type = "SMC"
preset = "thesis"
[[controllers]]
type = "CT"
name = "CT stiff"
Kp = 1e7
[initial]
start = "offset"
[simulation]
t_final = 0.05
u_bound = 1e4
[output]
plots = ["torque", "sliding"]
"""


def test_diverged_run_is_reported_and_outputs_are_deterministic(tmp_path, capsys):
    exp = load_config_text(DIVERGING)
    a = run_experiment(exp, out_dir=tmp_path / "a", quiet=True)
    assert [r.status for r in a.runs] == ["ok", "diverged"] and not a.ok
    assert "CT stiff diverged at t = " in capsys.readouterr().err
    # It failed at its first sample: one sample, nothing to plot, NaN metrics.
    assert a.runs[1].samples == 1 and a.runs[1].skipped_plots == ("torque", "sliding")
    assert np.all(np.isnan(a.metrics["CT stiff"]["rmse"])) and np.all(np.isfinite(a.metrics["SMC"]["rmse"]))
    names = {p.name for p in a.paths}
    assert {"SMC.npz", "SMC_torque_1.png", "SMC_torque_2.png", "SMC_sliding.png", "CT_stiff.npz",
            "metrics.csv", "metrics.md", "experiment.json"} == names
    csv = (tmp_path / "a" / "metrics.csv").read_text()
    assert csv.splitlines()[0].endswith(",status,fail_time") and ",diverged," in csv
    assert "| CT stiff | diverged | \\|u\\| exceeded" in (tmp_path / "a" / "metrics.md").read_text()
    run_experiment(exp, out_dir=tmp_path / "b", quiet=True)
    for name in ("metrics.csv", "metrics.md", "SMC_torque_1.png", "SMC_sliding.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    ja, jb = (json.loads((tmp_path / d / "experiment.json").read_text()) for d in "ab")
    for j in (ja, jb):
        for run in j["runs"]:
            run.pop("wall_time_s")
    assert ja == jb and ja["experiment"]["controllers"][1]["name"] == "CT stiff"
    assert ja["runs"][1]["status"] == "diverged" and ja["runs"][1]["fail_time"] == 0.0


# ------------------------------------------------------------------------------ the CLI
def scara(*argv, cwd=None):
    return subprocess.run([sys.executable, "-m", "scara_control.cli", *map(str, argv)], capture_output=True,
                          text=True, cwd=cwd)


def test_scara_simulate_end_to_end(tmp_path):
    cfg = tmp_path / "short.toml"
    cfg.write_text(textwrap.dedent("""\
        name = "short"
        [[controllers]]
        type = "FSMC"
        preset = "thesis"
        [[controllers]]
        type = "CT"
        [simulation]
        t_final = 0.05
        [output]
        dir = "unused"
        save = ["npz", "parquet"]
        plots = ["overview", "compare"]
        """))
    proc = scara("simulate", cfg, "--out", tmp_path / "out", "--quiet", "--set", "plant.model=rigid-body", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    assert not (tmp_path / "unused").exists()  # --out replaces [output] dir
    for name in ("FSMC.npz", "FSMC.parquet", "FSMC_overview.png", "CT.npz", "CT_overview.png", "compare_e.png",
                 "compare_u.png", "metrics.csv", "metrics.md", "experiment.json"):
        assert (out / name).is_file(), name
    assert len(Result.load(out / "CT.parquet")) == len(Result.load(out / "FSMC.npz")) == 501
    assert json.loads((out / "experiment.json").read_text())["experiment"]["plant"] == "rigid-body"
    assert "| FSMC | rmse |" in (out / "metrics.md").read_text()


def test_scara_simulate_bad_config_is_one_line_exit_2(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(BASE + "[robot]\nm1 = -3\n")
    proc = scara("simulate", cfg)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"scara: error: {cfg}: robot.m1: m1 must be positive")
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_scara_init_writes_a_runnable_example_and_refuses_to_overwrite(tmp_path, capsys):
    path = tmp_path / "experiment.toml"
    assert main(["init", "--out", str(path)]) == 0
    assert path.read_text() == EXAMPLE_CONFIG
    proc = scara("simulate", "experiment.toml", "--set", "simulation.t_final=0.05", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "scara-results" / "FSMC_overview.png").is_file()  # [output] dir, relative to the cwd
    capsys.readouterr()
    assert main(["init", "--out", str(path)]) == 2
    assert capsys.readouterr().err == f"scara: error: {path} already exists; use --force to overwrite it\n"
    path.write_text("changed")
    assert main(["init", "--out", str(path), "--force"]) == 0 and path.read_text() == EXAMPLE_CONFIG
