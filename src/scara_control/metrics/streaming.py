"""Streaming (one sample at a time) tracking and chattering metrics, as compiled kernels.

The one implementation of the metrics of docs/metrics.md: the simulators update them inside their
loop (so 1000 runs need no stored time series) and :func:`scara_control.metrics.compute_metrics`
feeds a recorded :class:`~scara_control.sim.result.Result` through the same kernels.

Per joint, over the samples ``t_k`` (the control instants) with ``e = q_d - q``, ``ed``, ``s``
and the applied torque ``u_k`` (held over ``[t_k, t_{k+1})``):

* RMSE ``sqrt(mean e_k^2)``; max ``|e|`` over the run, the time of that peak, and max ``|e|``
  over the steady window ``t >= t_ss``; same for ``ed`` (NaN when no sample lies in the window);
* IAE, ISE, ITAE: trapezoidal integrals of ``|e|``, ``e^2``, ``t |e|``;
* control energy ``sum u_k^2 (t_{k+1} - t_k)`` (exact for the zero-order-hold torque);
  RMS and peak ``|u|`` over the samples; total variation ``sum |u_k - u_{k-1}|`` and per second;
* sign switches of ``s`` per second (``s_k s_{k-1} < 0``); max ``|s|`` over ``t >= t_ss``;
* reaching time: from ``t_0`` to the first sample after the last one with ``|s| > band``
  (0 if never outside, NaN if still outside at the end);
* Lyapunov fraction: among samples with ``|s_{k-1}| > band``, the fraction with
  ``V_k <= V_{k-1}`` (``V = s^2/2``) - eqs. 4.14-4.17 checked numerically.

The one metric that needs the whole series, the high-frequency power fraction of the torque
(:func:`hf_power_fraction`), is the last of :data:`METRIC_NAMES`; the kernels fill the first
:data:`N_STREAMING`.
"""

from __future__ import annotations

import math

import numpy as np

from scara_control._jit import njit
from scara_control._lanes import at

DEFAULT_BAND = 1e-2
"""Default steady-state band on |s| (units of s: rad/s or m/s) for reaching time and the
Lyapunov check; it must exceed the discrete-time chattering amplitude (~ Q control_dt)."""
DEFAULT_HF_CUTOFF = 25.0
"""Default cut-off (Hz) above which torque power counts as chattering."""

METRIC_NAMES = (
    "rmse", "max_abs_e", "t_max_abs_e", "max_abs_e_ss", "iae", "ise", "itae", "rmse_ed", "max_abs_ed",
    "max_abs_ed_ss", "control_energy", "rms_u", "peak_abs_u", "tv", "tv_per_s", "s_switches_per_s",
    "max_abs_s_ss", "reaching_time", "lyapunov_fraction", "hf_power_fraction",
)
"""Every metric, in the order of the rows of a metrics array (docs/metrics.md)."""
N_METRICS = len(METRIC_NAMES)
N_STREAMING = N_METRICS - 1
"""Rows the streaming kernels fill (all but ``hf_power_fraction``)."""

# Row of each metric (derived from METRIC_NAMES, so the two cannot disagree).
M_RMSE = METRIC_NAMES.index("rmse")
M_MAX_E = METRIC_NAMES.index("max_abs_e")
M_T_MAX_E = METRIC_NAMES.index("t_max_abs_e")
M_MAX_E_SS = METRIC_NAMES.index("max_abs_e_ss")
M_IAE = METRIC_NAMES.index("iae")
M_ISE = METRIC_NAMES.index("ise")
M_ITAE = METRIC_NAMES.index("itae")
M_RMSE_ED = METRIC_NAMES.index("rmse_ed")
M_MAX_ED = METRIC_NAMES.index("max_abs_ed")
M_MAX_ED_SS = METRIC_NAMES.index("max_abs_ed_ss")
M_ENERGY = METRIC_NAMES.index("control_energy")
M_RMS_U = METRIC_NAMES.index("rms_u")
M_PEAK_U = METRIC_NAMES.index("peak_abs_u")
M_TV = METRIC_NAMES.index("tv")
M_TV_PER_S = METRIC_NAMES.index("tv_per_s")
M_SWITCH_PER_S = METRIC_NAMES.index("s_switches_per_s")
M_MAX_S_SS = METRIC_NAMES.index("max_abs_s_ss")
M_REACH_TIME = METRIC_NAMES.index("reaching_time")
M_LYAP_FRACTION = METRIC_NAMES.index("lyapunov_fraction")
M_HF_FRACTION = METRIC_NAMES.index("hf_power_fraction")

