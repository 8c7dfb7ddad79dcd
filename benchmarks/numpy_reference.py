"""The thesis FSMC closed loop written in plain NumPy, without scara-control.

Two jobs:

* the "plain NumPy loop" baseline of benchmarks/bench_simulation.py: matrices, vectors, numpy
  operations and ``np.linalg.solve``, the way a user would write the thesis simulation without
  this package;
* an independent cross-check of the compiled simulator (tests/test_numpy_reference.py): every
  equation is written here again from the thesis text, not imported.

What is simulated (thesis chapter 4-5, appendix A1):

* plant: appendix A1 ``M(q) qdd + N(q, qd) = tau``, the m11 parenthesis fixed as in Appendix B
  (``2 m3 a1 a2 (c1 c12 + s1 s12)``), gravity on the quill ``5 (m3 + 2 m4)`` as printed;
* controller (eq. 4.13): the same model with gravity dropped (``5*(m3+2*m4)*0``, appendix A4),
  ``s = ed + lam e + (lam/2)^2 int e`` with the integral by the trapezoidal rule,
  ``u = M [Q exp(-alpha/|s|) sgn(s) + k_fuz s + qdd_d + lam ed + (lam/2)^2 e] + N_no_gravity``,
  ``k_fuz = clip(N_f k_f(|s|), K1, K2)`` with ``k_f`` the weighted average of eq. 4.10 over five
  Gaussian rules (Table 4.1: VS->VL, ..., VL->VS);
* torque held over each step, classical RK4 on ``x = (q, qd)``, control period = step = dt.

The membership-function numbers are the package's choice (``FuzzyGainScheduler.thesis()``, the
thesis shows them only as figures): centres ``s_max (0, 0.25, 0.5, 0.75, 1)``, widths
``0.1 s_max`` with ``s_max = (1, 1, 0.5, 1)``, output peaks ``(0, 0.25, 0.5, 0.75, 1)``,
``K1 = 0.02 N_f``, ``K2 = N_f``.
"""

from __future__ import annotations

import numpy as np

# Thesis Table 4.1 / appendix A1 (SI units).
a1, a2 = 0.5, 0.4
m1, m2, m3, m4 = 15.0, 12.0, 3.0, 3.0
I2, I3, I4 = 0.08 * m2, 0.05, 0.02 * m4

# FSMC, thesis chapter 5.
LAM = np.array([30.0, 30.0, 35.0, 35.0])
Q_GAIN = np.array([35.0, 30.0, 33.0, 10.0])
ALPHA = 0.8
N_F = np.array([120.0, 120.0, 80.0, 65.0])
K1, K2 = 0.02 * N_F, N_F.copy()

# Fuzzy rule base (weighted average, eq. 4.10).
S_MAX = np.array([1.0, 1.0, 0.5, 1.0])
_FRACTIONS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
MF_CENTERS = S_MAX[:, None] * _FRACTIONS  # (4 joints, 5 sets VS..VL)
MF_SIGMAS = 0.1 * S_MAX[:, None] * np.ones(5)
RULE_PEAKS = _FRACTIONS[[4, 3, 2, 1, 0]]  # consequent peak of the rule "if |s| is VS..VL"


def mass_matrix(q):
    """Inertia matrix of appendix A1 (m11 parenthesis fixed per Appendix B)."""
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    c12, s12 = np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
    m11 = (0.25 * m1 * a1**2 + m2 * a1**2 + m2 * a1 * a2 * (c1 * c12) + m2 * a1**2 + m2 * a1 * a2 * s1 * s12
           + 0.25 * m2 * a2**2 + I2 + m3 * a1**2 + 2 * m3 * a1 * a2 * (c1 * c12 + s1 * s12) + I3
           + m4 * (a1**2 + a2**2 + 2 * a1 * a2 * (c1 * c12 + s1 * s12)) + I4)
    m12 = (0.25 * m2 * a2**2 + 0.5 * m2 * a1 * a2 * (c1 * c12 + s1 * s12) + I2
           + m3 * (a2**2 + a1 * a2 * (c1 * c12 - s1 * s12)) + I3
           + m4 * (a2**2 + a1 * a2 * (c1 * c12 - s1 * s12)) + I4)
    m22 = 0.25 * m2 * a2**2 + I2 + m3 * a2**2 + m4 * a2**2 + I4
    m33 = 0.25 * m3 + m4
    return np.array([
        [m11, m12, 0.0, I4],
        [m12, m22, 0.0, I4],
        [0.0, 0.0, m33, 0.0],
        [I4, I4, 0.0, I4],
    ])


