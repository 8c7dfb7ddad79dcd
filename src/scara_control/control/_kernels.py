"""The compiled controller step: every built-in control law, one implementation, for a block of
runs in lock-step (the lane-major layout of :mod:`scara_control._lanes`).

:func:`controller_lanes` advances the controllers of ``L`` runs by one sample: it reads each
lane's measured ``q, qd`` and per-run gains, model parameters, fuzzy N, K1, K2 and state from
its slots (``CB_*`` of :mod:`._layout`, from a base slot ``cb``) and writes ``u``, ``s`` and
``k``. The simulator calls it with ``L = 1`` (single run) and ``L = LANES`` (batch), and
:func:`control_step` wraps it for one controller called from Python (the Python path and
external loops such as MuJoCo). What every lane shares - the law's codes and the fuzzy rule
base's shape - is branched on outside the loops over lanes, so each loop is straight-line code
that LLVM vectorises across runs.

The integral of ``e`` is advanced by the trapezoidal rule over the actual time since the
previous call, so the controller needs no knowledge of its own sample period.
"""

from __future__ import annotations

import math

from scara_control._jit import njit
from scara_control._lanes import at, load13, store4
from scara_control.control import law
from scara_control.control._layout import (
    C_CORIOLIS,
    C_FUZZY,
    C_GRAVITY,
    C_LAW,
    C_MODEL,
    C_REACH,
    C_SURFACE,
    CB_FZ_K1,
    CB_FZ_K2,
    CB_FZ_N,
    CB_GAINS,
    CB_K,
    CB_MP,
    CB_QDM,
    CB_QM,
    CB_S,
    CB_STATE,
    CB_U,
    FUZZY_CENTROID,
    FUZZY_NONE,
    LAW_COMPUTED_TORQUE,
    LAW_PID,
    ROW_KD,
    ROW_KI,
    ROW_KP,
    ROW_LAM,
    ST_EPREV,
    ST_I,
    ST_INIT,
    ST_SPREV,
    ST_TPREV,
    ST_Z,
)
from scara_control.control.fuzzy import fuzzy_gain_centroid, k_fuz, wavg_general, wavg_uniform
from scara_control.control.reaching import (
    REACH_CONST_PROP,
    REACH_CONSTANT,
    REACH_EXP,
    REACH_POWER,
    REACH_SAT,
    REACH_STA,
    REACH_TANH,
    ROW_K,
    ROW_K2,
    reaching_rate,
    sign,
)
from scara_control.control.surfaces import SURFACE_PD, SURFACE_PI, SURFACE_PID, surface_known_rate, surface_value
from scara_control.model import _kernels as dyn

__all__ = ["controller_lanes", "control_step"]


@njit(forceinline=True)
def _gain(W, L, r, cb, row, j):
    return W[at(cb + CB_GAINS + 4 * row + j, L, r)]


@njit(forceinline=True)
def _state(W, L, r, cb, k):
    return at(cb + CB_STATE + k, L, r)


@njit(forceinline=True)
def _errors(W, L, r, cb, qr_j, qdr_j, j):
    """``(e, ed)`` of joint ``j`` from the measured state of lane ``r`` and the reference ``qr_j, qdr_j``."""
    return qr_j - W[at(cb + CB_QM + j, L, r)], qdr_j - W[at(cb + CB_QDM + j, L, r)]


@njit(forceinline=True)
def _advance_state(W, L, r, cb, t, qr):
    """Time since the previous call ``h`` (0 at the first), the trapezoidal integral of ``e`` and the
    super-twisting ``z dot = k2 sgn(s_prev)``, then the stored ``e``."""
    init = W[_state(W, L, r, cb, ST_INIT)]
    h = 0.0 if init == 0.0 else t - W[_state(W, L, r, cb, ST_TPREV)]
    W[_state(W, L, r, cb, ST_INIT)] = 1.0
    W[_state(W, L, r, cb, ST_TPREV)] = t
    # one call per joint: constant indices (a loop over joints with tuple indexing stays a loop and
    # keeps the lanes from vectorising; the same below)
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for j in range(4):
            _advance_joint(W, L, r, cb, j, h, qr[j])
    else:
        _advance_joint(W, L, r, cb, 0, h, qr[0])
        _advance_joint(W, L, r, cb, 1, h, qr[1])
        _advance_joint(W, L, r, cb, 2, h, qr[2])
        _advance_joint(W, L, r, cb, 3, h, qr[3])


