"""Per-joint tracking, effort and chattering metrics of a run (definitions: docs/metrics.md).

All but one metric come from the streaming kernels in :mod:`scara_control.metrics.streaming` (the
same code the simulators run inside their loop). The exception is the high-frequency power
fraction of the torque, which needs the whole series (Welch's method,
:func:`~scara_control.metrics.streaming.welch_psd`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scara_control._validation import check_nonnegative, check_positive, check_vector
from scara_control.metrics import streaming as MK
from scara_control.metrics.cases import case_of_result
from scara_control.model.params import FORCE_UNITS, JOINT_NAMES, JOINT_UNITS

__all__ = [
    "Metrics",
    "MetricOptions",
    "METRIC_NAMES",
    "compute_metrics",
    "metric_unit",
    "unit_power",
    "FORCE_UNITS",
    "hf_power_fraction",
    "METRIC_INFO",
    "METRIC_LABELS",
    "metrics_table",
    "table_to_markdown",
    "table_to_csv",
    "DEFAULT_BAND",
    "DEFAULT_HF_CUTOFF",
]

DEFAULT_BAND = MK.DEFAULT_BAND
DEFAULT_HF_CUTOFF = MK.DEFAULT_HF_CUTOFF
hf_power_fraction = MK.hf_power_fraction

# name -> (unit template, description); {u} is the joint's unit (rad or m), {f} its force unit (N m or N);
# {u2}, {f2} their squares, a compound unit in parentheses: "(N m)^2", "N^2" (see metric_unit)
METRIC_INFO: dict[str, tuple[str, str]] = {
    "rmse": ("{u}", "root-mean-square position error"),
    "max_abs_e": ("{u}", "max |e| over the run"),
    "t_max_abs_e": ("s", "time of the max |e| over the run"),
    "max_abs_e_ss": ("{u}", "max |e| for t >= t_ss"),
    "iae": ("{u} s", "integral of |e|"),
    "ise": ("{u2} s", "integral of e^2"),
    "itae": ("{u} s^2", "integral of t |e|"),
    "rmse_ed": ("{u}/s", "root-mean-square velocity error"),
    "max_abs_ed": ("{u}/s", "max |ed| over the run"),
    "max_abs_ed_ss": ("{u}/s", "max |ed| for t >= t_ss"),
    "control_energy": ("{f2} s", "integral of u^2 (zero-order hold)"),
    "rms_u": ("{f}", "RMS torque"),
    "peak_abs_u": ("{f}", "peak |u|"),
    "tv": ("{f}", "total variation sum |u_k - u_(k-1)|"),
    "tv_per_s": ("{f}/s", "total variation per second"),
    "s_switches_per_s": ("1/s", "sign changes of s per second"),
    "max_abs_s_ss": ("{u}/s", "max |s| for t >= t_ss (steady-state band)"),
    "reaching_time": ("s", "time until |s| stays within the band"),
    "lyapunov_fraction": ("-", "fraction of out-of-band samples with V_k <= V_(k-1)"),
    "hf_power_fraction": ("-", "fraction of u's power above the cut-off frequency (Welch)"),
}
METRIC_LABELS: dict[str, str] = {
    "rmse": "RMS e", "max_abs_e": "max |e|", "t_max_abs_e": "time of max |e|", "max_abs_e_ss": "max |e|, steady",
    "iae": "IAE", "ise": "ISE", "itae": "ITAE", "rmse_ed": "RMS ed", "max_abs_ed": "max |ed|",
    "max_abs_ed_ss": "max |ed|, steady", "control_energy": "control energy", "rms_u": "RMS u",
    "peak_abs_u": "peak |u|", "tv": "TV of u", "tv_per_s": "TV of u per second",
    "s_switches_per_s": "sign changes of s per second", "max_abs_s_ss": "max |s|, steady",
    "reaching_time": "reaching time", "lyapunov_fraction": "Lyapunov fraction",
    "hf_power_fraction": "HF power fraction",
}
"""A short name of each metric for table rows and axis labels ("steady": over t >= t_ss)."""
METRIC_NAMES = MK.METRIC_NAMES
if set(METRIC_INFO) != set(METRIC_NAMES) or set(METRIC_LABELS) != set(METRIC_NAMES):  # pragma: no cover
    raise RuntimeError("METRIC_INFO, METRIC_LABELS and METRIC_NAMES disagree")


class SteadyWindowWarning(UserWarning):
    """The steady-state window of a metric computation holds no sample."""


@dataclass(frozen=True)
class MetricOptions:
    """Options of the metrics (docs/metrics.md), one set of defaults for every caller.

    Parameters
    ----------
    t_ss : float, optional
        Start of the steady-state window, s (default: the middle of the run). The steady-state
        metrics are NaN, with a :class:`SteadyWindowWarning`, when no sample lies at or after it.
    band : float or 4 floats
        Band on |s| for the reaching time and the Lyapunov fraction.
    hf_cutoff : float
        Cut-off frequency, Hz, of the high-frequency torque power fraction.
    """

    t_ss: float | None = None
    band: float | tuple[float, ...] = DEFAULT_BAND
    hf_cutoff: float = DEFAULT_HF_CUTOFF

    def __post_init__(self) -> None:
        if self.t_ss is not None:
            object.__setattr__(self, "t_ss", check_nonnegative("t_ss", self.t_ss))
        b = self.band
        band = check_vector("band", b, positive=True)
        object.__setattr__(self, "band", band[0] if np.ndim(b) == 0 else band)
        object.__setattr__(self, "hf_cutoff", check_positive("hf_cutoff", self.hf_cutoff))

    def window_start(self, t_first: float, t_last: float) -> float:
        """``t_ss``, or the middle of a run from ``t_first`` to ``t_last`` when it is not set."""
        return float(t_first + 0.5 * (t_last - t_first)) if self.t_ss is None else float(self.t_ss)

    def band_vector(self) -> np.ndarray:
        """The band as a (4,) array."""
        return np.asarray(check_vector("band", self.band, positive=True))

    def replace(self, **changes: Any) -> MetricOptions:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def check_steady_window(t_ss: float, t_last: float) -> None:
    """Warn when the steady window ``t >= t_ss`` holds no sample of a run ending at ``t_last``."""
    if t_ss > t_last + 1e-12 and math.isfinite(t_last):
        warnings.warn(f"metrics: t_ss = {t_ss:g} s is after the last sample (t = {t_last:g} s); the steady-state "
                      "metrics are NaN", SteadyWindowWarning, stacklevel=3)


def unit_power(unit: str, p: int) -> str:
    """``unit`` raised to ``p``: "N^2" for a simple unit, "(N m)^2" for a product or quotient
    (where "N m^2" would square only the metre)."""
    if p == 1:
        return unit
    return f"({unit})^{p}" if (" " in unit or "/" in unit) else f"{unit}^{p}"


def metric_unit(name: str, joint: int) -> str:
    """Unit string of ``name`` for joint index ``joint`` (0..3), e.g. "(N m)^2 s" for the control
    energy of a revolute joint and "N^2 s" for the quill's."""
    u = JOINT_UNITS[joint]
    f = FORCE_UNITS[joint]
    return METRIC_INFO[name][0].format(u=u, f=f, u2=unit_power(u, 2), f2=unit_power(f, 2))


