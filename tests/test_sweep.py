"""Sweeps: determinism, the grid and Monte Carlo layouts, resume after a kill, a killed Dask
worker, divergent runs, config errors and the CLI's one-line errors."""

from __future__ import annotations

import itertools
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from scara_control.cli import main  # noqa: E402
from scara_control.experiments.config import ConfigError  # noqa: E402
from scara_control.experiments.sweep import load_sweep, load_sweep_text, run_sweep  # noqa: E402

BASE = """
name = "tiny"
[robot]
preset = "thesis"
[plant]
model = "rigid-body"
[[controllers]]
type = "SMC"
preset = "thesis"
gravity = true
[[controllers]]
type = "CT"
omega = 20.0
[simulation]
t_final = {t_final}
dt = {dt}
[perturbations]
seed = 0
[perturbations.sensor]
q_std = 1e-5
[perturbations.disturbance]
kind = "constant"
amplitude = 0.0
"""

MONTE_CARLO = BASE + """
[sweep]
mode = "monte-carlo"
samples = {samples}
seed = {seed}
chunk_size = {chunk_size}
metrics = ["max_abs_e"]
[[sweep.parameters]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
[[sweep.parameters]]
key = "controllers[*].model_error.m2"
distribution = "normal"
mean = 0.0
std = 0.1
"""


def _mc(samples=6, seed=1, chunk_size=4, t_final=0.05, dt=1e-4):
    return MONTE_CARLO.format(samples=samples, seed=seed, chunk_size=chunk_size, t_final=t_final, dt=dt)


def _write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _runs(out: Path):
    return pd.read_parquet(out / "runs.parquet")


# ---------------------------------------------------------------------------------------- determinism
def test_same_seed_same_table_different_seed_differs(tmp_path):
    cfg = _write(tmp_path, _mc())
    a = run_sweep(load_sweep(cfg), tmp_path / "a", local=True, quiet=True)
    b = run_sweep(load_sweep(cfg), tmp_path / "b", local=True, quiet=True)
    pd.testing.assert_frame_equal(_runs(tmp_path / "a"), _runs(tmp_path / "b"))
    runs = a.runs
    assert runs["run_id"].tolist() == list(range(12)) and (runs["status"] == "ok").all()
    assert runs["noise_seed"].nunique() == 6  # one noise seed per sample, shared by the controllers
    for f in ("summary.csv", "summary.md", "report.html", "sweep.json", "figures/box_max_abs_e.png",
              "figures/vs_robot.payload.png"):
        assert (tmp_path / "a" / f).is_file(), f
    assert b.chunks_run == 4 and b.chunks_resumed == 0

    other = run_sweep(load_sweep(cfg, overrides={"sweep.seed": 2}), tmp_path / "c", local=True, quiet=True).runs
    assert not np.allclose(other["robot.payload"], runs["robot.payload"])
    assert not np.allclose(other["max_abs_e.q1"], runs["max_abs_e.q1"])


def test_monte_carlo_values_in_bounds_and_independent_of_chunking():
    text = _mc(samples=40, chunk_size=3).replace('std = 0.1', 'std = 0.1\n[[sweep.parameters]]\nkey = '
                                                 '"perturbations.sensor.q_std"\ndistribution = "loguniform"\n'
                                                 'low = 1e-6\nhigh = 1e-4\n[[sweep.parameters]]\nkey = '
                                                 '"plant.model"\ndistribution = "choice"\nvalues = ["rigid-body", '
                                                 '"thesis"]')
    s3 = load_sweep_text(text, check_samples=False)
    s7 = load_sweep_text(text, overrides={"sweep.chunk_size": 7}, check_samples=False)
    bigger = load_sweep_text(text, overrides={"sweep.samples": 80}, check_samples=False)
    values = [s3.sample_values(i) for i in range(40)]
    assert values == [s7.sample_values(i) for i in range(40)] == [bigger.sample_values(i) for i in range(40)]
    payload = np.array([v["robot.payload"] for v in values])
    q_std = np.array([v["perturbations.sensor.q_std"] for v in values])
    assert np.all((payload >= 0) & (payload < 2)) and payload.std() > 0.3
    assert np.all((q_std >= 1e-6) & (q_std < 1e-4))
    assert {v["plant.model"] for v in values} == {"rigid-body", "thesis"}
    # The rows of the same runs do not depend on how they are chunked.
    ids = range(40, 46)  # CT, samples 0..5
    by3 = pd.concat([s3.run_chunk(ids[:3]), s3.run_chunk(ids[3:])], ignore_index=True)
    pd.testing.assert_frame_equal(by3, s7.run_chunk(ids))
    assert set(by3["controller"]) == {"CT"} and by3["sample"].tolist() == list(range(6))


