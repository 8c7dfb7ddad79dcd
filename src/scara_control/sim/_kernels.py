"""Compiled simulation core: the closed loop for a block of runs in lock-step, and its pieces.

One implementation serves every path. :func:`_simulate_block` advances ``L`` runs (lanes) through
the whole horizon with the lane-major layout of :mod:`scara_control._lanes`: at each control
sample it measures, calls the controllers (:func:`scara_control.control._kernels.controller_lanes`),
actuates, checks for divergence, updates the streaming metrics, then integrates the plants over
the control period with the torque held. It is compiled twice, with a constant lane count:

* :func:`run`, ``L = 1``: one run, recorded (``simulate``); :func:`run_metrics` the same without
  recording and with the streaming metrics (the scalar batch path);
* :func:`run_block`, ``L = LANES``: runs ``lo..hi`` of a batch in blocks of ``LANES``; each loop
  over the lanes is straight-line code that LLVM vectorises across runs (``simulate_batch``).

A run that diverges in a block is frozen (its state stops changing; the masks of
:func:`_apply_lane`) and records its status, time and sample count while the others go on; a
block stops when every run in it has stopped. The Python loop of :mod:`scara_control.sim.simulate`
(user-defined controllers, the adaptive integrator) calls the same pieces through the ``L = 1``
wrappers at the end of this module (:func:`measure`, :func:`actuate`, :func:`check`,
:func:`integrate_interval`, :func:`rhs`, :func:`advance_noise`).

The kernels take a few named packs, unpacked once at the top of :func:`_simulate_block`:
:class:`Plants` (model kind, per-run parameters, perturbations, initial states), the controllers'
:class:`~scara_control.control.controllers.ControllerPack`, :class:`Timing`, :class:`Limits`,
:class:`Reference`, :class:`MetricSpec`, :class:`Record`, and the scratch arrays.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from scara_control import _fastmath as fm
from scara_control._jit import njit
from scara_control._lanes import at, load4, load13, store4
from scara_control.control import _kernels as CK
from scara_control.control import _layout as CL
from scara_control.metrics import streaming as MK
from scara_control.model import _kernels as dyn
from scara_control.sim import _random as rng

# ---------------------------------------------------------------- perturbation vector layout
PT_VISCOUS = 0  # 4: viscous friction coefficients, N m s/rad (N s/m)
PT_COULOMB = 4  # 4: Coulomb friction levels, N m (N)
PT_STRIBECK_V = 8  # velocity scale of the tanh regularisation of sgn(qd), rad/s (m/s)
PT_DIST_KIND = 9  # 0 none, 1 constant, 2 step, 3 sinusoid, 4 band-limited noise
PT_DIST_AMP = 10  # 4: amplitude (noise: standard deviation), N m (N)
PT_DIST_T0 = 14  # step time / start time, s
PT_DIST_FREQ = 15  # sinusoid frequency / noise cut-off, Hz
PT_DIST_PHASE = 16  # sinusoid phase, rad
PT_NOISE_Q = 17  # 4: std of additive sensor noise on q
PT_NOISE_QD = 21  # 4: std of additive sensor noise on qd
PT_QUANT_Q = 25  # 4: quantisation step of q (0 = none)
PT_QUANT_QD = 29  # 4: quantisation step of qd (0 = none)
PT_TAU_MAX = 33  # 4: actuator saturation |u| <= tau_max (inf = none)
PT_RATE_MAX = 37  # 4: actuator rate limit |du/dt| <= rate_max (inf = none)
PT_DELAY = 41  # samples of control delay (0 or 1)
PT_SEED = 42  # seed of the noise generator
N_PERT = 43
DIST_NONE, DIST_CONSTANT, DIST_STEP, DIST_SINE, DIST_NOISE = 0, 1, 2, 3, 4

INTEGRATOR_EULER, INTEGRATOR_RK4 = 0, 1

# status codes
STATUS_OK, STATUS_NONFINITE, STATUS_JOINT_LIMIT, STATUS_TORQUE_BOUND, STATUS_BAD_TORQUE = 0, 1, 2, 3, 4
STATUS_MESSAGES = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "state became NaN or inf",
    STATUS_JOINT_LIMIT: "a joint went past its limit by more than the margin",
    STATUS_TORQUE_BOUND: "|u| exceeded the torque bound",
    STATUS_BAD_TORQUE: "the controller returned NaN or inf",
}

LANES = 16
"""Runs per block of the batch kernel (a multiple of the SIMD width: 4 doubles in AVX2, 8 in AVX-512)."""

# ---------------------------------------------------------------- lane slots: controller, plant, metrics
CB = 0  # the controller's slots (control/_layout.py)
SB = CB + CL.N_CB  # the plant's and the loop's
SB_P = SB  # N_EXT plant parameters
SB_PERT = SB_P + dyn.N_EXT  # N_PERT perturbation vector
SB_Q = SB_PERT + N_PERT  # true state q, qd
SB_QD = SB_Q + 4
SB_UPREV = SB_QD + 4  # previously applied torque (rate limit)
SB_UDELAY = SB_UPREV + 4  # the command waiting one sample (delay)
SB_UAPP = SB_UDELAY + 4  # torque applied over the interval
SB_DNOISE = SB_UAPP + 4  # band-limited noise disturbance
SB_NQ = SB_DNOISE + 4  # standard normal draws of the sample: sensor q, qd, disturbance
SB_NQD = SB_NQ + 4
SB_ND = SB_NQD + 4
SB_QS = SB_ND + 4  # RK4 stage state and weighted sums
SB_VS = SB_QS + 4
SB_AQ = SB_VS + 4
SB_AV = SB_AQ + 4
SB_A = SB_AV + 4  # stage acceleration
SB_D = SB_A + 4  # disturbance at the stage times t, t + dt/2, t + dt (3 x 4)
SB_ACTIVE = SB_D + 12  # 1 while the run is going on
SB_CODE = SB_ACTIVE + 1  # status code
SB_TFAIL = SB_CODE + 1  # time of the failing sample
SB_DONE = SB_TFAIL + 1  # samples completed
MB = SB_DONE + 1  # the streaming metrics (metrics/streaming.py)
N_W = MB + MK.N_MB
"""Slots per lane of the scratch array ``W`` (``N_W * L`` floats)."""


class Plants(NamedTuple):
    """The plant side of ``n`` runs: one model ``kind``, per-run extended parameters (n, N_EXT),
    perturbation vectors (n, N_PERT) and initial states (n, 8)."""

    kind: int
    params: np.ndarray
    pert: np.ndarray
    x0: np.ndarray


class Timing(NamedTuple):
    """Integrator code, plant step ``dt``, steps per control sample, control period ``Tc``, start ``t0`` (s)."""

    integrator: int
    dt: float
    n_sub: int
    Tc: float
    t0: float


class Limits(NamedTuple):
    """Divergence check: joint box ``qlo, qhi`` (4,) and the torque bound."""

    qlo: np.ndarray
    qhi: np.ndarray
    u_bound: float


class Reference(NamedTuple):
    """The reference on the control grid: q, qd, qdd, each (n_samples, 4)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class MetricSpec(NamedTuple):
    """Whether to compute the streaming metrics, the steady window start ``t_ss`` and the band (4,)."""

    on: bool
    t_ss: float
    band: np.ndarray


