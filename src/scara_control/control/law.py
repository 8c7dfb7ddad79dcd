"""The built-in control laws, one compiled function each, with its equation as its docstring.

Per joint, with ``e = q_d - q``, ``ed = qd_d - qd``, ``I = int e dt`` (controller state), every
model-based law commands an acceleration ``a``, and the torque is assembled with the controller's
own model (hats) by :func:`scara_control.model._kernels.model_torque`::

    u = M^(q) a + C^(q, qd) qd + G^(q)         (each of C^ qd, G^ optional: coriolis, gravity)

=================  ==========================================================  =================
controller         ``a`` per joint                                             thesis
=================  ==========================================================  =================
SMC                ``qdd_d + v + Q sgn(s) + K s``                               eq. 4.5
SMC-exp            ``qdd_d + v + Q exp(-alpha/|s|) sgn(s) + K s``               eqs. 4.6-4.7
FSMC               ``qdd_d + v + Q exp(-alpha/|s|) sgn(s) + k_fuz(|s|) s``      eq. 4.13
BL-SMC             ``qdd_d + v + Q sat(s/phi) + K s`` (or ``tanh``)             (baseline)
STA-SMC            ``qdd_d + v + k1 |s|^(1/2) sgn(s) + z + K s``                (baseline)
CT                 ``qdd_d + Kd ed + Kp e``                                     (baseline)
PID                (no model: ``u = Kp e + Ki I + Kd ed [+ G^]``)               (baseline)
=================  ==========================================================  =================

with the PID sliding surface ``s = ed + lam e + (lam/2)^2 I`` (eq. 4.2) and its known rate
``v = lam ed + (lam/2)^2 e`` (:mod:`.surfaces`). The sliding laws are :func:`sliding_mode` with
the reaching term ``r(s)`` of :mod:`.reaching` (``r`` chosen by the law's code), and for FSMC
``k_fuz = clamp(N k_f(|s|), K1, K2)`` from :func:`.fuzzy.k_fuz` (eqs. 4.10-4.11). These functions are
what the compiled controller step (:mod:`._kernels`) evaluates for every path: the single run,
the batch and :meth:`~scara_control.control.controllers.CompiledController.step`.
"""

from __future__ import annotations

from scara_control._jit import njit

__all__ = ["pid", "computed_torque", "sliding_mode"]


@njit(forceinline=True)
def pid(kp, ki, kd, e, ie, ed):
    """``u = Kp e + Ki I + Kd ed`` (independent-joint PID; ``G^(q)`` is added when compensating)."""
    return kp * e + ki * ie + kd * ed


@njit(forceinline=True)
def computed_torque(qdd_d, kp, kd, e, ed):
    """``a = qdd_d + Kd ed + Kp e`` (computed torque: on an exact model ``edd + Kd ed + Kp e = 0``)."""
    return qdd_d + kd * ed + kp * e


@njit(forceinline=True)
def sliding_mode(qdd_d, v, r):
    """``a = qdd_d + v + r(s)``: with ``s dot = (qdd_d - qdd) + v`` this gives ``s dot = -r(s)``
    on the controller's model (eqs. 4.3-4.5; ``r`` the reaching term of the law, e.g. FSMC's
    ``Q exp(-alpha/|s|) sgn(s) + k_fuz s``, eq. 4.13)."""
    return qdd_d + v + r
