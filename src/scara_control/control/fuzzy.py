"""Fuzzy tuning of the proportional reaching gain of the FSMC (thesis section 4.1, eqs. 4.8-4.12).

This module holds

* the compiled scalar kernels of the one-input/one-output fuzzy system ``|s_i| -> k_f``:
  :func:`fuzzy_gain_wavg` (weighted average, eq. 4.10) and :func:`fuzzy_gain_centroid`
  (Mamdani min/max inference with centroid defuzzification, eq. 3.32), plus
  :func:`packed_normalized_gain` / :func:`packed_gain`, which dispatch on the defuzzifier and add
  the normalisation ``k_fuz = N k_f`` (eq. 4.11) and the clamp to ``[K1, K2]``;
* :class:`FuzzyGainScheduler`, the immutable, self-validating rule base (membership functions,
  Table 4.1, N, K1, K2, defuzzifier) with vectorised evaluation and its packed form
  (:class:`PackedFuzzy`) for the compiled controller loop;
* :func:`plot_membership_functions`, the equivalents of the thesis's Figs. 4.2-4.6.

Conventions: the five linguistic sets are indexed ``0..4 = VS, S, M, L, VL`` (:data:`LABELS`), on
the input |s_i| and on the output alike. Rule ``r`` has antecedent set ``r`` ("if |s| is
LABELS[r]") and consequent set ``rules[r]``; Table 4.1 is ``rules = (4, 3, 2, 1, 0)``. Arrays
"in rule order" are therefore in antecedent order VS..VL. Equations and defaults: docs/fuzzy.md.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from scara_control import _fastmath as fm
from scara_control._jit import njit
from scara_control._validation import as_joint_array, check_vector, shown

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "CENTROID",
    "DEFUZZIFIERS",
    "LABELS",
    "N_JOINTS",
    "N_SETS",
    "WEIGHTED_AVERAGE",
    "FuzzyGainScheduler",
    "PackedFuzzy",
    "clamp_gain",
    "fuzzy_gain_centroid",
    "fuzzy_gain_wavg",
    "gaussian_mf",
    "k_fuz",
    "packed_gain",
    "packed_normalized_gain",
    "plot_membership_functions",
    "recurrence_row",
    "wavg_general",
    "wavg_uniform",
]

LABELS = ("VS", "S", "M", "L", "VL")
"""Names of the five fuzzy sets, index 0..4, for the input |s| and the output k alike."""

N_SETS = 5
N_JOINTS = 4

WEIGHTED_AVERAGE = 0
"""``PackedFuzzy.mode`` of the weighted-average defuzzifier (eq. 4.10)."""
CENTROID = 1
"""``PackedFuzzy.mode`` of the Mamdani min/max centroid defuzzifier (eq. 3.32)."""

DEFUZZIFIERS = {"weighted-average": WEIGHTED_AVERAGE, "centroid": CENTROID}

_TABLE_4_1 = (4, 3, 2, 1, 0)  # VS->VL, S->L, M->M, L->S, VL->VS


# ---------------------------------------------------------------------------------------- kernels
@njit(forceinline=True)
def gaussian_mf(x, c, sigma):
    """Gaussian membership ``exp(-0.5 ((x - c) / sigma)^2)`` (eq. 3.21 / 4.12), a float in [0, 1]."""
    z = (x - c) / sigma
    return fm.exp(-0.5 * z * z)


@njit(forceinline=True)
def fuzzy_gain_wavg(x, centers, sigmas, peaks_by_rule):
    """Weighted-average output ``k_f`` of the fuzzy system for one input ``x = |s|`` (eq. 4.10).

    ``k_f = sum_r k^r mu_r(x) / sum_r mu_r(x)``: rule ``r`` fires with the membership of its
    antecedent, ``mu_r(x) = exp(-0.5 ((x - c_r) / delta_r)^2)``, and contributes the peak ``k^r`` of
    its consequent.

    Parameters
    ----------
    x : float
        Crisp input, finite (|s_i| of one joint).
    centers, sigmas : ndarray, shape (5,)
        Centres ``c_r`` and widths ``delta_r > 0`` of the input sets, in rule order (VS..VL).
    peaks_by_rule : ndarray, shape (5,)
        Peak ``k^r`` of each rule's consequent set (normalised output universe).

    Returns
    -------
    float
        ``k_f``, a convex combination of ``peaks_by_rule``.

    Notes
    -----
    Numerator and denominator are both divided by the largest membership before the sums
    (``mu_r / max_m mu_m = exp(e_min - e_r)`` with ``e_r = 0.5 z_r^2``), which leaves eq. 4.10
    unchanged but means the memberships can never all underflow to 0: the largest scaled weight is
    exactly 1, so there is no 0/0 and no NaN for any finite ``x``. Far beyond every centre the
    result therefore tends continuously to the exact limit of eq. 4.10: the consequent peak of the
    rule whose set is widest, and among equally wide sets (the default rule base) the one whose
    centre is nearest, e.g. VL -> VS output for ``x -> +inf``. No allocation. The compiled
    controller calls :func:`wavg_general` with the reciprocal widths precomputed (the same
    numbers), or :func:`wavg_uniform` for equally spaced sets of equal width.
    """
    inv = (1.0 / sigmas[0], 1.0 / sigmas[1], 1.0 / sigmas[2], 1.0 / sigmas[3], 1.0 / sigmas[4])
    return wavg_general(x, centers, inv, peaks_by_rule)


@njit(forceinline=True)
def wavg_general(x, centers, inv_sigmas, peaks_by_rule):
    """:func:`fuzzy_gain_wavg` with the reciprocal widths ``1 / delta_r`` given (5 exp, 1 division)."""
    # Exponents e_r = 0.5 z_r^2, computed once (5 rules: unrolled into a tuple, no allocation).
    e0 = 0.5 * ((x - centers[0]) * inv_sigmas[0]) ** 2
    e1 = 0.5 * ((x - centers[1]) * inv_sigmas[1]) ** 2
    e2 = 0.5 * ((x - centers[2]) * inv_sigmas[2]) ** 2
    e3 = 0.5 * ((x - centers[3]) * inv_sigmas[3]) ** 2
    e4 = 0.5 * ((x - centers[4]) * inv_sigmas[4]) ** 2
    e_min = min(e0, e1, e2, e3, e4)
    w0 = fm.exp(e_min - e0)
    w1 = fm.exp(e_min - e1)
    w2 = fm.exp(e_min - e2)
    w3 = fm.exp(e_min - e3)
    w4 = fm.exp(e_min - e4)
    num = w0 * peaks_by_rule[0] + w1 * peaks_by_rule[1] + w2 * peaks_by_rule[2] + w3 * peaks_by_rule[3] \
        + w4 * peaks_by_rule[4]
    den = w0 + w1 + w2 + w3 + w4
    return num / den


N_RECURRENCE = 8
"""Length of a joint's row of :attr:`PackedFuzzy.recurrence`: ``c0, 1/h, d, 1/delta, g1..g4``."""


