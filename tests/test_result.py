"""Result object: named signals, persistence, DataFrame, figures."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from scara_control import RigidBodyDynamics, Robot, SimOptions
from scara_control.analysis.plots import PLOT_KINDS, compare
from scara_control.control.controllers import SMC, FuzzySMC
from scara_control.sim.result import Result
from scara_control.sim.simulate import simulate
from scara_control.trajectory.thesis import thesis_scenario


@pytest.fixture(scope="module")
def result():
    plant = RigidBodyDynamics(Robot.thesis())
    sc = thesis_scenario("offset")
    q0, qd0 = sc.initial_state()
    return simulate(plant, FuzzySMC.thesis(plant), sc.reference, 0.3, options=SimOptions(dt=1e-4, control_dt=1e-3),
                    q0=q0, qd0=qd0)


def test_signals_and_metadata(result):
    assert result.t.shape == (301,) and result.q.shape == (301, 4)
    np.testing.assert_array_equal(result.e, result.q_ref - result.q)
    np.testing.assert_array_equal(result.V, 0.5 * result.s**2)
    assert result.meta["dt"] == 1e-4 and result.meta["control_dt"] == 1e-3
    assert result.meta["controller"] == "FSMC" and result.meta["plant_model"] == "rigid-body"
    assert result.ok and result.meta["fail_time"] is None
    assert np.all(np.isfinite(result.k)) and np.all(result.k > 0)


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_save_load_round_trip(result, tmp_path, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    path = result.save(tmp_path / f"run{suffix}")
    back = Result.load(path)
    for name in ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "u", "s", "k"):
        np.testing.assert_array_equal(getattr(back, name), getattr(result, name))
    assert back.meta["controller"] == "FSMC"
    assert back.meta["dt"] == 1e-4


def test_load_errors(tmp_path):
    with pytest.raises(ValueError, match="no result file"):
        Result.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(ValueError, match="is not a scara-control result file"):
        Result.load(bad)
    with pytest.raises(ValueError, match="unsupported result format '.csv'"):
        Result.load(bad.with_suffix(".csv").touch() or bad.with_suffix(".csv"))


def test_dataframe(result):
    pytest.importorskip("pandas")
    df = result.to_dataframe()
    assert list(df.columns[:3]) == ["t", "q.q1", "q.q2"]
    assert "e.d3" in df.columns and "u.q4" in df.columns
    assert df.attrs["controller"] == "FSMC"
    assert len(df) == len(result)


@pytest.mark.parametrize("kind", PLOT_KINDS)
def test_plot_kinds_return_figures(result, kind, tmp_path):
    out = result.plot(kind)
    figs = out if isinstance(out, list) else [out]
    assert figs and all(isinstance(f, Figure) for f in figs)
    figs[0].savefig(tmp_path / f"{kind}.png")
    assert (tmp_path / f"{kind}.png").stat().st_size > 5000


def test_compare_overlays(result):
    plant = RigidBodyDynamics(Robot.thesis())
    sc = thesis_scenario("offset")
    q0, qd0 = sc.initial_state()
    other = simulate(plant, SMC.thesis(plant), sc.reference, 0.3, options=SimOptions(dt=1e-4, control_dt=1e-3), q0=q0,
                     qd0=qd0)
    fig = compare([result, other], "u")
    assert len(fig.axes[0].lines) == 2
    fig = compare([result, other], "e", logy=True, joints=(0, 2))
    assert sum(ax.get_visible() for ax in fig.axes) == 2
    with pytest.raises(ValueError, match="unknown signal 'torque'"):
        compare([result], "torque")
    with pytest.raises(ValueError, match="unknown plot kind 'bode'"):
        result.plot("bode")