@njit(forceinline=True)
def _advance_joint(W, L, r, cb, j, h, qr_j):
    e = qr_j - W[at(cb + CB_QM + j, L, r)]
    i_e = W[_state(W, L, r, cb, ST_I + j)]
    z = W[_state(W, L, r, cb, ST_Z + j)]
    i_new = i_e + 0.5 * h * (e + W[_state(W, L, r, cb, ST_EPREV + j)])
    z_new = z + _gain(W, L, r, cb, ROW_K2, j) * sign(W[_state(W, L, r, cb, ST_SPREV + j)]) * h
    W[_state(W, L, r, cb, ST_I + j)] = i_new if h > 0.0 else i_e
    W[_state(W, L, r, cb, ST_Z + j)] = z_new if h > 0.0 else z
    W[_state(W, L, r, cb, ST_EPREV + j)] = e


@njit(forceinline=True)
def _surface(W, L, r, cb, qr, qdr, kind):
    """``s`` of every joint (surface ``kind``) into ``CB_S`` and the stored previous ``s``."""
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for j in range(4):
            _surface_joint(W, L, r, cb, j, qr[j], qdr[j], kind)
    else:
        _surface_joint(W, L, r, cb, 0, qr[0], qdr[0], kind)
        _surface_joint(W, L, r, cb, 1, qr[1], qdr[1], kind)
        _surface_joint(W, L, r, cb, 2, qr[2], qdr[2], kind)
        _surface_joint(W, L, r, cb, 3, qr[3], qdr[3], kind)


@njit(forceinline=True)
def _surface_joint(W, L, r, cb, j, qr_j, qdr_j, kind):
    e, ed = _errors(W, L, r, cb, qr_j, qdr_j, j)
    s = surface_value(kind, _gain(W, L, r, cb, ROW_LAM, j), e, ed, W[_state(W, L, r, cb, ST_I + j)])
    W[at(cb + CB_S + j, L, r)] = s
    W[_state(W, L, r, cb, ST_SPREV + j)] = s


@njit(forceinline=True)
def _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, reach):
    """``a = qdd_d + v + r(s)`` (:func:`.law.sliding_mode`) with the law's reaching term ``reach``, into ``CB_U``."""
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for j in range(4):
            _sliding_joint(W, L, r, cb, j, qr[j], qdr[j], qddr[j], surface, reach)
    else:
        _sliding_joint(W, L, r, cb, 0, qr[0], qdr[0], qddr[0], surface, reach)
        _sliding_joint(W, L, r, cb, 1, qr[1], qdr[1], qddr[1], surface, reach)
        _sliding_joint(W, L, r, cb, 2, qr[2], qdr[2], qddr[2], surface, reach)
        _sliding_joint(W, L, r, cb, 3, qr[3], qdr[3], qddr[3], surface, reach)


@njit(forceinline=True)
def _sliding_joint(W, L, r, cb, j, qr_j, qdr_j, qddr_j, surface, reach):
    e, ed = _errors(W, L, r, cb, qr_j, qdr_j, j)
    g = (_gain(W, L, r, cb, 0, j), _gain(W, L, r, cb, 1, j), _gain(W, L, r, cb, 2, j),
         _gain(W, L, r, cb, 3, j), _gain(W, L, r, cb, 4, j), _gain(W, L, r, cb, 5, j))
    s = W[at(cb + CB_S + j, L, r)]
    rate = reaching_rate(reach, g, s, W[at(cb + CB_K + j, L, r)], W[_state(W, L, r, cb, ST_Z + j)])
    v = surface_known_rate(surface, _gain(W, L, r, cb, ROW_LAM, j), e, ed)
    W[at(cb + CB_U + j, L, r)] = law.sliding_mode(qddr_j, v, rate)