class Record(NamedTuple):
    """Recorded signals of a single run (rows = samples; zero rows: record nothing)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    s: np.ndarray
    k: np.ndarray


def neutral_perturbations() -> np.ndarray:
    """The perturbation vector of an ideal plant (no friction, disturbance, noise or limits)."""
    pert = np.zeros(N_PERT)
    pert[PT_STRIBECK_V] = 1.0
    pert[PT_TAU_MAX:PT_TAU_MAX + 4] = np.inf
    pert[PT_RATE_MAX:PT_RATE_MAX + 4] = np.inf
    return pert


def no_record() -> Record:
    """The ``rec`` of a kernel call that records nothing."""
    return Record(np.empty(0), *(np.empty((0, 4)) for _ in range(5)))


def no_metrics() -> tuple[MetricSpec, np.ndarray]:
    """The ``spec`` and ``out`` of a kernel call that computes no metrics."""
    return MetricSpec(False, 0.0, np.zeros(4)), np.zeros((1, 1, 4))


def scratch(lanes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch for a kernel call of ``lanes`` lanes: ``W`` and the noise generators' state."""
    return (np.zeros(N_W * lanes), *rng.new_state(lanes))


# ---------------------------------------------------------------- plant forces (scalars)
@njit(forceinline=True)
def friction_force(b, fc, v_s, qd, coulomb):
    """Joint friction ``b qd + Fc tanh(qd / v_s)`` (the Coulomb part only if ``coulomb`` and ``Fc != 0``)."""
    return b * qd + (fc * fm.tanh(qd / v_s) if coulomb & (fc != 0.0) else 0.0)


@njit(forceinline=True)
def disturbance_force(kind, amp, t0, freq, phase, dnoise, t, with_sine):
    """External disturbance of one joint at time ``t`` (kind ``DIST_*``; the sine only if ``with_sine``)."""
    sine = amp * fm.sin(2.0 * math.pi * freq * t + phase) if with_sine else 0.0
    started = t >= t0
    d = amp if kind == DIST_CONSTANT else 0.0
    d = (amp if started else 0.0) if kind == DIST_STEP else d
    d = sine if kind == DIST_SINE else d
    return (dnoise if started else 0.0) if kind == DIST_NOISE else d