def test_grid_is_the_cartesian_product(tmp_path):
    text = BASE.format(t_final=0.05, dt=1e-4) + """
[sweep]
mode = "grid"
chunk_size = 4
metrics = ["rmse"]
[[sweep.parameters]]
key = "robot.payload"
values = [0.0, 1.0, 2.5]
[[sweep.parameters]]
key = "perturbations.disturbance.amplitude"
values = [0.0, 2.0]
scale = [1.0, 1.0, 5.0, 0.1]
"""
    sweep = load_sweep(_write(tmp_path, text))
    assert sweep.n_samples == 6 and sweep.n_runs == 12
    out = run_sweep(sweep, tmp_path / "out", local=True, quiet=True)
    product = list(itertools.product([0.0, 1.0, 2.5], [0.0, 2.0]))
    for ctrl in ("SMC", "CT"):
        rows = out.runs[out.runs["controller"] == ctrl]
        assert list(zip(rows["robot.payload"], rows["perturbations.disturbance.amplitude"], strict=True)) == product
    exp = sweep.experiment_for(5)  # payload 2.5, level 2 -> amplitude 2 x scale
    assert exp.robot.m4 == pytest.approx(3.0 + 2.5)
    assert exp.perturbations.disturbance.amplitude == (2.0, 2.0, 10.0, 0.2)
    assert (tmp_path / "out" / "figures" / "heatmap_rmse.png").is_file()


# ---------------------------------------------------------------------------------------- resume
SLOW = dict(samples=20, chunk_size=5, t_final=0.4, dt=1e-5)  # 8 chunks of ~0.2 s each


def test_resume_after_kill_gives_the_uninterrupted_runs(tmp_path):
    cfg = _write(tmp_path, _mc(**SLOW))
    killed = tmp_path / "killed"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "sweep", str(cfg), "--out", str(killed),
                             "--local", "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.monotonic() + 60
        while not list((killed / "chunks").glob("chunk-*.parquet")):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no chunk written"
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    written = list((killed / "chunks").glob("chunk-*.parquet"))
    assert 1 <= len(written) < 8 and not (killed / "runs.parquet").exists()

    with pytest.raises(ConfigError, match="--resume"):  # no silent overwrite
        run_sweep(load_sweep(cfg), killed, local=True, quiet=True)
    assert main(["sweep", str(cfg), "--out", str(killed), "--local", "--quiet", "--resume"]) == 0
    resumed = _runs(killed)
    fresh = run_sweep(load_sweep(cfg), tmp_path / "fresh", local=True, quiet=True).runs
    pd.testing.assert_frame_equal(resumed, fresh)
    assert resumed["run_id"].tolist() == list(range(40))
    assert not list((killed / "chunks").glob(".*.tmp"))


def test_existing_chunks_force_and_a_different_config(tmp_path):
    cfg = _write(tmp_path, _mc())
    out = tmp_path / "out"
    run_sweep(load_sweep(cfg), out, local=True, quiet=True)
    with pytest.raises(ConfigError, match="already holds 4 chunk file.*--resume.*--force"):
        run_sweep(load_sweep(cfg), out, local=True, quiet=True)
    with pytest.raises(ConfigError, match=r"different sweep: sweep.parameters\[0\].high is 2.0 there and 3.0 here"):
        run_sweep(load_sweep(cfg, overrides={"sweep.parameters[0].high": 3.0}), out, local=True, resume=True,
                  quiet=True)
    with pytest.raises(ConfigError, match="simulation.t_final"):
        run_sweep(load_sweep(cfg, overrides={"simulation.t_final": 0.06}), out, local=True, resume=True, quiet=True)
    # A corrupt chunk is run again; the others are kept.
    (out / "chunks" / "chunk-2.parquet").write_bytes(b"not parquet")
    again = run_sweep(load_sweep(cfg), out, local=True, resume=True, quiet=True)
    assert (again.chunks_run, again.chunks_resumed) == (1, 3)
    forced = run_sweep(load_sweep(cfg), out, local=True, force=True, quiet=True)
    assert (forced.chunks_run, forced.chunks_resumed) == (4, 0)
    pd.testing.assert_frame_equal(again.runs, forced.runs)