@njit(inline="always")  # numba-inlined: its loops over lanes must see the constant stride
def _sliding_lanes(W, L, nl, cb, qr, qdr, qddr, surface, reach):
    """:func:`_sliding_acceleration` for every lane, one loop per reaching law (``reach`` is then a
    constant inside each loop, which vectorises). A single run (``L == 1``) takes one copy with the
    law chosen at run time (a predictable branch; the copies would only cost compile time)."""
    if L == 1:
        _sliding_acceleration(W, L, 0, cb, qr, qdr, qddr, surface, reach)
    elif reach == REACH_CONSTANT:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_CONSTANT)
    elif reach == REACH_CONST_PROP:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_CONST_PROP)
    elif reach == REACH_POWER:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_POWER)
    elif reach == REACH_EXP:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_EXP)
    elif reach == REACH_SAT:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_SAT)
    elif reach == REACH_TANH:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_TANH)
    else:
        for r in range(nl):
            _sliding_acceleration(W, L, r, cb, qr, qdr, qddr, surface, REACH_STA)


@njit(forceinline=True)
def _fuzzy_k(W, L, r, cb, j, kf):
    """``k_fuz`` (:func:`.fuzzy.k_fuz`) of joint ``j`` of lane ``r`` from its ``k_f``, into ``CB_K``."""
    W[at(cb + CB_K + j, L, r)] = k_fuz(kf, W[at(cb + CB_FZ_N + j, L, r)], W[at(cb + CB_FZ_K1 + j, L, r)],
                                       W[at(cb + CB_FZ_K2 + j, L, r)])


@njit(inline="always")  # numba-inlined: its loops over lanes must see the constant stride
def _proportional_gain_lanes(W, L, nl, cb, fuzzy, pack):
    """The proportional reaching gain of every joint and lane into ``CB_K``: ``K`` or ``k_fuz(|s|)``.

    The rule base's shape is shared by the lanes: its numbers are read once, outside the loops
    (tuples), and the weighted average takes the one-exp path for equally spaced sets."""
    if fuzzy == FUZZY_NONE:
        for r in range(nl):
            for j in range(4):
                W[at(cb + CB_K + j, L, r)] = _gain(W, L, r, cb, ROW_K, j)
        return
    pk = (pack.fz_peaks[0], pack.fz_peaks[1], pack.fz_peaks[2], pack.fz_peaks[3], pack.fz_peaks[4])
    for j in range(4):
        if fuzzy == FUZZY_CENTROID:  # data-dependent loops: one lane at a time
            for r in range(nl):
                x = abs(W[at(cb + CB_S + j, L, r)])
                _fuzzy_k(W, L, r, cb, j, fuzzy_gain_centroid(x, pack.fz_centers[j], pack.fz_sigmas[j],
                                                             pack.fz_grid, pack.fz_outmf))
        elif pack.fz_uniform != 0:
            rc = pack.fz_recurrence[j]
            rec = (rc[0], rc[1], rc[2], rc[3], rc[4], rc[5], rc[6], rc[7])
            for r in range(nl):
                _fuzzy_k(W, L, r, cb, j, wavg_uniform(abs(W[at(cb + CB_S + j, L, r)]), rec, pk))
        else:
            c = (pack.fz_centers[j, 0], pack.fz_centers[j, 1], pack.fz_centers[j, 2], pack.fz_centers[j, 3],
                 pack.fz_centers[j, 4])
            iv = (pack.fz_inv_sigmas[j, 0], pack.fz_inv_sigmas[j, 1], pack.fz_inv_sigmas[j, 2],
                  pack.fz_inv_sigmas[j, 3], pack.fz_inv_sigmas[j, 4])
            for r in range(nl):
                _fuzzy_k(W, L, r, cb, j, wavg_general(abs(W[at(cb + CB_S + j, L, r)]), c, iv, pk))


@njit(forceinline=True)
def _computed_torque_acceleration(W, L, r, cb, qr, qdr, qddr):
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for j in range(4):
            _computed_torque_joint(W, L, r, cb, j, qr[j], qdr[j], qddr[j])
    else:
        _computed_torque_joint(W, L, r, cb, 0, qr[0], qdr[0], qddr[0])
        _computed_torque_joint(W, L, r, cb, 1, qr[1], qdr[1], qddr[1])
        _computed_torque_joint(W, L, r, cb, 2, qr[2], qdr[2], qddr[2])
        _computed_torque_joint(W, L, r, cb, 3, qr[3], qdr[3], qddr[3])