RECURRENCE_MAX_D = 8.0
"""Largest spacing-to-width ratio ``d = h / delta`` of the one-exp path: with ``d <= 8`` every
``E^m`` and ``g_m`` of :func:`wavg_uniform` is a normal number (``g_4 = exp(-8 d^2) >= e^-512``,
``E^4 <= exp(2 d^2)``), so their products cannot become ``inf * 0``."""


def recurrence_row(centers: np.ndarray, sigmas: np.ndarray) -> np.ndarray | None:
    """The constants of :func:`wavg_uniform` for one joint, or None if its sets are not equally
    spaced (to 4 ulp of the spacing) with equal widths and ``d = h / delta <= RECURRENCE_MAX_D``:
    ``c0``, ``1/h``, ``d``, ``1/delta`` and ``g_m = exp(-m^2 d^2 / 2)`` for ``m = 1..4``."""
    h = (centers[-1] - centers[0]) / (N_SETS - 1)
    if not (np.all(np.abs(np.diff(centers) - h) <= 4 * np.spacing(h)) and np.all(sigmas == sigmas[0])):
        return None
    d = h / sigmas[0]
    if d > RECURRENCE_MAX_D:
        return None
    g = [math.exp(-0.5 * (m * d) ** 2) for m in range(1, N_SETS)]
    return np.array([centers[0], 1.0 / h, d, 1.0 / sigmas[0], *g])


@njit(forceinline=True)
def _power(b, m):
    """``b^m`` for ``m`` in 1..4 (a float) by multiplications, without a branch."""
    b2 = b * b
    return b if m == 1.0 else (b2 if m == 2.0 else (b2 * b if m == 3.0 else b2 * b2))


@njit(forceinline=True)
def _rule_weight(m, E, Einv, g1, g2, g3, g4):
    """``w = E^m g_|m|`` for the rule ``m`` places above the nearest one (1 for ``m = 0``)."""
    am = abs(m)
    gm = g1 if am == 1.0 else (g2 if am == 2.0 else (g3 if am == 3.0 else g4))
    pw = _power(E, am) if m > 0.0 else _power(Einv, am)
    return 1.0 if m == 0.0 else pw * gm


@njit(forceinline=True)
def wavg_uniform(x, rec, peaks_by_rule):
    """Eq. 4.10 for equally spaced sets ``c_r = c0 + r h`` of equal width ``delta``: one exp.

    With ``z_r = (x - c_r) / delta = z* - m d`` (``d = h / delta``, ``m = r - r*``, ``r*`` the
    nearest centre, the largest membership), the scaled weights of :func:`fuzzy_gain_wavg` are
    ``exp(e_{r*} - e_r) = exp(m d z* - m^2 d^2 / 2) = E^m g_|m|``, ``E = exp(d z*)``,
    ``g_m = exp(-m^2 d^2 / 2)`` (constants, ``rec`` = :func:`recurrence_row`). Equal to the
    general path to a few ulp of each weight; the nearest weight is exactly 1 in both.
    """
    c0, inv_h, d, inv_sigma, g1, g2, g3, g4 = rec[0], rec[1], rec[2], rec[3], rec[4], rec[5], rec[6], rec[7]
    rs = min(max(np.floor((x - c0) * inv_h + 0.5), 0.0), 4.0)
    zs = (x - c0) * inv_sigma - rs * d
    E = fm.exp(d * zs)
    Einv = 1.0 / E
    w0 = _rule_weight(0.0 - rs, E, Einv, g1, g2, g3, g4)
    w1 = _rule_weight(1.0 - rs, E, Einv, g1, g2, g3, g4)
    w2 = _rule_weight(2.0 - rs, E, Einv, g1, g2, g3, g4)
    w3 = _rule_weight(3.0 - rs, E, Einv, g1, g2, g3, g4)
    w4 = _rule_weight(4.0 - rs, E, Einv, g1, g2, g3, g4)
    num = w0 * peaks_by_rule[0] + w1 * peaks_by_rule[1] + w2 * peaks_by_rule[2] + w3 * peaks_by_rule[3] \
        + w4 * peaks_by_rule[4]
    den = w0 + w1 + w2 + w3 + w4
    return num / den