# ---------------------------------------------------------------------------------------- Dask
def test_a_killed_dask_worker_loses_no_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg = _write(tmp_path, _mc(**SLOW))
    out = tmp_path / "out"
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=logging.CRITICAL)
    client = distributed.Client(cluster)
    pids = list(client.run(os.getpid).values())
    client.close()
    seen: dict[str, int] = {}

    def kill_one_worker() -> None:
        deadline = time.monotonic() + 90
        while not list((out / "chunks").glob("chunk-*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.005)
        seen["chunks"] = len(list((out / "chunks").glob("chunk-*.parquet")))
        os.kill(pids[0], signal.SIGKILL)

    killer = threading.Thread(target=kill_one_worker)
    try:
        killer.start()
        result = run_sweep(load_sweep(cfg), out, scheduler=cluster.scheduler_address, quiet=True)
        killer.join()
        with distributed.Client(cluster) as client:  # the nanny replaced the killed worker process
            assert pids[0] not in client.run(os.getpid).values()
    finally:
        cluster.close()
    assert 1 <= seen["chunks"] < 8  # the worker died in the middle of the sweep
    runs = result.runs
    assert runs["run_id"].tolist() == list(range(40)) and (runs["status"] == "ok").all()
    fresh = run_sweep(load_sweep(cfg), tmp_path / "fresh", local=True, quiet=True).runs
    pd.testing.assert_frame_equal(runs, fresh)


# ---------------------------------------------------------------------------------------- failures
def test_diverged_runs_are_counted_and_explained(tmp_path):
    text = BASE.format(t_final=0.1, dt=1e-4) + """
[sweep]
mode = "grid"
metrics = ["max_abs_e", "peak_abs_u"]
[[sweep.parameters]]
key = "perturbations.disturbance.amplitude"
values = [0.0, 20000.0]
[[sweep.parameters]]
key = "robot.payload"
values = [0.0, 1.0]
"""
    out = run_sweep(load_sweep(_write(tmp_path, text)), tmp_path / "out", local=True, quiet=True)
    runs = out.runs
    bad = runs["perturbations.disturbance.amplitude"] > 0
    assert (runs.loc[bad, "status"] == "diverged").all() and (runs.loc[~bad, "status"] == "ok").all()
    assert (runs.loc[bad, "reason"] == "a joint went past its limit by more than the margin").all()
    assert ((runs.loc[bad, "fail_time"] > 0) & (runs.loc[bad, "fail_time"] < 0.1)).all()
    assert runs.loc[~bad, "fail_time"].isna().all() and (runs.loc[~bad, "reason"] == "").all()
    assert out.failure_rate == {"SMC": 0.5, "CT": 0.5}
    s = out.summary
    assert (s["failure_rate"] == 0.5).all() and (s["n"] == 2).all()  # statistics over the completed runs only
    assert "past its limit" in s["failure_reasons"].iloc[0]
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| SMC | 4 | 2 | 50.0% | a joint went past its limit by more than the margin (2) |" in md


# ---------------------------------------------------------------------------------------- config errors
@pytest.mark.parametrize("change, match", [
    (("mode = \"monte-carlo\"", "mode = \"monte-carlo\"\nsampels = 3"),
     r"sweep.sampels: unknown key \(did you mean 'samples'\?\)"),
    (('distribution = "uniform"', 'distribution = "gaussian"'), r"sweep.parameters\[0\].distribution: expected one of"),
    (("high = 2.0", "high = 0.0"), r"sweep.parameters\[0\].high: must be greater than low = 0.0, got 0.0"),
    (('"robot.payload"', '"robot.paylod"'),
     r"sweep.parameters\[0\].key: \"robot.paylod\" does not apply: robot.paylod: unknown key "
     r"\(did you mean 'payload'\?\)"),
    (('"robot.payload"', '"controllers[2].Q"'), r"sweep.parameters\[0\].key: \"controllers\[2\].Q\".*has 2 entries"),
    (("std = 0.1", "std = 0.1\nlow = 1.0"), r"sweep.parameters\[1\].low: unknown key for distribution \"normal\""),
    (('metrics = ["max_abs_e"]', 'metrics = ["hf_power_fraction"]'), r"sweep.metrics\[0\].*whole torque series"),
    (('key = "controllers[*].model_error.m2"', 'key = "robot.payload"'), r"sweep.parameters\[1\].key.*already swept"),
    (("mode = \"monte-carlo\"", "mode = \"grid\""), r"sweep.samples: only for mode = \"monte-carlo\""),
    (("seed = 1", "seed = -1"), r"sweep.seed: must be an integer in \[0, 2\*\*63\)"),
    (("chunk_size = 4", "chunk_size = 0"), r"sweep.chunk_size: must be at least 1"),
])
def test_config_errors_name_the_key(change, match):
    old, new = change
    text = _mc()
    assert old in text
    with pytest.raises(ConfigError, match=match):
        load_sweep_text(text.replace(old, new, 1), "s.toml")


def test_a_value_that_fails_for_one_sample_names_the_sample():
    text = _mc(samples=30).replace('low = 0.0\nhigh = 2.0', 'low = -1.0\nhigh = 2.0')
    with pytest.raises(ConfigError, match=r"s.toml: sweep.parameters\[0\].low: -1.0 does not apply: robot.payload: "
                                          r"payload must be non-negative"):
        load_sweep_text(text, "s.toml")
    text = _mc(samples=200).replace("std = 0.1", "std = 0.6")  # a model error below -100 % somewhere
    with pytest.raises(ConfigError, match=r"s.toml: sweep sample \d+ \(robot.payload = .*, "
                                          r"controllers\[\*\].model_error.m2 = -1\.\d+\): controllers\[0\]"):
        load_sweep_text(text, "s.toml")
    with pytest.raises(ConfigError, match=r"missing required table \[sweep\]"):
        load_sweep_text(BASE.format(t_final=0.05, dt=1e-4), "s.toml")


def test_cli_bad_config_is_one_line_and_exit_2(tmp_path, capsys):
    bad = _write(tmp_path, _mc().replace("samples = 6", "samples = 0"))
    assert main(["sweep", str(bad), "--local"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("scara: error: ") and "sweep.samples: must be at least 1" in err
    good = _write(tmp_path, _mc(), "good.toml")
    assert main(["sweep", str(good), "--workers", "2", "--local"]) == 2
    assert "--workers" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(good), "--local", "--scheduler", "tcp://127.0.0.1:1"])
    assert exc.value.code == 2


# ---------------------------------------------------------------------------------------- sampling
def _sampling_sweep(sampler: str, samples: int, seed: int = 3, extra: str = ""):
    text = BASE.format(t_final=0.05, dt=1e-4) + f"""
[sweep]
samples = {samples}
seed = {seed}
sampler = "{sampler}"
[[sweep.parameters]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
[[sweep.parameters]]
key = "perturbations.disturbance.amplitude"
distribution = "uniform"
low = 0.0
high = 1.0
""" + extra
    return load_sweep_text(text, check_samples=False)


def _column_of(sweep, key):
    return np.array([sweep.sample_values(i)[key] for i in range(sweep.n_samples)])


def test_sobol_is_the_default_and_fills_the_space():
    text = _mc(samples=16)
    sweep = load_sweep_text(text, check_samples=False)
    assert sweep.spec.sampler == "sobol" and sweep.manifest()["sampler"] == "sobol"
    s = _sampling_sweep("sobol", 16)
    u = np.column_stack([_column_of(s, "robot.payload") / 2.0, _column_of(s, "perturbations.disturbance.amplitude")])
    # The first 2^m points of a (scrambled) Sobol' sequence are a (0, m, 2)-net in its first two
    # dimensions: every elementary box of area 1/16 holds exactly one point. In 1-D, one per 1/16
    # bin; in 2-D, one per cell of the 4 x 4 grid (and of the 2 x 8 and 8 x 2 grids).
    for bx, by in ((16, 1), (1, 16), (4, 4), (2, 8), (8, 2)):
        cells = np.floor(u[:, 0] * bx).astype(int) * by + np.floor(u[:, 1] * by).astype(int)
        assert sorted(cells) == list(range(16)), (bx, by)
    # i.i.d. draws do not (with these seeds, several payload bins of 1/16 are empty or doubled).
    r = _sampling_sweep("random", 16)
    assert len(set(np.floor(_column_of(r, "robot.payload") / 2.0 * 16).astype(int))) < 16


def test_latin_hypercube_stratifies_each_parameter_for_any_n():
    s = _sampling_sweep("lhs", 10)
    for key, high in (("robot.payload", 2.0), ("perturbations.disturbance.amplitude", 1.0)):
        bins = np.floor(_column_of(s, key) / high * 10).astype(int)
        assert sorted(bins) == list(range(10)), key


def test_same_seed_same_samples_in_another_process_and_other_seeds_differ():
    for sampler in ("sobol", "lhs", "random"):
        a = _sampling_sweep(sampler, 12)
        values = [a.sample_values(i) for i in range(12)]
        code = (f"import json; from tests.test_sweep import _sampling_sweep; s = _sampling_sweep({sampler!r}, 12); "
                "print(json.dumps([s.sample_values(i) for i in range(12)]))")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parents[1], check=True)
        assert values == [dict(v) for v in __import__("json").loads(proc.stdout)], sampler
        other = _sampling_sweep(sampler, 12, seed=4)
        assert values != [other.sample_values(i) for i in range(12)], sampler


def test_random_sampler_draws_each_sample_from_its_own_stream():
    s = _sampling_sweep("random", 5)
    for i in range(5):
        rng = np.random.default_rng([3, i, 0])  # the documented stream of sample i
        want = {"robot.payload": rng.uniform(0.0, 2.0), "perturbations.disturbance.amplitude": rng.uniform(0.0, 1.0)}
        assert s.sample_values(i) == want


def test_distributions_map_through_their_inverse_cdf():
    from scipy import stats

    extra = """[[sweep.parameters]]
key = "perturbations.sensor.q_std"
distribution = "loguniform"
low = 1e-6
high = 1e-4
[[sweep.parameters]]
key = "controllers[*].model_error.m2"
distribution = "normal"
mean = 0.1
std = 0.05
[[sweep.parameters]]
key = "plant.model"
distribution = "choice"
values = ["rigid-body", "thesis"]
"""
    for sampler in ("sobol", "lhs"):
        s = _sampling_sweep(sampler, 32, extra=extra)
        # Each parameter's CDF values are stratified: one sample per 1/32 of probability.
        log_u = (np.log(_column_of(s, "perturbations.sensor.q_std")) - np.log(1e-6)) / (np.log(1e-4) - np.log(1e-6))
        normal_u = stats.norm.cdf(_column_of(s, "controllers[*].model_error.m2"), loc=0.1, scale=0.05)
        for u in (log_u, normal_u):
            assert sorted(np.floor(u * 32).astype(int)) == list(range(32)), sampler
        models = list(_column_of(s, "plant.model"))
        assert models.count("thesis") == models.count("rigid-body") == 16, sampler  # exactly balanced


def test_sampler_errors_name_the_key():
    with pytest.raises(ConfigError, match=r"sweep.sampler: expected one of \"sobol\", \"lhs\", \"random\", got "
                                          r"\"sobel\" \(did you mean 'sobol'\?\)"):
        load_sweep_text(_mc().replace('mode = "monte-carlo"', 'mode = "monte-carlo"\nsampler = "sobel"'), "s.toml")
    grid = BASE.format(t_final=0.05, dt=1e-4) + ('[sweep]\nmode = "grid"\nsampler = "lhs"\n[[sweep.parameters]]\n'
                                                 'key = "robot.payload"\nvalues = [0.0, 1.0]\n')
    with pytest.raises(ConfigError, match=r"sweep.sampler: only for mode = \"monte-carlo\""):
        load_sweep_text(grid, "s.toml")


def test_resuming_with_another_sampler_is_refused(tmp_path):
    cfg = _write(tmp_path, _mc())
    out = tmp_path / "out"
    run_sweep(load_sweep(cfg), out, local=True, quiet=True)
    with pytest.raises(ConfigError, match=r"different sweep: sweep.sampler is absent there and \"random\" here"):
        run_sweep(load_sweep(cfg, overrides={"sweep.sampler": "random"}), out, local=True, resume=True, quiet=True)


@pytest.mark.parametrize("sampler", ["sobol", "lhs", "random"])
def test_overview_names_the_sampler_of_the_sweep(sampler):
    """The report's overview sentence is generated from the sweep's spec: change the sampler (or
    the seed) in the config and the sentence changes with it."""
    from scara_control.experiments.sweep import report

    sweep = load_sweep_text(_mc(), overrides={"sweep.sampler": sampler, "sweep.seed": 7}, check_samples=False)
    text = " ".join(report._overview(sweep))
    assert f"`monte-carlo` ({sampler} sampling), seed 7," in text