@dataclass(frozen=True)
class Metrics:
    """Metric values per joint (``metrics["rmse"]`` is a (4,) array) and the conditions."""

    values: dict[str, np.ndarray]
    conditions: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"unknown metric {name!r}; known: {', '.join(self.values)}") from None

    def __iter__(self):
        return iter(self.values)

    def as_dict(self) -> dict[str, float]:
        """Flat ``{"rmse.q1": ..., ...}``."""
        return {f"{m}.{jn}": float(v[j]) for m, v in self.values.items() for j, jn in enumerate(JOINT_NAMES)}


def compute_metrics(result: Any, options: MetricOptions | None = None) -> Metrics:
    """Metrics of a :class:`~scara_control.sim.result.Result` (docs/metrics.md), with the window,
    band and cut-off of ``options`` (:class:`MetricOptions`; default: its defaults)."""
    opts = MetricOptions() if options is None else options
    if not isinstance(opts, MetricOptions):
        raise ValueError(f"options must be a MetricOptions, got {type(opts).__name__}")
    t = np.ascontiguousarray(result.t, dtype=float)
    if t.shape[0] < 2:
        raise ValueError("a result needs at least 2 samples for metrics")
    t_ss = opts.window_start(t[0], t[-1])
    check_steady_window(t_ss, float(t[-1]))
    band_v = opts.band_vector()
    hf_cutoff = opts.hf_cutoff
    out = np.empty((MK.N_METRICS, 4))
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (result.e, result.ed, result.s, result.u)]
    MK.metrics_from_series(t, *arrays, t_ss, band_v, out)
    out[MK.M_HF_FRACTION] = hf_power_fraction(result.u, 1.0 / float(result.control_dt), hf_cutoff)
    values = {name: out[i].copy() for i, name in enumerate(METRIC_NAMES)}
    case = case_of_result(result)
    conditions = {
        "label": result.label,
        "controller": result.meta.get("controller", result.label),
        "plant_model": result.meta.get("plant_model"),
        "controller_model": case.controller_model,
        "gravity": case.gravity,
        "perturbations": "; ".join(case.perturbations) or "none",
        "start": case.start,
        "case": case.label(),
        "dt": result.dt,
        "control_dt": result.control_dt,
        "integrator": result.meta.get("integrator"),
        "t_ss": t_ss,
        "band": band_v.tolist(),
        "hf_cutoff": hf_cutoff,
        "status": result.status,
    }
    return Metrics(values, conditions)