@njit(forceinline=True)
def _pt(W, L, r, k):
    return W[at(SB_PERT + k, L, r)]


# ---------------------------------------------------------------- one lane: measure, apply
@njit(forceinline=True)
def _measure_lane(W, L, r, quantised):
    """Sensor model: additive Gaussian noise (the draws of the sample), then quantisation (if
    ``quantised``: any lane quantises), into the controller's measured ``q, qd``."""
    _measure_joint(W, L, r, 0, quantised)
    _measure_joint(W, L, r, 1, quantised)
    _measure_joint(W, L, r, 2, quantised)
    _measure_joint(W, L, r, 3, quantised)


@njit(forceinline=True)
def _measure_joint(W, L, r, j, quantised):
    a = W[at(SB_Q + j, L, r)] + _pt(W, L, r, PT_NOISE_Q + j) * W[at(SB_NQ + j, L, r)]
    v = W[at(SB_QD + j, L, r)] + _pt(W, L, r, PT_NOISE_QD + j) * W[at(SB_NQD + j, L, r)]
    if quantised:
        hq = _pt(W, L, r, PT_QUANT_Q + j)
        hqd = _pt(W, L, r, PT_QUANT_QD + j)
        a = hq * np.floor(a / hq + 0.5) if hq > 0.0 else a
        v = hqd * np.floor(v / hqd + 0.5) if hqd > 0.0 else v
    W[at(CB + CL.CB_QM + j, L, r)] = a
    W[at(CB + CL.CB_QDM + j, L, r)] = v


@njit(forceinline=True)
def actuated(u_cmd, u_prev, rate_max, tau_max, Tc):
    """Actuator model: rate limit relative to the previously applied torque, then saturation."""
    r = rate_max * Tc
    v = u_prev + min(r, max(-r, u_cmd - u_prev)) if r < math.inf else u_cmd
    return min(tau_max, max(-tau_max, v))


@njit(forceinline=True)
def status_code(q, qd, u, qlo, qhi, u_bound):
    """Divergence check of one state (4-tuples) and commanded torque: a status code (0 = fine).
    The first failing test decides: non-finite state, then per joint the limit, a non-finite
    torque and the torque bound."""
    code = STATUS_OK  # the last test first, so that the first failing one is written last
    code = _joint_status(code, q[3], u[3], qlo[3], qhi[3], u_bound)
    code = _joint_status(code, q[2], u[2], qlo[2], qhi[2], u_bound)
    code = _joint_status(code, q[1], u[1], qlo[1], qhi[1], u_bound)
    code = _joint_status(code, q[0], u[0], qlo[0], qhi[0], u_bound)
    finite = math.isfinite(q[0]) & math.isfinite(q[1]) & math.isfinite(q[2]) & math.isfinite(q[3]) \
        & math.isfinite(qd[0]) & math.isfinite(qd[1]) & math.isfinite(qd[2]) & math.isfinite(qd[3])
    return code if finite else STATUS_NONFINITE


@njit(forceinline=True)
def _joint_status(code, q, u, qlo, qhi, u_bound):
    code = STATUS_TORQUE_BOUND if abs(u) > u_bound else code
    code = STATUS_BAD_TORQUE if not math.isfinite(u) else code
    return STATUS_JOINT_LIMIT if ((q < qlo) | (q > qhi)) else code


@njit(forceinline=True)
def _actuate_joint(W, L, r, j, delay, Tc):
    u_cmd = W[at(CB + CL.CB_U + j, L, r)]
    u_delayed = W[at(SB_UDELAY + j, L, r)]
    u = actuated(u_delayed if delay else u_cmd, W[at(SB_UPREV + j, L, r)], _pt(W, L, r, PT_RATE_MAX + j),
                 _pt(W, L, r, PT_TAU_MAX + j), Tc)
    W[at(SB_UDELAY + j, L, r)] = u_cmd if delay else u_delayed
    W[at(SB_UPREV + j, L, r)] = u
    W[at(SB_UAPP + j, L, r)] = u


