"""The commands users reach for: ``scara plot``, ``compare``, ``presets``, ``export CONFIG``, and
a description in every subcommand's ``--help``."""

from __future__ import annotations

import argparse
import csv
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from scara_control import SMC, ExponentialSMC, FuzzySMC, Result, Robot, ThesisDynamics
from scara_control.cli import build_parser, main
from scara_control.experiments.config import load_config_text

TWO = """\
name = "two"
[[controllers]]
type = "SMC"
preset = "thesis"
[[controllers]]
type = "FSMC"
preset = "thesis"
[initial]
start = "offset"
[simulation]
t_final = 0.1
[output]
plots = []
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    cfg = folder / "two.toml"
    cfg.write_text(TWO)
    assert main(["simulate", str(cfg), "--out", str(folder / "out"), "--quiet"]) == 0
    return folder / "out"


def test_every_subcommand_has_a_description():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert {"simulate", "sweep", "plot", "compare", "presets", "export", "animate", "init", "demo",
            "reproduce"} <= set(sub.choices)
    for name, p in sub.choices.items():
        assert p.description and len(p.description) > 40, name
        helped = [a for a in sub._choices_actions if a.dest == name]
        assert helped and helped[0].help, name


def test_plot_writes_the_kinds_asked_for(runs, tmp_path, capsys):
    src = runs / "FSMC.npz"
    assert main(["plot", str(src), "--kind", "torque", "--kind", "sliding", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["FSMC_sliding.png", "FSMC_torque_1.png", "FSMC_torque_2.png"]  # torque: joints 1-2, 3-4
    assert all(p.stat().st_size > 10_000 for p in tmp_path.iterdir())
    assert capsys.readouterr().out.startswith("wrote ")
    assert main(["plot", str(src), "--out", str(tmp_path / "one.svg")]) == 0
    assert (tmp_path / "one.svg").read_text().lstrip().startswith("<?xml")
    assert main(["plot", str(src), "--kind", "overveiw"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("scara: error: --kind 'overveiw' is not a plot kind (did you mean 'overview'?)")
    assert main(["plot", str(src), "--out", str(tmp_path / "x.png"), "--format", "svg"]) == 2
    assert "does not match the file name 'x.png'" in capsys.readouterr().err
    assert main(["plot", str(src), "--out", str(tmp_path / "fig.jpg")]) == 2  # not a folder named fig.jpg
    assert "unsupported figure format '.jpg'" in capsys.readouterr().err and not (tmp_path / "fig.jpg").exists()


def test_result_plot_compare_overlays_the_runs(runs):
    smc, fsmc = Result.load(runs / "SMC.npz"), Result.load(runs / "FSMC.npz")
    fig = smc.plot("compare", others=[fsmc], signal="u")
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 4
    for j, ax in enumerate(axes):
        assert [line.get_label() for line in ax.lines] == ["SMC", "FSMC"]
        # the first line is SMC's torque on joint j (no envelope: fewer samples than MAX_POINTS)
        np.testing.assert_array_equal(ax.lines[0].get_ydata(), smc.u[:, j])
    with pytest.raises(ValueError, match="others is for kind='compare'"):
        smc.plot("torque", others=[fsmc])


def test_compare_writes_overlays_and_a_metric_table(runs, tmp_path, capsys):
    a, b = runs / "SMC.npz", runs / "FSMC.npz"
    assert main(["compare", str(a), str(b), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("compare_e.png", "compare_u.png", "compare_metrics.csv", "compare_metrics.md"):
        assert (tmp_path / name).is_file(), name
    # The table against the definitions of docs/metrics.md, computed here from the saved signals.
    rows = list(csv.DictReader((tmp_path / "compare_metrics.csv").open()))
    for path, label in ((a, "SMC"), (b, "FSMC")):
        r = Result.load(path)
        rmse = np.sqrt(np.mean(r.e**2, axis=0))
        got = {x["joint"]: float(x["value"]) for x in rows if x["run"] == label and x["metric"] == "rmse"}
        np.testing.assert_allclose([got[j] for j in ("q1", "q2", "d3", "q4")], rmse, rtol=1e-5)  # 6 digits in CSV
        printed = [line for line in out.splitlines() if line.split()[:2] == [label, "peak_abs_u"]]
        np.testing.assert_allclose([float(x) for x in printed[0].split()[2:]], np.max(np.abs(r.u), axis=0),
                                   rtol=1e-3)
    assert main(["compare", str(a)]) == 2
    assert "at least two result files" in capsys.readouterr().err


def test_compare_names_runs_of_the_same_label_by_file(runs, tmp_path):
    copy = tmp_path / "again.npz"
    copy.write_bytes((runs / "FSMC.npz").read_bytes())
    assert main(["compare", str(runs / "FSMC.npz"), str(copy), "--out", str(tmp_path), "--signal", "e"]) == 0
    text = (tmp_path / "compare_metrics.md").read_text()
    assert f"FSMC ({runs / 'FSMC.npz'})" in text and f"FSMC ({copy})" in text


def test_presets_print_config_tables_that_build_the_presets(capsys):
    assert main(["presets", "robots", "controllers"]) == 0
    text = capsys.readouterr().out
    blocks = text.split("\n\n")
    robots = [b for b in blocks if "\n[robot]\n" in b]
    ctrls = [b for b in blocks if "\n[[controllers]]\n" in b]
    assert len(robots) == 2 and len(ctrls) == 4
    base = "[simulation]\nt_final = 0.01\n"
    model = ThesisDynamics(Robot.thesis())
    built = {"thesis": Robot.thesis(), "default": Robot()}
    for block in robots:
        exp = load_config_text(block + '\n[[controllers]]\ntype = "CT"\n' + base)
        name = 'thesis' if 'preset = "thesis"' in block else "default"
        assert exp.robot == built[name]
    want = [SMC.thesis(model), ExponentialSMC.thesis(model), FuzzySMC.thesis(model),
            FuzzySMC.thesis(model, variant="appendix")]
    for block, expected in zip(ctrls, want, strict=True):
        (got,) = load_config_text(block + "\n" + base).controllers
        assert type(got) is type(expected)
        for x, y in zip(got.pack(), expected.pack(), strict=True):
            np.testing.assert_array_equal(x, y)
    assert "g = 10.0" in robots[0] and "m1 = 15.0" in robots[0]  # Table 4.1


def test_presets_json_and_a_bad_section(capsys):
    import json

    assert main(["presets", "experiments", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    from scara_control.experiments.config import PRESETS

    by_name = {e["name"]: e for e in data["experiments"]}
    assert list(by_name) == list(PRESETS) and {"thesis", "thesis-offset"} <= set(by_name)
    assert by_name["thesis-offset"]["start"] == "offset" and by_name["thesis"]["start"] == "on-reference"
    assert main(["presets", "robotz"]) == 2
    assert "did you mean 'robots'?" in capsys.readouterr().err


def test_export_writes_the_robot_of_a_config(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[robot]\npreset = "default"\npayload = 1.5\nm2 = 11.0\n[[controllers]]\ntype = "CT"\n'
                   "[simulation]\nt_final = 0.01\ndt = 5e-4\n")
    out = tmp_path / "r.mjcf"
    assert main(["export", str(cfg), "--out", str(out)]) == 0
    root = ET.parse(out).getroot()
    masses = {b.get("name"): float(b.find("inertial").get("mass")) for b in root.iter("body")}
    assert masses["link2"] == 11.0 and masses["link4"] == pytest.approx(3.0 + 1.5)
    assert root.find("option").get("gravity") == "0.0 0.0 -9.81" and root.find("option").get("timestep") == "0.0005"
    text = out.read_text()
    assert "its dynamics use g = 9.81 m/s^2" in text and "The thesis uses g = 10 m/s^2, not 9.81." in text
    assert "MJCF of the [robot] of" in capsys.readouterr().out
    urdf = tmp_path / "r.urdf"
    assert main(["export", str(cfg), "--out", str(urdf), "--set", "robot.payload=0.5"]) == 0
    links = {x.get("name"): x for x in ET.parse(urdf).getroot().iter("link")}
    assert float(links["link4"].find("inertial/mass").get("value")) == pytest.approx(3.5)
    assert "URDF carries no gravity" in urdf.read_text()
