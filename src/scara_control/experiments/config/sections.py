"""The tables around the loop: ``[simulation]``, ``[initial]``, ``[perturbations]``, ``[metrics]``
and ``[output]``.

Each ``read_*`` function reads one table into the object the simulator takes (``SimOptions``,
the initial state, ``Perturbations``, ``MetricOptions``) or, for ``[output]``, a plain dict.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.experiments.config.schema import Context, Section, building, is_number
from scara_control.metrics.compute import MetricOptions
from scara_control.model.kinematics import check_joint_limits
from scara_control.model.params import Robot
from scara_control.sim.options import INTEGRATORS, RECORD_BYTES_PER_SAMPLE, SimOptions
from scara_control.sim.perturbations import Actuator, Disturbance, Friction, Perturbations, SensorNoise
from scara_control.trajectory.thesis import THESIS_OFFSET, THESIS_T_FINAL

__all__ = ["SIM_KEYS", "START_MODES", "PERTURBATION_PARTS", "SAVE_FORMATS", "FIGURE_FORMATS", "DEFAULT_PLOTS",
           "plot_choices", "read_simulation", "budget_key", "read_initial", "read_perturbations", "read_metrics",
           "read_output"]

SIM_KEYS = ("t_final", "dt", "control_dt", "integrator", "limit_margin", "u_bound")
START_MODES = ("on-reference", "offset", "explicit")
PERTURBATION_PARTS = {  # table -> (class, {key: "vec" | "vec-inf" | "num" | "str" | "int"})
    "friction": (Friction, {"viscous": "vec", "coulomb": "vec", "v_s": "num"}),
    "disturbance": (Disturbance, {"kind": "str", "amplitude": "vec", "t0": "num", "frequency": "num", "phase": "num"}),
    "sensor": (SensorNoise, {"q_std": "vec", "qd_std": "vec", "q_step": "vec", "qd_step": "vec"}),
    "actuator": (Actuator, {"tau_max": "vec-inf", "rate_max": "vec-inf", "delay": "int"}),
}
SAVE_FORMATS = ("npz", "parquet")
FIGURE_FORMATS = ("png", "svg", "pdf")
DEFAULT_PLOTS = ("overview",)
_SIM_DEFAULTS = SimOptions()


def read_simulation(ctx: Context, data: Any) -> tuple[float, SimOptions]:
    """``(t_final, SimOptions)`` of ``[simulation]`` (``control_dt`` defaults to ``dt``)."""
    sec = Section(ctx, {} if data is None else data, "simulation", SIM_KEYS)
    t_final = sec.number("t_final", THESIS_T_FINAL)
    kw = {k: sec.number(k, getattr(_SIM_DEFAULTS, k)) for k in ("dt", "limit_margin", "u_bound")}
    kw["control_dt"] = sec.number("control_dt", kw["dt"])
    kw["integrator"] = sec.string("integrator", _SIM_DEFAULTS.integrator, INTEGRATORS)
    with building(ctx, "simulation", {k: sec.key(k) for k in kw}):
        return t_final, SimOptions(**kw)


def budget_key(t_final: float, options: SimOptions, data: Any) -> str:
    """The ``[simulation]`` key to blame for a run over ``max_steps`` or ``max_record_bytes``.

    ``t_final`` if the run would fit with the thesis's horizon instead; else the step (``dt``)
    or, when the recording is too large, the sample period (``control_dt`` if given).
    """
    def over(t: float) -> tuple[bool, bool]:
        n = options.n_samples(t)
        return n * options.substeps > options.max_steps, n * RECORD_BYTES_PER_SAMPLE > options.max_record_bytes

    steps, record = over(min(t_final, THESIS_T_FINAL))
    if not (steps or record):
        return "simulation.t_final"
    if not steps and "control_dt" in (data or {}):
        return "simulation.control_dt"
    return "simulation.dt"


def read_initial(ctx: Context, data: Any, robot: Robot, q_ref0: np.ndarray, qd_ref0: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(q0, qd0)`` (read-only arrays) of ``[initial]``, given the reference at t = 0."""
    sec = Section(ctx, {} if data is None else data, "initial", ("start", "q0", "qd0"))
    start = sec.string("start", "on-reference", START_MODES)
    if start != "explicit":
        for k in ("q0", "qd0"):
            if k in sec:
                raise ctx.error(sec.key(k), f'only used with start = "explicit" (start is {json.dumps(start)})')
    if start == "on-reference":
        q0, qd0 = q_ref0.copy(), qd_ref0.copy()
    elif start == "offset":  # thesis_scenario("offset"): the errors THESIS_OFFSET, at rest
        q0, qd0 = q_ref0 + np.asarray(THESIS_OFFSET), np.zeros(4)
    else:
        q0 = np.array(sec.vector("q0", broadcast=False), dtype=float)
        qd0 = np.array(sec.vector("qd0", (0.0,) * 4), dtype=float)
    with building(ctx, sec.key("q0") if start == "explicit" else "initial"):
        check_joint_limits(robot, q0, what=f'initial configuration q0 (start = "{start}")')
    for a in (q0, qd0):
        a.setflags(write=False)
    return q0, qd0