@njit(forceinline=True)
def _apply_lane(W, L, r, i, t, Tc, qr, qdr, qlo, qhi, u_bound, metrics_on, t_ss, band):
    """Actuate the command (delay, rate limit, saturation), check the state, and count the sample
    in the status and the metrics - or, for a failing check, stop the run (``SB_ACTIVE = 0``)."""
    delay = _pt(W, L, r, PT_DELAY) > 0.0
    _actuate_joint(W, L, r, 0, delay, Tc)
    _actuate_joint(W, L, r, 1, delay, Tc)
    _actuate_joint(W, L, r, 2, delay, Tc)
    _actuate_joint(W, L, r, 3, delay, Tc)
    q = load4(W, L, r, SB_Q)
    qd = load4(W, L, r, SB_QD)
    code = status_code(q, qd, load4(W, L, r, CB + CL.CB_U), qlo, qhi, u_bound)
    active = W[at(SB_ACTIVE, L, r)] != 0.0
    fail = active & (code != STATUS_OK)
    on = active & (code == STATUS_OK)
    W[at(SB_CODE, L, r)] = code if fail else W[at(SB_CODE, L, r)]
    W[at(SB_TFAIL, L, r)] = t if fail else W[at(SB_TFAIL, L, r)]
    W[at(SB_DONE, L, r)] = i + 1.0 if on else W[at(SB_DONE, L, r)]
    W[at(SB_ACTIVE, L, r)] = 1.0 if on else 0.0
    e = (qr[0] - q[0], qr[1] - q[1], qr[2] - q[2], qr[3] - q[3])
    ed = (qdr[0] - qd[0], qdr[1] - qd[1], qdr[2] - qd[2], qdr[3] - qd[3])
    MK.metrics_update(W, L, r, MB, t, e, ed, load4(W, L, r, CB + CL.CB_S), load4(W, L, r, SB_UAPP), t_ss, band,
                      on & metrics_on)


# ---------------------------------------------------------------- one lane: the plant over one step
@njit(forceinline=True)
def _disturbance_lane(W, L, r, t, dt, with_sine):
    """The disturbance at the RK4 stage times ``t, t + dt/2, t + dt`` into ``SB_D``."""
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for c in range(3):
            for j in range(4):
                _disturbance_joint(W, L, r, c, j, t + (0.5 * c) * dt, with_sine)
    else:
        _disturbance_at(W, L, r, 0, t, with_sine)
        _disturbance_at(W, L, r, 1, t + 0.5 * dt, with_sine)
        _disturbance_at(W, L, r, 2, t + 1.0 * dt, with_sine)


@njit(forceinline=True)
def _disturbance_at(W, L, r, c, tc, with_sine):
    _disturbance_joint(W, L, r, c, 0, tc, with_sine)
    _disturbance_joint(W, L, r, c, 1, tc, with_sine)
    _disturbance_joint(W, L, r, c, 2, tc, with_sine)
    _disturbance_joint(W, L, r, c, 3, tc, with_sine)


@njit(forceinline=True)
def _disturbance_joint(W, L, r, c, j, tc, with_sine):
    W[at(SB_D + 4 * c + j, L, r)] = disturbance_force(
        _pt(W, L, r, PT_DIST_KIND), _pt(W, L, r, PT_DIST_AMP + j), _pt(W, L, r, PT_DIST_T0), _pt(W, L, r, PT_DIST_FREQ),
        _pt(W, L, r, PT_DIST_PHASE), W[at(SB_DNOISE + j, L, r)], tc, with_sine)


@njit(forceinline=True)
def _stage_begin(W, L, r):
    for j in range(4):
        W[at(SB_QS + j, L, r)] = W[at(SB_Q + j, L, r)]
        W[at(SB_VS + j, L, r)] = W[at(SB_QD + j, L, r)]
        W[at(SB_AQ + j, L, r)] = 0.0
        W[at(SB_AV + j, L, r)] = 0.0


@njit(forceinline=True)
def _force(W, L, r, j, c, v_s, coulomb):
    """The generalized force on joint ``j`` at the stage: ``u - friction + disturbance``."""
    return W[at(SB_UAPP + j, L, r)] - friction_force(_pt(W, L, r, PT_VISCOUS + j), _pt(W, L, r, PT_COULOMB + j), v_s,
                                                     W[at(SB_VS + j, L, r)], coulomb) + W[at(SB_D + 4 * c + j, L, r)]


@njit(forceinline=True)
def _stage_system(W, L, r, kind, c, coulomb):
    """``M`` and ``f - h`` at the stage state, ``f = u + d(t) - (b qd + Fc tanh(qd / v_s))``, a tuple
    ``(m00, m01, m03, m11, m13, m22, m33, r0, r1, r2, r3)``."""
    v_s = _pt(W, L, r, PT_STRIBECK_V)
    f0 = _force(W, L, r, 0, c, v_s, coulomb)
    f1 = _force(W, L, r, 1, c, v_s, coulomb)
    f2 = _force(W, L, r, 2, c, v_s, coulomb)
    f3 = _force(W, L, r, 3, c, v_s, coulomb)
    d = load13(W, L, r, SB_P + dyn.N_BASE)
    m00, m01, m03, m11, m13, m22, m33, h0, h1, h2, h3 = dyn.structured_terms(
        kind, d, W[at(SB_QS, L, r)], W[at(SB_QS + 1, L, r)], W[at(SB_VS, L, r)], W[at(SB_VS + 1, L, r)])
    return m00, m01, m03, m11, m13, m22, m33, f0 - h0, f1 - h1, f2 - h2, f3 - h3