# Accumulator rows (N_ACC, 4).
(A_SUM_E2, A_MAX_E, A_MAX_E_SS, A_IAE, A_ISE, A_ITAE, A_SUM_ED2, A_MAX_ED, A_MAX_ED_SS, A_ENERGY, A_SUM_U2,
 A_PEAK_U, A_TV, A_SWITCHES, A_MAX_S_SS, A_LAST_OUT, A_N_OUT, A_N_DEC, A_PREV_E, A_PREV_U, A_PREV_S,
 A_ANY_OUT, A_S_NAN, A_T_MAX_E) = range(24)
N_ACC = 24
# Scalars (N_SCALARS,): sample count, first and previous sample time, samples in the steady window.
S_COUNT, S_T_FIRST, S_T_PREV, S_COUNT_SS = range(4)
N_SCALARS = 4
N_MB = 4 * N_ACC + N_SCALARS
"""Slots of one run's accumulators in a lane-major scratch array (:mod:`scara_control._lanes`):
accumulator ``a`` of joint ``j`` at ``mb + 4 a + j``, scalar ``k`` at ``mb + 4 N_ACC + k``."""


@njit(forceinline=True)
def _acc(mb, row, j, L, r):
    return at(mb + 4 * row + j, L, r)


@njit(forceinline=True)
def _sc(mb, k, L, r):
    return at(mb + 4 * N_ACC + k, L, r)


@njit(forceinline=True)
def _put(W, i, value, on):
    """``W[i] = value`` if ``on``, else unchanged (a select and a store: vectorises)."""
    W[i] = value if on else W[i]


@njit(forceinline=True)
def metrics_init(W, L, r, mb):
    """Empty accumulators for lane ``r`` (slots from ``mb``)."""
    for k in range(N_MB):
        W[at(mb + k, L, r)] = 0.0


