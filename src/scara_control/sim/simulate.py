"""``simulate``: one closed-loop run of a plant, a controller and a reference.

The controller is sampled every ``control_dt`` seconds and its torque held (zero-order hold)
while the plant is integrated with fixed steps ``dt`` (RK4 or Euler) or, for accuracy checks,
adaptively by :func:`scipy.integrate.solve_ivp` over each control interval. The controller is
never called inside an integrator, so its log lines up with time and a switching law cannot stall
the step size.

Two paths run the same kernels: the **compiled** loop (built-in controllers, fixed-step
integrators) and the **Python** loop (any controller with ``initial_state()`` and ``step()``, and
the adaptive integrator). ``backend="auto"`` picks the compiled one when it can.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from scara_control._validation import check_finite, shown
from scara_control.control.controllers import CompiledController, ControlStep
from scara_control.model.dynamics import DynamicsModel
from scara_control.model.kinematics import check_joint_limits
from scara_control.sim import _kernels as SK
from scara_control.sim.options import INTEGRATORS, RECORD_BYTES_PER_SAMPLE, SimOptions
from scara_control.sim.perturbations import Perturbations
from scara_control.sim.result import Result
from scara_control.trajectory.base import Trajectory

__all__ = ["simulate", "SimOptions", "INTEGRATORS", "BACKENDS", "SimulationError", "prepare", "Prepared"]

INTEGRATOR_CODES = {"euler": SK.INTEGRATOR_EULER, "rk4": SK.INTEGRATOR_RK4, "adaptive": -1}
"""Kernel code of each of :data:`~scara_control.sim.options.INTEGRATORS` (-1: not compiled)."""
BACKENDS = ("auto", "compiled", "python")
_NO_PERTURBATIONS = Perturbations()
_DEFAULT_OPTIONS = SimOptions()


class SimulationError(ValueError):
    """The inputs of a simulation are inconsistent (e.g. control_dt not a multiple of dt)."""


class Prepared:
    """Validated, array-form inputs shared by the single-run and batch simulators: the options,
    the control grid ``t_grid`` (``n`` samples, ``n_sub`` plant steps each), the reference on it,
    and the joint-limit box ``qlo, qhi`` of the divergence check."""

    __slots__ = ("options", "n", "n_sub", "dt", "Tc", "t0", "t_grid", "ref_q", "ref_qd", "ref_qdd", "ref_repr",
                 "integrator", "qlo", "qhi", "u_bound", "lo", "hi")

    def timing(self) -> SK.Timing:
        """The kernels' :class:`~scara_control.sim._kernels.Timing` (fixed-step integrators only)."""
        return SK.Timing(INTEGRATOR_CODES[self.integrator], self.dt, self.n_sub, self.Tc, self.t0)

    def limits(self) -> SK.Limits:
        return SK.Limits(self.qlo, self.qhi, self.u_bound)

    def reference(self) -> SK.Reference:
        return SK.Reference(self.ref_q, self.ref_qd, self.ref_qdd)