@njit(forceinline=True)
def _stage_accel(W, L, r, kind, c, coulomb):
    """Plant accelerations at the stage state, ``M qdd = f - h`` (:func:`_stage_system`), by LDL^T
    into ``SB_A``; returns 1 if the block of M was not positive definite (see :func:`_stage_cramer`)."""
    m = _stage_system(W, L, r, kind, c, coulomb)
    x0, x1, x2, x3, ok = dyn.solve_ldl(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10])
    W[at(SB_A, L, r)] = x0
    W[at(SB_A + 1, L, r)] = x1
    W[at(SB_A + 2, L, r)] = x2
    W[at(SB_A + 3, L, r)] = x3
    return 0 if ok else 1


@njit(forceinline=True)
def _stage_cramer(W, L, r, kind, c, coulomb):
    """Where LDL^T failed, the accelerations by Cramer's rule (an indefinite published model; rare,
    so the system is evaluated again rather than stored)."""
    m = _stage_system(W, L, r, kind, c, coulomb)
    ok = dyn.solve_ldl(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10])[4]
    x = dyn.solve_cramer(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10])
    store4(W, L, r, SB_A, load4(W, L, r, SB_A) if ok else x)


@njit(forceinline=True)
def _stage_end(W, L, r, b, cn, dt):
    """Add the stage to the RK4 sums and set the next stage's state ``x + cn dt k``."""
    for j in range(4):
        vs = W[at(SB_VS + j, L, r)]
        a = W[at(SB_A + j, L, r)]
        W[at(SB_AQ + j, L, r)] += b * vs
        W[at(SB_AV + j, L, r)] += b * a
        W[at(SB_QS + j, L, r)] = W[at(SB_Q + j, L, r)] + cn * dt * vs
        W[at(SB_VS + j, L, r)] = W[at(SB_QD + j, L, r)] + cn * dt * a


@njit(forceinline=True)
def _step_end(W, L, r, scale):
    """``x += scale * sum``; a stopped run keeps its state."""
    on = W[at(SB_ACTIVE, L, r)] != 0.0
    for j in range(4):
        q = W[at(SB_Q + j, L, r)]
        qd = W[at(SB_QD + j, L, r)]
        W[at(SB_Q + j, L, r)] = q + scale * W[at(SB_AQ + j, L, r)] if on else q
        W[at(SB_QD + j, L, r)] = qd + scale * W[at(SB_AV + j, L, r)] if on else qd


@njit(inline="always")  # numba-inlined: its loops over lanes must see the constant stride
def _stage_lanes(W, L, nl, kind, c, coulomb):
    """The stage accelerations of every lane (one loop per model kind and friction model, so that
    both are constants inside it), with the Cramer fix-up where needed."""
    bad = 0
    if L == 1:  # a single run: one copy, model and friction chosen at run time (see control/_kernels)
        bad = _stage_accel(W, L, 0, kind, c, coulomb)
    elif kind == dyn.RIGID_BODY:
        if coulomb:
            for r in range(nl):
                bad += _stage_accel(W, L, r, dyn.RIGID_BODY, c, True)
        else:
            for r in range(nl):
                bad += _stage_accel(W, L, r, dyn.RIGID_BODY, c, False)
    else:
        if coulomb:
            for r in range(nl):
                bad += _stage_accel(W, L, r, dyn.THESIS, c, True)
        else:
            for r in range(nl):
                bad += _stage_accel(W, L, r, dyn.THESIS, c, False)
    if bad > 0:
        for r in range(nl):
            _stage_cramer(W, L, r, kind, c, coulomb)


@njit(inline="always")  # numba-inlined: its loops over lanes must see the constant stride
def _plant_step(W, L, nl, kind, integrator, t, dt, disturbed, with_sine, coulomb):
    """One plant step of ``dt`` from ``t`` for every lane: classical RK4 (or explicit Euler) with the
    torque held, written as a loop over its stages so that the plant appears once per model kind."""
    if disturbed:
        if L == 1:
            _disturbance_lane(W, L, 0, t, dt, with_sine)
        elif with_sine:
            for r in range(nl):
                _disturbance_lane(W, L, r, t, dt, True)
        else:
            for r in range(nl):
                _disturbance_lane(W, L, r, t, dt, False)
    for r in range(nl):
        _stage_begin(W, L, r)
    n_stages = 1 if integrator == INTEGRATOR_EULER else 4
    for stage in range(n_stages):
        # RK4 tableau: c = (0, 1/2, 1/2, 1), b = (1, 2, 2, 1)/6; c indexes SB_D (t, t + dt/2, t + dt)
        c = 0 if stage == 0 else (2 if stage == 3 else 1)
        b = 1.0 if (stage == 0 or stage == 3) else 2.0
        cn = 1.0 if stage == 2 else 0.5  # c of the next stage
        _stage_lanes(W, L, nl, kind, c, coulomb)
        for r in range(nl):
            _stage_end(W, L, r, b, cn, dt)
    scale = dt if n_stages == 1 else dt / 6.0
    for r in range(nl):
        _step_end(W, L, r, scale)