@njit(forceinline=True)
def _update_joint(W, L, r, mb, j, t, t_prev, dtk, first, steady, on, e, ed, s, u, band):
    """:func:`metrics_update` for joint ``j`` (scalars; called once per joint, so that every index
    is a constant: a loop over joints with tuple indexing would keep the lanes from vectorising)."""
    ae = abs(e)
    aed = abs(ed)
    au = abs(u)
    sj = s
    pe = W[_acc(mb, A_PREV_E, j, L, r)]
    ape = abs(pe)
    pu = W[_acc(mb, A_PREV_U, j, L, r)]
    ps = W[_acc(mb, A_PREV_S, j, L, r)]
    later = on & (not first)  # the increments over [t_prev, t]
    _put(W, _acc(mb, A_IAE, j, L, r), W[_acc(mb, A_IAE, j, L, r)] + 0.5 * dtk * (ae + ape), later)
    _put(W, _acc(mb, A_ISE, j, L, r), W[_acc(mb, A_ISE, j, L, r)] + 0.5 * dtk * (ae * ae + pe * pe), later)
    _put(W, _acc(mb, A_ITAE, j, L, r), W[_acc(mb, A_ITAE, j, L, r)] + 0.5 * dtk * (t * ae + t_prev * ape), later)
    _put(W, _acc(mb, A_ENERGY, j, L, r), W[_acc(mb, A_ENERGY, j, L, r)] + pu * pu * dtk, later)
    _put(W, _acc(mb, A_TV, j, L, r), W[_acc(mb, A_TV, j, L, r)] + abs(u - pu), later)
    _put(W, _acc(mb, A_SWITCHES, j, L, r), W[_acc(mb, A_SWITCHES, j, L, r)] + 1.0, later & (sj * ps < 0.0))
    out_prev = later & (abs(ps) > band)
    _put(W, _acc(mb, A_N_OUT, j, L, r), W[_acc(mb, A_N_OUT, j, L, r)] + 1.0, out_prev)
    _put(W, _acc(mb, A_N_DEC, j, L, r), W[_acc(mb, A_N_DEC, j, L, r)] + 1.0, out_prev & (abs(sj) <= abs(ps)))
    _put(W, _acc(mb, A_SUM_E2, j, L, r), W[_acc(mb, A_SUM_E2, j, L, r)] + ae * ae, on)
    _put(W, _acc(mb, A_SUM_ED2, j, L, r), W[_acc(mb, A_SUM_ED2, j, L, r)] + aed * aed, on)
    _put(W, _acc(mb, A_SUM_U2, j, L, r), W[_acc(mb, A_SUM_U2, j, L, r)] + au * au, on)
    new_max = on & ((ae > W[_acc(mb, A_MAX_E, j, L, r)]) | first)
    _put(W, _acc(mb, A_MAX_E, j, L, r), ae, new_max)
    _put(W, _acc(mb, A_T_MAX_E, j, L, r), t, new_max)
    _put(W, _acc(mb, A_MAX_ED, j, L, r), max(W[_acc(mb, A_MAX_ED, j, L, r)], aed), on)
    _put(W, _acc(mb, A_PEAK_U, j, L, r), max(W[_acc(mb, A_PEAK_U, j, L, r)], au), on)
    in_ss = on & steady
    _put(W, _acc(mb, A_MAX_E_SS, j, L, r), max(W[_acc(mb, A_MAX_E_SS, j, L, r)], ae), in_ss)
    _put(W, _acc(mb, A_MAX_ED_SS, j, L, r), max(W[_acc(mb, A_MAX_ED_SS, j, L, r)], aed), in_ss)
    _put(W, _acc(mb, A_MAX_S_SS, j, L, r), max(W[_acc(mb, A_MAX_S_SS, j, L, r)], abs(sj)), in_ss)
    s_nan = sj != sj
    outside = (not s_nan) & (abs(sj) > band)
    _put(W, _acc(mb, A_S_NAN, j, L, r), 1.0, on & s_nan)
    last_out = t if outside else (math.nan if first else W[_acc(mb, A_LAST_OUT, j, L, r)])
    _put(W, _acc(mb, A_LAST_OUT, j, L, r), last_out, on)
    _put(W, _acc(mb, A_ANY_OUT, j, L, r), 1.0, on & outside)
    _put(W, _acc(mb, A_PREV_E, j, L, r), e, on)
    _put(W, _acc(mb, A_PREV_U, j, L, r), u, on)
    _put(W, _acc(mb, A_PREV_S, j, L, r), sj, on)


@njit(forceinline=True)
def metrics_update(W, L, r, mb, t, e, ed, s, u, t_ss, band, on):
    """Add the sample at time ``t`` to lane ``r`` if ``on`` (4-tuples: errors, sliding variable,
    applied torque; ``band`` a 4-tuple). Straight-line code: it vectorises across lanes."""
    n = W[_sc(mb, S_COUNT, L, r)]
    t_prev = W[_sc(mb, S_T_PREV, L, r)]
    dtk = t - t_prev
    first = n == 0.0
    steady = t >= t_ss
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for j in range(4):
            _update_joint(W, L, r, mb, j, t, t_prev, dtk, first, steady, on, e[j], ed[j], s[j], u[j], band[j])
    else:
        _update_joint(W, L, r, mb, 0, t, t_prev, dtk, first, steady, on, e[0], ed[0], s[0], u[0], band[0])
        _update_joint(W, L, r, mb, 1, t, t_prev, dtk, first, steady, on, e[1], ed[1], s[1], u[1], band[1])
        _update_joint(W, L, r, mb, 2, t, t_prev, dtk, first, steady, on, e[2], ed[2], s[2], u[2], band[2])
        _update_joint(W, L, r, mb, 3, t, t_prev, dtk, first, steady, on, e[3], ed[3], s[3], u[3], band[3])
    _put(W, _sc(mb, S_COUNT_SS, L, r), W[_sc(mb, S_COUNT_SS, L, r)] + 1.0, on & steady)
    _put(W, _sc(mb, S_T_FIRST, L, r), t, on & first)
    _put(W, _sc(mb, S_T_PREV, L, r), t, on)
    _put(W, _sc(mb, S_COUNT, L, r), n + 1.0, on)


