"""Compiled dynamics kernels: the thesis's published equations, dispatch by model kind, and the
structured solve. These are the only implementation of the dynamics; the Python classes in
:mod:`scara_control.model.dynamics` and the compiled simulator both call them.

Model kinds (``kind`` argument): ``RIGID_BODY = 0`` (derived, :mod:`._rigid_body_generated`) and
``THESIS = 1`` (appendix A1 as published, see :func:`thesis_structured_terms`).

Both models share the SCARA structure ``M13 = M23 = M34 = 0`` (0-based: the quill decouples), so
the hot path works on the tuple ``(m00, m01, m03, m11, m13, m22, m33, h0, h1, h2, h3)`` of the
non-zero entries of the symmetric ``M`` and of ``h = C(q, qd) qd + G(q)``, in registers. The
terms take the derived coefficients ``d = p[N_BASE:]`` as an array (the array methods below) or as
a tuple (the lane kernels of the simulator, :mod:`scara_control._lanes`), and every branch-free
piece (terms, :func:`solve_ldl`, :func:`model_torque`) vectorises across runs.
"""

from __future__ import annotations

import math

import numpy as np

from scara_control import _fastmath as fm
from scara_control._jit import njit
from scara_control.model import _rigid_body_generated as rb

RIGID_BODY = 0
THESIS = 1


N_BASE = 13
"""Length of the base parameter vector (``Robot.as_array()``)."""
N_DERIVED = 13
"""Slots for derived coefficients (the thesis model has 13, the rigid body ``rb.N_DERIVED``)."""
N_EXT = N_BASE + N_DERIVED
"""Length of the extended vector the kernels read: base parameters, then derived coefficients."""


def thesis_derived_coefficients(p) -> list[float]:
    """The parameter-only products of the thesis's appendix-A1 equations, computed once per model
    (the published terms regrouped by the trigonometric factor they multiply)."""
    a1, a2, m1, m2, m3, m4 = p[0], p[1], p[2], p[3], p[4], p[5]
    I2, I3, I4, g = p[7], p[8], p[9], p[12]
    a12 = a1 * a2
    return [
        # m11 = k0 + k1 (c1 c12 + s1 s12): 0.25 m1 a1^2 + m2 a1^2 + m2 a1^2 (twice, as printed) + ...
        0.25 * m1 * a1**2 + m2 * a1**2 + m2 * a1**2 + 0.25 * m2 * a2**2 + I2 + m3 * a1**2 + I3
        + m4 * (a1**2 + a2**2) + I4,
        m2 * a12 + 2.0 * m3 * a12 + 2.0 * m4 * a12,
        # m12 = k2 + k3 (c1 c12 + s1 s12) + k4 (c1 c12 - s1 s12)
        0.25 * m2 * a2**2 + I2 + m3 * a2**2 + I3 + m4 * a2**2 + I4,
        0.5 * m2 * a12,
        m3 * a12 + m4 * a12,
        # m22, m33, I4
        0.25 * m2 * a2**2 + I2 + m3 * a2**2 + m4 * a2**2 + I4,
        0.25 * m3 + m4,
        I4,
        # b112, b122 (times s1 c12 - c1 s12); b211 = k10 s1 c12 + k11 (s1 c12 - c1 s12)
        m2 * a12 + 2.0 * m3 * a12 + 2.0 * m4 * a12,
        0.5 * m2 * a12 - m3 * a12 - m4 * a12,
        -2.0 * m3 * a12 - 2.0 * m4 * a12,
        -m2 * a12,
        # gravity on the quill, printed 5 (m3 + 2 m4): g (m3/2 + m4), equal at g = 10
        g * (0.5 * m3 + m4),
    ]


@njit(forceinline=True)
def thesis_structured_terms(d, s1, c1, s12, c12, qd0, qd1):
    """Thesis appendix A1, as published (unbalanced parenthesis in m11 fixed per Appendix B): the
    structured tuple of M and ``N = C qd + G``. Uses neither I1, r1 nor r2. ``d``: the parameter
    products (:func:`thesis_derived_coefficients`, stored at ``p[13:]``); ``s1, c1, s12, c12``:
    sin and cos of q1 and q1 + q2.
    """
    cp = c1 * c12 + s1 * s12  # = cos(q2)
    cm = c1 * c12 - s1 * s12  # = cos(2 q1 + q2), as printed in m12
    sm = s1 * c12 - c1 * s12  # = -sin(q2)
    m11 = d[0] + d[1] * cp
    m12 = d[2] + d[3] * cp + d[4] * cm
    I4 = d[7]
    h0 = d[8] * sm * qd0 * qd1 + d[9] * sm * qd1 ** 2
    h1 = (d[10] * s1 * c12 + d[11] * sm) * qd0 ** 2
    return (m11, m12, I4, d[5], I4, d[6], I4, h0, h1, d[12], 0.0)


