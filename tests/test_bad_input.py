"""The bad-input suite: every input that once escaped the one-line-error promise (issue 12's
table), driven through ``scara``'s ``main([...])`` (or a subprocess where signals, warnings or
other processes are involved). Each ends in one line ``scara: error: ...`` and exit code 2, or the
stated behaviour, and leaves no half-written files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from scara_control.cli import main

SHORT = """\
name = "short"
[[controllers]]
type = "SMC"
preset = "thesis"
[simulation]
t_final = 0.2
[output]
plots = []
"""

# A run of about 20 s of compute: 6.9e7 plant steps (under max_steps = 1e8), 6.9e4 samples.
LONG = SHORT.replace("t_final = 0.2", "t_final = 6.9\ndt = 1e-7\ncontrol_dt = 1e-4")


def one_line_error(err: str) -> str:
    """The message of a one-line ``scara: error: ...`` (asserting it is one)."""
    assert err.startswith("scara: error: "), err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err[len("scara: error: "):].strip()


def scara(*argv, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "scara_control.cli", *map(str, argv)], capture_output=True,
                          text=True, **kw)


@pytest.fixture
def short(tmp_path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


# ---------------------------------------------------------------------------------------- run length
@pytest.mark.parametrize(("setting", "key", "limit"), [
    ("simulation.t_final=1e9", "simulation.t_final", "max_steps"),     # 1e13 steps, 72.8 TiB of recording
    ("simulation.t_final=1e4", "simulation.t_final", "max_record_bytes"),  # a typo for 4.0: 1e8 samples, 24.6 GiB
    ("simulation.dt=1e-12", "simulation.dt", "max_steps"),           # 4e12 steps at the thesis's 4 s
    ("simulation.t_final=1e308", "simulation.t_final", "max_steps"),  # no integer sample count (was OverflowError)
    ("simulation.control_dt=1e308", "simulation.control_dt", "plant steps per control sample"),  # ratio inf
])
def test_a_run_too_long_is_refused_before_allocating(tmp_path, short, capsys, setting, key, limit):
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["simulate", str(short), "--out", str(out), "--set", setting]) == 2
    assert time.perf_counter() - t0 < 10  # refused at validation, not after allocating or running
    msg = one_line_error(capsys.readouterr().err)
    assert msg.startswith(f"{short}: {key}: ") and limit in msg
    assert not out.exists()


def test_an_overflowing_friction_is_refused_in_one_line(short, capsys):
    """Fc = 1e308: the stiffness check overflows to inf, which is stiff; no RuntimeWarning line
    (pytest records warnings instead of printing them: here one would raise)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert main(["simulate", str(short), "--set", "perturbations.friction.coulomb=1e308"]) == 2
    msg = one_line_error(capsys.readouterr().err)
    assert msg.startswith(f"{short}: perturbations.friction.v_s: friction.v_s = 0.01 is too small")


def test_steady_state_window_after_the_end_is_an_error(short, capsys):
    assert main(["simulate", str(short), "--set", "metrics.t_ss=5"]) == 2
    msg = one_line_error(capsys.readouterr().err)
    assert msg.startswith(f"{short}: metrics.t_ss: the steady-state window must start before t_final = 0.2 s")


# ---------------------------------------------------------------------------------------- Ctrl-C
def _interrupt(proc: subprocess.Popen, ready) -> tuple[float, str]:
    """Wait until ``ready()``, send SIGINT, return (seconds until the process ended, its stderr)."""
    deadline = time.monotonic() + 120
    while not ready():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "the run did not start"
        time.sleep(0.05)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    return time.monotonic() - t0, err


def test_ctrl_c_stops_a_long_simulation_at_once_and_leaves_no_folder(tmp_path):
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "simulate", str(cfg), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = time.monotonic()
    elapsed, err = _interrupt(proc, lambda: time.monotonic() - started > 4)  # well inside the ~20 s run
    assert proc.returncode == 130
    assert elapsed < 2.0, elapsed
    assert err.strip().splitlines()[-1] == (f"scara: interrupted: short: stopped while simulating SMC (run 1 of 1); "
                                            f"nothing was written to {out}")
    assert "Traceback" not in err
    assert not out.exists()


def test_ctrl_c_stops_a_local_sweep_and_it_resumes(tmp_path):
    pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SHORT.replace("t_final = 0.2", "t_final = 0.4\ndt = 1e-5") + """
[sweep]
samples = 40
chunk_size = 4
[[sweep.parameters]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
""")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "sweep", str(cfg), "--out", str(out),
                             "--local", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    elapsed, err = _interrupt(proc, lambda: any((out / "chunks").glob("chunk-*.parquet")))
    assert proc.returncode == 130 and elapsed < 2.0, (elapsed, err)
    last = err.strip().splitlines()[-1]
    assert last.startswith("scara: interrupted: sweep short: ") and last.endswith("continue with --resume")
    done = list((out / "chunks").glob("chunk-*.parquet"))
    assert 1 <= len(done) < 10
    assert not list((out / "chunks").glob(".*.tmp")) and not (out / "sweep.lock").exists()