def n_vector(q, qd, gravity=True):
    """``N = B (qd qd) + C qd^2 + G`` of appendix A1; ``gravity=False`` as in the controllers."""
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    c12, s12 = np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
    b112 = (m2 * a1 * a2 * (s1 * c12 - c1 * s12) + 2 * m3 * a1 * a2 * (s1 * c12 - s12 * c1)
            + 2 * m4 * a1 * a2 * (c12 * s1 - c1 * s12))
    b122 = (0.5 * m2 * a1 * a2 * (s1 * c12 - c1 * s12) - m3 * a1 * a2 * (s1 * c12 - c1 * s12)
            - m4 * a1 * a2 * (s1 * c12 - c1 * s12))
    b211 = -2 * m3 * a1 * a2 * s1 * c12 - 2 * m4 * a1 * a2 * s1 * c12 - m2 * a1 * a2 * (s1 * c12 - c1 * s12)
    g3 = 5 * (m3 + 2 * m4) if gravity else 0.0
    return np.array([b112 * qd[0] * qd[1] + b122 * qd[1] ** 2, b211 * qd[0] ** 2, g3, 0.0])


def plant_rhs(x, tau):
    """``x dot = (qd, M^-1 (tau - N))`` for ``x = (q, qd)``."""
    q, qd = x[:4], x[4:]
    qdd = np.linalg.solve(mass_matrix(q), tau - n_vector(q, qd))
    return np.concatenate([qd, qdd])


def fuzzy_gain(abs_s):
    """``k_fuz = clip(N_f k_f(|s|), K1, K2)``, ``k_f`` the weighted average of eq. 4.10, per joint.

    The memberships are scaled by the largest one before the sums (it cancels in the ratio), so
    that they cannot all underflow to 0 for a large |s|.
    """
    z = 0.5 * ((abs_s[:, None] - MF_CENTERS) / MF_SIGMAS) ** 2  # (4, 5)
    w = np.exp(z.min(axis=1, keepdims=True) - z)
    k_f = (w @ RULE_PEAKS) / w.sum(axis=1)
    return np.clip(N_F * k_f, K1, K2)


def fsmc(q, qd, q_d, qd_d, qdd_d, ie):
    """FSMC torque (eq. 4.13); returns ``(u, s)``. ``ie`` is the integral of e so far."""
    e, ed = q_d - q, qd_d - qd
    s = ed + LAM * e + (LAM / 2) ** 2 * ie
    abs_s = np.abs(s)
    with np.errstate(divide="ignore"):
        smooth = np.exp(-ALPHA / abs_s)  # exp(-alpha/|s|); exp(-inf) = 0 at s = 0
    reach = Q_GAIN * smooth * np.sign(s) + fuzzy_gain(abs_s) * s
    v = qdd_d + LAM * ed + (LAM / 2) ** 2 * e + reach
    u = mass_matrix(q) @ v + n_vector(q, qd, gravity=False)
    return u, s


def simulate_fsmc(q_d, qd_d, qdd_d, dt, q0=None, qd0=None):
    """The closed loop over ``n = len(q_d)`` samples ``t_k = k dt``.

    ``q_d, qd_d, qdd_d`` (n, 4): the reference at the samples; ``q0, qd0``: the initial state
    (default: on the reference). At each sample the controller runs on the current state, the
    torque is held, and the plant takes one RK4 step.
    Returns ``(q, u)``, each (n, 4): the state and the torque at the samples.
    """
    n = q_d.shape[0]
    x = np.concatenate([q_d[0] if q0 is None else q0, qd_d[0] if qd0 is None else qd0])
    ie = np.zeros(4)
    e_prev = None
    q_log, u_log = np.empty((n, 4)), np.empty((n, 4))
    for k in range(n):
        e = q_d[k] - x[:4]
        if e_prev is not None:
            ie = ie + 0.5 * dt * (e + e_prev)  # trapezoidal integral of e
        e_prev = e
        u, _ = fsmc(x[:4], x[4:], q_d[k], qd_d[k], qdd_d[k], ie)
        q_log[k], u_log[k] = x[:4], u
        if k == n - 1:
            break
        k1 = plant_rhs(x, u)
        k2 = plant_rhs(x + 0.5 * dt * k1, u)
        k3 = plant_rhs(x + 0.5 * dt * k2, u)
        k4 = plant_rhs(x + dt * k3, u)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return q_log, u_log
