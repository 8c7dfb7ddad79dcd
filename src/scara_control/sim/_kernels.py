"""Compiled simulation core: plant right-hand side with perturbations, integrators over one control
interval, sensor and actuator models, and the closed loop (single run and parallel batch).

The pieces are the only implementation: the compiled loop :func:`run` strings them together, and
the Python loop in :mod:`scara_control.sim.simulate` (used for user-defined controllers and for the
adaptive integrator) calls the same kernels one by one.

Perturbation vector layout (``pert``, N_PERT floats; see :mod:`scara_control.sim.perturbations`).
"""

from __future__ import annotations

import math

import numpy as np

from scara_control._jit import njit
from scara_control.control import _kernels as CK
from scara_control.metrics import streaming as MK
from scara_control.model import _kernels as dyn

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


def neutral_perturbations() -> np.ndarray:
    """The perturbation vector of an ideal plant (no friction, disturbance, noise or limits)."""
    pert = np.zeros(N_PERT)
    pert[PT_STRIBECK_V] = 1.0
    pert[PT_TAU_MAX:PT_TAU_MAX + 4] = np.inf
    pert[PT_RATE_MAX:PT_RATE_MAX + 4] = np.inf
    return pert


@njit(inline="always")
def disturbance(pert, t, dnoise, j):
    """External disturbance torque on joint ``j`` at time ``t`` (``dnoise``: current noise sample)."""
    kind = pert[PT_DIST_KIND]
    amp = pert[PT_DIST_AMP + j]
    if kind == DIST_CONSTANT:
        return amp
    if kind == DIST_STEP:
        return amp if t >= pert[PT_DIST_T0] else 0.0
    if kind == DIST_SINE:
        return amp * math.sin(2.0 * math.pi * pert[PT_DIST_FREQ] * t + pert[PT_DIST_PHASE])
    if kind == DIST_NOISE:
        return dnoise[j] if t >= pert[PT_DIST_T0] else 0.0
    return 0.0


@njit(inline="always")
def friction(pert, qd, j):
    """Joint friction ``b qd + Fc tanh(qd / v_s)`` of joint ``j``."""
    f = pert[PT_VISCOUS + j] * qd[j]
    fc = pert[PT_COULOMB + j]
    if fc != 0.0:
        f += fc * math.tanh(qd[j] / pert[PT_STRIBECK_V])
    return f


@njit(inline="always")
def rhs(kind, p, pert, t, q, qd, u, dnoise, qdd):
    """Plant accelerations ``qdd`` at time ``t`` for state ``(q, qd)`` and torque ``u``:

    ``M qdd = u + d(t) - (b qd + Fc tanh(qd / v_s)) - C qd - G``.
    """
    disturbed = pert[PT_DIST_KIND] != DIST_NONE
    for j in range(4):  # the generalized force, in qdd until the solve (one call site each: compile time)
        f = u[j] - friction(pert, qd, j)
        if disturbed:
            f += disturbance(pert, t, dnoise, j)
        qdd[j] = f
    x0, x1, x2, x3 = dyn.accel(kind, p, q, qd, qdd[0], qdd[1], qdd[2], qdd[3])
    qdd[0] = x0
    qdd[1] = x1
    qdd[2] = x2
    qdd[3] = x3


@njit
def integrate_interval(kind, p, pert, integrator, t0, dt, n_sub, q, qd, u, dnoise, qs, vs, a, accq, accv):
    """Advance ``(q, qd)`` in place by ``n_sub`` steps of ``dt`` from ``t0`` with ``u`` held.

    Classical RK4 (or explicit Euler) written as a loop over its stages, so that the inlined
    right-hand side appears once in the compiled code (compile time). Scratch (4,) arrays: ``qs, vs``
    (stage state), ``a`` (stage acceleration), ``accq, accv`` (weighted sums of the stages).
    """
    n_stages = 1 if integrator == INTEGRATOR_EULER else 4
    for i in range(n_sub):
        t = t0 + i * dt
        for j in range(4):
            qs[j] = q[j]
            vs[j] = qd[j]
            accq[j] = 0.0
            accv[j] = 0.0
        for stage in range(n_stages):
            # RK4 tableau: c = (0, 1/2, 1/2, 1), b = (1, 2, 2, 1)/6
            c = 0.0 if stage == 0 else (1.0 if stage == 3 else 0.5)
            b = 1.0 if (stage == 0 or stage == 3) else 2.0
            rhs(kind, p, pert, t + c * dt, qs, vs, u, dnoise, a)
            if stage < n_stages - 1:
                cn = 1.0 if stage == 2 else 0.5  # c of the next stage
                for j in range(4):
                    accq[j] += b * vs[j]
                    accv[j] += b * a[j]
                    qs[j] = q[j] + cn * dt * vs[j]
                    vs[j] = qd[j] + cn * dt * a[j]
            else:
                for j in range(4):
                    accq[j] += b * vs[j]
                    accv[j] += b * a[j]
        scale = dt if n_stages == 1 else dt / 6.0
        for j in range(4):
            q[j] += scale * accq[j]
            qd[j] += scale * accv[j]