def test_ctrl_c_stops_a_dask_sweep_and_its_workers(tmp_path):
    pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP.replace("samples = 24", "samples = 240"))  # 80 chunks: still running at the signal
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "sweep", str(cfg), "--out", str(out),
                             "--workers", "2", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    workers: list = []

    def ready() -> bool:
        if not any((out / "chunks").glob("chunk-*.parquet")):
            return False
        workers[:] = psutil.Process(proc.pid).children(recursive=True)
        return True

    elapsed, err = _interrupt(proc, ready)
    assert proc.returncode == 130 and elapsed < 2.0, (elapsed, err)
    assert err.strip().splitlines()[-1].endswith("continue with --resume")
    assert len(workers) >= 2
    _, alive = psutil.wait_procs(workers, timeout=5)  # (multiprocessing's resource tracker exits after us)
    assert alive == []


# ---------------------------------------------------------------------------------------- result files
def test_a_truncated_or_garbage_result_file_is_one_line(tmp_path, short, capsys):
    assert main(["simulate", str(short), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    good = (tmp_path / "run" / "SMC.npz").read_bytes()
    cases = {
        "truncated.npz": good[: len(good) // 3],
        "garbage.npz": b"not a zip file at all\n",
        "flipped.npz": good[:len(good) // 2] + bytes([good[len(good) // 2] ^ 0xFF]) + good[len(good) // 2 + 1:],
    }
    np.savez(tmp_path / "other.npz", t=np.zeros(3))  # a valid archive, but not a result
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    for name in (*cases, "other.npz"):
        assert main(["animate", str(tmp_path / name), "--out", str(tmp_path / "a.gif")]) == 2, name
        msg = one_line_error(capsys.readouterr().err)
        assert msg.startswith(f"{tmp_path / name} is not a scara-control result file ("), msg
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("target", ["/proc/x/a.gif", "/proc/a.gif"])
def test_an_unwritable_animation_is_one_line_without_warnings(tmp_path, short, target):
    assert main(["simulate", str(short), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    proc = scara("animate", tmp_path / "run" / "SMC.npz", "--out", target)
    assert proc.returncode == 2
    assert one_line_error(proc.stderr) == f"cannot write {target}: No such file or directory"


# ---------------------------------------------------------------------------------------- the output folder
def test_simulate_refuses_a_folder_of_another_experiment(tmp_path, short, capsys):
    out = tmp_path / "out"
    other = tmp_path / "other.toml"
    other.write_text(SHORT.replace('name = "short"', 'name = "other"')
                     .replace('type = "SMC"\npreset = "thesis"', 'type = "CT"'))
    assert main(["simulate", str(other), "--out", str(out), "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "CT.npz" in before

    assert main(["simulate", str(short), "--out", str(out), "--quiet"]) == 2
    msg = one_line_error(capsys.readouterr().err)
    assert msg == (f"{out} holds the results of another experiment ('other' from {other}); use --force to replace "
                   "them, or choose another --out")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched

    # The same experiment again is a re-run, allowed.
    assert main(["simulate", str(other), "--out", str(out), "--quiet"]) == 0
    # --force replaces the other experiment's files: none of them is left beside the new ones.
    assert main(["simulate", str(short), "--out", str(out), "--quiet", "--force"]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"SMC.npz", "metrics.csv", "metrics.md", "experiment.json"}
    assert json.loads((out / "experiment.json").read_text())["files"] == ["SMC.npz", "metrics.csv", "metrics.md",
                                                                          "experiment.json"]


def test_simulate_creates_no_folder_before_validation_passes(tmp_path, short, capsys):
    out = tmp_path / "new" / "out"
    assert main(["simulate", str(short), "--out", str(out), "--set", "robot.m1=-3"]) == 2
    assert one_line_error(capsys.readouterr().err).startswith(f"{short}: robot.m1: m1 must be positive")
    assert not (tmp_path / "new").exists()
    (tmp_path / "file").write_text("x")
    assert main(["simulate", str(short), "--out", str(tmp_path / "file")]) == 2
    assert one_line_error(capsys.readouterr().err) == f"{tmp_path / 'file'}: exists and is not a folder"


def test_simulate_names_the_files_it_wrote(tmp_path, short, capsys):
    assert main(["simulate", str(short), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert f"wrote 4 files to {tmp_path / 'out'}: SMC.npz, metrics.csv, metrics.md, experiment.json" in \
        " ".join(out.split())


# ---------------------------------------------------------------------------------------- sweeps
SWEEP = SHORT.replace("t_final = 0.2", "t_final = 0.4\ndt = 1e-5") + """
[sweep]
samples = 24
chunk_size = 3
[[sweep.parameters]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
"""


def test_a_second_sweep_on_the_same_folder_is_refused(tmp_path, capsys):
    pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    from scara_control.experiments.sweep import SweepLock

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP)
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "sweep", str(cfg), "--out", str(out),
                              "--local", "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not (out / "sweep.lock").exists():
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        assert main(["sweep", str(cfg), "--out", str(out), "--local", "--quiet", "--resume"]) == 2
        msg = one_line_error(capsys.readouterr().err)
        assert msg == (f"{out}: another sweep (pid {first.pid}) is writing to this folder; wait for it to finish, "
                       "or choose another --out")
        first.send_signal(signal.SIGKILL)  # a killed sweep leaves its lock file, but the OS released the lock
        first.wait(10)
    finally:
        if first.poll() is None:
            first.kill()
    assert (out / "sweep.lock").exists()
    with SweepLock(out):
        pass
    assert main(["sweep", str(cfg), "--out", str(out), "--local", "--quiet", "--resume"]) == 0
    assert (out / "runs.parquet").is_file() and not (out / "sweep.lock").exists()


def _listening(pid: int) -> list[tuple[str, int]]:
    import psutil

    root = psutil.Process(pid)
    out = []
    for p in [root, *root.children(recursive=True)]:
        try:
            out += [(c.laddr.ip, c.laddr.port) for c in p.net_connections(kind="inet")
                    if c.status == psutil.CONN_LISTEN]
        except psutil.NoSuchProcess:
            pass
    return out


def test_a_local_dask_sweep_listens_on_loopback_only_and_serves_no_dashboard(tmp_path):
    pytest.importorskip("distributed")
    pytest.importorskip("psutil")
    import urllib.request

    from scara_control.experiments.sweep import load_sweep, run_sweep

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP)
    seen: list[list[tuple[str, int]]] = []
    served: list[str] = []
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            sockets = _listening(os.getpid())
            if len(sockets) >= 2 + 2 + 2 * 2:  # scheduler (comm, http), 2 nannies, 2 workers (comm, http)
                seen.append(sockets)
                for ip, port in sockets:
                    try:
                        with urllib.request.urlopen(f"http://{ip}:{port}/status", timeout=1) as r:
                            served.append(f"{port}: {r.status}")
                    except Exception:  # noqa: BLE001 - not an HTTP server, or no such page: what we want
                        pass
                return
            time.sleep(0.05)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        run_sweep(load_sweep(cfg), tmp_path / "out", workers=2, quiet=True)
    finally:
        done.set()
        watcher.join()
    assert seen, "the cluster's sockets were never seen"
    sockets = seen[0]
    assert all(ip == "127.0.0.1" for ip, _ in sockets), sockets
    assert 8787 not in {port for _, port in sockets}
    assert served == []  # no dashboard page on any of them


def test_dashboard_is_refused_where_it_cannot_apply(tmp_path, capsys):
    pytest.importorskip("pandas")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP)
    assert main(["sweep", str(cfg), "--local", "--dashboard"]) == 2
    assert "--dashboard" in one_line_error(capsys.readouterr().err)


# ---------------------------------------------------------------------------------------- export
@pytest.mark.parametrize(("argv", "message"), [
    (["--format", "mjcf", "--out", "r.urdf"],
     "--format mjcf does not match the file name 'r.urdf' (urdf); rename the file or leave out --format"),
    (["--format", "urdf", "--out", "r.mjcf"],
     "--format urdf does not match the file name 'r.mjcf' (mjcf); rename the file or leave out --format"),
    (["--out", "r.xml"], "cannot tell the format from 'r.xml': name the file .urdf or .mjcf, or give --format"),
])
def test_export_refuses_a_format_the_file_name_contradicts(tmp_path, capsys, argv, message):
    argv = [a if not a.startswith("r.") else str(tmp_path / a) for a in argv]
    assert main(["export", *argv]) == 2
    assert one_line_error(capsys.readouterr().err) == message
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("name", "fmt", "root"), [("r.urdf", None, "<robot"), ("r.mjcf", None, "<mujoco"),
                                                   ("r.xml", "mjcf", "<mujoco"), ("r.xml", "urdf", "<robot")])
def test_export_infers_the_format_from_the_suffix(tmp_path, name, fmt, root):
    out = tmp_path / name
    assert main(["export", "--out", str(out), *(["--format", fmt] if fmt else [])]) == 0
    text = out.read_text()
    assert root in text and "The thesis uses g = 10 m/s^2, not 9.81." in text


# ---------------------------------------------------------------------------------------- payload
def test_a_payload_is_the_real_robots_not_the_controllers_models(tmp_path, short):
    out = tmp_path / "out"
    assert main(["simulate", str(short), "--out", str(out), "--quiet", "--set", "robot.payload=1.5"]) == 0
    exp = json.loads((out / "experiment.json").read_text())["experiment"]
    assert exp["robot"]["m4"] == pytest.approx(3.0 + 1.5)  # Table 4.1: m4 = 3 kg, plus the payload
    assert exp["controllers"][0]["model_robot"]["m4"] == 3.0