@njit(forceinline=True)
def _grid_column(out_mf_by_rule, j):
    """The 5 consequent memberships at grid point ``j``, a tuple."""
    m = out_mf_by_rule
    return m[0, j], m[1, j], m[2, j], m[3, j], m[4, j]


@njit(forceinline=True)
def _aggregate(cuts, m):
    """The Mamdani aggregate ``max_r min(w_r, m_r)`` (>= 0) at a point where the consequents are ``m``."""
    v = max(0.0, min(cuts[0], m[0]))
    v = max(v, min(cuts[1], m[1]))
    v = max(v, min(cuts[2], m[2]))
    v = max(v, min(cuts[3], m[3]))
    return max(v, min(cuts[4], m[4]))


@njit(forceinline=True)
def _crosses(cuts, m0, m1):
    """Whether any consequent crosses its clip level strictly inside a grid interval (memberships
    ``m0`` and ``m1`` at its ends); no branch."""
    return (((m0[0] - cuts[0]) * (m1[0] - cuts[0]) < 0.0) | ((m0[1] - cuts[1]) * (m1[1] - cuts[1]) < 0.0)
            | ((m0[2] - cuts[2]) * (m1[2] - cuts[2]) < 0.0) | ((m0[3] - cuts[3]) * (m1[3] - cuts[3]) < 0.0)
            | ((m0[4] - cuts[4]) * (m1[4] - cuts[4]) < 0.0))


@njit(forceinline=True)
def _trapezoid(pa, pb, ya, yb, moment, area):
    """``moment, area`` plus ``int_pa^pb y f(y) dy`` and ``int_pa^pb f(y) dy`` for ``f`` linear
    from ``ya`` to ``yb``."""
    h = pb - pa
    if h > 0.0:
        a = 0.5 * h * (ya + yb)
        moment += pa * a + h * h * (ya / 6.0 + yb / 3.0)
        area += a
    return moment, area


@njit
def _split_interval(cuts, x0, x1, ya, out_mf_by_rule, j, moment, area):
    """The centroid sums over grid interval ``[x0, x1]`` (``j - 1 .. j``) in which a consequent
    crosses its clip level: split at every crossing point, the aggregate evaluated at each point
    and taken as linear between them (see :func:`fuzzy_gain_centroid`). Returns the updated
    ``moment, area`` and the aggregate at ``x1``."""
    pa = x0
    while True:
        # Next clip-crossing point in (pa, x1), or the grid point x1.
        pb = x1
        for r in range(N_SETS):
            c = cuts[r]
            m0 = out_mf_by_rule[r, j - 1]
            m1 = out_mf_by_rule[r, j]
            if (m0 - c) * (m1 - c) < 0.0:
                p = x0 + (c - m0) * (x1 - x0) / (m1 - m0)
                if pa < p < pb:
                    pb = p
        yb = 0.0
        if pb == x1:
            yb = _aggregate(cuts, _grid_column(out_mf_by_rule, j))
        else:
            for r in range(N_SETS):
                m0 = out_mf_by_rule[r, j - 1]
                m1 = out_mf_by_rule[r, j]
                v = min(cuts[r], m0 + (m1 - m0) / (x1 - x0) * (pb - x0))
                if v > yb:
                    yb = v
        moment, area = _trapezoid(pa, pb, ya, yb, moment, area)
        pa = pb
        ya = yb
        if pb == x1:
            return moment, area, ya