TABLE_CONDITIONS = ("plant_model", "controller_model", "gravity", "perturbations", "start", "case")
"""Conditions of a run repeated on every row of :func:`metrics_table` (from the run's objects)."""


def metrics_table(items: dict[str, Metrics], names: tuple[str, ...] = METRIC_NAMES) -> list[dict[str, Any]]:
    """Long-format rows ``{run, metric, joint, value, unit, dt, control_dt, plant_model,
    controller_model, gravity, perturbations, start, case}`` for CSV/Markdown: the conditions are
    those of :func:`compute_metrics` (generated from the run's objects, see
    :mod:`scara_control.metrics.cases`); ``controller`` is the controller's name."""
    rows = []
    for run, m in items.items():
        c = m.conditions
        for name in names:
            for j, jn in enumerate(JOINT_NAMES):
                row = {"run": run, "metric": name, "joint": jn, "value": float(m[name][j]),
                       "unit": metric_unit(name, j), "dt": c.get("dt"), "control_dt": c.get("control_dt")}
                row.update({k: c.get(k) for k in TABLE_CONDITIONS})
                row["controller"] = c.get("controller", c.get("label"))
                rows.append(row)
    return rows


def table_to_csv(rows: list[dict[str, Any]]) -> str:
    """CSV text of :func:`metrics_table` rows."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def table_to_markdown(items: dict[str, Metrics], names: tuple[str, ...] = METRIC_NAMES) -> str:
    """A wide Markdown table: one row per (run, metric), one column per joint; conditions above."""
    lines = []
    conds = {(m.conditions.get("plant_model"), m.conditions.get("dt"), m.conditions.get("control_dt"))
             for m in items.values()}
    for plant, dt, cdt in sorted(conds, key=str):
        lines.append(f"Conditions: plant model `{plant}`, dt = {dt:g} s, control_dt = {cdt:g} s.")
    lines.append("")
    lines.append("| run | metric | " + " | ".join(JOINT_NAMES) + " |")
    lines.append("|---|---|" + "---|" * 4)
    for run, m in items.items():
        for name in names:
            cells = " | ".join(_fmt(v) + f" {metric_unit(name, j)}" for j, v in enumerate(m[name]))
            lines.append(f"| {run} | {name} | {cells} |")
    return "\n".join(lines) + "\n"


def _fmt(v: float) -> str:
    if not np.isfinite(v):
        return "n/a" if np.isnan(v) else "inf"
    return f"{v:.3g}"
