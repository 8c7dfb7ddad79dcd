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


@njit
def metrics_init(acc, sc):
    acc[:, :] = 0.0
    sc[:] = 0.0


@njit
def metrics_update(acc, sc, t, e, ed, s, u, t_ss, band):
    """Add the sample at time ``t`` (arrays of 4: errors, sliding variable, applied torque)."""
    n = sc[S_COUNT]
    dtk = t - sc[S_T_PREV]
    for j in range(4):
        ae = abs(e[j])
        aed = abs(ed[j])
        au = abs(u[j])
        sj = s[j]
        if n == 0.0:
            acc[A_LAST_OUT, j] = math.nan
        else:
            pe = acc[A_PREV_E, j]
            ape = abs(pe)
            acc[A_IAE, j] += 0.5 * dtk * (ae + ape)
            acc[A_ISE, j] += 0.5 * dtk * (ae * ae + pe * pe)
            acc[A_ITAE, j] += 0.5 * dtk * (t * ae + sc[S_T_PREV] * ape)
            pu = acc[A_PREV_U, j]
            acc[A_ENERGY, j] += pu * pu * dtk
            acc[A_TV, j] += abs(u[j] - pu)
            ps = acc[A_PREV_S, j]
            if sj * ps < 0.0:
                acc[A_SWITCHES, j] += 1.0
            if abs(ps) > band[j]:
                acc[A_N_OUT, j] += 1.0
                if abs(sj) <= abs(ps):
                    acc[A_N_DEC, j] += 1.0
        acc[A_SUM_E2, j] += ae * ae
        acc[A_SUM_ED2, j] += aed * aed
        acc[A_SUM_U2, j] += au * au
        if ae > acc[A_MAX_E, j] or n == 0.0:
            acc[A_MAX_E, j] = ae
            acc[A_T_MAX_E, j] = t
        acc[A_MAX_ED, j] = max(acc[A_MAX_ED, j], aed)
        acc[A_PEAK_U, j] = max(acc[A_PEAK_U, j], au)
        if t >= t_ss:
            acc[A_MAX_E_SS, j] = max(acc[A_MAX_E_SS, j], ae)
            acc[A_MAX_ED_SS, j] = max(acc[A_MAX_ED_SS, j], aed)
            acc[A_MAX_S_SS, j] = max(acc[A_MAX_S_SS, j], abs(sj))
        if sj != sj:
            acc[A_S_NAN, j] = 1.0
        elif abs(sj) > band[j]:
            acc[A_LAST_OUT, j] = t
            acc[A_ANY_OUT, j] = 1.0
        acc[A_PREV_E, j] = e[j]
        acc[A_PREV_U, j] = u[j]
        acc[A_PREV_S, j] = sj
    if t >= t_ss:
        sc[S_COUNT_SS] += 1.0
    if n == 0.0:
        sc[S_T_FIRST] = t
    sc[S_T_PREV] = t
    sc[S_COUNT] = n + 1.0


@njit
def metrics_finalize(acc, sc, out):
    """Write the first N_STREAMING metric rows of the samples seen so far into ``out``."""
    n = sc[S_COUNT]
    duration = sc[S_T_PREV] - sc[S_T_FIRST]
    for j in range(4):
        if n == 0.0:
            for m in range(N_STREAMING):
                out[m, j] = math.nan
            continue
        out[M_RMSE, j] = math.sqrt(acc[A_SUM_E2, j] / n)
        out[M_MAX_E, j] = acc[A_MAX_E, j]
        out[M_T_MAX_E, j] = acc[A_T_MAX_E, j]
        steady = sc[S_COUNT_SS] > 0.0  # the steady window holds samples
        out[M_MAX_E_SS, j] = acc[A_MAX_E_SS, j] if steady else math.nan
        out[M_IAE, j] = acc[A_IAE, j]
        out[M_ISE, j] = acc[A_ISE, j]
        out[M_ITAE, j] = acc[A_ITAE, j]
        out[M_RMSE_ED, j] = math.sqrt(acc[A_SUM_ED2, j] / n)
        out[M_MAX_ED, j] = acc[A_MAX_ED, j]
        out[M_MAX_ED_SS, j] = acc[A_MAX_ED_SS, j] if steady else math.nan
        out[M_ENERGY, j] = acc[A_ENERGY, j]
        out[M_RMS_U, j] = math.sqrt(acc[A_SUM_U2, j] / n)
        out[M_PEAK_U, j] = acc[A_PEAK_U, j]
        out[M_TV, j] = acc[A_TV, j]
        out[M_TV_PER_S, j] = acc[A_TV, j] / duration if duration > 0 else math.nan
        if acc[A_S_NAN, j] == 1.0:
            out[M_SWITCH_PER_S, j] = math.nan
            out[M_MAX_S_SS, j] = math.nan
            out[M_REACH_TIME, j] = math.nan
            out[M_LYAP_FRACTION, j] = math.nan
            continue
        out[M_SWITCH_PER_S, j] = acc[A_SWITCHES, j] / duration if duration > 0 else math.nan
        out[M_MAX_S_SS, j] = acc[A_MAX_S_SS, j] if steady else math.nan
        if acc[A_ANY_OUT, j] == 0.0:
            out[M_REACH_TIME, j] = 0.0
        elif acc[A_LAST_OUT, j] >= sc[S_T_PREV]:
            out[M_REACH_TIME, j] = math.nan  # still outside the band at the end
        else:
            # the sample after the last out-of-band one: last_out + one sample period (uniform grid)
            out[M_REACH_TIME, j] = acc[A_LAST_OUT, j] - sc[S_T_FIRST] + duration / (n - 1.0)
        out[M_LYAP_FRACTION, j] = acc[A_N_DEC, j] / acc[A_N_OUT, j] if acc[A_N_OUT, j] > 0 else math.nan


@njit(allocates=True)
def metrics_from_series(t, e, ed, s, u, t_ss, band, out):
    """Run the streaming kernels over recorded series (t (n,), others (n, 4))."""
    acc = np.empty((N_ACC, 4))
    sc = np.empty(N_SCALARS)
    metrics_init(acc, sc)
    for k in range(t.shape[0]):
        metrics_update(acc, sc, t[k], e[k], ed[k], s[k], u[k], t_ss, band)
    metrics_finalize(acc, sc, out)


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
    if nperseg is None:
        nperseg = min(u.shape[0], 1 << max(4, math.ceil(math.log2(fs * 100.0 / cutoff))))
    f, P = welch(u, fs=fs, nperseg=nperseg, axis=0, detrend="constant")
    total = P.sum(axis=0)
    hi = P[f > cutoff].sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[:] = np.where(total > 0, hi / total, np.nan)
    return out