@njit
def seed_noise(seed):
    """Seed the generator used by :func:`measure` and the noise disturbance (per thread).

    numba's nopython mode supports only the legacy ``np.random`` functions (with a per-thread
    state), hence NPY002 is silenced here and in the two draws below.
    """
    np.random.seed(seed)  # noqa: NPY002


@njit
def measure(pert, q, qd, qm, qdm):
    """Sensor model: additive Gaussian noise, then quantisation, on q and qd."""
    for j in range(4):
        sq = pert[PT_NOISE_Q + j]
        sqd = pert[PT_NOISE_QD + j]
        a = q[j] + (sq * np.random.normal() if sq > 0.0 else 0.0)  # noqa: NPY002
        v = qd[j] + (sqd * np.random.normal() if sqd > 0.0 else 0.0)  # noqa: NPY002
        hq = pert[PT_QUANT_Q + j]
        hqd = pert[PT_QUANT_QD + j]
        qm[j] = hq * math.floor(a / hq + 0.5) if hq > 0.0 else a
        qdm[j] = hqd * math.floor(v / hqd + 0.5) if hqd > 0.0 else v


@njit
def advance_noise(pert, Tc, dnoise):
    """First-order low-pass filtered white noise, one sample per control interval, with stationary
    standard deviation equal to the amplitude: ``d_{k+1} = a d_k + sqrt(1 - a^2) sigma n_k``."""
    if pert[PT_DIST_KIND] != DIST_NOISE:
        return
    a = math.exp(-2.0 * math.pi * pert[PT_DIST_FREQ] * Tc)
    c = math.sqrt(1.0 - a * a)
    for j in range(4):
        dnoise[j] = a * dnoise[j] + c * pert[PT_DIST_AMP + j] * np.random.normal()  # noqa: NPY002


@njit
def actuate(pert, u_cmd, u_prev, Tc, u_out):
    """Actuator model: rate limit relative to the previously applied torque, then saturation."""
    for j in range(4):
        v = u_cmd[j]
        r = pert[PT_RATE_MAX + j] * Tc
        if r < math.inf:
            v = u_prev[j] + min(r, max(-r, v - u_prev[j]))
        tm = pert[PT_TAU_MAX + j]
        u_out[j] = min(tm, max(-tm, v))


@njit
def check(q, qd, u, qlo, qhi, u_bound):
    """Divergence check: a status code (0 = fine)."""
    for j in range(4):
        if not (math.isfinite(q[j]) and math.isfinite(qd[j])):
            return STATUS_NONFINITE
    for j in range(4):
        if q[j] < qlo[j] or q[j] > qhi[j]:
            return STATUS_JOINT_LIMIT
        if not math.isfinite(u[j]):
            return STATUS_BAD_TORQUE
        if abs(u[j]) > u_bound:
            return STATUS_TORQUE_BOUND
    return STATUS_OK


