"""`scara reproduce` end to end on a short horizon, and `scara animate`."""

from __future__ import annotations

import json
import subprocess
import sys
from html import escape as html_escape

import pytest

from scara_control.analysis.claims import CLAIMS, DEPENDS, FAILS, HOLDS
from scara_control.cli import main
from scara_control.metrics import METRIC_NAMES


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["reproduce", "--out", str(out), "--t-final", "0.3", "--quiet"]) == 0
    return out


def test_reproduce_writes_report_tables_and_figures(report_dir):
    html = (report_dir / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "data:image/png;base64," in html
    assert "src=\"figures/" not in html  # self-contained
    claims = json.loads((report_dir / "claims.json").read_text())
    assert [c["key"] for c in claims] == [c.key for c in CLAIMS]
    assert all(c["verdict"] in (HOLDS, FAILS, DEPENDS) for c in claims)
    for c in claims:
        assert c["verdict"] in html and html_escape(c["claim"]) in html
    csv = (report_dir / "metrics.csv").read_text().splitlines()
    assert csv[0].startswith("run,metric,joint,value,unit,dt,control_dt")
    # 2 models x 2 scenarios x 3 controllers x every metric x 4 joints
    assert len(csv) - 1 == 2 * 2 * 3 * len(METRIC_NAMES) * 4
    assert "control_dt" in (report_dir / "metrics.md").read_text()
    sens = (report_dir / "sensitivity.csv").read_text().splitlines()
    assert len(sens) - 1 == 2 * 3 * 7 * 5 * 4
    figs = list((report_dir / "figures").glob("*.png"))
    thesis_figs = [f for f in figs if f.name.startswith("thesis_")]
    assert len(thesis_figs) == 57  # every thesis Fig. 5.x equivalent, per joint and controller
    assert len(list((report_dir / "runs").glob("*.npz"))) == 12


def test_reproduce_is_deterministic(report_dir, tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--t-final", "0.3", "--quiet", "--model", "thesis"]) == 0
    a = json.loads((tmp_path / "claims.json").read_text())
    b = json.loads((report_dir / "claims.json").read_text())
    # the thesis-model cases are identical to those of the two-model run
    for ca, cb in zip(a, b, strict=True):
        thesis_cases = [c for c in cb["cases"] if c["case"].startswith("thesis ")]
        assert [c for c in ca["cases"] if c["case"].startswith("thesis ")] == thesis_cases
    again = tmp_path / "again"
    assert main(["reproduce", "--out", str(again), "--t-final", "0.3", "--quiet", "--model", "thesis"]) == 0
    assert (again / "claims.json").read_text() == (tmp_path / "claims.json").read_text()
    assert (again / "metrics.csv").read_text() == (tmp_path / "metrics.csv").read_text()


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["reproduce", "--model", "ideal"], "invalid choice: 'ideal'"),
        (["reproduce", "--t-final", "-1"], "expected a positive number"),
        (["reproduce", "--format", "jpg"], "invalid choice: 'jpg'"),
        (["animate", "missing.npz"], "no result file at missing.npz"),
    ],
)
def test_bad_arguments(argv, fragment, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "scara_control.cli", *argv], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 2
    assert fragment in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_animate_a_saved_run(report_dir, tmp_path):
    run = report_dir / "runs" / "thesis_thesis_FSMC.npz"
    out = tmp_path / "fsmc.gif"
    assert main(["animate", str(run), "--out", str(out), "--fps", "10"]) == 0
    assert out.stat().st_size > 10_000