def extended_params(kind: int, base) -> np.ndarray:
    """Base parameters followed by the model's derived coefficients (length N_EXT, float64)."""
    base = np.asarray(base, dtype=np.float64)
    derived = rb.derived_coefficients(base) if kind == RIGID_BODY else thesis_derived_coefficients(base)
    out = np.zeros(N_EXT)
    out[:N_BASE] = base
    out[N_BASE:N_BASE + len(derived)] = derived
    return out


@njit(forceinline=True)
def structured_terms(kind, d, q0, q1, qd0, qd1):
    """``(m00, m01, m03, m11, m13, m22, m33, h0, h1, h2, h3)`` for model ``kind`` at ``q1, q2`` (the
    terms depend on no other coordinate) and ``qd1, qd2``; ``d``: the model's derived coefficients
    (``p[N_BASE:]``, an array or a tuple of 13). sin and cos by :func:`scara_control._fastmath.sincos`.
    """
    if kind == RIGID_BODY:
        s2, c2 = fm.sincos(q1)
        return rb.structured_terms(d, c2, s2, (qd0, qd1))
    s1, c1 = fm.sincos(q0)
    s12, c12 = fm.sincos(q0 + q1)
    return thesis_structured_terms(d, s1, c1, s12, c12, qd0, qd1)


@njit(forceinline=True)
def solve_ldl(m00, m01, m03, m11, m13, m22, m33, r0, r1, r2, r3):
    """Solve ``M x = r`` for the structured symmetric SCARA ``M`` by LDL^T; ``(x0, x1, x2, x3, ok)``.

    Joint 3 (index 2) decouples; joints (0, 1, 3) form a symmetric 3x3 block. Four reciprocals, no
    branch (it vectorises); ``ok`` is False when the block is not positive definite, and then
    ``x`` must be taken from :func:`solve_cramer` instead.
    """
    x2 = r2 * (1.0 / m22)
    i0 = 1.0 / m00
    l10 = m01 * i0
    l30 = m03 * i0
    d1 = m11 - l10 * m01
    i1 = 1.0 / d1
    l31 = (m13 - l30 * m01) * i1
    d3 = m33 - l30 * m03 - l31 * l31 * d1
    y1 = r1 - l10 * r0
    y3 = r3 - l30 * r0 - l31 * y1
    x3 = y3 * (1.0 / d3)
    x1 = y1 * i1 - l31 * x3
    x0 = r0 * i0 - l10 * x1 - l30 * x3
    return x0, x1, x2, x3, (m00 > 0.0) & (d1 > 0.0) & (d3 > 0.0)


@njit(forceinline=True)
def solve_cramer(m00, m01, m03, m11, m13, m22, m33, r0, r1, r2, r3):
    """Solve ``M x = r`` by Cramer's rule on the 3x3 block (for an indefinite block, possible for a
    published model with errors). A singular ``M`` gives nan (never raises), which the simulator's
    divergence check reports."""
    x2 = r2 * (1.0 / m22)
    det = m00 * (m11 * m33 - m13 * m13) - m01 * (m01 * m33 - m13 * m03) + m03 * (m01 * m13 - m11 * m03)
    inv = math.nan if det == 0.0 else 1.0 / det
    x0 = (r0 * (m11 * m33 - m13 * m13) - m01 * (r1 * m33 - m13 * r3) + m03 * (r1 * m13 - m11 * r3)) * inv
    x1 = (m00 * (r1 * m33 - m13 * r3) - r0 * (m01 * m33 - m13 * m03) + m03 * (m01 * r3 - r1 * m03)) * inv
    x3 = (m00 * (m11 * r3 - r1 * m13) - m01 * (m01 * r3 - r1 * m03) + r0 * (m01 * m13 - m11 * m03)) * inv
    return x0, x1, x2, x3


@njit(forceinline=True)
def solve_structured(m00, m01, m03, m11, m13, m22, m33, r0, r1, r2, r3):
    """Solve ``M x = r``: :func:`solve_ldl`, or :func:`solve_cramer` where the block is indefinite."""
    x0, x1, x2, x3, ok = solve_ldl(m00, m01, m03, m11, m13, m22, m33, r0, r1, r2, r3)
    if ok:
        return x0, x1, x2, x3
    return solve_cramer(m00, m01, m03, m11, m13, m22, m33, r0, r1, r2, r3)


@njit(forceinline=True)
def accel(kind, p, q, qd, f0, f1, f2, f3):
    """``qdd = M(q)^-1 (f - C(q, qd) qd - G(q))`` for the generalized force ``f``; a tuple."""
    m00, m01, m03, m11, m13, m22, m33, h0, h1, h2, h3 = structured_terms(kind, p[N_BASE:], q[0], q[1], qd[0], qd[1])
    return solve_structured(m00, m01, m03, m11, m13, m22, m33, f0 - h0, f1 - h1, f2 - h2, f3 - h3)


