"""The app's model layer without a browser (and without Panel): widget state -> raw config dict ->
Experiment, the run and what the page draws from it, the debounced worker, the ``scara app`` command."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import threading
import time
import tomllib

import numpy as np
import pytest
import tomli_w

from scara_control.app import state as S
from scara_control.app.command import exposure_warning, require_panel
from scara_control.app.run import (
    SHOWN_METRICS,
    arm_frames,
    chattering_badge,
    describe_run,
    minmax_decimate,
    simulate_state,
)
from scara_control.app.worker import DebouncedWorker
from scara_control.cli import main
from scara_control.control.controllers import FuzzySMC
from scara_control.control.fuzzy import FuzzyGainScheduler
from scara_control.experiments.config import ConfigError, build_experiment, load_config
from scara_control.metrics import METRIC_NAMES, Metrics, compute_metrics
from scara_control.model.dynamics import ThesisDynamics
from scara_control.model.kinematics import tool_pose
from scara_control.model.params import Robot
from scara_control.sim.result import Result
from scara_control.trajectory.thesis import THESIS_OFFSET


def _short(state: S.AppState, t_final: float = 1.0) -> S.AppState:
    out = state.copy()
    out.t_final = t_final
    return out


# ---------------------------------------------------------------------------------------- state -> raw -> experiment
def test_default_state_is_the_thesis_fsmc_of_the_python_api():
    exp = S.build(S.AppState())
    ctrl = exp.controllers[0]
    ref = FuzzySMC.thesis(ThesisDynamics(Robot.thesis()))  # the Python API's thesis FSMC, gravity dropped
    assert isinstance(ctrl, FuzzySMC)
    for f in ("lam", "Q", "alpha", "gravity", "coriolis", "surface"):
        assert getattr(ctrl, f) == getattr(ref, f), f
    assert ctrl.scheduler == FuzzyGainScheduler.thesis()
    assert exp.plant.name == "thesis" and exp.robot == Robot.thesis()
    np.testing.assert_allclose(exp.q0 - exp.reference(0.0).q, THESIS_OFFSET, rtol=0, atol=1e-15)  # start = "offset"


def _its_gains_from_the_config(kind: str) -> list[str]:
    """The config layer's own list of a type's gains, from its error message for a foreign gain."""
    foreign = next(g for k in S.CONTROLLER_TYPES for g in S.gain_names(k) if g not in S.gain_names(kind))
    with pytest.raises(ConfigError) as info:
        build_experiment({"controllers": [{"type": kind, foreign: 1.0}]})
    m = re.search(r"its gains: ([^)]*)\)", str(info.value))
    assert m, str(info.value)
    return [g.strip() for g in m.group(1).split(",")]


@pytest.mark.parametrize("kind", list(S.CONTROLLER_TYPES))
def test_gain_names_are_the_config_layers(kind):
    config = _its_gains_from_the_config(kind)
    # CT also takes omega (Kp = omega^2, Kd = 2 omega), an alternative to its two gains, not a gain of its own.
    assert list(S.gain_names(kind)) == [g for g in config if g != "omega"]


@pytest.mark.parametrize(("kind", "preset"), [(k, p) for k in S.CONTROLLER_TYPES
                                              for p in (None, *S.CONTROLLER_PRESETS.get(k, ()))])
def test_every_type_and_preset_builds_and_every_gain_reaches_the_controller(kind, preset):
    state = _short(S.AppState().with_controller(kind, preset))
    assert state.preset == preset
    ctrl = S.build(state).controllers[0]
    assert type(ctrl) is S.CONTROLLER_TYPES[kind]
    for g in S.gain_names(kind):
        v = state.gains[g]
        new = tuple(1.5 * x for x in v) if S.is_vector_gain(v) else 1.5 * v
        changed = state.copy()
        changed.gains[g] = new
        built = getattr(S.build(changed).controllers[0], g)
        assert built == pytest.approx(new), g
    for o in S.controller_options(kind):
        assert getattr(ctrl, o) == state.options[o]


@pytest.mark.parametrize("kind", list(S.CONTROLLER_TYPES))
def test_presets_the_page_offers_are_exactly_the_configs(kind):
    for name in ("thesis", "appendix"):
        raw = {"controllers": [{"type": kind, "preset": name}], "simulation": {"t_final": 0.01}}
        if name in S.CONTROLLER_PRESETS.get(kind, ()):
            build_experiment(raw)
        else:
            with pytest.raises(ConfigError):
                build_experiment(raw)


def test_disturbance_kinds_are_the_simulators():
    for kind in S.DISTURBANCE_KINDS[1:]:
        state = _short(S.AppState())
        state.disturbance = kind
        assert S.build(state).perturbations.disturbance.kind == kind
    state = _short(S.AppState())
    state.disturbance = "chirp"
    with pytest.raises(ConfigError, match="disturbance"):
        S.build(state)


def _varied_state() -> S.AppState:
    st = S.AppState().with_controller("BL-SMC", None)
    st.robot = {"a1": 0.55, "m1": 15.0}
    st.payload = 1.5
    st.plant = "rigid-body"
    st.model = "thesis"
    st.model_knows_payload = True
    st.model_error = {"m2": 0.2, "I1": 0.0}
    st.options["shape"] = "tanh"
    st.start = "on-reference"
    st.control_dt = 2e-4
    st.t_final = 1.0
    st.disturbance = "sine"
    st.noise_q_std = (1e-5, 0.0, 0.0, 0.0)
    st.tau_max = (300.0, math.inf, 500.0, math.inf)
    return st


def test_raw_config_is_toml_data_and_says_what_the_widgets_say():
    st = _varied_state()
    raw = st.to_raw()
    assert tomllib.loads(tomli_w.dumps(raw)) == raw  # plain TOML data, nothing lost
    assert raw["robot"] == {"preset": "thesis", "a1": 0.55, "payload": 1.5}  # m1 as the preset's: not written
    ctrl = raw["controllers"][0]
    assert ctrl["type"] == "BL-SMC" and "preset" not in ctrl and ctrl["shape"] == "tanh"
    assert ctrl["model_robot"] == {"payload": 1.5} and ctrl["model_error"] == {"m2": 0.2}
    assert raw["perturbations"]["actuator"]["tau_max"] == [300.0, "inf", 500.0, "inf"]

    exp = S.build(st)
    c = exp.controllers[0]
    thesis = Robot.thesis()
    assert exp.robot.a1 == 0.55 and exp.robot.m4 == pytest.approx(thesis.m4 + 1.5)  # the plant carries it
    assert c.model.name == "thesis" and exp.plant.name == "rigid-body"
    assert c.model.robot.m4 == pytest.approx(thesis.m4 + 1.5)  # told the payload
    assert c.model.robot.m2 == pytest.approx(1.2 * thesis.m2)
    assert exp.options.control_dt == 2e-4
    assert exp.perturbations.disturbance.kind == "sine"
    assert exp.perturbations.sensor.q_std == (1e-5, 0.0, 0.0, 0.0)
    assert exp.perturbations.actuator.tau_max == (300.0, math.inf, 500.0, math.inf)
    np.testing.assert_array_equal(exp.q0, exp.reference(0.0).q)


def test_the_robot_is_the_one_the_page_shows():
    st = _short(S.AppState())
    st.robot = {k: getattr(Robot.thesis(), k) for k in S.ROBOT_PARAMETERS}  # as the page fills it
    st.robot["a1"] = 0.6  # r1 still shows the preset's 0.25 m
    raw = st.to_raw()
    assert raw["robot"] == {"preset": "thesis", "a1": 0.6, "r1": 0.25}
    robot = S.build(st).robot
    assert (robot.a1, robot.r1, robot.r2) == (0.6, 0.25, 0.2)


def test_a_neutral_state_writes_no_perturbations_and_the_payload_is_unknown_to_the_model():
    st = _short(S.AppState())
    assert "perturbations" not in st.to_raw()
    st.payload = 2.0
    exp = S.build(st)
    assert exp.robot.m4 == pytest.approx(Robot.thesis().m4 + 2.0)
    assert exp.controllers[0].model.robot.m4 == Robot.thesis().m4


def test_fuzzy_clamp_follows_n_unless_given():
    st = _short(S.AppState())
    st.fuzzy["N"] = (200.0, 120.0, 80.0, 65.0)
    sched = S.build(st).controllers[0].scheduler
    assert sched == FuzzyGainScheduler.thesis(N=(200.0, 120.0, 80.0, 65.0))  # K1 = 0.02 N, K2 = N
    st.fuzzy_auto_clamp = False
    st.fuzzy["K1"], st.fuzzy["K2"] = (1.0, 1.0, 1.0, 1.0), (150.0, 100.0, 70.0, 60.0)
    sched = S.build(st).controllers[0].scheduler
    np.testing.assert_array_equal(sched.K1, 1.0)
    np.testing.assert_array_equal(sched.K2, (150.0, 100.0, 70.0, 60.0))


def test_controller_defaults_read_the_preset_from_the_config_layer():
    d = S.controller_defaults("FSMC", "appendix")
    assert d["gains"]["lam"] == (30.0, 30.0, 41.0, 35.0) and d["gains"]["Q"] == (35.0, 15.0, 50.0, 10.0)  # A4 code
    assert d["options"]["gravity"] is False  # a preset drops gravity, as the thesis's code does
    assert d["fuzzy"]["s_max"] == (1.0, 1.0, 0.5, 1.0)  # the VL centres of the thesis schedule
    assert S.controller_defaults("CT", None)["options"]["gravity"] is True


# ---------------------------------------------------------------------------------------- errors: the CLI's line
def _cli_line(raw: dict, tmp_path, monkeypatch, capsys) -> str:
    monkeypatch.chdir(tmp_path)
    (tmp_path / S.SOURCE).write_text(tomli_w.dumps(raw))
    assert main(["simulate", S.SOURCE, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    return err.strip()


@pytest.mark.parametrize("change", ["negative-gain", "unreachable", "control-period"])
def test_a_bad_value_gives_the_clis_message(change, tmp_path, monkeypatch, capsys):
    st = S.AppState()
    if change == "negative-gain":
        st.gains["Q"] = (35.0, -1.0, 33.0, 10.0)
    elif change == "unreachable":
        st.reference = "cartesian-circle"
        st.circle = {**st.circle, "radius": 0.5}  # reaches past a1 + a2 = 0.9 m
    else:
        st.control_dt = 1.5e-4
    with pytest.raises(ConfigError) as info:
        S.build(st)
    assert _cli_line(st.to_raw(), tmp_path, monkeypatch, capsys) == f"scara: error: {info.value}"
    assert str(info.value).startswith(f"{S.SOURCE}: ")


# ---------------------------------------------------------------------------------------- the run
def test_the_pages_run_is_what_scara_simulate_computes(tmp_path, monkeypatch):
    st = _varied_state()
    run = simulate_state(st)
    monkeypatch.chdir(tmp_path)
    (tmp_path / S.SOURCE).write_text(tomli_w.dumps(run.raw))
    assert main(["simulate", S.SOURCE, "--quiet", "--out", "out"]) == 0
    exp = load_config(tmp_path / S.SOURCE)
    saved = Result.load(tmp_path / "out" / "BL-SMC.npz")
    np.testing.assert_array_equal(saved.u, run.result.u)
    cli = compute_metrics(saved, exp.metrics)
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(cli[name], run.metrics[name], err_msg=name)


def test_the_shown_metrics_exist():
    assert {k for k, _ in SHOWN_METRICS} <= set(METRIC_NAMES)
    assert {"max_abs_e", "max_abs_e_ss", "tv_per_s", "hf_power_fraction", "control_energy"} <= {
        k for k, _ in SHOWN_METRICS}


def _metrics_with_hf(hf) -> Metrics:
    return Metrics({"hf_power_fraction": np.asarray(hf, dtype=float)}, {"hf_cutoff": 25.0})


def test_chattering_badge_rule():
    assert chattering_badge(_metrics_with_hf([0.001, 0.002, 0.6, 0.0])).level == "chattering"  # one joint > 0.5
    assert chattering_badge(_metrics_with_hf([0.01, 0.0, 0.005, 0.01])).level == "smooth"  # all <= 0.01
    assert chattering_badge(_metrics_with_hf([0.02, 0.0, 0.0, 0.0])).level == "some"
    assert chattering_badge(_metrics_with_hf([np.nan, 0.0, 0.0, 0.0])).level == "n/a"
    rule = chattering_badge(_metrics_with_hf([0.001, 0.002, 0.6, 0.0])).rule
    assert "0.5" in rule and "0.01" in rule and "25 Hz" in rule and "d3 0.6" in rule


def test_chattering_badge_on_the_thesis_laws():
    """The sign law chatters and FSMC does not (the report's claims, at control_dt = 1e-4 s)."""
    levels = {}
    for kind in ("SMC", "FSMC"):
        st = _short(S.AppState().with_controller(kind, "thesis"), 2.0)
        levels[kind] = simulate_state(st).badge.level
    assert levels == {"SMC": "chattering", "FSMC": "smooth"}


def test_describe_run_changes_with_the_config():
    base = _short(S.AppState())
    text = describe_run(S.build(base))
    assert "FSMC (FuzzySMC) on the thesis plant" in text and "gravity not compensated" in text
    assert "starting off it" in text and "perturbations: none" in text and "parameters as the plant's" in text
    st = base.copy()
    st.options["gravity"], st.plant, st.start, st.payload = True, "rigid-body", "on-reference", 1.0
    st.disturbance = "sine"
    text2 = describe_run(S.build(st))
    assert "gravity compensated" in text2 and "on the rigid-body plant" in text2
    assert "its own model: rigid-body" in text2
    assert "starting on the reference" in text2 and "sine disturbance [5, 2, 5, 0.1] at 2 Hz" in text2
    assert "differs in m4 3 (plant 4)" in text2  # thesis m4 = 3 kg, plus the 1 kg payload the model does not know


def test_minmax_decimate_keeps_every_buckets_extremes():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 4.0, 40_001)
    y = np.sin(7 * t) + rng.normal(0, 0.1, t.size)
    y[1234] = 9.0
    td, yd = minmax_decimate(t, y, 1000)
    assert td.size <= 1002 and np.all(np.diff(td) > 0)
    assert yd.max() == 9.0 and yd.min() == y.min()
    assert np.isin(yd, y).all() and np.isin(td, t).all()
    w = t.size // 500
    for b in (0, 17, 499):  # each bucket's own max and min are kept
        seg = y[b * w:(b + 1) * w]
        assert seg.max() in yd and seg.min() in yd
    ts, ys = minmax_decimate(t[:500], y[:500], 1000)
    np.testing.assert_array_equal(ys, y[:500])


