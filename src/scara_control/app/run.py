"""One run of the page: simulate an :class:`~scara_control.app.state.AppState`, measure it, and
prepare what the page draws (decimated series, arm frames, the chattering badge, a sentence
saying what ran). Plain NumPy; nothing here imports Panel.

* :func:`simulate_state` builds the state's experiment through the config layer, runs its
  controller (:meth:`Experiment.run`) and computes its metrics (:func:`compute_metrics` with the
  experiment's ``[metrics]`` options): what ``scara simulate`` would compute for the same TOML.
* :func:`chattering_badge` applies the report's chattering thresholds to the HF power fraction.
* :func:`minmax_decimate` thins a long series for display, keeping each bucket's extremes.
* :func:`arm_frames` places the links for the top and side views with :meth:`Robot.fk`.
* :func:`describe_run` writes the run's conditions as a sentence, from the run's objects.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.analysis.animation import frame_indices
from scara_control.analysis.claims import CHATTER_HF_MAX, SMC_CHATTER_HF_MIN
from scara_control.app.state import AppState, build
from scara_control.experiments.config import Experiment
from scara_control.metrics import METRIC_INFO, Metrics, compute_metrics, metric_unit
from scara_control.model.params import JOINT_NAMES, Robot
from scara_control.sim.result import Result

__all__ = ["AppRun", "Badge", "SHOWN_METRICS", "animation_indices", "arm_frames", "chattering_badge", "describe_run",
           "metric_rows", "minmax_decimate", "simulate_state"]

SHOWN_METRICS: tuple[tuple[str, str], ...] = (
    ("max_abs_e", "max |e|"),
    ("max_abs_e_ss", "steady-state max |e|"),
    ("rmse", "RMS e"),
    ("tv_per_s", "TV(u) / s"),
    ("hf_power_fraction", "HF fraction of u"),
    ("control_energy", "energy ∫u² dt"),
)
"""The metrics of the page's table (key, label); definitions in docs/metrics.md."""
for _key, _ in SHOWN_METRICS:  # a development error, caught on import
    if _key not in METRIC_INFO:  # pragma: no cover
        raise RuntimeError(f"unknown metric {_key!r}")


@dataclass(frozen=True)
class Badge:
    """The chattering verdict of a run: ``level`` "chattering" | "some" | "smooth" | "n/a",
    ``text`` (what the page shows), ``rule`` (how it was decided, with the numbers)."""

    level: str
    text: str
    rule: str


def chattering_badge(metrics: Metrics) -> Badge:
    """Chattering from the HF power fraction of the torque (the share of its power above the
    metrics' cut-off frequency, Welch), with the thresholds of the report's claims
    (:mod:`scara_control.analysis.claims`):

    * ``"chattering"`` if any joint has more than ``SMC_CHATTER_HF_MIN`` (0.5) of its power above
      the cut-off ("SMC shows chattering");
    * ``"smooth"`` if every joint has at most ``CHATTER_HF_MAX`` (0.01) ("chattering removed");
    * ``"some"`` in between; ``"n/a"`` if the fraction is not finite (e.g. too short a run).
    """
    hf = np.asarray(metrics["hf_power_fraction"], dtype=float)
    cutoff = metrics.conditions.get("hf_cutoff")
    where = f" above {cutoff:g} Hz" if isinstance(cutoff, int | float) else " above the cut-off"
    worst = int(np.nanargmax(hf)) if np.any(np.isfinite(hf)) else 0
    values = ", ".join(f"{jn} {v:.3g}" for jn, v in zip(JOINT_NAMES, hf, strict=True))
    rule = (f"HF power fraction of u{where} ({values}): chattering if any joint > {SMC_CHATTER_HF_MIN:g}, "
            f"smooth if every joint <= {CHATTER_HF_MAX:g} (the report's thresholds)")
    if not np.all(np.isfinite(hf)):
        return Badge("n/a", "chattering: n/a", rule)
    if np.any(hf > SMC_CHATTER_HF_MIN):
        return Badge("chattering", f"chattering ({JOINT_NAMES[worst]}: {hf[worst]:.0%} of u's power is HF)", rule)
    if np.all(hf <= CHATTER_HF_MAX):
        return Badge("smooth", f"no chattering (HF fraction <= {CHATTER_HF_MAX:g})", rule)
    return Badge("some", f"some HF torque ({JOINT_NAMES[worst]}: {hf[worst]:.1%})", rule)