def read_perturbations(ctx: Context, data: Any) -> Perturbations | None:
    """The ``Perturbations`` of ``[perturbations]`` (None if the table is absent)."""
    if data is None:
        return None
    sec = Section(ctx, data, "perturbations", ("seed", *PERTURBATION_PARTS))
    parts: dict[str, Any] = {}
    for name, (cls, spec) in PERTURBATION_PARTS.items():
        table = sec.table(name)
        if table is None:
            continue
        psec = Section(ctx, table, sec.key(name), spec)
        kwargs: dict[str, Any] = {}
        for key, kind in spec.items():
            if key not in psec:
                continue
            if kind in ("vec", "vec-inf"):
                kwargs[key] = psec.vector(key, inf_string=kind == "vec-inf")
            elif kind == "num":
                kwargs[key] = psec.number(key)
            elif kind == "int":
                kwargs[key] = psec.integer(key)
            else:
                kwargs[key] = psec.string(key)
        with building(ctx, psec.path, {k: psec.key(k) for k in kwargs}):
            parts[name] = cls(**kwargs)
    seed = sec.integer("seed", 0)
    with building(ctx, sec.key("seed"), {}):
        return Perturbations(seed=seed, **parts)


def read_metrics(ctx: Context, data: Any, t_final: float) -> MetricOptions:
    """The ``MetricOptions`` of ``[metrics]``; the steady-state window must start before t_final."""
    sec = Section(ctx, {} if data is None else data, "metrics", ("t_ss", "band", "hf_cutoff"))
    kw: dict[str, Any] = {}
    if "t_ss" in sec:
        kw["t_ss"] = sec.number("t_ss")
        if kw["t_ss"] >= t_final:
            raise ctx.error(sec.key("t_ss"), f"the steady-state window must start before t_final = {t_final:g} s, "
                                             f"got {kw['t_ss']:g} s")
    if "band" in sec:  # one number, or 4
        kw["band"] = sec.number("band") if is_number(sec.data["band"]) else sec.vector("band")
    if "hf_cutoff" in sec:
        kw["hf_cutoff"] = sec.number("hf_cutoff")
    with building(ctx, "metrics", {k: sec.key(k) for k in kw}):
        return MetricOptions(**kw)


def plot_choices() -> tuple[str, ...]:
    """Values of ``[output] plots``: the kinds of :func:`~scara_control.analysis.plots.plot_result`
    and ``"compare"`` (imports matplotlib, so only called when plots are asked for)."""
    from scara_control.analysis.plots import PLOT_KINDS

    return (*PLOT_KINDS, "compare")


def read_output(ctx: Context, data: Any) -> dict[str, Any]:
    """``[output]``: ``dir`` (Path), ``format``, ``save`` and ``plots`` (tuples of names)."""
    sec = Section(ctx, {} if data is None else data, "output", ("dir", "format", "save", "plots"))
    directory = sec.string("dir", "scara-results")
    if not directory.strip():
        raise ctx.error(sec.key("dir"), "must not be empty")
    save = sec.strings("save", ("npz",), SAVE_FORMATS)
    if "parquet" in save and importlib.util.find_spec("pyarrow") is None:
        raise ctx.error(sec.key("save"), "saving Parquet needs pyarrow: pip install 'scara-control[io]'")
    given = sec.data.get("plots")
    plots = sec.strings("plots", DEFAULT_PLOTS, plot_choices() if given else ())
    return {"dir": Path(directory), "format": sec.string("format", "png", FIGURE_FORMATS), "save": save,
            "plots": plots}
