"""Shared material of the scara tune tests (no tests here): a tiny tuning config and helpers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("optuna")

ROOT = Path(__file__).resolve().parents[1]

# A tiny study: the thesis FSMC on the rigid-body plant, 0.2 s of the thesis reference, three
# training samples (payload and a model error), four held-out samples, six trials.
TINY = """
name = "tiny"
[robot]
preset = "thesis"
[plant]
model = "rigid-body"
[[controllers]]
type = "FSMC"
preset = "thesis"
gravity = true
[controllers.model_robot]
payload = 0.0
[simulation]
t_final = 0.2
dt = 1e-4
[perturbations.disturbance]
kind = "sine"
amplitude = [1.0, 1.0, 1.0, 0.05]
frequency = 2.0

[tune]
trials = 6
seed = 3
sampler = "tpe"
validate_pareto = 2
threads = 1
[tune.sampler_options]
n_startup_trials = 3
[tune.gains.lam]
low = 10.0
high = 60.0
log = true
[tune.gains.N]
low = 20.0
high = 200.0
[tune.gains.alpha]
low = 0.1
high = 2.0

[[tune.objectives]]
name = "accuracy"
metric = "max_abs_e"
over_samples = "p95"
[[tune.objectives]]
name = "chattering"
metric = "tv_per_s"

[uncertainty]
samples = 3
seed = 1
holdout_samples = 4
[[uncertainty.parameters]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 5.0
[[uncertainty.parameters]]
key = "controllers[0].model_error.m2"
distribution = "uniform"
low = -0.2
high = 0.2
"""


def write(tmp_path: Path, text: str = TINY, name: str = "tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def scara(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``scara`` in a new process (this interpreter)."""
    return subprocess.run([sys.executable, "-m", "scara_control.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "PYTHONWARNINGS": "ignore"})


def load_study(storage: Path, name: str = "tiny"):
    import optuna

    from scara_control.experiments.tune.storage import parse_storage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=name, storage=parse_storage(str(storage), storage.parent).open())