def test_arm_frames_match_the_kinematics():
    robot = Robot.thesis()
    rng = np.random.default_rng(5)
    lo, hi = robot.limits
    q = rng.uniform(lo, hi, size=(50, 4))
    fr = arm_frames(robot, q, q)
    pose = tool_pose(robot, q)  # x, y, z = -d3, yaw (a second implementation)
    np.testing.assert_allclose(np.column_stack([fr["x"], fr["y"], fr["z"]]), pose[:, :3], atol=1e-12)
    np.testing.assert_allclose(np.hypot(fr["ex"], fr["ey"]), robot.a1)
    np.testing.assert_allclose(np.hypot(fr["x"] - fr["ex"], fr["y"] - fr["ey"]), robot.a2)
    np.testing.assert_allclose(np.cos(fr["yaw"] - pose[:, 3]), 1.0)
    np.testing.assert_allclose(fr["r"], np.hypot(pose[:, 0], pose[:, 1]))
    np.testing.assert_array_equal(fr["ref_x"], fr["x"])


# ---------------------------------------------------------------------------------------- worker
def test_debounced_worker_runs_only_the_newest_job():
    seen, done = [], []
    ev = threading.Event()

    def fn(job):
        seen.append(job)
        if job == "boom":
            raise ValueError("bad")
        return job * 2

    def on_done(job, value, error):
        done.append((job, value, None if error is None else str(error)))
        ev.set()

    w = DebouncedWorker(fn, on_done, delay=0.05)
    for i in range(5):
        w.submit(i)
    assert w.wait_idle(10.0)
    assert seen == [4] and done == [(4, 8, None)]
    w.submit("boom")
    assert w.wait_idle(10.0)
    assert done[-1] == ("boom", None, "bad")
    w.close()
    with pytest.raises(RuntimeError):
        w.submit(1)