@dataclass(frozen=True)
class AppRun:
    """A simulated state: its raw config, experiment, result, metrics, badge and sentence."""

    state: AppState
    raw: dict[str, Any]
    experiment: Experiment
    result: Result
    metrics: Metrics | None
    badge: Badge
    sentence: str
    wall_time_s: float

    @property
    def controller(self) -> Any:
        return self.experiment.controllers[0]


def simulate_state(state: AppState, *, on_built: Callable[[Experiment], None] | None = None) -> AppRun:
    """Build (raises ``ConfigError``), simulate and measure ``state``; ``on_built(experiment)`` is
    called between the build and the run."""
    start = time.perf_counter()
    exp = build(state)
    if on_built is not None:
        on_built(exp)
    result = exp.run(0)
    metrics = compute_metrics(result, exp.metrics) if len(result) >= 2 else None
    badge = chattering_badge(metrics) if metrics is not None else Badge("n/a", "chattering: n/a", "no samples")
    return AppRun(state=state.copy(), raw=exp.raw, experiment=exp, result=result, metrics=metrics, badge=badge,
                  sentence=describe_run(exp, result), wall_time_s=time.perf_counter() - start)


# ---------------------------------------------------------------------------------------- display
def minmax_decimate(t: np.ndarray, y: np.ndarray, n_out: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """At most about ``n_out`` points of the series ``y(t)`` for a line plot: the samples split
    into ``n_out // 2`` buckets of equal count, and from each its smallest and largest value, in
    time order (so a chattering band keeps its envelope). NaN entries are skipped unless a bucket
    holds nothing else. Short series are returned as they are."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.shape[0]
    if n <= n_out:
        return t, y
    nb = max(n_out // 2, 1)
    w = n // nb
    m = nb * w
    block = y[:m].reshape(nb, w)
    nan = np.isnan(block)
    lo = np.argmin(np.where(nan, np.inf, block), axis=1)
    hi = np.argmax(np.where(nan, -np.inf, block), axis=1)
    base = np.arange(nb) * w
    idx = np.sort(np.concatenate([base + lo, base + hi]))
    idx = np.unique(np.concatenate([[0], idx, np.arange(m, n)[-1:] if m < n else [n - 1]]))
    return t[idx], y[idx]


def arm_frames(robot: Robot, q: np.ndarray, q_ref: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Where the links are for each row of ``q`` (n, 4), for the top view (x-y) and the side view
    (r-z, r the horizontal distance of the tool from the base axis):

    ``ex, ey`` the elbow (``a1 (cos q1, sin q1)``), ``x, y, z`` the tool point (translation of
    :meth:`Robot.fk`, ``z = -d3``), ``r = hypot(x, y)``, ``yaw`` the tool's heading (from the
    rotation of :meth:`Robot.fk`); with ``q_ref`` the same for the reference prefixed ``ref_``.
    Rows with a non-finite ``q`` are NaN."""
    out: dict[str, np.ndarray] = {}
    for prefix, qq in (("", q), ("ref_", q_ref)):
        if qq is None:
            continue
        qq = np.asarray(qq, dtype=float)
        good = np.all(np.isfinite(qq), axis=1)
        T = np.full((qq.shape[0], 4, 4), np.nan)
        if np.any(good):
            T[good] = robot.fk(qq[good])
        out[prefix + "ex"] = robot.a1 * np.cos(qq[:, 0])
        out[prefix + "ey"] = robot.a1 * np.sin(qq[:, 0])
        out[prefix + "x"], out[prefix + "y"], out[prefix + "z"] = T[:, 0, 3], T[:, 1, 3], T[:, 2, 3]
        out[prefix + "r"] = np.hypot(T[:, 0, 3], T[:, 1, 3])
        out[prefix + "yaw"] = np.arctan2(T[:, 1, 0], T[:, 0, 0])
    return out


def animation_indices(result: Result, fps: float = 25.0) -> np.ndarray:
    """Samples shown by the arm views' time slider: the frames of ``scara animate`` at ``fps``."""
    return frame_indices(result, fps=fps)


# ---------------------------------------------------------------------------------------- labels
def _vec(v: Any, unit: str = "") -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(v, dtype=float)) + "]" + (f" {unit}" if unit else "")