@njit(forceinline=True)
def metrics_finalize(W, L, r, mb, out):
    """Write the first N_STREAMING metric rows of the samples lane ``r`` has seen into ``out`` (N_METRICS, 4)."""
    n = W[_sc(mb, S_COUNT, L, r)]
    t_prev = W[_sc(mb, S_T_PREV, L, r)]
    duration = t_prev - W[_sc(mb, S_T_FIRST, L, r)]
    steady = W[_sc(mb, S_COUNT_SS, L, r)] > 0.0  # the steady window holds samples
    for j in range(4):
        if n == 0.0:
            for m in range(N_STREAMING):
                out[m, j] = math.nan
            continue

        out[M_RMSE, j] = math.sqrt(W[_acc(mb, A_SUM_E2, j, L, r)] / n)
        out[M_MAX_E, j] = W[_acc(mb, A_MAX_E, j, L, r)]
        out[M_T_MAX_E, j] = W[_acc(mb, A_T_MAX_E, j, L, r)]
        out[M_MAX_E_SS, j] = W[_acc(mb, A_MAX_E_SS, j, L, r)] if steady else math.nan
        out[M_IAE, j] = W[_acc(mb, A_IAE, j, L, r)]
        out[M_ISE, j] = W[_acc(mb, A_ISE, j, L, r)]
        out[M_ITAE, j] = W[_acc(mb, A_ITAE, j, L, r)]
        out[M_RMSE_ED, j] = math.sqrt(W[_acc(mb, A_SUM_ED2, j, L, r)] / n)
        out[M_MAX_ED, j] = W[_acc(mb, A_MAX_ED, j, L, r)]
        out[M_MAX_ED_SS, j] = W[_acc(mb, A_MAX_ED_SS, j, L, r)] if steady else math.nan
        out[M_ENERGY, j] = W[_acc(mb, A_ENERGY, j, L, r)]
        out[M_RMS_U, j] = math.sqrt(W[_acc(mb, A_SUM_U2, j, L, r)] / n)
        out[M_PEAK_U, j] = W[_acc(mb, A_PEAK_U, j, L, r)]
        out[M_TV, j] = W[_acc(mb, A_TV, j, L, r)]
        out[M_TV_PER_S, j] = W[_acc(mb, A_TV, j, L, r)] / duration if duration > 0 else math.nan
        if W[_acc(mb, A_S_NAN, j, L, r)] == 1.0:
            out[M_SWITCH_PER_S, j] = math.nan
            out[M_MAX_S_SS, j] = math.nan
            out[M_REACH_TIME, j] = math.nan
            out[M_LYAP_FRACTION, j] = math.nan
            continue
        out[M_SWITCH_PER_S, j] = W[_acc(mb, A_SWITCHES, j, L, r)] / duration if duration > 0 else math.nan
        out[M_MAX_S_SS, j] = W[_acc(mb, A_MAX_S_SS, j, L, r)] if steady else math.nan
        if W[_acc(mb, A_ANY_OUT, j, L, r)] == 0.0:
            out[M_REACH_TIME, j] = 0.0
        elif W[_acc(mb, A_LAST_OUT, j, L, r)] >= t_prev:
            out[M_REACH_TIME, j] = math.nan  # still outside the band at the end
        else:
            # the sample after the last out-of-band one: last_out + one sample period (uniform grid)
            out[M_REACH_TIME, j] = W[_acc(mb, A_LAST_OUT, j, L, r)] - W[_sc(mb, S_T_FIRST, L, r)] + duration / (n - 1.0)
        n_out = W[_acc(mb, A_N_OUT, j, L, r)]
        out[M_LYAP_FRACTION, j] = W[_acc(mb, A_N_DEC, j, L, r)] / n_out if n_out > 0 else math.nan