@njit(allocates=True)
def run(kind, p, pert, integrator, dt, n_sub, Tc, t0,
        codes, gains, mp, fz_centers, fz_sigmas, fz_peaks, fz_grid, fz_outmf, fz_N, fz_K1, fz_K2,
        ref_q, ref_qd, ref_qdd, x0, state0, qlo, qhi, u_bound,
        rec_t, rec_q, rec_qd, rec_u, rec_s, rec_k,
        do_metrics, t_ss, band, metrics_out, status):
    """One closed-loop run over ``n = ref_q.shape[0]`` control samples ``t_k = t0 + k Tc``.

    At each sample: measure, control, actuate (delay, rate limit, saturation), record, update the
    metrics, check for divergence, then integrate the plant over ``[t_k, t_k + Tc]`` with ``n_sub``
    steps of ``dt`` and the torque held. Records only if the ``rec_*`` arrays have ``n`` rows.
    ``status`` receives ``(code, time, samples completed)``.
    """
    q, qd = x0[:4].copy(), x0[4:].copy()
    state = state0.copy()
    w = np.zeros((N_WORK, 4))
    acc = np.empty((MK.N_ACC, 4))
    sc = np.empty(MK.N_SCALARS)
    loop(kind, p, pert, integrator, dt, n_sub, Tc, t0,
         codes, gains, mp, fz_centers, fz_sigmas, fz_peaks, fz_grid, fz_outmf, fz_N, fz_K1, fz_K2,
         ref_q, ref_qd, ref_qdd, q, qd, state, qlo, qhi, u_bound,
         rec_t, rec_q, rec_qd, rec_u, rec_s, rec_k, do_metrics, t_ss, band, metrics_out, status,
         w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10], w[11], w[12], w[13], w[14], w[15],
         w[16], w[17], w[18], w[19], w[20], acc, sc)


N_WORK = 21


@njit
def loop(kind, p, pert, integrator, dt, n_sub, Tc, t0,
         codes, gains, mp, fz_centers, fz_sigmas, fz_peaks, fz_grid, fz_outmf, fz_N, fz_K1, fz_K2,
         ref_q, ref_qd, ref_qdd, q, qd, state, qlo, qhi, u_bound,
         rec_t, rec_q, rec_qd, rec_u, rec_s, rec_k, do_metrics, t_ss, band, metrics_out, status,
         qm, qdm, qr, qdr, qddr, u_cmd, u_app, u_prev, u_delayed, s, k, e, ed, a, tmp, dnoise,
         qs, vs, sa, sq, sv, acc, sc):
    """The loop of :func:`run`, allocation-free (compiled without reference counting); every
    scratch array is passed in. ``u_app, u_prev, u_delayed, dnoise`` must start at zero."""
    n = ref_q.shape[0]
    record = rec_t.shape[0] == n
    MK.metrics_init(acc, sc)
    seed_noise(int(pert[PT_SEED]))
    delay = pert[PT_DELAY] > 0.0
    status[0] = STATUS_OK
    status[1] = math.nan
    done = 0
    for i in range(n):
        t = t0 + i * Tc
        for j in range(4):
            qr[j] = ref_q[i, j]
            qdr[j] = ref_qd[i, j]
            qddr[j] = ref_qdd[i, j]
        measure(pert, q, qd, qm, qdm)
        CK.control_step(codes, gains, mp, fz_centers, fz_sigmas, fz_peaks, fz_grid, fz_outmf, fz_N, fz_K1, fz_K2,
                        t, qm, qdm, qr, qdr, qddr, state, u_cmd, s, k, a, tmp)
        if delay:
            actuate(pert, u_delayed, u_prev, Tc, u_app)
            for j in range(4):
                u_delayed[j] = u_cmd[j]
        else:
            actuate(pert, u_cmd, u_prev, Tc, u_app)
        for j in range(4):
            u_prev[j] = u_app[j]
            e[j] = qr[j] - q[j]
            ed[j] = qdr[j] - qd[j]
        if record:
            rec_t[i] = t
            for j in range(4):
                rec_q[i, j] = q[j]
                rec_qd[i, j] = qd[j]
                rec_u[i, j] = u_app[j]
                rec_s[i, j] = s[j]
                rec_k[i, j] = k[j]
        code = check(q, qd, u_cmd, qlo, qhi, u_bound)
        if code != STATUS_OK:
            status[0] = code
            status[1] = t
            break
        if do_metrics:
            MK.metrics_update(acc, sc, t, e, ed, s, u_app, t_ss, band)
        done = i + 1
        if i < n - 1:
            integrate_interval(kind, p, pert, integrator, t, dt, n_sub, q, qd, u_app, dnoise, qs, vs, sa, sq, sv)
            advance_noise(pert, Tc, dnoise)
    status[2] = done
    if do_metrics:
        MK.metrics_finalize(acc, sc, metrics_out)