@njit(forceinline=True)
def _noise_lane(W, L, r, Tc):
    """First-order low-pass filtered white noise, one sample per control interval, with stationary
    standard deviation equal to the amplitude: ``d_{k+1} = a d_k + sqrt(1 - a^2) sigma n_k``."""
    noise = _pt(W, L, r, PT_DIST_KIND) == DIST_NOISE
    a = fm.exp(-2.0 * math.pi * _pt(W, L, r, PT_DIST_FREQ) * Tc)
    c = math.sqrt(1.0 - a * a)
    for j in range(4):
        d = W[at(SB_DNOISE + j, L, r)]
        new = a * d + c * _pt(W, L, r, PT_DIST_AMP + j) * W[at(SB_ND + j, L, r)]
        W[at(SB_DNOISE + j, L, r)] = new if noise else d


# ---------------------------------------------------------------- noise draws (scalar, per lane)
@njit(forceinline=True)
def _draw_sensor(W, L, r, mt, aux):
    """The sample's sensor-noise draws of lane ``r``, in the order of joints, q before qd."""
    for j in range(4):
        nq = rng.normal(mt, aux, r) if _pt(W, L, r, PT_NOISE_Q + j) > 0.0 else 0.0
        nqd = rng.normal(mt, aux, r) if _pt(W, L, r, PT_NOISE_QD + j) > 0.0 else 0.0
        W[at(SB_NQ + j, L, r)] = nq
        W[at(SB_NQD + j, L, r)] = nqd


@njit(forceinline=True)
def _draw_disturbance(W, L, r, mt, aux):
    if _pt(W, L, r, PT_DIST_KIND) == DIST_NOISE:
        for j in range(4):
            W[at(SB_ND + j, L, r)] = rng.normal(mt, aux, r)


# ---------------------------------------------------------------- the block
@njit(forceinline=True)
def _load_lane(W, L, r, plants, ctrl, i, mt, aux):
    """Lane ``r`` := run ``i``: parameters, perturbations, initial state, zero controller state, an
    empty metric record, a seeded noise generator."""
    CK.load_controller(W, L, r, CB, ctrl, i)
    for k in range(CL.N_STATE):
        W[at(CB + CL.CB_STATE + k, L, r)] = 0.0
    for k in range(dyn.N_EXT):
        W[at(SB_P + k, L, r)] = plants.params[i, k]
    for k in range(N_PERT):
        W[at(SB_PERT + k, L, r)] = plants.pert[i, k]
    for j in range(4):
        W[at(SB_Q + j, L, r)] = plants.x0[i, j]
        W[at(SB_QD + j, L, r)] = plants.x0[i, 4 + j]
        for slot in (SB_UPREV, SB_UDELAY, SB_UAPP, SB_DNOISE, SB_NQ, SB_NQD, SB_ND):
            W[at(slot + j, L, r)] = 0.0
    W[at(SB_ACTIVE, L, r)] = 1.0
    W[at(SB_CODE, L, r)] = STATUS_OK
    W[at(SB_TFAIL, L, r)] = math.nan
    W[at(SB_DONE, L, r)] = 0.0
    MK.metrics_init(W, L, r, MB)
    rng.seed(mt, aux, r, int(plants.pert[i, PT_SEED]))