def _robot_differences(plant: Robot, model: Robot) -> list[str]:
    a, b = plant.to_dict(), model.to_dict()
    return [f"{k} {b[k]:.4g} (plant {a[k]:.4g})" for k in a if k != "name" and a[k] != b[k]
            and isinstance(a[k], float)]


def describe_run(exp: Experiment, result: Result | None = None) -> str:
    """What the run used, as one sentence built from its objects: controller, plant, the
    controller's own model (kind, gravity and Coriolis compensation, parameters that differ from
    the plant's), reference and start, timing, perturbations and, after the run, its status."""
    ctrl = exp.controllers[0]
    parts = [f"{ctrl.name} ({type(ctrl).__name__}) on the {exp.plant.name} plant (robot {exp.robot.name!r})"]
    model = getattr(ctrl, "model", None)
    if model is not None:
        comp = []
        if hasattr(ctrl, "gravity"):
            comp.append("gravity compensated" if ctrl.gravity else "gravity not compensated")
        if hasattr(ctrl, "coriolis"):
            comp.append("Coriolis compensated" if ctrl.coriolis else "Coriolis not compensated")
        diff = _robot_differences(exp.robot, model.robot)
        comp.append("parameters as the plant's" if not diff else "differs in " + ", ".join(diff))
        parts.append(f"its own model: {model.name}, " + ", ".join(comp))
    e0 = np.asarray(exp.reference(exp.options.t0).q, dtype=float).reshape(4) - exp.q0
    start = "starting on the reference" if np.allclose(e0, 0.0) else f"starting off it, e(0) = {_vec(e0)}"
    parts.append(f"reference {type(exp.reference).__name__}, {start}")
    parts.append(f"t_final {exp.t_final:g} s, dt {exp.options.dt:g} s, control period {exp.options.control_dt:g} s")
    pert = exp.perturbations
    items = []
    if pert is not None:
        d, sn, act, fr = pert.disturbance, pert.sensor, pert.actuator, pert.friction
        if d is not None:
            extra = {"sine": f" at {d.frequency:g} Hz", "noise": f", cut-off {d.frequency:g} Hz from {d.t0:g} s",
                     "step": f" from {d.t0:g} s"}.get(d.kind, "")
            items.append(f"{d.kind} disturbance {_vec(d.amplitude)}{extra}")
        if sn is not None and (np.any(sn.q_std) or np.any(sn.qd_std) or np.any(sn.q_step) or np.any(sn.qd_step)):
            items.append(f"sensor noise q_std {_vec(sn.q_std)}")
        if act is not None and np.any(np.isfinite(act.tau_max)):
            items.append(f"saturation |u| <= {_vec(act.tau_max)}")
        if fr is not None:
            items.append(f"friction viscous {_vec(fr.viscous)}, Coulomb {_vec(fr.coulomb)}")
    parts.append("perturbations: " + ("; ".join(items) if items else "none"))
    text = "; ".join(parts)
    if result is not None and not result.ok:
        text += f". DIVERGED at t = {result.meta.get('fail_time'):.4g} s ({result.meta.get('status_message')})"
    return text + "."


def metric_rows(metrics: Metrics) -> list[tuple[str, str, list[tuple[float, str]]]]:
    """Rows of the metrics table: (key, label, [(value, unit) per joint])."""
    return [(key, label, [(float(metrics[key][j]), metric_unit(key, j)) for j in range(4)])
            for key, label in SHOWN_METRICS]