@njit
def fuzzy_gain_centroid(x, centers, sigmas, out_grid, out_mf_by_rule):
    """Mamdani min/max centroid output ``k_f`` for one input ``x = |s|`` (eq. 3.32).

    Each rule ``r`` fires with ``w_r = mu_r(x)`` (input Gaussian, as in :func:`fuzzy_gain_wavg`),
    clips its consequent set at ``w_r`` (implication = min), the clipped sets are aggregated by max,
    and the crisp output is the centroid ``int y A(y) dy / int A(y) dy`` of the aggregate ``A``
    over the discretised output universe.

    Parameters
    ----------
    x : float
        Crisp input, finite (|s_i| of one joint).
    centers, sigmas : ndarray, shape (5,)
        Centres and widths of the input sets, in rule order (VS..VL); exactly 5 rules.
    out_grid : ndarray, shape (G,)
        Increasing points of the output universe, G >= 2.
    out_mf_by_rule : ndarray, shape (5, G)
        Membership of each rule's consequent set at ``out_grid`` (precomputed, so the kernel
        evaluates only 5 exponentials per call).

    Returns
    -------
    float
        ``k_f`` in ``[out_grid[0], out_grid[-1]]``.

    Notes
    -----
    *Input saturation.* ``x`` is first clamped to ``[centers[0], centers[-1]]``: the outer sets
    VS and VL act as shoulders. Without it, Mamdani clipping misbehaves beyond the last centre:
    as every firing strength tends to 0 the clipped sets flatten into a plateau over the whole
    universe and the centroid climbs back to the middle of the universe (about 0.4 at
    ``|s| = 1.8 s_max`` for the default rule base), contradicting Table 4.1 (large |s| -> small K).
    scikit-fuzzy behaves the same way for an antecedent universe ending at the last centre (its
    ``interp_membership`` clamps at the universe ends).

    *Quadrature* (the same as scikit-fuzzy's ``control`` centroid, so the two agree to rounding on
    a common grid): each consequent membership is linear between grid points; in every grid
    interval the points where a consequent crosses its clip level are inserted, the aggregate is
    evaluated at the grid and inserted points and taken as linear between them, and the centroid
    of that piecewise-linear function is integrated exactly (trapezoids). An interval in which no
    consequent crosses its level (all but a few: a Gaussian crosses a level at most twice) is one
    trapezoid, found by a branch-free test; only the others take the split walk
    (:func:`_split_interval`). The sums are the same, in the same order, as walking every interval
    (2.6x faster, measured; the result is the same to the bit).

    *Underflow guard.* If the aggregate has zero area (every firing strength underflowed to 0,
    possible only for a rule base whose neighbouring sets barely overlap), the result is the peak
    (grid point of maximal membership) of the consequent of the rule with the smallest
    ``|x - c_r| / delta_r``, i.e. the nearest centre for equal widths (first such rule on a tie).
    No allocation.
    """
    # Saturate the input at the outer centres (see Notes).
    xs = x
    if xs < centers[0]:
        xs = centers[0]
    elif xs > centers[N_SETS - 1]:
        xs = centers[N_SETS - 1]
    # Firing strengths: a tuple, so that no array is allocated.
    cuts = (
        gaussian_mf(xs, centers[0], sigmas[0]),
        gaussian_mf(xs, centers[1], sigmas[1]),
        gaussian_mf(xs, centers[2], sigmas[2]),
        gaussian_mf(xs, centers[3], sigmas[3]),
        gaussian_mf(xs, centers[4], sigmas[4]),
    )
    n_grid = out_grid.shape[0]
    m0 = _grid_column(out_mf_by_rule, 0)
    ya = _aggregate(cuts, m0)  # the aggregate at the first grid point
    moment = 0.0
    area = 0.0
    x0 = out_grid[0]
    for j in range(1, n_grid):
        x1 = out_grid[j]
        m1 = _grid_column(out_mf_by_rule, j)
        if _crosses(cuts, m0, m1):
            moment, area, ya = _split_interval(cuts, x0, x1, ya, out_mf_by_rule, j, moment, area)
        else:  # no clip crossing: one trapezoid, the same sums as the split walk (bit for bit)
            yb = _aggregate(cuts, m1)
            moment, area = _trapezoid(x0, x1, ya, yb, moment, area)
            ya = yb
        x0 = x1
        m0 = m1
    if area > 0.0:
        return moment / area
    # Underflow guard: consequent peak of the rule nearest in units of its width.
    best = 0
    best_z = math.inf
    for r in range(N_SETS):
        z = abs(xs - centers[r]) / sigmas[r]
        if z < best_z:
            best_z = z
            best = r
    j_peak = 0
    for j in range(1, n_grid):
        if out_mf_by_rule[best, j] > out_mf_by_rule[best, j_peak]:
            j_peak = j
    return out_grid[j_peak]


class PackedFuzzy(NamedTuple):
    """The rule base as contiguous float64 arrays, for compiled code.

    Pass it whole to the compiled kernels :func:`packed_gain` / :func:`packed_normalized_gain`
    (numba accepts this named tuple as one argument), or unpack the fields.

    Attributes
    ----------
    centers, sigmas : ndarray, shape (4, 5)
        Input set centres and widths per joint, rule (= antecedent) order VS..VL.
    inv_sigmas : ndarray, shape (4, 5)
        ``1 / sigmas`` (the kernels multiply instead of dividing).
    peaks_by_rule : ndarray, shape (5,)
        ``output_centers[rules[r]]``: the consequent peak of rule ``r`` (weighted average).
    out_grid : ndarray, shape (G,)
        Output universe, ``linspace(output_centers[0], output_centers[-1], grid_points)``.
    out_mf_by_rule : ndarray, shape (5, G)
        Consequent membership of rule ``r`` on ``out_grid`` (centroid).
    recurrence : ndarray, shape (4, N_RECURRENCE)
        Constants of :func:`wavg_uniform` per joint (zeros unless ``uniform``).
    N, K1, K2 : ndarray, shape (4,)
        Normalisation (eq. 4.11) and clamp bounds of ``k_fuz`` per joint.
    mode : int
        :data:`WEIGHTED_AVERAGE` (0) or :data:`CENTROID` (1).
    uniform : int
        1 if every joint's input sets are equally spaced with equal widths (the weighted average
        then takes the one-exp path :func:`wavg_uniform`), else 0.
    """

    centers: np.ndarray
    sigmas: np.ndarray
    inv_sigmas: np.ndarray
    peaks_by_rule: np.ndarray
    out_grid: np.ndarray
    out_mf_by_rule: np.ndarray
    recurrence: np.ndarray
    N: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    mode: int
    uniform: int