@njit(inline="always")  # numba-inlined: its loops over lanes must see the constant stride
def _simulate_block(L, nl, plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux, i0, n_real,
                    with_metrics, with_record):
    """Runs ``i0 .. i0 + n_real - 1`` (``n_real <= L``; the other lanes repeat run ``i0``) over the
    whole reference; see the module docstring. ``with_metrics``, ``with_record``: constants of the
    caller (so that each entry point compiles only its own path): update the streaming metrics
    (``spec``) into ``out``; record into ``rec`` (it must have a row per sample)."""
    kind, _, pert, _ = plants
    integrator, dt, n_sub, Tc, t0 = timing
    qlo4 = (limits.qlo[0], limits.qlo[1], limits.qlo[2], limits.qlo[3])
    qhi4 = (limits.qhi[0], limits.qhi[1], limits.qhi[2], limits.qhi[3])
    u_bound = limits.u_bound
    metrics_on, t_ss = with_metrics, spec.t_ss
    band = (spec.band[0], spec.band[1], spec.band[2], spec.band[3])
    n = ref.q.shape[0]
    record = with_record
    sensor = disturbed = with_sine = dnoise = coulomb = quantised = False
    for r in range(nl):
        i = i0 + (r if r < n_real else 0)
        _load_lane(W, L, r, plants, ctrl, i, mt, aux)
        for j in range(4):
            sensor = sensor or pert[i, PT_NOISE_Q + j] > 0.0 or pert[i, PT_NOISE_QD + j] > 0.0
            coulomb = coulomb or pert[i, PT_COULOMB + j] != 0.0
            quantised = quantised or pert[i, PT_QUANT_Q + j] > 0.0 or pert[i, PT_QUANT_QD + j] > 0.0
        disturbed = disturbed or pert[i, PT_DIST_KIND] != DIST_NONE
        with_sine = with_sine or pert[i, PT_DIST_KIND] == DIST_SINE
        dnoise = dnoise or pert[i, PT_DIST_KIND] == DIST_NOISE
    for i in range(n):
        t = t0 + i * Tc
        qr = (ref.q[i, 0], ref.q[i, 1], ref.q[i, 2], ref.q[i, 3])
        qdr = (ref.qd[i, 0], ref.qd[i, 1], ref.qd[i, 2], ref.qd[i, 3])
        qddr = (ref.qdd[i, 0], ref.qdd[i, 1], ref.qdd[i, 2], ref.qdd[i, 3])
        if sensor:
            for r in range(nl):
                _draw_sensor(W, L, r, mt, aux)
        if L == 1:
            _measure_lane(W, L, 0, quantised)
        elif quantised:
            for r in range(nl):
                _measure_lane(W, L, r, True)
        else:
            for r in range(nl):
                _measure_lane(W, L, r, False)
        CK.controller_lanes(W, L, nl, CB, ctrl, t, qr, qdr, qddr)
        if metrics_on:
            for r in range(nl):
                _apply_lane(W, L, r, i, t, Tc, qr, qdr, qlo4, qhi4, u_bound, True, t_ss, band)
        else:
            for r in range(nl):
                _apply_lane(W, L, r, i, t, Tc, qr, qdr, qlo4, qhi4, u_bound, False, t_ss, band)
        if record:
            rec.t[i] = t
            for j in range(4):
                rec.q[i, j] = W[SB_Q + j]
                rec.qd[i, j] = W[SB_QD + j]
                rec.u[i, j] = W[SB_UAPP + j]
                rec.s[i, j] = W[CB + CL.CB_S + j]
                rec.k[i, j] = W[CB + CL.CB_K + j]
        going = 0
        for r in range(nl):
            going += 1 if W[at(SB_ACTIVE, L, r)] != 0.0 else 0
        if going == 0 or i == n - 1:
            break
        for sub in range(n_sub):
            _plant_step(W, L, nl, kind, integrator, t + sub * dt, dt, disturbed, with_sine, coulomb)
        if dnoise:
            for r in range(nl):
                _draw_disturbance(W, L, r, mt, aux)
            for r in range(nl):
                _noise_lane(W, L, r, Tc)
    for r in range(n_real):
        status[i0 + r, 0] = W[at(SB_CODE, L, r)]
        status[i0 + r, 1] = W[at(SB_TFAIL, L, r)]
        status[i0 + r, 2] = W[at(SB_DONE, L, r)]
        if metrics_on:
            MK.metrics_finalize(W, L, r, MB, out[i0 + r])


@njit
def run(plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux):
    """Row 0 of the packs, one lane (``W``: ``N_W`` floats, ``mt, aux``: one generator), recorded
    into ``rec`` (a row per sample); ``status[0]`` receives ``(code, time of failure, samples
    completed)``. What :func:`~scara_control.sim.simulate.simulate` runs."""
    _simulate_block(1, 1, plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux, 0, 1,
                    False, True)


@njit
def run_metrics(plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux):
    """As :func:`run`, without recording, with the streaming metrics of ``spec`` into ``out[0]``
    (the batch's ``kernel="scalar"``, one run at a time)."""
    _simulate_block(1, 1, plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux, 0, 1,
                    True, False)


@njit
def run_block(plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux, lo, hi):
    """Rows ``lo .. hi - 1`` of the packs in blocks of :data:`LANES` lanes (``W``: ``N_W * LANES``
    floats, generators for ``LANES`` lanes); metrics into ``out``, status into ``status``.

    The loops over lanes run to ``W.shape[0] // N_W`` (= LANES), not to the constant: the compiler
    then knows that every index stays inside ``W`` (which it needs to vectorise) but not the trip
    count (a known trip count of 8 is unrolled before the loop is vectorised); the slot stride
    ``LANES`` is the constant that proves the lanes independent."""
    lanes = W.shape[0] // N_W
    for i0 in range(lo, hi, LANES):
        _simulate_block(LANES, lanes, plants, ctrl, timing, limits, ref, spec, rec, out, status, W, mt, aux,
                        i0, min(LANES, hi - i0), True, False)