def test_debounced_worker_waits_for_quiet():
    stamps = []
    w = DebouncedWorker(lambda job: stamps.append(time.monotonic()), lambda *a: None, delay=0.2)
    start = time.monotonic()
    for i in range(3):
        w.submit(i)
        time.sleep(0.1)
    assert w.wait_idle(10.0)
    assert len(stamps) == 1 and stamps[0] - start >= 0.2 + 0.2  # 0.2 s after the last of 3 changes 0.1 s apart
    w.close()


# ---------------------------------------------------------------------------------------- the command
def test_cli_and_app_package_do_not_import_panel():
    code = ("import sys; import scara_control.cli as c, scara_control.app, scara_control.app.run; c.build_parser(); "
            "print('panel' in sys.modules, 'bokeh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_app_arguments_and_exposure_warning():
    from scara_control.cli import build_parser

    args = build_parser().parse_args(["app", "--port", "0", "--no-browser"])
    assert (args.port, args.address, args.no_browser) == (0, "127.0.0.1", True)
    assert exposure_warning("127.0.0.1", 5006) is None and exposure_warning("localhost", 1) is None
    assert exposure_warning("::1", 5006) is None
    warning = exposure_warning("0.0.0.0", 5006)
    assert warning.startswith("scara: warning: serving on 0.0.0.0:5006") and "other machines" in warning


def test_bad_port_is_one_line_exit_2():
    proc = subprocess.run([sys.executable, "-m", "scara_control.cli", "app", "--port", "70000"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "expected a port number 0..65535" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_missing_panel_is_one_line(monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "panel" else real(name, *a))
    with pytest.raises(ValueError, match=r"pip install 'scara-control\[app\]'"):
        require_panel()
    assert main(["app", "--no-browser"]) == 2
    assert capsys.readouterr().err == "scara: error: scara app needs panel: pip install 'scara-control[app]'\n"