@njit
def packed_normalized_gain(p, j, x):
    """``k_f`` (before N and the clamp) of joint ``j`` for input ``x = |s_j|``, from a :class:`PackedFuzzy`."""
    if p.mode == CENTROID:
        return fuzzy_gain_centroid(x, p.centers[j], p.sigmas[j], p.out_grid, p.out_mf_by_rule)
    if p.uniform != 0:
        return wavg_uniform(x, p.recurrence[j], p.peaks_by_rule)
    return wavg_general(x, p.centers[j], p.inv_sigmas[j], p.peaks_by_rule)


@njit(forceinline=True)
def clamp_gain(k, lo, hi):
    """``k`` clamped to ``[lo, hi]``; a NaN ``k`` propagates (it is not clamped away)."""
    if k < lo:
        return lo
    if k > hi:
        return hi
    return k


@njit(forceinline=True)
def k_fuz(kf, N, K1, K2):
    """``k_fuz = clamp(N k_f, K1, K2)`` (eq. 4.11 and ``k_fuz in [K1, K2]``): the one place the
    normalisation and the clamp are applied (compiled controller, batch, :meth:`FuzzyGainScheduler.gain`
    and :meth:`~scara_control.control.controllers.CompiledController.reaching_rate`)."""
    return clamp_gain(N * kf, K1, K2)


@njit
def packed_gain(p, j, x):
    """``k_fuz = N_j k_f`` (eq. 4.11) clamped to ``[K1_j, K2_j]`` for joint ``j``, ``x = |s_j|``;
    ``p`` is a :class:`PackedFuzzy`. No allocation."""
    return k_fuz(packed_normalized_gain(p, j, x), p.N[j], p.K1[j], p.K2[j])


@njit
def _gain_batch(p, abs_s, normalized, out):
    for i in range(abs_s.shape[0]):
        for j in range(abs_s.shape[1]):
            kf = packed_normalized_gain(p, j, abs_s[i, j])
            out[i, j] = kf if normalized else k_fuz(kf, p.N[j], p.K1[j], p.K2[j])


@njit
def _memberships_batch(x, centers, sigmas, out):
    for i in range(x.shape[0]):
        for r in range(centers.shape[0]):
            out[i, r] = gaussian_mf(x[i], centers[r], sigmas[r])


