"""Compiled dynamics kernels: the thesis's published equations, dispatch by model kind, and a
4x4 linear solve. These are the only implementation of the dynamics; the Python classes in
:mod:`scara_control.model.dynamics` and the compiled simulator both call them.

Model kinds (``kind`` argument): ``RIGID_BODY = 0`` (derived, :mod:`._rigid_body_generated`) and
``THESIS = 1`` (appendix A1 as published, see :func:`thesis_mass_matrix`).
"""

from __future__ import annotations

import math

import numpy as np

from scara_control._jit import njit
from scara_control.model import _rigid_body_generated as rb

RIGID_BODY = 0
THESIS = 1


@njit
def thesis_mass_matrix(p, q, out):
    """Thesis appendix A1 inertia matrix, as published (unbalanced parenthesis in m11 fixed per
    Appendix B). Uses neither I1, r1 nor r2 (mid-link COMs are built in)."""
    a1, a2, m1, m2, m3, m4 = p[0], p[1], p[2], p[3], p[4], p[5]
    I2, I3, I4 = p[7], p[8], p[9]
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    cp = c1 * c12 + s1 * s12  # = cos(q2)
    cm = c1 * c12 - s1 * s12  # = cos(2 q1 + q2), as printed in m12
    m11 = (0.25 * m1 * a1**2 + m2 * a1**2 + m2 * a1 * a2 * (c1 * c12) + m2 * a1**2
           + m2 * a1 * a2 * s1 * s12 + 0.25 * m2 * a2**2 + I2 + m3 * a1**2
           + 2.0 * m3 * a1 * a2 * cp + I3
           + m4 * (a1**2 + a2**2 + 2.0 * a1 * a2 * cp) + I4)
    m12 = (0.25 * m2 * a2**2 + 0.5 * m2 * a1 * a2 * cp + I2
           + m3 * (a2**2 + a1 * a2 * cm) + I3 + m4 * (a2**2 + a1 * a2 * cm) + I4)
    m22 = 0.25 * m2 * a2**2 + I2 + m3 * a2**2 + m4 * a2**2 + I4
    out[:, :] = 0.0
    out[0, 0] = m11
    out[0, 1] = m12
    out[1, 0] = m12
    out[1, 1] = m22
    out[0, 3] = I4
    out[3, 0] = I4
    out[1, 3] = I4
    out[3, 1] = I4
    out[2, 2] = 0.25 * m3 + m4
    out[3, 3] = I4


@njit
def thesis_coriolis(p, q, qd, out):
    """Thesis appendix A1 velocity terms ``N[0:2] = [b112 q1d q2d + b122 q2d^2, b211 q1d^2]``."""
    a1, a2, m2, m3, m4 = p[0], p[1], p[3], p[4], p[5]
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    sm = s1 * c12 - c1 * s12  # = -sin(q2)
    b112 = m2 * a1 * a2 * sm + 2.0 * m3 * a1 * a2 * sm + 2.0 * m4 * a1 * a2 * sm
    b122 = 0.5 * m2 * a1 * a2 * sm - m3 * a1 * a2 * sm - m4 * a1 * a2 * sm
    b211 = -2.0 * m3 * a1 * a2 * s1 * c12 - 2.0 * m4 * a1 * a2 * s1 * c12 - m2 * a1 * a2 * sm
    out[0] = b112 * qd[0] * qd[1] + b122 * qd[1] ** 2
    out[1] = b211 * qd[0] ** 2
    out[2] = 0.0
    out[3] = 0.0


@njit
def thesis_gravity(p, q, out):
    """Thesis gravity vector ``G = [0, 0, 5 (m3 + 2 m4), 0]`` (eq. 2.33, A1), written as
    ``g (m3/2 + m4)`` so that it equals the printed value at the thesis's g = 10 m/s^2."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = p[12] * (0.5 * p[4] + p[5])
    out[3] = 0.0


@njit
def mass_matrix(kind, p, q, out):
    """M(q) for model ``kind`` into ``out`` (4, 4)."""
    if kind == RIGID_BODY:
        rb.mass_matrix(p, q, out)
    else:
        thesis_mass_matrix(p, q, out)


@njit
def coriolis(kind, p, q, qd, out):
    """C(q, qd) qd for model ``kind`` into ``out`` (4,)."""
    if kind == RIGID_BODY:
        rb.coriolis(p, q, qd, out)
    else:
        thesis_coriolis(p, q, qd, out)


@njit
def gravity(kind, p, q, out):
    """G(q) for model ``kind`` into ``out`` (4,)."""
    if kind == RIGID_BODY:
        rb.gravity(p, q, out)
    else:
        thesis_gravity(p, q, out)


@njit
def bias(kind, p, q, qd, out, tmp):
    """``C(q, qd) qd + G(q)`` into ``out``; ``tmp`` is a (4,) scratch array."""
    coriolis(kind, p, q, qd, out)
    gravity(kind, p, q, tmp)
    for i in range(4):
        out[i] += tmp[i]


@njit
def solve4(A, b, x):
    """Solve the 4x4 system ``A x = b`` by Gaussian elimination with partial pivoting.

    ``A`` and ``b`` are overwritten. A singular matrix yields nan in ``x`` (never an exception),
    so the simulator's divergence check reports it.
    """
    n = 4
    for k in range(n):
        piv = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                piv = i
        if big == 0.0:
            for i in range(n):
                x[i] = np.nan
            return
        if piv != k:
            for j in range(n):
                A[k, j], A[piv, j] = A[piv, j], A[k, j]
            b[k], b[piv] = b[piv], b[k]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] * inv
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]


@njit
def forward(kind, p, q, qd, tau, qdd, M, rhs, tmp):
    """Joint accelerations ``qdd = M^-1 (tau - C qd - G)`` into ``qdd``.

    ``M`` (4, 4), ``rhs`` and ``tmp`` (4,) are scratch arrays supplied by the caller so the hot
    loop allocates nothing.
    """
    mass_matrix(kind, p, q, M)
    bias(kind, p, q, qd, rhs, tmp)
    for i in range(4):
        rhs[i] = tau[i] - rhs[i]
    solve4(M, rhs, qdd)


@njit
def inverse(kind, p, q, qd, qdd, tau, M, tmp):
    """Joint torques ``tau = M qdd + C qd + G`` into ``tau``."""
    mass_matrix(kind, p, q, M)
    bias(kind, p, q, qd, tau, tmp)
    for i in range(4):
        acc = 0.0
        for j in range(4):
            acc += M[i, j] * qdd[j]
        tau[i] += acc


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
    M = np.empty((4, 4))
    rhs = np.empty(4)
    tmp = np.empty(4)
    for i in range(Q.shape[0]):
        forward(kind, p, Q[i], QD[i], TAU[i], out[i], M, rhs, tmp)


@njit
def inverse_batch(kind, p, Q, QD, QDD, out):
    M = np.empty((4, 4))
    tmp = np.empty(4)
    for i in range(Q.shape[0]):
        inverse(kind, p, Q[i], QD[i], QDD[i], out[i], M, tmp)