@njit(forceinline=True)
def model_torque(kind, d, q0, q1, qd0, qd1, a, coriolis, gravity):
    """The torque a model-based controller commands: ``u = M(q) a (+ C(q, qd) qd if coriolis)
    (+ G(q) if gravity)``, a 4-tuple; ``a`` the commanded acceleration (4-tuple), ``d`` the
    controller's model's derived coefficients. ``G(q) = h(q, 0)`` (the velocity terms vanish at
    ``qd = 0``); with ``coriolis`` but not ``gravity`` the gravity part of ``h`` is taken out."""
    m00, m01, m03, m11, m13, m22, m33, h0, h1, h2, h3 = structured_terms(kind, d, q0, q1, qd0, qd1)
    g0, g1, g2, g3 = gravity_terms(kind, d, q0, q1)
    u0 = m00 * a[0] + m01 * a[1] + m03 * a[3]
    u1 = m01 * a[0] + m11 * a[1] + m13 * a[3]
    u2 = m22 * a[2]
    u3 = m03 * a[0] + m13 * a[1] + m33 * a[3]
    if coriolis:
        u0 += h0
        u1 += h1
        u2 += h2
        u3 += h3
    if coriolis != gravity:  # add G, or take it out of C qd + G
        sgn = 1.0 if gravity else -1.0
        u0 += sgn * g0
        u1 += sgn * g1
        u2 += sgn * g2
        u3 += sgn * g3
    return u0, u1, u2, u3


@njit(forceinline=True)
def gravity_terms(kind, d, q0, q1):
    """``G(q)`` as a 4-tuple: ``h(q, qd = 0)`` of :func:`structured_terms`."""
    t = structured_terms(kind, d, q0, q1, 0.0, 0.0)
    return t[7], t[8], t[9], t[10]


# ----------------------------------------------------------------------------- array views of the model
@njit
def mass_matrix(kind, p, q, out):
    """M(q) for model ``kind`` into ``out`` (4, 4)."""
    if kind == RIGID_BODY:
        rb.mass_matrix(p, q, out)
        return
    m00, m01, m03, m11, m13, m22, m33, _, _, _, _ = structured_terms(kind, p[N_BASE:], q[0], q[1], 0.0, 0.0)
    out[:, :] = 0.0
    out[0, 0] = m00
    out[0, 1] = m01
    out[1, 0] = m01
    out[0, 3] = m03
    out[3, 0] = m03
    out[1, 1] = m11
    out[1, 3] = m13
    out[3, 1] = m13
    out[2, 2] = m22
    out[3, 3] = m33


@njit
def gravity(kind, p, q, out):
    """G(q) for model ``kind`` into ``out`` (4,)."""
    g = gravity_terms(kind, p[N_BASE:], q[0], q[1])
    for i in range(4):
        out[i] = g[i]


@njit
def coriolis(kind, p, q, qd, out):
    """C(q, qd) qd for model ``kind`` into ``out`` (4,)."""
    if kind == RIGID_BODY:
        rb.coriolis(p, q, qd, out)
        return
    t = structured_terms(kind, p[N_BASE:], q[0], q[1], qd[0], qd[1])
    out[0] = t[7]
    out[1] = t[8]
    out[2] = 0.0
    out[3] = t[10]


@njit
def forward(kind, p, q, qd, tau, qdd):
    """Joint accelerations ``qdd = M^-1 (tau - C qd - G)`` into ``qdd``."""
    x0, x1, x2, x3 = accel(kind, p, q, qd, tau[0], tau[1], tau[2], tau[3])
    qdd[0] = x0
    qdd[1] = x1
    qdd[2] = x2
    qdd[3] = x3


@njit
def inverse(kind, p, q, qd, qdd, tau):
    """Joint torques ``tau = M qdd + C qd + G`` into ``tau``."""
    u = model_torque(kind, p[N_BASE:], q[0], q[1], qd[0], qd[1], (qdd[0], qdd[1], qdd[2], qdd[3]), True, True)
    for i in range(4):
        tau[i] = u[i]


# ----------------------------------------------------------------------------- batched wrappers
@njit
def mass_matrix_batch(kind, p, Q, out):
    for i in range(Q.shape[0]):
        mass_matrix(kind, p, Q[i], out[i])


@njit
def coriolis_batch(kind, p, Q, QD, out):
    for i in range(Q.shape[0]):
        coriolis(kind, p, Q[i], QD[i], out[i])


@njit
def gravity_batch(kind, p, Q, out):
    for i in range(Q.shape[0]):
        gravity(kind, p, Q[i], out[i])


@njit
def coriolis_matrix_batch(p, Q, QD, out):
    for i in range(Q.shape[0]):
        rb.coriolis_matrix(p, Q[i], QD[i], out[i])


@njit
def forward_batch(kind, p, Q, QD, TAU, out):
    for i in range(Q.shape[0]):
        forward(kind, p, Q[i], QD[i], TAU[i], out[i])


@njit
def inverse_batch(kind, p, Q, QD, QDD, out):
    for i in range(Q.shape[0]):
        inverse(kind, p, Q[i], QD[i], QDD[i], out[i])