# ------------------------------------------------------------------------------------ rule base
@dataclass(frozen=True, kw_only=True, eq=False)
class FuzzyGainScheduler:
    """Immutable rule base of the fuzzy gain ``k_fuz(|s_i|)`` of the FSMC (thesis section 4.1).

    Per joint ``i``, for ``x = |s_i|`` (units of s_i: rad/s for joints 1, 2, 4, m/s for joint 3):

    * input sets VS..VL, ``mu_i^l(x) = exp(-0.5 ((x - c_i^l) / delta_i^l)^2)`` (eq. 4.12);
    * rules (Table 4.1) ``if |s| is LABELS[r] then K is LABELS[rules[r]]``;
    * ``k_f`` by weighted average of the consequent peaks (eq. 4.10) or by Mamdani min/max
      centroid (eq. 3.32) -- see :func:`fuzzy_gain_wavg`, :func:`fuzzy_gain_centroid`;
    * ``k_fuz = clamp(N_i k_f, K1_i, K2_i)`` (eq. 4.11 and ``k_fuz in [K1, K2]``, 0 < K1 < K2).

    All fields are keyword-only; array fields are stored as read-only float64 arrays.

    Parameters
    ----------
    centers : array_like, shape (4, 5)
        Input set centres per joint (rows) for VS, S, M, L, VL (columns), strictly increasing.
    sigmas : array_like, shape (4, 5)
        Input set widths ``delta > 0``, same layout.
    output_centers : array_like, shape (5,)
        Peaks ``k^l`` of the output sets VS..VL on the normalised output universe, strictly
        increasing. The output universe (centroid grid) spans ``output_centers[0]..[-1]``.
    output_sigmas : array_like, shape (5,)
        Widths of the output Gaussians, > 0 (used by the centroid method and the plots only).
    N : float or array_like, shape (4,)
        Normalisation ``k_fuz = N k_f`` per joint, > 0 (a scalar is broadcast).
    K1, K2 : float or array_like, shape (4,)
        Clamp bounds of ``k_fuz``, ``0 < K1 < K2`` element-wise.
    rules : sequence of 5 int, default (4, 3, 2, 1, 0)
        ``rules[a]`` is the index (0..4 = VS..VL) of the output set that the rule with antecedent
        set ``a`` concludes. The default is Table 4.1: VS->VL, S->L, M->M, L->S, VL->VS.
    defuzzifier : {"weighted-average", "centroid"}, default "weighted-average"
        Eq. 4.10 (the thesis's FSMC) or Mamdani min/max with centroid (eq. 3.32).
    grid_points : int, default 201
        Points of the output universe grid for the centroid, >= 51.

    Raises
    ------
    ValueError
        On a wrong shape, a non-finite value, non-increasing centres, a non-positive width,
        N or K1, ``K2 <= K1``, a rule index outside 0..4, an unknown defuzzifier or too few grid
        points; the message names the field (and index).
    """

    centers: np.ndarray
    sigmas: np.ndarray
    output_centers: np.ndarray
    output_sigmas: np.ndarray
    N: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    rules: tuple[int, int, int, int, int] = _TABLE_4_1
    defuzzifier: str = "weighted-average"
    grid_points: int = 201
    _packed: PackedFuzzy = field(init=False, repr=False)

    def __post_init__(self) -> None:
        centers = _matrix("centers", self.centers, (N_JOINTS, N_SETS))
        sigmas = _matrix("sigmas", self.sigmas, (N_JOINTS, N_SETS), positive=True)
        for i in range(N_JOINTS):
            if not np.all(np.diff(centers[i]) > 0.0):
                raise ValueError(
                    f"centers[{i}] must be increasing (VS < S < M < L < VL), got {centers[i].tolist()}"
                )
        out_c = _matrix("output_centers", self.output_centers, (N_SETS,))
        if not np.all(np.diff(out_c) > 0.0):
            raise ValueError(f"output_centers must be increasing (VS < S < M < L < VL), got {out_c.tolist()}")
        out_s = _matrix("output_sigmas", self.output_sigmas, (N_SETS,), positive=True)
        N = _frozen(np.array(check_vector("N", self.N, N_JOINTS, positive=True)))
        K1 = _frozen(np.array(check_vector("K1", self.K1, N_JOINTS, positive=True)))
        K2 = _frozen(np.array(check_vector("K2", self.K2, N_JOINTS, positive=True)))
        for i in range(N_JOINTS):
            if not K2[i] > K1[i]:
                raise ValueError(f"K2[{i}] must be > K1[{i}] (0 < K1 < K2), got K1[{i}] = {K1[i]}, K2[{i}] = {K2[i]}")
        rules = _rules(self.rules)
        if not isinstance(self.defuzzifier, str) or self.defuzzifier not in DEFUZZIFIERS:
            raise ValueError(f"defuzzifier must be one of {sorted(DEFUZZIFIERS)}, got {self.defuzzifier!r}")
        grid_points = _grid_points(self.grid_points)

        for name, value in (
            ("centers", centers), ("sigmas", sigmas), ("output_centers", out_c), ("output_sigmas", out_s),
            ("N", N), ("K1", K1), ("K2", K2), ("rules", rules), ("grid_points", grid_points),
        ):
            object.__setattr__(self, name, value)

        idx = np.array(rules)
        out_grid = np.linspace(out_c[0], out_c[-1], grid_points)
        out_mf = np.empty((grid_points, N_SETS))  # (G, 5); packed transposed to (5, G)
        _memberships_batch(out_grid, out_c[idx], out_s[idx], out_mf)
        rows = [recurrence_row(centers[j], sigmas[j]) for j in range(N_JOINTS)]
        uniform = all(r is not None for r in rows)
        packed = PackedFuzzy(
            centers=centers,
            sigmas=sigmas,
            inv_sigmas=_frozen(1.0 / sigmas),
            peaks_by_rule=_frozen(out_c[idx]),
            out_grid=_frozen(out_grid),
            out_mf_by_rule=_frozen(np.ascontiguousarray(out_mf.T)),
            recurrence=_frozen(np.array(rows) if uniform else np.zeros((N_JOINTS, N_RECURRENCE))),
            N=N,
            K1=K1,
            K2=K2,
            mode=DEFUZZIFIERS[self.defuzzifier],
            uniform=int(uniform),
        )
        object.__setattr__(self, "_packed", packed)

    # ------------------------------------------------------------------ preset
    @classmethod
    def thesis(
        cls,
        N: float | tuple[float, ...] = (120.0, 120.0, 80.0, 65.0),
        s_max: float | tuple[float, ...] = (1.0, 1.0, 0.5, 1.0),
        K1: float | tuple[float, ...] | None = None,
        K2: float | tuple[float, ...] | None = None,
        defuzzifier: str = "weighted-average",
    ) -> FuzzyGainScheduler:
        """The FSMC gain schedule of the thesis: Table 4.1, N of chapter 5, our membership functions.

        ``N = diag(120, 120, 80, 65)`` is the thesis's FSMC setting (chapter 5). The thesis shows
        the membership functions only as pictures (Figs. 4.2-4.6), so the numbers below are ours:

        * input, joint j: centres ``s_max_j * (0, 0.25, 0.5, 0.75, 1)`` and widths
          ``0.1 s_max_j``: five evenly spaced Gaussians covering ``[0, s_max_j]``, neighbours
          crossing at ``exp(-0.5 (0.125 / 0.1)^2) = 0.458``, so every |s| in the range has one or
          two clearly active sets and the schedule is smooth and monotone;
        * output: peaks ``(0, 0.25, 0.5, 0.75, 1)``, widths 0.1 on the normalised universe
          ``[0, 1]``: the VL output is 1, so ``k_fuz = N k_f`` tops out near ``N`` close to the
          sliding surface (|s| -> 0: ``k_f = 0.989`` with the weighted average) and falls towards
          0 for large |s|, as Table 4.1 asks;
        * ``K1 = 0.02 N`` (a strictly positive proportional rate, eq. 4.17 needs ``K1 > 0``; it
          binds only near and beyond ``s_max``) and ``K2 = N`` (never binding here since
          ``k_f <= 1``).

        Parameters
        ----------
        N : float or tuple of 4 floats
            Normalisation per joint, > 0.
        s_max : float or tuple of 4 floats
            Upper end of the |s_j| universe per joint (where VL peaks), > 0; rad/s for joints 1, 2,
            4 and m/s for joint 3.
        K1, K2 : float or tuple of 4 floats, optional
            Clamp bounds; defaults ``0.02 N`` and ``N``.
        defuzzifier : {"weighted-average", "centroid"}

        Returns
        -------
        FuzzyGainScheduler
        """
        n = np.array(check_vector("N", N, N_JOINTS, positive=True))
        smax = np.array(check_vector("s_max", s_max, N_JOINTS, positive=True))
        fractions = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
        return cls(
            centers=smax[:, None] * fractions,
            sigmas=np.repeat(0.1 * smax[:, None], N_SETS, axis=1),
            output_centers=fractions,
            output_sigmas=np.full(N_SETS, 0.1),
            N=n,
            K1=0.02 * n if K1 is None else K1,
            K2=n if K2 is None else K2,
            defuzzifier=defuzzifier,
        )

    # ------------------------------------------------------------------ evaluation
    def gain(self, abs_s: np.ndarray) -> np.ndarray:
        """``k_fuz = clamp(N k_f(|s|), K1, K2)`` per joint.

        Parameters
        ----------
        abs_s : array_like, shape (4,) or (n, 4)
            |s| per joint (non-negative, finite).

        Returns
        -------
        ndarray
            Same shape as ``abs_s``.
        """
        return self._evaluate(abs_s, normalized=False)

    def normalized_gain(self, abs_s: np.ndarray) -> np.ndarray:
        """``k_f(|s|)`` per joint, before the normalisation N and the clamp (same shapes as :meth:`gain`)."""
        return self._evaluate(abs_s, normalized=True)

    def memberships(self, joint: int, x: np.ndarray) -> np.ndarray:
        """Input memberships ``mu^l(x)`` of joint ``joint`` (0..3), shape ``(len(x), 5)``, columns VS..VL."""
        j = _joint(joint)
        xv = _vector("x", x)
        out = np.empty((xv.shape[0], N_SETS))
        _memberships_batch(xv, self.centers[j], self.sigmas[j], out)
        return out

    def output_memberships(self, y: np.ndarray) -> np.ndarray:
        """Output-set memberships ``mu^l(y)`` on the normalised universe, shape ``(len(y), 5)``, columns VS..VL."""
        yv = _vector("y", y)
        out = np.empty((yv.shape[0], N_SETS))
        _memberships_batch(yv, self.output_centers, self.output_sigmas, out)
        return out

    def packed(self) -> PackedFuzzy:
        """The contiguous read-only arrays the compiled controller loop takes; see :class:`PackedFuzzy`."""
        return self._packed

    def _evaluate(self, abs_s: np.ndarray, *, normalized: bool) -> np.ndarray:
        arr, single = as_joint_array("abs_s", abs_s, width=N_JOINTS)
        if arr.size and arr.min() < 0.0:
            raise ValueError(f"abs_s must be non-negative (pass |s|), got a minimum of {arr.min()}")
        out = np.empty_like(arr)
        _gain_batch(self._packed, arr, normalized, out)
        return out[0] if single else out

    # ------------------------------------------------------------------ value semantics
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FuzzyGainScheduler):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self) if f.init)

    def __hash__(self) -> int:
        parts = []
        for f in fields(self):
            if f.init:
                v = getattr(self, f.name)
                parts.append(v.tobytes() if isinstance(v, np.ndarray) else v)
        return hash(tuple(parts))


