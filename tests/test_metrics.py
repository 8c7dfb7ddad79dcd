"""Metrics against values computed by hand on synthetic signals (docs/metrics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_control import MetricOptions
from scara_control.metrics import (
    compute_metrics,
    hf_power_fraction,
    metrics_table,
    table_to_csv,
    table_to_markdown,
)
from scara_control.metrics.streaming import welch_psd
from scara_control.sim.result import Result


def synthetic(t, e=None, ed=None, s=None, u=None):
    n = t.shape[0]
    z = np.zeros((n, 4))
    e = z if e is None else e
    ed = z if ed is None else ed
    return Result(t=t, q=-e, qd=-ed, q_ref=z.copy(), qd_ref=z.copy(), qdd_ref=z.copy(),
                  u=z if u is None else u, s=z if s is None else s, k=z.copy(),
                  meta={"dt": t[1] - t[0], "control_dt": t[1] - t[0], "plant_model": "synthetic", "label": "x"})


def test_constant_error_integrals():
    t = np.linspace(0.0, 2.0, 201)  # h = 0.01
    c = np.array([0.1, -0.2, 0.3, 0.0])
    r = synthetic(t, e=np.tile(c, (201, 1)))
    m = compute_metrics(r, MetricOptions(t_ss=1.0))
    np.testing.assert_allclose(m["rmse"], np.abs(c))
    np.testing.assert_allclose(m["max_abs_e"], np.abs(c))
    np.testing.assert_allclose(m["iae"], np.abs(c) * 2.0)  # |c| T
    np.testing.assert_allclose(m["ise"], c**2 * 2.0)  # c^2 T
    np.testing.assert_allclose(m["itae"], np.abs(c) * 2.0**2 / 2)  # |c| T^2 / 2 (trapezoid exact, linear)


def test_ramp_error_and_steady_state_window():
    t = np.linspace(0.0, 1.0, 101)
    e = np.outer(t, [1.0, 2.0, -1.0, 0.5])  # e = a t
    m = compute_metrics(synthetic(t, e=e), MetricOptions(t_ss=0.5))
    a = np.array([1.0, 2.0, 1.0, 0.5])
    np.testing.assert_allclose(m["max_abs_e"], a)
    np.testing.assert_allclose(m["max_abs_e_ss"], a)  # max at the end
    # mean of (a t_k)^2 over t_k = k/100: a^2 (sum k^2)/100^2/101 = a^2 * 338350/1010000
    np.testing.assert_allclose(m["rmse"], a * math.sqrt(338350 / 1010000))
    # trapezoid of |a t| is exact for a linear function: a/2
    np.testing.assert_allclose(m["iae"], a / 2)
    # ISE by the trapezoid: a^2 (1/3 + h^2/6) with h = 0.01
    np.testing.assert_allclose(m["ise"], a**2 * (1 / 3 + 1e-4 / 6))


def test_alternating_torque_total_variation_energy_and_switches():
    n = 1001
    t = np.linspace(0.0, 1.0, n)  # h = 1e-3
    sgn = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    u = np.column_stack([3 * sgn, np.ones(n), np.zeros(n), sgn])
    s = np.column_stack([sgn, np.ones(n), -np.ones(n), sgn])
    m = compute_metrics(synthetic(t, u=u, s=s))
    # TV: |3 - (-3)| = 6 per step, 1000 steps
    np.testing.assert_allclose(m["tv"], [6000.0, 0.0, 0.0, 2000.0])
    np.testing.assert_allclose(m["tv_per_s"], [6000.0, 0.0, 0.0, 2000.0])
    # energy: sum over the 1000 held intervals of u^2 h
    np.testing.assert_allclose(m["control_energy"], [9.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(m["rms_u"], [3.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(m["peak_abs_u"], [3.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(m["s_switches_per_s"], [1000.0, 0.0, 0.0, 1000.0])
    # An alternating signal at the Nyquist frequency is all high-frequency power.
    assert m["hf_power_fraction"][0] == pytest.approx(1.0)


def test_reaching_time_and_lyapunov_fraction_by_hand():
    t = np.arange(0, 11) * 0.1  # 11 samples, h = 0.1
    # joint 0: |s| decreases 1.0, 0.8, ..., enters the band (0.25) at sample 4 (0.2) and stays
    s0 = np.array([1.0, 0.8, 0.6, 0.4, 0.2, 0.1, 0.05, 0.0, 0.0, 0.0, 0.0])
    # joint 1: one increase while outside the band: |s| 1.0, 1.2, 0.9, 0.1 ... -> 3 out-of-band
    # predecessors (1.0, 1.2, 0.9), 2 of which are followed by a decrease
    s1 = np.array([1.0, 1.2, 0.9, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    # joint 2: never inside -> reaching time NaN
    s2 = np.full(11, 0.5)
    # joint 3: always inside -> reaching time 0, Lyapunov fraction undefined
    s3 = np.zeros(11)
    r = synthetic(t, s=np.column_stack([s0, s1, s2, s3]))
    m = compute_metrics(r, MetricOptions(band=0.25))
    assert m["reaching_time"][0] == pytest.approx(0.4)  # first in-band sample after the last out-of-band
    assert m["reaching_time"][1] == pytest.approx(0.3)
    assert math.isnan(m["reaching_time"][2])
    assert m["reaching_time"][3] == 0.0
    assert m["lyapunov_fraction"][0] == 1.0
    assert m["lyapunov_fraction"][1] == pytest.approx(2 / 3)
    assert m["lyapunov_fraction"][2] == 1.0  # V_k = V_(k-1) counts as non-increasing
    assert math.isnan(m["lyapunov_fraction"][3])
    assert m["max_abs_s_ss"][2] == 0.5


def test_hf_power_fraction_of_two_tones():
    fs = 1000.0
    t = np.arange(0, 8.192, 1 / fs)
    low = np.sin(2 * np.pi * 5 * t)
    high = 0.5 * np.sin(2 * np.pi * 200 * t)
    u = np.column_stack([low + high, low, high, np.zeros_like(t)])
    f = hf_power_fraction(u, fs, cutoff=50.0)
    # power ratio of the tones: 0.25 / (1 + 0.25) = 0.2
    assert f[0] == pytest.approx(0.2, abs=2e-3)
    assert f[1] < 1e-3
    assert f[2] == pytest.approx(1.0, abs=1e-3)
    assert math.isnan(f[3])


@pytest.mark.parametrize("n, nperseg", [(40001, 32768), (1001, 1000), (5000, 512), (101, 17), (16, 16)])
def test_welch_psd_equals_scipy_welch(n, nperseg):
    """Our numpy Welch (kept to avoid importing scipy.signal on every run) against scipy's, with
    even and odd segment lengths, one and many segments."""
    from scipy.signal import welch

    rng = np.random.default_rng(n)
    u = rng.standard_normal((n, 3)).cumsum(axis=0) + np.sin(0.3 * np.arange(n))[:, None]
    f_ref, p_ref = welch(u, fs=1e4, nperseg=nperseg, axis=0, detrend="constant")
    f, p = welch_psd(u, 1e4, nperseg)
    np.testing.assert_array_equal(f, f_ref)
    np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-13 * np.abs(p_ref).max())


def test_metrics_without_sliding_variable_are_nan_for_s_metrics():
    t = np.linspace(0, 1, 11)
    r = synthetic(t, s=np.full((11, 4), np.nan))
    m = compute_metrics(r)
    assert np.all(np.isnan(m["reaching_time"])) and np.all(np.isnan(m["s_switches_per_s"]))
    assert np.all(m["rmse"] == 0)


def test_tables_state_dt_and_control_dt():
    t = np.linspace(0, 1, 11)
    m = compute_metrics(synthetic(t, e=np.ones((11, 4))))
    md = table_to_markdown({"run": m}, names=("rmse",))
    assert "dt = 0.1 s, control_dt = 0.1 s" in md
    assert "| run | rmse | 1 rad | 1 rad | 1 m | 1 rad |" in md
    csv = table_to_csv(metrics_table({"run": m}, names=("rmse",)))
    head = "run,metric,joint,value,unit,dt,control_dt,plant_model,controller_model,gravity,perturbations,start,case"
    assert csv.splitlines()[0] == head + ",controller"
    # a synthetic result says nothing of a controller: its case is read from what its metadata holds
    # (and its start from the first samples: e = 1 everywhere, so e(0) = 1)
    start = "initial error e(0) = (1 rad, 1 rad, 1 m, 1 rad)"
    assert csv.splitlines()[1] == (f'run,rmse,q1,1,rad,0.1,0.1,synthetic,none,,none,"{start}","synthetic plant; '
                                   f'controller model: no model; no gravity term; start with {start}",x')
    with pytest.raises(KeyError, match="unknown metric 'rsme'"):
        m["rsme"]
    with pytest.raises(ValueError, match=r"band\[0\] must be positive"):
        compute_metrics(synthetic(t), MetricOptions(band=0.0))


def test_time_of_the_peak_error():
    # e_j(t) = sin(pi t) peaks at t = 0.5; joint 2 is a ramp (peak at the end); joint 4 is constant
    # (the first sample is the peak: ties keep the earliest time).
    t = np.linspace(0.0, 1.0, 101)
    e = np.column_stack([np.sin(np.pi * t), -np.sin(np.pi * t), t, np.full(101, 0.3)])
    m = compute_metrics(synthetic(t, e=e))
    np.testing.assert_allclose(m["t_max_abs_e"], [0.5, 0.5, 1.0, 0.0], atol=1e-12)


def test_an_empty_steady_window_gives_nan_and_a_warning():
    from scara_control.metrics import SteadyWindowWarning

    t = np.linspace(0.0, 0.2, 21)
    e = np.tile([0.1, 0.2, 0.3, 0.4], (21, 1))
    with pytest.warns(SteadyWindowWarning, match="t_ss = 5 s is after the last sample"):
        m = compute_metrics(synthetic(t, e=e), MetricOptions(t_ss=5.0))
    for name in ("max_abs_e_ss", "max_abs_ed_ss", "max_abs_s_ss"):
        assert np.all(np.isnan(m[name])), name  # not 0, which would read as perfect tracking
    np.testing.assert_allclose(m["max_abs_e"], [0.1, 0.2, 0.3, 0.4])  # the whole-run metrics stand
    # A window holding only the last sample is not empty.
    m = compute_metrics(synthetic(t, e=e), MetricOptions(t_ss=0.2))
    np.testing.assert_allclose(m["max_abs_e_ss"], [0.1, 0.2, 0.3, 0.4])


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(t_ss=-1.0), "t_ss must be non-negative"),
    (dict(band=(1, 2, 3)), "band must be a scalar or a sequence of 4"),
    (dict(band=0.0), r"band\[0\] must be positive"),
    (dict(hf_cutoff=float("nan")), "hf_cutoff must be finite"),
])
def test_metric_options_validate_themselves(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MetricOptions(**kwargs)


def test_case_labels_come_from_the_objects():
    """The conditions of a run are read from the built objects: change the config, the label changes."""
    from scara_control.experiments.config import load_preset
    from scara_control.metrics.cases import Case

    def case(overrides):
        exp = load_preset("thesis", overrides={"simulation.t_final": 0.01, **overrides})
        c = exp.controllers[2]
        ref0 = exp.reference.evaluate(0.0)
        return Case.of(exp.plant, c, q0=exp.q0, qd0=exp.qd0, q_ref0=ref0.q, qd_ref0=ref0.qd,
                       perturbations=exp.perturbations, reference=exp.reference)

    base = case({})
    assert base.label() == ("thesis plant; controller model: thesis equations; gravity not compensated; reference: "
                            "Quintic on q1, q2, q4; LinearRamp on d3; start on the reference")
    assert case({"controllers[*].model": "rigid-body"}).controller_model == "rigid-body"
    assert "gravity compensated" in case({"controllers[*].gravity": True}).label()
    assert case({"plant.model": "rigid-body"}).label().startswith("rigid-body plant; controller model: rigid-body")
    off = case({"initial.start": "offset"})
    # e = q_d - q0; at rest, while the quill's reference moves at 5 cm/s
    assert off.start == ("initial error e(0) = (-0.05 rad, 0.05 rad, -0.01 m, -0.05 rad), "
                         "ed(0) = (0 rad/s, 0 rad/s, 0.05 m/s, 0 rad/s)")
    # a payload the controller does not know, and a model error, show as model-vs-plant differences
    unc = case({"robot.payload": 2.0, "controllers[2].model_error": {"m2": -0.2},
                "perturbations.disturbance": {"kind": "sine", "amplitude": [5.0, 3.0, 5.0, 0.5], "frequency": 2.0}})
    assert {f for f, _, _ in unc.model_error} == {"m2", "m4"}
    assert "m4 3 vs 5 kg (-40%)" in unc.label() and "m2 9.6 vs 12 kg (-20%)" in unc.label()
    assert "disturbance sine 2 Hz, amplitude (5, 3, 5, 0.5) N m / N" in unc.label()
    assert Case.from_dict(unc.to_dict()) == unc


def test_units_of_squared_compound_quantities():
    """Units derived by hand from each definition (docs/metrics.md): control energy = int u^2 dt,
    u in N m on a revolute joint -> (N m)^2 s (not "N m^2 s", which squares only the metre), u in N
    on the quill -> N^2 s; ise = int e^2 dt -> rad^2 s / m^2 s; tv_per_s = TV / duration -> N m/s."""
    from scara_control.metrics.compute import METRIC_INFO, metric_unit, unit_power

    assert [metric_unit("control_energy", j) for j in range(4)] == ["(N m)^2 s", "(N m)^2 s", "N^2 s", "(N m)^2 s"]
    assert [metric_unit("ise", j) for j in (0, 2)] == ["rad^2 s", "m^2 s"]
    assert [metric_unit("tv_per_s", j) for j in (0, 2)] == ["N m/s", "N/s"]
    assert [metric_unit("max_abs_ed", j) for j in (0, 2)] == ["rad/s", "m/s"]
    assert unit_power("rad/s", 2) == "(rad/s)^2" and unit_power("kg", 1) == "kg"
    # no template squares a bare placeholder: every power of a joint unit goes through unit_power
    assert not any("}^" in tpl for tpl, _ in METRIC_INFO.values())
    # the CSV carries the same unit
    t = np.linspace(0.0, 1.0, 11)
    m = compute_metrics(synthetic(t, u=np.ones((11, 4))))
    rows = [r for r in metrics_table({"x": m}) if r["metric"] == "control_energy"]
    assert [r["unit"] for r in rows] == ["(N m)^2 s", "(N m)^2 s", "N^2 s", "(N m)^2 s"]
