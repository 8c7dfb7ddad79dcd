"""The compiled controller step: every built-in control law, one implementation.

Called once per control sample by the compiled simulator and, through
:meth:`scara_control.control.controllers.CompiledController.step`, by the Python path and by any
external loop (MuJoCo, a real robot). A controller is described by plain arrays (its "pack"):

* ``codes`` (N_CODES,) int64: law, surface, reaching law, internal model kind, gravity and Coriolis
  compensation flags, fuzzy defuzzifier (-1 = no fuzzy scheduling);
* ``gains`` (N_CTRL_ROWS, 4): reaching-law rows (see :mod:`.reaching`), then lambda, Kp, Ki, Kd;
* ``mp``: packed parameters of the controller's own dynamics model (not the plant's);
* the fuzzy rule base arrays (see :meth:`FuzzyGainScheduler.packed`).

Controller state (N_STATE,) float64, explicit and owned by the caller: the integral of ``e``, the
previous ``e`` and ``s``, the super-twisting integral ``z``, the previous sample time and an
"initialised" flag. The integral is advanced by the trapezoidal rule over the actual time since
the previous call, so the controller needs no knowledge of its own sample period.
"""

from __future__ import annotations

import math

from scara_control._jit import njit
from scara_control.control.fuzzy import clamp_gain, fuzzy_gain_centroid, fuzzy_gain_wavg
from scara_control.control.reaching import ROW_K, ROW_K2, reaching_rate, sign
from scara_control.control.surfaces import surface_known_rate, surface_value
from scara_control.model import _kernels as dyn

LAW_PID, LAW_COMPUTED_TORQUE, LAW_SMC = 0, 1, 2
C_LAW, C_SURFACE, C_REACH, C_MODEL, C_GRAVITY, C_CORIOLIS, C_FUZZY = range(7)
N_CODES = 7
ROW_LAM, ROW_KP, ROW_KI, ROW_KD = 6, 7, 8, 9
N_CTRL_ROWS = 10
ST_I, ST_EPREV, ST_SPREV, ST_Z = 0, 4, 8, 12
ST_TPREV, ST_INIT = 16, 17
N_STATE = 18
FUZZY_NONE, FUZZY_WAVG, FUZZY_CENTROID = -1, 0, 1


@njit
def control_step(codes, gains, mp, fz_centers, fz_sigmas, fz_peaks, fz_grid, fz_outmf, fz_N, fz_K1, fz_K2,
                 t, q, qd, qr, qdr, qddr, state, u, s_out, k_out, a, tmp):
    """Compute the torque ``u`` (4,) at time ``t`` and advance ``state`` in place.

    ``q, qd`` are the measured joint state, ``qr, qdr, qddr`` the reference sample. Also writes the
    sliding variable ``s_out`` and the proportional reaching gain in use ``k_out`` (NaN for laws
    without them). ``a`` and ``tmp`` (4,) are scratch arrays.
    """
    law = codes[C_LAW]
    if state[ST_INIT] == 0.0:
        h = 0.0
        state[ST_INIT] = 1.0
    else:
        h = t - state[ST_TPREV]
    state[ST_TPREV] = t
    for j in range(4):
        e = qr[j] - q[j]
        if h > 0.0:
            state[ST_I + j] += 0.5 * h * (e + state[ST_EPREV + j])
            state[ST_Z + j] += gains[ROW_K2, j] * sign(state[ST_SPREV + j]) * h
        state[ST_EPREV + j] = e

    if law == LAW_PID:
        for j in range(4):
            e = qr[j] - q[j]
            ed = qdr[j] - qd[j]
            u[j] = gains[ROW_KP, j] * e + gains[ROW_KI, j] * state[ST_I + j] + gains[ROW_KD, j] * ed
            s_out[j] = math.nan
            k_out[j] = math.nan
        if codes[C_GRAVITY] != 0:
            dyn.gravity(codes[C_MODEL], mp, q, tmp)
            for j in range(4):
                u[j] += tmp[j]
        return

    fuzzy = codes[C_FUZZY]
    for j in range(4):
        e = qr[j] - q[j]
        ed = qdr[j] - qd[j]
        if law == LAW_COMPUTED_TORQUE:
            a[j] = qddr[j] + gains[ROW_KD, j] * ed + gains[ROW_KP, j] * e
            s_out[j] = math.nan
            k_out[j] = math.nan
        else:
            kind = codes[C_SURFACE]
            lam = gains[ROW_LAM, j]
            s = surface_value(kind, lam, e, ed, state[ST_I + j])
            if fuzzy == FUZZY_NONE:
                k = gains[ROW_K, j]
            else:
                if fuzzy == FUZZY_WAVG:
                    kf = fuzzy_gain_wavg(abs(s), fz_centers[j], fz_sigmas[j], fz_peaks)
                else:
                    kf = fuzzy_gain_centroid(abs(s), fz_centers[j], fz_sigmas[j], fz_grid, fz_outmf)
                k = clamp_gain(fz_N[j] * kf, fz_K1[j], fz_K2[j])
            r = reaching_rate(codes[C_REACH], gains, j, s, k, state[ST_Z + j])
            a[j] = qddr[j] + surface_known_rate(kind, lam, e, ed) + r
            s_out[j] = s
            k_out[j] = k
            state[ST_SPREV + j] = s
    # u = M(q) a + [C(q, qd) qd] + [G(q)] with the controller's own model
    model = codes[C_MODEL]
    coriolis = codes[C_CORIOLIS] != 0
    gravity = codes[C_GRAVITY] != 0
    dyn.matvec_plus(model, mp, q, qd, a, coriolis, u)
    if coriolis != gravity:  # add G, or take it out of C qd + G
        dyn.gravity(model, mp, q, tmp)
        sgn = 1.0 if gravity else -1.0
        for i in range(4):
            u[i] += sgn * tmp[i]