# ------------------------------------------------------------------------------------ validation
def _frozen(arr: np.ndarray) -> np.ndarray:
    out = np.ascontiguousarray(arr, dtype=np.float64).copy()
    out.setflags(write=False)
    return out


def _matrix(name: str, value: object, shape: tuple[int, ...], *, positive: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric with shape {shape}") from None
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}[{', '.join(map(str, bad[0]))}] must be finite, got {arr[tuple(bad[0])]}")
    if positive:
        bad = np.argwhere(arr <= 0.0)
        if bad.size:
            raise ValueError(f"{name}[{', '.join(map(str, bad[0]))}] must be positive, got {arr[tuple(bad[0])]}")
    return _frozen(arr)


_RULE_INDEX = "an integer 0..4 (index of the consequent VS..VL)"


def _rules(value: object) -> tuple[int, ...]:
    try:
        items = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"rules must be a sequence of {N_SETS} integers, got {shown(value)}") from None
    if len(items) != N_SETS:
        raise ValueError(f"rules must have {N_SETS} entries (one consequent per antecedent VS..VL), got {len(items)}")
    out = []
    for a, item in enumerate(items):
        try:
            if isinstance(item, bool | np.bool_):
                raise TypeError
            k = operator.index(item)
        except TypeError:
            raise ValueError(f"rules[{a}] must be {_RULE_INDEX}, got {item!r}") from None
        if not 0 <= k < N_SETS:
            raise ValueError(f"rules[{a}] must be {_RULE_INDEX}, got {k}")
        out.append(k)
    return tuple(out)