@njit(forceinline=True)
def _computed_torque_joint(W, L, r, cb, j, qr_j, qdr_j, qddr_j):
    e, ed = _errors(W, L, r, cb, qr_j, qdr_j, j)
    W[at(cb + CB_U + j, L, r)] = law.computed_torque(qddr_j, _gain(W, L, r, cb, ROW_KP, j),
                                                     _gain(W, L, r, cb, ROW_KD, j), e, ed)
    W[at(cb + CB_S + j, L, r)] = math.nan
    W[at(cb + CB_K + j, L, r)] = math.nan


@njit(forceinline=True)
def _model_torque(W, L, r, cb, model, coriolis, gravity):
    """``u = M^ a (+ C^ qd) (+ G^)`` with lane ``r``'s own model (``a`` is in ``CB_U``)."""
    d = load13(W, L, r, cb + CB_MP + dyn.N_BASE)
    a = (W[at(cb + CB_U, L, r)], W[at(cb + CB_U + 1, L, r)], W[at(cb + CB_U + 2, L, r)], W[at(cb + CB_U + 3, L, r)])
    u = dyn.model_torque(model, d, W[at(cb + CB_QM, L, r)], W[at(cb + CB_QM + 1, L, r)], W[at(cb + CB_QDM, L, r)],
                         W[at(cb + CB_QDM + 1, L, r)], a, coriolis, gravity)
    store4(W, L, r, cb + CB_U, u)


@njit(forceinline=True)
def _pid_torque(W, L, r, cb, qr, qdr, model, gravity):
    d = load13(W, L, r, cb + CB_MP + dyn.N_BASE)
    g = dyn.gravity_terms(model, d, W[at(cb + CB_QM, L, r)], W[at(cb + CB_QM + 1, L, r)])
    if L == 1:  # a single run: one copy in a loop (the copies are for vectorising lanes)
        for j in range(4):
            _pid_joint(W, L, r, cb, j, qr[j], qdr[j], g[j], gravity)
    else:
        _pid_joint(W, L, r, cb, 0, qr[0], qdr[0], g[0], gravity)
        _pid_joint(W, L, r, cb, 1, qr[1], qdr[1], g[1], gravity)
        _pid_joint(W, L, r, cb, 2, qr[2], qdr[2], g[2], gravity)
        _pid_joint(W, L, r, cb, 3, qr[3], qdr[3], g[3], gravity)


@njit(forceinline=True)
def _pid_joint(W, L, r, cb, j, qr_j, qdr_j, g_j, gravity):
    e, ed = _errors(W, L, r, cb, qr_j, qdr_j, j)
    u = law.pid(_gain(W, L, r, cb, ROW_KP, j), _gain(W, L, r, cb, ROW_KI, j), _gain(W, L, r, cb, ROW_KD, j), e,
                W[_state(W, L, r, cb, ST_I + j)], ed)
    W[at(cb + CB_U + j, L, r)] = u + g_j if gravity else u
    W[at(cb + CB_S + j, L, r)] = math.nan
    W[at(cb + CB_K + j, L, r)] = math.nan