def _duration(seconds: float) -> str:
    for unit, size in (("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def _refuse_steps(t_final: float, dt: float, steps: float, max_steps: int) -> None:
    need = (f"{steps:.3g} integration steps (about {_duration(steps * 0.5e-6)} at 0.5 us per step)"
            if math.isfinite(steps) else "more integration steps than a float can count")
    raise SimulationError(f"t_final = {t_final:g} s at dt = {dt:g} s needs {need}, more than max_steps = "
                          f"{max_steps:.3g}; check t_final and dt, or raise max_steps")


def prepare(plant: DynamicsModel, reference: Any, t_final: float, options: SimOptions, *,
            record: bool = True) -> Prepared:
    """Validate a run's size and evaluate the reference on the control grid.

    Refuses, before allocating anything, a run that needs more than ``options.max_steps`` plant
    steps or, when ``record``, more than ``options.max_record_bytes`` of recorded signals.
    """
    if not isinstance(options, SimOptions):
        raise SimulationError(f"options must be a SimOptions, got {type(options).__name__}")
    if not isinstance(plant, DynamicsModel):
        raise SimulationError(
            f"plant must be a DynamicsModel (e.g. RigidBodyDynamics(robot)), got {type(plant).__name__}"
        )
    if not hasattr(reference, "evaluate"):
        raise SimulationError(f"reference must be a Trajectory (with evaluate(t)), got {type(reference).__name__}")
    pr = Prepared()
    pr.options = options
    pr.dt, pr.Tc, pr.t0, pr.n_sub = options.dt, options.sample_period, options.t0, options.substeps
    try:
        t_final = check_finite("t_final", t_final)
    except ValueError as exc:
        raise SimulationError(str(exc)) from None
    if t_final <= pr.t0:
        raise SimulationError(f"t_final ({t_final:g} s) must be greater than t0 ({pr.t0:g} s)")
    periods = (t_final - pr.t0) / pr.Tc  # a float: t_final = 1e308 has no integer sample count
    if not periods * pr.n_sub <= 2.0 * options.max_steps:
        _refuse_steps(t_final, pr.dt, periods * pr.n_sub, options.max_steps)
    n = options.n_samples(t_final)
    if n < 2:
        raise SimulationError(f"t_final - t0 ({t_final - pr.t0:g} s) is shorter than one control period")
    steps = (n - 1) * pr.n_sub
    if steps > options.max_steps:
        _refuse_steps(t_final, pr.dt, steps, options.max_steps)
    if record and n * RECORD_BYTES_PER_SAMPLE > options.max_record_bytes:
        need = n * RECORD_BYTES_PER_SAMPLE
        raise SimulationError(
            f"t_final = {t_final:g} s at control_dt = {pr.Tc:g} s records {n:.3g} samples ({need / 1024**3:.3g} GiB), "
            f"more than max_record_bytes = {options.max_record_bytes / 1024**3:.3g} GiB; check t_final and "
            "control_dt, or raise max_record_bytes"
        )
    pr.n = n
    pr.t_grid, pr.ref_q, pr.ref_qd, pr.ref_qdd, pr.ref_repr = _reference_on_grid(reference, pr.t0, pr.Tc, n)
    pr.integrator = options.integrator
    pr.lo, pr.hi = lo, hi = plant.robot.limits
    if options.limit_margin is None:
        pr.qlo, pr.qhi = np.full(4, -np.inf), np.full(4, np.inf)
    else:
        with np.errstate(over="ignore"):  # a margin of 1e308: no limit (inf), not a warning
            m = options.limit_margin * (hi - lo)
        pr.qlo, pr.qhi = lo - m, hi + m
    pr.u_bound = options.u_bound
    return pr


def initial_state(plant: DynamicsModel, pr: Prepared, q0: Any, qd0: Any) -> np.ndarray:
    """``x0 = (q0, qd0)``; defaults: on the reference at t0. Rejects a start outside the limits."""
    x0 = np.empty(8)
    for name, val, default, sl in (("q0", q0, pr.ref_q[0], slice(0, 4)), ("qd0", qd0, pr.ref_qd[0], slice(4, 8))):
        if val is None:
            x0[sl] = default
            continue
        v = np.asarray(val, dtype=np.float64)
        if v.shape != (4,) or not np.isfinite(v).all():
            raise SimulationError(f"{name} must be 4 finite numbers, got {shown(val)}")
        x0[sl] = v
    q = x0[:4]
    if ((q < pr.lo - LIMIT_TOL) | (q > pr.hi + LIMIT_TOL)).any():  # the message names the joint
        check_joint_limits(plant.robot, q, what="initial configuration q0", tol=LIMIT_TOL)
    return x0


LIMIT_TOL = 1e-9
"""Tolerance (rad or m) of the start's joint-limit check
(:func:`~scara_control.model.kinematics.check_joint_limits`)."""

_REF_CACHE: OrderedDict[tuple, tuple] = OrderedDict()
_REF_LOCK = threading.Lock()
_REF_LAST: list[tuple | None] = [None]
"""The last cached ``(reference, grid, value)``: the same object again skips hashing it."""
_REF_CACHE_BYTES = 64 * 2**20
"""Most bytes of reference samples :func:`_reference_on_grid` keeps (13 floats per sample)."""


def _reference_on_grid(reference: Any, t0: float, Tc: float, n: int) -> tuple:
    """``(t_grid, q, qd, qdd, repr)`` of ``reference`` on ``t0 + k Tc``, ``k < n``, validated.

    A built-in reference (a frozen, hashable :class:`~scara_control.trajectory.base.Trajectory`
    dataclass: equal fields, equal samples) is evaluated once per value and grid and kept, the
    least recently used first out beyond :data:`_REF_CACHE_BYTES`: an optimiser calling
    :func:`simulate` in a loop, or a sweep building the same reference for every run, does not
    evaluate it again. The arrays are never handed out (results get copies). Any other object
    with ``evaluate(t)`` is evaluated on every call.
    """
    last = _REF_LAST[0]
    if last is not None and last[0] is reference and last[1] == (t0, Tc, n):  # the same object again
        return last[2]
    key = None
    params = getattr(type(reference), "__dataclass_params__", None)
    if isinstance(reference, Trajectory) and params is not None and params.frozen:
        try:
            key = (reference, float(t0), float(Tc), int(n))
            hash(key)
        except TypeError:  # a field that is not hashable (an array, a list): no caching
            key = None
        if key is not None:
            with _REF_LOCK:  # simulate_batch(keep_series=True) calls simulate from threads
                hit = _REF_CACHE.get(key)
                if hit is not None:
                    _REF_CACHE.move_to_end(key)
                    _REF_LAST[0] = (reference, (t0, Tc, n), hit)
                    return hit
    t_grid = t0 + np.arange(n) * Tc
    sample = reference.evaluate(t_grid)
    arrays = []
    for name, arr in zip(("q", "qd", "qdd"), sample, strict=True):
        arr = np.ascontiguousarray(arr, dtype=np.float64)
        if arr.shape != (n, 4):
            raise SimulationError(f"reference {name} has shape {arr.shape}, expected ({n}, 4)")
        if not np.isfinite(arr).all():
            raise SimulationError(f"reference {name} contains NaN or inf")
        arrays.append(arr)
    value = (t_grid, *arrays, repr(reference))
    if key is not None and 13 * 8 * n <= _REF_CACHE_BYTES:
        with _REF_LOCK:
            _REF_CACHE[key] = value
            _REF_LAST[0] = (reference, (t0, Tc, n), value)
            while sum(13 * 8 * k[3] for k in _REF_CACHE) > _REF_CACHE_BYTES:
                _REF_CACHE.popitem(last=False)
    return value


def check_friction_stiffness(plant: DynamicsModel, pert: np.ndarray, x0: np.ndarray, dt: float) -> None:
    """Refuse a Coulomb regularisation the fixed-step integrator cannot resolve (see perturbations)."""
    fc = pert[SK.PT_COULOMB:SK.PT_COULOMB + 4]
    if not fc.max() > 0.0:
        return
    minv = np.diag(np.linalg.inv(plant.mass_matrix(x0[:4])))
    with np.errstate(over="ignore"):  # Fc = 1e308 is stiff (inf), not a warning
        stiff = fc / pert[SK.PT_STRIBECK_V] * minv * dt
    if np.any(stiff > 1.0):
        j = int(np.argmax(stiff))
        need = fc[j] * minv[j] * dt
        raise SimulationError(
            f"friction.v_s = {pert[SK.PT_STRIBECK_V]:g} is too small for dt = {dt:g}: the regularised Coulomb "
            f"friction of joint {j + 1} is numerically stiff; use v_s >= {need:.3g} or a smaller dt"
        )


def simulate(
    plant: DynamicsModel,
    controller: Any,
    reference: Any,
    t_final: float,
    *,
    options: SimOptions | None = None,
    q0: Any = None,
    qd0: Any = None,
    perturbations: Perturbations | None = None,
    backend: str = "auto",
    label: str | None = None,
) -> Result:
    """Simulate ``plant`` under ``controller`` tracking ``reference`` from ``options.t0`` to ``t_final``.

    Parameters
    ----------
    plant : DynamicsModel
        The "true" robot (:class:`RigidBodyDynamics` or :class:`ThesisDynamics` of a Robot).
    controller : Controller
        A built-in controller or any object with ``initial_state()`` and ``step(t, q, qd, ref, state)``.
    reference : Trajectory
        Evaluated once on the control grid (``reference.evaluate(t)`` -> q, qd, qdd).
    t_final : float
        End time in s; the last sample is the last control instant <= t_final.
    options : SimOptions, optional
        Integration step, control period, integrator, divergence limits (default: ``SimOptions()``,
        dt = control_dt = 1e-4 s, RK4).
    q0, qd0 : array_like (4,), optional
        Initial state; default: on the reference at t0.
    perturbations : Perturbations, optional
        Friction, disturbances, sensor noise, actuator limits/delay.
    backend : {"auto", "compiled", "python"}
        "auto" runs built-in controllers with a fixed-step integrator on the compiled loop.
    label : str, optional
        Name of the run in plots and tables (default: the controller's name).

    Returns
    -------
    Result
        Signals at the control instants and metadata; ``result.ok`` is False if the run diverged
        (the arrays then end at the last good sample).
    """
    options = _DEFAULT_OPTIONS if options is None else options
    if backend not in BACKENDS:
        raise SimulationError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if not (hasattr(controller, "step") and hasattr(controller, "initial_state")):
        raise SimulationError(f"controller must have initial_state() and step(); got {type(controller).__name__}")
    pr = prepare(plant, reference, t_final, options)
    integrator = options.integrator
    x0 = initial_state(plant, pr, q0, qd0)
    if perturbations is not None and not isinstance(perturbations, Perturbations):
        raise SimulationError(f"perturbations must be a Perturbations object, got {type(perturbations).__name__}")
    perturbations = perturbations or _NO_PERTURBATIONS
    pert = perturbations.pack()
    if integrator != "adaptive":
        check_friction_stiffness(plant, pert, x0, pr.dt)
    compiled_ok = isinstance(controller, CompiledController) and integrator != "adaptive"
    if backend == "compiled" and not compiled_ok:
        raise SimulationError("backend 'compiled' needs a built-in controller and a fixed-step integrator")
    use_compiled = compiled_ok and backend != "python"

    n = pr.n
    block = np.full((5, n, 4), np.nan)  # one allocation, C-contiguous (n, 4) rows for the kernel
    rec = dict(zip(("q", "qd", "u", "s", "k"), block, strict=True))
    rec_t = np.full(n, np.nan)
    status = np.zeros((1, 3))
    wall = time.perf_counter()
    if use_compiled:
        spec, out = SK.no_metrics()
        SK.run(SK.Plants(plant.kind, plant.params[None], pert[None], x0[None]), controller.pack(), pr.timing(),
               pr.limits(), pr.reference(), spec, SK.Record(rec_t, rec["q"], rec["qd"], rec["u"], rec["s"], rec["k"]),
               out, status, *SK.scratch(1))
    else:
        _python_loop(plant, controller, pr, x0, pert, options.rtol, options.atol, rec_t, rec, status[0])
    wall = time.perf_counter() - wall
    status = status[0]

    code = int(status[0])
    m = int(status[2]) if code == SK.STATUS_OK else int(status[2]) + 1  # keep the failing sample
    m = min(m, n)
    meta: dict[str, Any] = {
        "label": label or getattr(controller, "name", type(controller).__name__),
        "controller": getattr(controller, "name", type(controller).__name__),
        "controller_params": controller.describe() if hasattr(controller, "describe") else {},
        "plant_model": plant.name,
        "robot": plant.robot.to_dict(),
        "reference": pr.ref_repr,
        "dt": pr.dt,
        "control_dt": pr.Tc,
        "integrator": integrator,
        "t0": pr.t0,
        "options": options.to_dict(),
        "t_final": float(pr.t_grid[-1]),
        "q0": x0[:4].tolist(),
        "qd0": x0[4:].tolist(),
        "perturbations": perturbations.describe(),
        "backend": "compiled" if use_compiled else "python",
        "wall_time_s": wall,
        "status": "ok" if code == SK.STATUS_OK else "diverged",
        "status_message": SK.STATUS_MESSAGES[code],
        "status_code": code,
        "fail_time": None if code == SK.STATUS_OK else float(status[1]),
    }
    return Result(
        t=pr.t_grid[:m].copy(), q=rec["q"][:m], qd=rec["qd"][:m], q_ref=pr.ref_q[:m].copy(),
        qd_ref=pr.ref_qd[:m].copy(), qdd_ref=pr.ref_qdd[:m].copy(), u=rec["u"][:m], s=rec["s"][:m],
        k=rec["k"][:m], meta=meta,
    )


class _RefView:
    """(q, qd, qdd) of one control sample, as the controller's ``ref`` argument."""

    __slots__ = ("q", "qd", "qdd")

    def __init__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        self.q, self.qd, self.qdd = q, qd, qdd

    def __iter__(self):
        return iter((self.q, self.qd, self.qdd))


def _python_loop(plant, controller, pr, x0, pert, rtol, atol, rec_t, rec, status) -> None:
    """The Python twin of ``_kernels.run`` (same order of operations, same kernels)."""
    q, qd = x0[:4].copy(), x0[4:].copy()
    state = controller.initial_state()
    qm, qdm = np.empty(4), np.empty(4)
    u_app, u_prev, u_delayed = np.zeros(4), np.zeros(4), np.zeros(4)
    dnoise = np.zeros(4)
    W, mt, aux = SK.scratch(1)
    delay = pert[SK.PT_DELAY] > 0
    integ = INTEGRATOR_CODES[pr.integrator]
    SK.seed_noise(int(pert[SK.PT_SEED]), mt, aux)
    status[0], status[1], status[2] = SK.STATUS_OK, math.nan, 0
    for i in range(pr.n):
        t = pr.t0 + i * pr.Tc
        SK.measure(pert, q, qd, qm, qdm, W, mt, aux)
        out = controller.step(t, qm.copy(), qdm.copy(), _RefView(pr.ref_q[i], pr.ref_qd[i], pr.ref_qdd[i]), state)
        if not isinstance(out, ControlStep):
            if isinstance(out, tuple) and len(out) == 2:
                out = ControlStep(*out)
            else:
                raise SimulationError("controller.step must return a ControlStep or a (u, state) tuple")
        u_cmd = np.ascontiguousarray(out.u, dtype=np.float64)
        if u_cmd.shape != (4,):
            raise SimulationError(f"controller.step returned u of shape {u_cmd.shape}, expected (4,)")
        state = out.state
        if delay:
            SK.actuate(pert, u_delayed, u_prev, pr.Tc, u_app)
            u_delayed[:] = u_cmd
        else:
            SK.actuate(pert, u_cmd, u_prev, pr.Tc, u_app)
        u_prev[:] = u_app
        rec_t[i] = t
        rec["q"][i] = q
        rec["qd"][i] = qd
        rec["u"][i] = u_app
        if out.s is not None:
            rec["s"][i] = out.s
        if out.k is not None:
            rec["k"][i] = out.k
        code = SK.check(q, qd, u_cmd, pr.qlo, pr.qhi, pr.u_bound)
        if code != SK.STATUS_OK:
            status[0], status[1] = code, t
            break
        status[2] = i + 1
        if i < pr.n - 1:
            if integ >= 0:
                SK.integrate_interval(plant.kind, plant.params, pert, integ, t, pr.dt, pr.n_sub, q, qd, u_app,
                                      dnoise, W)
            else:
                x = _adaptive_interval(plant, pert, t, pr.Tc, pr.dt, np.concatenate([q, qd]), u_app.copy(),
                                       dnoise.copy(), rtol, atol, W)
                q[:], qd[:] = x[:4], x[4:]
            SK.advance_noise(pert, pr.Tc, dnoise, W, mt, aux)


def _adaptive_interval(plant, pert, t, Tc, max_step, x, u, dnoise, rtol, atol, W) -> np.ndarray:
    from scipy.integrate import solve_ivp

    qdd = np.empty(4)

    def f(tt: float, xx: np.ndarray) -> np.ndarray:
        SK.rhs(plant.kind, plant.params, pert, tt, np.ascontiguousarray(xx[:4]), np.ascontiguousarray(xx[4:]), u,
               dnoise, qdd, W)
        return np.concatenate([xx[4:], qdd])

    sol = solve_ivp(f, (t, t + Tc), x, method="DOP853", rtol=rtol, atol=atol, max_step=max_step)
    if not sol.success:
        return np.full(8, np.nan)
    return sol.y[:, -1]