def _integer(value: object, lo: int, hi: float, message: str) -> int:
    """``value`` as an int in ``[lo, hi]`` (bools rejected), else ValueError ``message``."""
    try:
        if isinstance(value, bool | np.bool_):
            raise TypeError
        k = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"{message}, got {shown(value)}") from None
    if not lo <= k <= hi:
        raise ValueError(f"{message}, got {k}")
    return k


def _grid_points(value: object) -> int:
    return _integer(value, 51, math.inf, "grid_points must be an integer >= 51")


def _joint(joint: object) -> int:
    return _integer(joint, 0, N_JOINTS - 1, "joint must be an integer 0..3")


def _vector(name: str, value: object) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a scalar or 1-D, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


# ------------------------------------------------------------------------------------ plots
def plot_membership_functions(scheduler: FuzzyGainScheduler, *, gain_curves: bool = True,
                              combined: bool = False) -> list[Figure]:
    """Figures of the membership functions (thesis Figs. 4.2-4.6) and of the resulting gains.

    Parameters
    ----------
    scheduler : FuzzyGainScheduler
    gain_curves : bool, default True
        Also return one figure (2 x 2 axes, one per joint) of ``k_fuz(|s_i|)`` for both
        defuzzifiers, with the clamp bounds K1, K2.
    combined : bool, default False
        Draw the five membership-function plots as the panels of one figure (2 x 3 axes).

    Returns
    -------
    list of matplotlib.figure.Figure
        Four figures of the input sets VS..VL on |s_1|..|s_4| (Figs. 4.2-4.5), one of the output
        sets on the normalised k_f universe (Fig. 4.6) - or, with ``combined``, one figure of
        them all - then the gain-curve figure if asked. Axes carry units: |s_i| in rad/s
        (joints 1, 2, 4) or m/s (joint 3), k_fuz in 1/s, memberships and k_f dimensionless.
        Built with :class:`matplotlib.figure.Figure` (no pyplot); save with ``fig.savefig``.
    """
    from matplotlib.figure import Figure

    units = ("rad/s", "rad/s", "m/s", "rad/s")
    figures = []
    if combined:
        big = Figure(figsize=(10.0, 5.6), layout="constrained")
        panels = list(big.subplots(2, 3).ravel())
        panels[-1].set_visible(False)
    else:
        panels = []
    for j in range(N_JOINTS):
        c, sg = scheduler.centers[j], scheduler.sigmas[j]
        x = np.linspace(max(0.0, c[0] - 3.0 * sg[0]), c[-1] + 3.0 * sg[-1], 400)
        mu = scheduler.memberships(j, x)
        if combined:
            ax = panels[j]
        else:
            fig = Figure(figsize=(6.0, 3.5), layout="constrained")
            ax = fig.add_subplot()
            figures.append(fig)
        for r, label in enumerate(LABELS):
            ax.plot(x, mu[:, r], label=label)
        ax.set(xlabel=f"|s{j + 1}| [{units[j]}]", ylabel="membership [-]", ylim=(0.0, 1.05),
               title=f"|s{j + 1}| (cf. thesis Fig. 4.{j + 2})" if combined else
               f"Membership functions for |s{j + 1}| (cf. thesis Fig. 4.{j + 2})")
        if not combined or j == 0:
            ax.legend(loc="upper right", ncols=5 if not combined else 1, fontsize="small")

    y = np.linspace(scheduler.output_centers[0], scheduler.output_centers[-1], 400)
    if combined:
        ax = panels[4]
    else:
        fig = Figure(figsize=(6.0, 3.5), layout="constrained")
        ax = fig.add_subplot()
        figures.append(fig)
    mu = scheduler.output_memberships(y)
    for r, label in enumerate(LABELS):
        ax.plot(y, mu[:, r], label=label)
    ax.set(xlabel="k_f (normalised output) [-]", ylabel="membership [-]", ylim=(0.0, 1.05),
           title="output K_f (cf. thesis Fig. 4.6)" if combined else
           "Membership functions for the output K_f (cf. thesis Fig. 4.6)")
    if not combined:
        ax.legend(loc="upper right", ncols=5, fontsize="small")
    else:
        big.suptitle("Membership functions of the fuzzy gain (VS, S, M, L, VL)")
        figures.append(big)

    if gain_curves:
        import dataclasses

        fig = Figure(figsize=(10.0, 5.6) if combined else (9.0, 6.0), layout="constrained")
        axes = fig.subplots(2, 2).ravel()
        top = scheduler.centers[:, -1] * 1.5
        s = np.linspace(0.0, 1.0, 301)[:, None] * top[None, :]
        for name in DEFUZZIFIERS:
            k = dataclasses.replace(scheduler, defuzzifier=name).gain(s)
            for j, ax in enumerate(axes):
                ax.plot(s[:, j], k[:, j], label=name)
        for j, ax in enumerate(axes):
            ax.axhline(scheduler.K1[j], color="0.5", ls="--", lw=0.8, label="K1, K2")
            ax.axhline(scheduler.K2[j], color="0.5", ls="--", lw=0.8)
            ax.set(xlabel=f"|s{j + 1}| [{units[j]}]", ylabel=f"k_fuz,{j + 1} [1/s]", title=f"joint {j + 1}")
            ax.legend(fontsize="small")
        fig.suptitle("Fuzzy-tuned gain k_fuz = clamp(N k_f(|s|), K1, K2)")
        figures.append(fig)
    return figures