def metrics_from_series(t, e, ed, s, u, t_ss, band, out):
    """Run the streaming kernels over recorded series (t (n,), others (n, 4)); ``out`` (N_METRICS, 4)."""
    _series(np.empty(N_MB), t, e, ed, s, u, float(t_ss), band, out)


@njit
def _series(W, t, e, ed, s, u, t_ss, band, out):
    metrics_init(W, 1, 0, 0)
    b = (band[0], band[1], band[2], band[3])
    for k in range(t.shape[0]):
        metrics_update(W, 1, 0, 0, t[k], (e[k, 0], e[k, 1], e[k, 2], e[k, 3]), (ed[k, 0], ed[k, 1], ed[k, 2], ed[k, 3]),
                       (s[k, 0], s[k, 1], s[k, 2], s[k, 3]), (u[k, 0], u[k, 1], u[k, 2], u[k, 3]), t_ss, b, True)
    metrics_finalize(W, 1, 0, 0, out)


def hf_power_fraction(u: np.ndarray, fs: float, cutoff: float, nperseg: int | None = None) -> np.ndarray:
    """Fraction of the power of each column of ``u`` above ``cutoff`` Hz (Welch, mean removed per
    segment). NaN for a column with no power or fewer than 16 samples.

    Segments last at least ``100 / cutoff`` seconds (4 s at the default 25 Hz; a power of two of
    samples, at most the whole series), so the cut-off sits ~100 bins up and slow motion is not
    smeared across it, whatever the sample rate; a fixed number of samples would put the cut-off
    in the first bins at fast sampling.
    The one metric that needs the whole series (not a streaming kernel).
    """
    u = np.asarray(u, dtype=float)
    out = np.full(u.shape[1], np.nan)
    if u.shape[0] < 16:
        return out
    if nperseg is None:
        nperseg = min(u.shape[0], 1 << max(4, math.ceil(math.log2(fs * 100.0 / cutoff))))
    f, P = welch_psd(u, fs, nperseg)
    total = P.sum(axis=0)
    hi = P[f > cutoff].sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[:] = np.where(total > 0, hi / total, np.nan)
    return out


def welch_psd(u: np.ndarray, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density of each column of ``u`` by Welch's method, as
    :func:`scipy.signal.welch` with its defaults (periodic Hann window, 50 % overlap, the mean of
    each segment removed, density scaling): frequencies ``f`` and ``P`` of shape
    ``(nperseg // 2 + 1, columns)``.

    Written with :mod:`numpy.fft` because importing :mod:`scipy.signal` costs ~0.7 s, more than a
    short simulation; tests/test_metrics.py checks it against scipy.
    """
    n = u.shape[0]
    step = nperseg - nperseg // 2
    win = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(nperseg) / nperseg)
    P = np.zeros((nperseg // 2 + 1, u.shape[1]))
    n_seg = (n - nperseg) // step + 1
    for k in range(n_seg):  # one segment at a time: memory stays one segment, however long the run
        seg = u[k * step:k * step + nperseg]
        X = np.fft.rfft((seg - seg.mean(axis=0)) * win[:, None], axis=0)
        P += X.real**2 + X.imag**2
    P /= n_seg * fs * float(win @ win)
    P[1:] *= 2.0  # one-sided: every bin but DC (and Nyquist, for an even length) counted twice
    if nperseg % 2 == 0:
        P[-1] /= 2.0
    return np.fft.rfftfreq(nperseg, 1.0 / fs), P