@njit(inline="always")  # numba-inlined: its loops over lanes must see the constant stride
def controller_lanes(W, L, nl, cb, pack, t, qr, qdr, qddr):
    """One control sample at time ``t`` for the ``nl`` lanes of ``W`` (stride ``L``, controller slots
    from ``cb``).

    ``pack`` is the controllers' :class:`~scara_control.control.controllers.ControllerPack`; the
    kernel reads its shared fields (the law's codes, the fuzzy rule base's shape) and takes the
    per-run ones from the lanes (loaded by :func:`load_controller`). ``qr, qdr, qddr``: the
    reference sample (4-tuples). Writes ``u`` (``CB_U``), ``s`` and ``k`` (NaN for laws without
    them) and advances the state of every lane.
    """
    codes = pack.codes
    law_code = codes[C_LAW]
    model = codes[C_MODEL]
    gravity = codes[C_GRAVITY] != 0
    coriolis = codes[C_CORIOLIS] != 0
    for r in range(nl):
        _advance_state(W, L, r, cb, t, qr)
    if law_code == LAW_PID:
        if L == 1:  # a single run: one copy, the model chosen at run time (see _sliding_lanes)
            _pid_torque(W, L, 0, cb, qr, qdr, model, gravity)
        elif model == dyn.RIGID_BODY:
            for r in range(nl):
                _pid_torque(W, L, r, cb, qr, qdr, dyn.RIGID_BODY, gravity)
        else:
            for r in range(nl):
                _pid_torque(W, L, r, cb, qr, qdr, dyn.THESIS, gravity)
        return
    if law_code == LAW_COMPUTED_TORQUE:
        for r in range(nl):
            _computed_torque_acceleration(W, L, r, cb, qr, qdr, qddr)
    else:
        surface = codes[C_SURFACE]
        if L == 1:
            _surface(W, L, 0, cb, qr, qdr, surface)
        elif surface == SURFACE_PD:
            for r in range(nl):
                _surface(W, L, r, cb, qr, qdr, SURFACE_PD)
        elif surface == SURFACE_PI:
            for r in range(nl):
                _surface(W, L, r, cb, qr, qdr, SURFACE_PI)
        else:
            for r in range(nl):
                _surface(W, L, r, cb, qr, qdr, SURFACE_PID)
        _proportional_gain_lanes(W, L, nl, cb, codes[C_FUZZY], pack)
        _sliding_lanes(W, L, nl, cb, qr, qdr, qddr, surface, codes[C_REACH])
    if L == 1:
        _model_torque(W, L, 0, cb, model, coriolis, gravity)
    elif model == dyn.RIGID_BODY:
        for r in range(nl):
            _model_torque(W, L, r, cb, dyn.RIGID_BODY, coriolis, gravity)
    else:
        for r in range(nl):
            _model_torque(W, L, r, cb, dyn.THESIS, coriolis, gravity)


@njit
def control_step(pack, t, q, qd, qr, qdr, qddr, state, u, s_out, k_out, W):
    """One controller (a :class:`~scara_control.control.controllers.ControllerPack` of one row) at
    time ``t``: the torque ``u`` (4,), ``s_out`` and ``k_out``; ``state`` is advanced in place.
    ``W`` (``_layout.N_CB``,) is scratch. The lane kernel with ``L = 1``."""
    load_controller(W, 1, 0, 0, pack, 0)
    for k in range(state.shape[0]):
        W[CB_STATE + k] = state[k]
    for j in range(4):
        W[CB_QM + j] = q[j]
        W[CB_QDM + j] = qd[j]
    controller_lanes(W, 1, 1, 0, pack, t, (qr[0], qr[1], qr[2], qr[3]),
                     (qdr[0], qdr[1], qdr[2], qdr[3]), (qddr[0], qddr[1], qddr[2], qddr[3]))
    for j in range(4):
        u[j] = W[CB_U + j]
        s_out[j] = W[CB_S + j]
        k_out[j] = W[CB_K + j]
    for k in range(state.shape[0]):
        state[k] = W[CB_STATE + k]


@njit(forceinline=True)
def load_controller(W, L, r, cb, pack, i):
    """Write row ``i`` of ``pack`` (gains, model parameters, fuzzy N, K1, K2) into lane ``r``."""
    gains = pack.gains[i]
    for row in range(gains.shape[0]):
        for j in range(4):
            W[at(cb + CB_GAINS + 4 * row + j, L, r)] = gains[row, j]
    for k in range(pack.mp.shape[1]):
        W[at(cb + CB_MP + k, L, r)] = pack.mp[i, k]
    for j in range(4):
        W[at(cb + CB_FZ_N + j, L, r)] = pack.fz_nk[i, 0, j]
        W[at(cb + CB_FZ_K1 + j, L, r)] = pack.fz_nk[i, 1, j]
        W[at(cb + CB_FZ_K2 + j, L, r)] = pack.fz_nk[i, 2, j]