# ---------------------------------------------------------------- L = 1 pieces for the Python loop
@njit
def friction(pert, qd, j):
    """Joint friction ``b qd + Fc tanh(qd / v_s)`` of joint ``j`` (the kernel's :func:`friction_force`)."""
    return friction_force(pert[PT_VISCOUS + j], pert[PT_COULOMB + j], pert[PT_STRIBECK_V], qd[j], True)


@njit
def disturbance(pert, t, dnoise, j):
    """External disturbance torque on joint ``j`` at time ``t`` (``dnoise``: current noise sample)."""
    return disturbance_force(pert[PT_DIST_KIND], pert[PT_DIST_AMP + j], pert[PT_DIST_T0], pert[PT_DIST_FREQ],
                             pert[PT_DIST_PHASE], dnoise[j], t, True)


@njit
def measure(pert, q, qd, qm, qdm, W, mt, aux):
    """Sensor model for one run (lane 0 of ``W``, generator 0): measured ``qm, qdm``."""
    _put_plant(W, pert, q, qd)
    _draw_sensor(W, 1, 0, mt, aux)
    _measure_lane(W, 1, 0, True)
    for j in range(4):
        qm[j] = W[CB + CL.CB_QM + j]
        qdm[j] = W[CB + CL.CB_QDM + j]


@njit
def actuate(pert, u_cmd, u_prev, Tc, u_out):
    """Actuator model: rate limit relative to the previously applied torque, then saturation."""
    for j in range(4):
        u_out[j] = actuated(u_cmd[j], u_prev[j], pert[PT_RATE_MAX + j], pert[PT_TAU_MAX + j], Tc)


@njit
def check(q, qd, u, qlo, qhi, u_bound):
    """Divergence check: a status code (0 = fine)."""
    return status_code((q[0], q[1], q[2], q[3]), (qd[0], qd[1], qd[2], qd[3]), (u[0], u[1], u[2], u[3]), qlo, qhi,
                       u_bound)


@njit(forceinline=True)
def _put_plant(W, pert, q, qd):
    for k in range(N_PERT):
        W[SB_PERT + k] = pert[k]
    for j in range(4):
        W[SB_Q + j] = q[j]
        W[SB_QD + j] = qd[j]


@njit(forceinline=True)
def _put_interval(W, kind, p, pert, q, qd, u, dnoise):
    _put_plant(W, pert, q, qd)
    for k in range(dyn.N_EXT):
        W[SB_P + k] = p[k]
    for j in range(4):
        W[SB_UAPP + j] = u[j]
        W[SB_DNOISE + j] = dnoise[j]
    W[SB_ACTIVE] = 1.0


@njit
def integrate_interval(kind, p, pert, integrator, t0, dt, n_sub, q, qd, u, dnoise, W):
    """Advance ``(q, qd)`` of one run in place by ``n_sub`` steps of ``dt`` from ``t0`` with ``u``
    held (the kernel's plant step, lane 0 of ``W``)."""
    _put_interval(W, kind, p, pert, q, qd, u, dnoise)
    dist = pert[PT_DIST_KIND] != DIST_NONE
    coulomb = pert[PT_COULOMB] != 0.0 or pert[PT_COULOMB + 1] != 0.0 or pert[PT_COULOMB + 2] != 0.0 \
        or pert[PT_COULOMB + 3] != 0.0
    for i in range(n_sub):
        _plant_step(W, 1, 1, kind, integrator, t0 + i * dt, dt, dist, dist, coulomb)
    for j in range(4):
        q[j] = W[SB_Q + j]
        qd[j] = W[SB_QD + j]


@njit
def rhs(kind, p, pert, t, q, qd, u, dnoise, qdd, W):
    """Plant accelerations ``qdd`` at time ``t`` for state ``(q, qd)`` and torque ``u`` (the kernel's
    stage: ``M qdd = u + d(t) - (b qd + Fc tanh(qd / v_s)) - C qd - G``)."""
    _put_interval(W, kind, p, pert, q, qd, u, dnoise)
    _disturbance_lane(W, 1, 0, t, 0.0, True)
    _stage_begin(W, 1, 0)
    _stage_lanes(W, 1, 1, kind, 0, True)
    for j in range(4):
        qdd[j] = W[SB_A + j]


@njit
def advance_noise(pert, Tc, dnoise, W, mt, aux):
    """Advance the band-limited noise disturbance of one run by one control interval."""
    _put_plant(W, pert, dnoise, dnoise)
    for j in range(4):
        W[SB_DNOISE + j] = dnoise[j]
    _draw_disturbance(W, 1, 0, mt, aux)
    _noise_lane(W, 1, 0, Tc)
    for j in range(4):
        dnoise[j] = W[SB_DNOISE + j]


@njit
def seed_noise(seed, mt, aux):
    """Seed generator 0 of ``mt, aux`` (as a run does at its start)."""
    rng.seed(mt, aux, 0, seed)
