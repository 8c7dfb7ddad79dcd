"""The ``scara`` CLI: demo, export and the one-line error policy (exit code 2, no traceback)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from scara_control.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_demo_writes_plot(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "arm.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "ik(fk(q), elbow='right') = [ 0.4  0.9  0.1 -0.3]" in out


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["export", "--format", "xml", "--out", "x"], "invalid choice: 'xml'"),
        (["export", "--format", "urdf"], "the following arguments are required: --out"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
    ],
)
def test_bad_arguments_one_line_exit_2(argv, fragment):
    proc = subprocess.run([sys.executable, "-m", "scara_control.cli", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    assert fragment in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_unwritable_output_is_exit_2(capsys):
    assert main(["demo", "--out", "/proc/no-such-dir"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("scara: error:") and len(err.strip().splitlines()) == 1


def test_readme_quick_start_is_two_commands_and_ci_runs_the_second():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\s+```(?:bash)?\n(.*?)```", readme, re.S)
    assert block, "README has no Quick start code block"
    commands = [line for line in block.group(1).splitlines() if line.strip()]
    assert len(commands) == 2
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1].strip() in ci


@pytest.mark.parametrize(("fmt", "root"), [("urdf", "<robot"), ("mjcf", "<mujoco")])
def test_export_writes_model(tmp_path, fmt, root):
    out = tmp_path / "sub" / f"robot.{fmt}"
    assert main(["export", "--format", fmt, "--out", str(out)]) == 0
    assert root in out.read_text()


def test_readme_python_api_example_runs(tmp_path, monkeypatch):
    """The README's API block is executed as written (it writes no files)."""
    monkeypatch.chdir(tmp_path)
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## Python API\s+```python\n(.*?)```", readme, re.S)
    assert block, "README has no Python API block"
    scope: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["result"].ok
    assert scope["m"]["max_abs_e"].shape == (4,)


def test_readme_config_block_is_a_valid_config():
    from scara_control.experiments.config import load_config_text

    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## Config files\s+```toml\n(.*?)```", readme, re.S)
    assert block, "README has no Config files block"
    exp = load_config_text(block.group(1), "README.md", overrides={"simulation.t_final": 0.01})
    assert exp.name == "fsmc-payload" and exp.robot.m4 == pytest.approx(3.0 + 1.5)
    assert exp.controllers[0].model.robot.m4 == 3.0  # the payload is unknown to the controller's model
    assert exp.output["plots"] == ("overview", "compare")


def test_documented_run_limits_are_the_defaults():
    from scara_control.experiments.config import EXAMPLE_CONFIG
    from scara_control.sim.options import RECORD_BYTES_PER_SAMPLE, SimOptions

    opts = SimOptions()
    assert (opts.max_steps, opts.max_record_bytes) == (10**8, 2 * 1024**3)
    assert "more than 1e8 steps" in EXAMPLE_CONFIG and "2 GiB" in EXAMPLE_CONFIG
    assert f"{RECORD_BYTES_PER_SAMPLE} bytes per control" in EXAMPLE_CONFIG
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert "more than 1e8 integration steps or 2 GiB of recorded signals" in readme
