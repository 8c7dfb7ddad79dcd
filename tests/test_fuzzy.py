"""Fuzzy gain scheduler (scara_control.control.fuzzy): hand-computed values, scikit-fuzzy as an
independent implementation, properties of the default rule base, validation, plots."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from scara_control.control.fuzzy import (
    CENTROID,
    LABELS,
    WEIGHTED_AVERAGE,
    FuzzyGainScheduler,
    fuzzy_gain_centroid,
    fuzzy_gain_wavg,
    packed_gain,
    packed_normalized_gain,
    plot_membership_functions,
    wavg_uniform,
)

DEFUZZIFIERS = ("weighted-average", "centroid")


@pytest.fixture(scope="module")
def wavg() -> FuzzyGainScheduler:
    return FuzzyGainScheduler.thesis()


@pytest.fixture(scope="module")
def cog() -> FuzzyGainScheduler:
    return FuzzyGainScheduler.thesis(defuzzifier="centroid")


@pytest.fixture(scope="module")
def odd() -> FuzzyGainScheduler:
    """A rule base with no symmetry: uneven centres and widths, a scrambled rule table."""
    return FuzzyGainScheduler(
        centers=[[0.0, 0.2, 0.45, 0.6, 1.1], [0.05, 0.3, 0.5, 0.9, 1.3],
                 [0.0, 0.07, 0.2, 0.31, 0.5], [0.1, 0.15, 0.4, 0.8, 0.95]],
        sigmas=[[0.08, 0.12, 0.1, 0.2, 0.15], [0.1, 0.1, 0.3, 0.1, 0.2],
                [0.03, 0.05, 0.04, 0.06, 0.05], [0.05, 0.1, 0.15, 0.1, 0.12]],
        output_centers=[0.0, 0.1, 0.45, 0.7, 1.0],
        output_sigmas=[0.12, 0.08, 0.15, 0.1, 0.09],
        N=[100.0, 90.0, 70.0, 60.0],
        K1=[1.0, 2.0, 3.0, 0.5],
        K2=[90.0, 80.0, 50.0, 55.0],
        rules=(3, 0, 4, 1, 2),
        defuzzifier="centroid",
        grid_points=151,
    )


# ------------------------------------------------------------------------------ hand-computed
def test_wavg_hand_values_joint1(wavg):
    # Default joint 1: centres c = (0, .25, .5, .75, 1), widths 0.1; rules VS->VL ... VL->VS give
    # consequent peaks by rule k = (1, .75, .5, .25, 0). Eq. 4.10: k_f = sum k_l mu_l / sum mu_l.
    #
    # x = 0.5 (M centre): z_l = (x - c_l)/0.1 = (5, 2.5, 0, -2.5, -5),
    #   mu = (b, a, 1, a, b) with a = exp(-0.5 * 2.5^2) = exp(-3.125), b = exp(-12.5).
    #   num = 1 b + .75 a + .5 + .25 a + 0 b = 0.5 + a + b;  den = 1 + 2a + 2b
    #   => k_f = 0.5 (num = den / 2) exactly.
    assert wavg.normalized_gain([0.5, 0.5, 0.25, 0.5])[0] == pytest.approx(0.5, abs=1e-15)
    #
    # x = 0 (VS centre): z = (0, -2.5, -5, -7.5, -10), mu = (1, a, b, c, d), a = exp(-3.125)
    #   = 0.0439369336, b = exp(-12.5) = 3.72665e-6, c = exp(-28.125) = 6.1019e-13, d = exp(-50).
    #   num = 1 + .75 a + .5 b + .25 c = 1.0329545635; den = 1 + a + b + c + d = 1.0439406603
    #   => k_f = 0.9894763207.
    a, b, c, d = math.exp(-3.125), math.exp(-12.5), math.exp(-28.125), math.exp(-50.0)
    expected = (1 + 0.75 * a + 0.5 * b + 0.25 * c) / (1 + a + b + c + d)
    assert expected == pytest.approx(0.9894763207, abs=1e-10)
    assert wavg.normalized_gain([0.0, 0.0, 0.0, 0.0])[0] == pytest.approx(expected, rel=1e-14)
    #
    # x = 0.375 (midpoint between S and M): z = (3.75, 1.25, -1.25, -3.75, -6.25),
    #   mu = (q, p, p, q, r), p = exp(-0.78125) = 0.4578333618 (the neighbour crossing level),
    #   q = exp(-7.03125) = 8.8383e-4, r = exp(-19.53125) = 3.2937e-9.
    #   num = q + .75 p + .5 p + .25 q = 1.25 (p + q);  den = 2 (p + q) + r
    #   => k_f = 0.625 * 2(p+q) / (2(p+q) + r) = 0.6249999978 (midway between L and M peaks,
    #      pulled down by the VL rule firing at r).
    p, q, r = math.exp(-0.78125), math.exp(-7.03125), math.exp(-19.53125)
    expected = 0.625 * 2 * (p + q) / (2 * (p + q) + r)
    assert expected == pytest.approx(0.6249999978, abs=1e-10)
    got = wavg.normalized_gain([0.375, 0.375, 0.1875, 0.375])
    # Joint 3 has s_max = 0.5: the same point in its own scale, the same k_f.
    np.testing.assert_allclose(got, expected, rtol=1e-14)


def test_gain_applies_N_and_clamp_by_hand(wavg):
    # k_fuz = clamp(N k_f, K1, K2) with N = (120, 120, 80, 65), K1 = 0.02 N, K2 = N.
    # At |s| = M centre, k_f = 0.5 (above): k_fuz = N / 2 = (60, 60, 40, 32.5).
    np.testing.assert_allclose(wavg.gain([0.5, 0.5, 0.25, 0.5]), [60.0, 60.0, 40.0, 32.5], rtol=1e-14)
    # At |s| = VL centre, k_f = 0.0105 (VL -> VS peak 0, L -> S peak .25 at exp(-3.125)/(1 + ...))
    # < 0.02, so the clamp gives K1 = 0.02 N = (2.4, 2.4, 1.6, 1.3).
    np.testing.assert_allclose(wavg.gain([1.0, 1.0, 0.5, 1.0]), [2.4, 2.4, 1.6, 1.3], rtol=1e-14)


def test_centroid_hand_values_on_a_two_point_grid():
    # One rule whose consequent is the ramp mu(y) = y on the grid [0, 1]; the other rules are so far
    # away (centres 1e3.., width 1) that they fire with exp(-0.5 * 1e6) = 0 exactly.
    centers = np.array([0.0, 1e3, 2e3, 3e3, 4e3])
    sigmas = np.ones(5)
    grid = np.array([0.0, 1.0])
    mf = np.zeros((5, 2))
    mf[0] = [0.0, 1.0]
    # Firing 1 (x on the centre): A(y) = y, centroid = int y^2 / int y = (1/3) / (1/2) = 2/3.
    assert fuzzy_gain_centroid(0.0, centers, sigmas, grid, mf) == pytest.approx(2.0 / 3.0, rel=1e-14)
    # Firing 0.5 (x = sqrt(2 ln 2)): A(y) = min(0.5, y), the clip point y = 0.5 is inserted.
    #   area = int_0^.5 y dy + int_.5^1 .5 dy = 0.125 + 0.25 = 0.375
    #   moment = int_0^.5 y^2 dy + int_.5^1 .5 y dy = 1/24 + 0.1875 = 0.2291667
    #   centroid = 0.2291667 / 0.375 = 11/18 = 0.6111.
    x = math.sqrt(2.0 * math.log(2.0))
    assert fuzzy_gain_centroid(x, centers, sigmas, grid, mf) == pytest.approx(11.0 / 18.0, rel=1e-12)


def test_centroid_symmetric_at_the_M_centre(cog):
    # Default base is symmetric about (M, 0.5): aggregate symmetric on the symmetric grid [0, 1].
    np.testing.assert_allclose(cog.normalized_gain([0.5, 0.5, 0.25, 0.5]), 0.5, atol=1e-14)


# ------------------------------------------------------------------------------ scikit-fuzzy
def _skfuzzy_system(sched: FuzzyGainScheduler, joint: int, antecedent_universe: np.ndarray):
    skfuzzy = pytest.importorskip("skfuzzy")
    ctrl = pytest.importorskip("skfuzzy.control")  # needs networkx
    s = ctrl.Antecedent(antecedent_universe, "abs_s")
    k = ctrl.Consequent(np.array(sched.packed().out_grid), "k", defuzzify_method="centroid")
    for r, label in enumerate(LABELS):
        s[label] = skfuzzy.gaussmf(s.universe, sched.centers[joint, r], sched.sigmas[joint, r])
        k[label] = skfuzzy.gaussmf(k.universe, sched.output_centers[r], sched.output_sigmas[r])
    rules = [ctrl.Rule(s[LABELS[a]], k[LABELS[c]]) for a, c in enumerate(sched.rules)]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


# skfuzzy 0.5 calls np.maximum with a positional out argument, deprecated in NumPy 2.4.
@pytest.mark.filterwarnings("ignore:Passing more than 2 positional arguments:DeprecationWarning")
@pytest.mark.parametrize("base", ["cog", "odd"])
def test_centroid_matches_skfuzzy_control(base, request):
    # How scikit-fuzzy discretises, and why the two agree to rounding here:
    # * Antecedent memberships come from np.interp on the antecedent universe: we evaluate at
    #   points of that universe, where the interpolation returns gaussmf exactly. Beyond the
    #   universe np.interp holds the end value, which is our input saturation at the last centre
    #   (the universe ends at the last centre), so we test points beyond it too.
    # * The consequent universe is our out_grid and its sets are gaussmf on it: the same values.
    # * skfuzzy inserts, for each consequent, the points where its linear interpolant crosses the
    #   clip level, takes the max-min aggregate at the union of grid and inserted points, and
    #   integrates the centroid of that piecewise-linear function exactly: our quadrature.
    # * skfuzzy divides by max(area, eps); the area here is never below ~0.03 (some rule fires
    #   >= 0.45), so that changes nothing.
    # Remaining differences are rounding in the order of operations: measured 3e-16.
    sched = request.getfixturevalue(base)
    p = sched.packed()
    worst = 0.0
    for j in range(4):
        lo, hi = sched.centers[j, 0], sched.centers[j, -1]
        universe = np.linspace(lo, hi, 61)
        sim = _skfuzzy_system(sched, j, universe)
        xs = np.concatenate([universe, hi * np.array([1.1, 2.0, 10.0])])
        for x in xs:
            sim.input["abs_s"] = x
            sim.compute()
            ours = fuzzy_gain_centroid(x, p.centers[j], p.sigmas[j], p.out_grid, p.out_mf_by_rule)
            worst = max(worst, abs(sim.output["k"] - ours))
    assert worst < 1e-12


@pytest.mark.parametrize("base", ["wavg", "odd"])
def test_weighted_average_matches_skfuzzy_memberships(base, request):
    skfuzzy = pytest.importorskip("skfuzzy")
    sched = request.getfixturevalue(base)
    p = sched.packed()
    peaks = np.asarray(sched.output_centers)[list(sched.rules)]
    for j in range(4):
        x = np.linspace(0.0, 1.5 * sched.centers[j, -1], 301)
        # Eq. 4.10 from skfuzzy's gaussmf, each rule contributing its consequent's peak.
        mu = np.stack([skfuzzy.gaussmf(x, sched.centers[j, r], sched.sigmas[j, r]) for r in range(5)])
        expected = (peaks[:, None] * mu).sum(axis=0) / mu.sum(axis=0)
        ours = np.array([fuzzy_gain_wavg(v, p.centers[j], p.sigmas[j], p.peaks_by_rule) for v in x])
        np.testing.assert_allclose(ours, expected, rtol=1e-12, atol=1e-15)
        # ... and the memberships themselves against skfuzzy.interp_membership on a universe (at
        # its points, i.e. gaussmf). rtol 1e-12: exp(-t) for t up to ~1100 here amplifies the
        # rounding of t (computed as 0.5 z^2 vs skfuzzy's (x - c)^2 / (2 sigma^2)) to t * 2e-16.
        universe = np.linspace(0.0, 2.0 * sched.centers[j, -1], 201)
        for r in range(5):
            mf = skfuzzy.gaussmf(universe, sched.centers[j, r], sched.sigmas[j, r])
            np.testing.assert_allclose(
                sched.memberships(j, universe[::10])[:, r],
                [skfuzzy.interp_membership(universe, mf, u) for u in universe[::10]],
                rtol=1e-12, atol=1e-300,
            )


# ------------------------------------------------------------------------------ properties
@pytest.mark.parametrize("defuzzifier", DEFUZZIFIERS)
def test_default_gain_is_monotone_non_increasing(defuzzifier):
    sched = FuzzyGainScheduler.thesis(defuzzifier=defuzzifier)
    s = np.linspace(0.0, 3.0, 6001)[:, None] * sched.centers[:, -1][None, :]
    kf = sched.normalized_gain(s)
    assert np.all(np.diff(kf, axis=0) <= 1e-15)
    k = sched.gain(s)
    assert np.all(np.diff(k, axis=0) <= 1e-12)
    # It really varies: from near the VL peak at |s| = 0 to near the VS peak at s_max.
    assert np.all(kf[0] > 0.85) and np.all(kf[-1] < 0.11)


@pytest.mark.parametrize("base", ["wavg", "cog", "odd"])
def test_gain_within_bounds_and_equal_to_scalar_kernels(base, request, rng):
    sched = request.getfixturevalue(base)
    p = sched.packed()
    s = 10.0 ** rng.uniform(-6, 6, size=(200, 4))
    s[:10] = rng.uniform(0, 1, size=(10, 4))
    k = sched.gain(s)
    kf = sched.normalized_gain(s)
    assert np.all(np.isfinite(k))
    assert np.all((k >= sched.K1) & (k <= sched.K2))
    for i in range(0, 200, 7):
        for j in range(4):
            if p.mode == CENTROID:
                ref = fuzzy_gain_centroid(s[i, j], p.centers[j], p.sigmas[j], p.out_grid, p.out_mf_by_rule)
            elif p.uniform:
                ref = wavg_uniform(s[i, j], p.recurrence[j], p.peaks_by_rule)
                # the one-exp path against eq. 4.10 evaluated with five exps (convex weights: absolute)
                assert abs(ref - fuzzy_gain_wavg(s[i, j], p.centers[j], p.sigmas[j], p.peaks_by_rule)) <= 1e-14
            else:
                ref = fuzzy_gain_wavg(s[i, j], p.centers[j], p.sigmas[j], p.peaks_by_rule)
            assert kf[i, j] == ref
            assert k[i, j] == min(max(sched.N[j] * ref, sched.K1[j]), sched.K2[j])
            assert packed_gain(p, j, s[i, j]) == k[i, j]
            assert packed_normalized_gain(p, j, s[i, j]) == ref
    # A single (4,) row gives a (4,) result equal to the batch row.
    np.testing.assert_array_equal(sched.gain(s[3]), k[3])


def test_uniform_path_equals_five_exps_densely(wavg):
    """The recurrence (one exp per joint) for the equally spaced, equally wide default sets against
    eq. 4.10 with an exp per rule, on a dense grid of |s| from far below to far above the centres.
    Derivation of the bound: each scaled weight E^m g_m carries the error of exp(d z*) times |m| <= 4
    plus 3 products, i.e. <= ~8 ulp relative; k_f is a convex combination of peaks in [0, 1], so its
    error is below 8 * 2.2e-16 * max|peak| < 2e-15 (1e-14 with margin for the division)."""
    p = wavg.packed()
    assert p.uniform == 1
    x = np.concatenate([np.linspace(0.0, 3.0, 20_001), np.geomspace(1e-12, 1e3, 2_000)])
    for j in range(4):
        xj = x * wavg.centers[j, -1]
        got = np.array([wavg_uniform(v, p.recurrence[j], p.peaks_by_rule) for v in xj])
        ref = np.array([fuzzy_gain_wavg(v, p.centers[j], p.sigmas[j], p.peaks_by_rule) for v in xj])
        assert np.max(np.abs(got - ref)) <= 1e-14
    # the path is only taken where it is exact to that bound: not for narrow sets (d = h / sigma > 8)
    narrow = dataclasses.replace(wavg, sigmas=np.full((4, 5), 0.01))
    assert narrow.packed().uniform == 0


def test_underflow_far_beyond_every_centre(wavg, cog):
    x = np.full(4, 1e6)  # every plain membership exp(-0.5 (1e7)^2) underflows to 0
    # Weighted average: the VL rule dominates -> VS output peak 0; N * 0 < K1 -> K1.
    assert np.array_equal(wavg.normalized_gain(x), np.zeros(4))
    np.testing.assert_array_equal(wavg.gain(x), wavg.K1)
    # Centroid: the input saturates at the VL centre, the smallest k_f of the schedule.
    kf = cog.normalized_gain(x)
    assert np.all(np.isfinite(kf))
    np.testing.assert_array_equal(kf, cog.normalized_gain(cog.centers[:, -1]))
    np.testing.assert_array_equal(cog.gain(x), np.maximum(cog.N * kf, cog.K1))


def test_underflow_guard_between_narrow_sets():
    # Sets of width 1e-3 at 0..4: at x = 0.4 every membership is exp(-0.5 * 400^2) = 0.
    base = FuzzyGainScheduler(
        centers=np.tile(np.arange(5.0), (4, 1)), sigmas=np.full((4, 5), 1e-3),
        output_centers=[0.0, 0.25, 0.5, 0.75, 1.0], output_sigmas=np.full(5, 0.1),
        N=1.0, K1=1e-6, K2=10.0,
    )
    for name in DEFUZZIFIERS:
        sched = dataclasses.replace(base, defuzzifier=name)
        # nearest centre 0 (VS -> VL, peak 1) at 0.4; nearest centre 1 (S -> L, peak .75) at 0.6
        np.testing.assert_array_equal(sched.normalized_gain([0.4, 0.6, 0.4, 0.6]), [1.0, 0.75, 1.0, 0.75])


def test_wavg_limit_follows_the_widest_set():
    # Eq. 4.10's own limit for x -> inf is the peak of the widest set's consequent (here M -> M).
    sigmas = np.full((4, 5), 0.1)
    sigmas[:, 2] = 0.3
    sched = dataclasses.replace(FuzzyGainScheduler.thesis(), sigmas=sigmas)
    np.testing.assert_array_equal(sched.normalized_gain(np.full(4, 1e3)), np.full(4, 0.5))


def test_memberships(wavg):
    mu = wavg.memberships(2, [0.0, 0.0625, 0.5])  # joint 3: centres 0, .125, .25, .375, .5, width .05
    assert mu.shape == (3, 5)
    assert mu[0, 0] == 1.0 and mu[2, 4] == 1.0
    # midway between VS and S: exp(-0.5 (0.0625 / 0.05)^2) = exp(-0.78125) = 0.4578
    np.testing.assert_allclose(mu[1, :2], math.exp(-0.78125), rtol=1e-15)
    assert wavg.output_memberships(0.25)[0, 1] == 1.0
    with pytest.raises(ValueError, match="joint must be an integer 0..3"):
        wavg.memberships(4, [0.0])


# ------------------------------------------------------------------------------ the record
def test_packed_layout(wavg, cog):
    p = wavg.packed()
    assert p.mode == WEIGHTED_AVERAGE and cog.packed().mode == CENTROID
    shapes = {"centers": (4, 5), "sigmas": (4, 5), "peaks_by_rule": (5,), "out_grid": (201,),
              "out_mf_by_rule": (5, 201), "N": (4,), "K1": (4,), "K2": (4,)}
    for name, shape in shapes.items():
        arr = getattr(p, name)
        assert arr.shape == shape and arr.dtype == np.float64
        assert arr.flags.c_contiguous and not arr.flags.writeable
    np.testing.assert_array_equal(p.peaks_by_rule, [1.0, 0.75, 0.5, 0.25, 0.0])  # Table 4.1
    np.testing.assert_array_equal(p.out_grid[[0, -1]], [0.0, 1.0])
    # Row r is rule r's consequent: rule 0 (VS) concludes VL, peaked at y = 1.
    assert p.out_mf_by_rule[0, -1] == 1.0


def test_immutable_and_value_semantics(wavg):
    with pytest.raises(dataclasses.FrozenInstanceError):
        wavg.N = np.ones(4)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        wavg.centers[0, 0] = 5.0
    centers = np.array(wavg.centers)
    sched = dataclasses.replace(wavg, centers=centers)
    centers[0, 0] = -9.0  # the scheduler holds its own copy
    assert sched.centers[0, 0] == 0.0
    assert sched == wavg and hash(sched) == hash(wavg)
    assert dataclasses.replace(wavg, defuzzifier="centroid") != wavg
    assert FuzzyGainScheduler.thesis(K1=1.0).K1.tolist() == [1.0] * 4


def test_thesis_defaults(wavg):
    np.testing.assert_array_equal(wavg.N, [120, 120, 80, 65])
    np.testing.assert_allclose(wavg.K1, 0.02 * wavg.N)
    np.testing.assert_array_equal(wavg.K2, wavg.N)
    np.testing.assert_allclose(wavg.centers[2], [0, 0.125, 0.25, 0.375, 0.5])
    np.testing.assert_allclose(wavg.sigmas[2], 0.05)
    assert wavg.rules == (4, 3, 2, 1, 0) and wavg.defuzzifier == "weighted-average"


# ------------------------------------------------------------------------------ validation
_BAD_CENTERS = np.tile([0.0, 0.25, 0.5, 0.75, 1.0], (4, 1))
_BAD_CENTERS[2] = [0.0, 0.25, 0.25, 0.75, 1.0]
_NEG_SIGMA = np.full((4, 5), 0.1)
_NEG_SIGMA[1, 3] = -0.1
_NAN_CENTERS = np.tile([0.0, 0.25, 0.5, 0.75, 1.0], (4, 1))
_NAN_CENTERS[0, 1] = np.nan


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("centers", np.zeros((4, 4)), r"centers must have shape \(4, 5\), got \(4, 4\)"),
        ("centers", _BAD_CENTERS, r"centers\[2\] must be increasing \(VS < S < M < L < VL\)"),
        ("centers", _NAN_CENTERS, r"centers\[0, 1\] must be finite"),
        ("centers", "wide", r"centers must be numeric"),
        ("sigmas", _NEG_SIGMA, r"sigmas\[1, 3\] must be positive"),
        ("sigmas", np.full((5, 4), 0.1), r"sigmas must have shape \(4, 5\)"),
        ("output_centers", [0.0, 0.5, 0.25, 0.75, 1.0], r"output_centers must be increasing"),
        ("output_centers", [0.0, 0.5, 1.0], r"output_centers must have shape \(5,\)"),
        ("output_sigmas", [0.0, 0.1, 0.1, 0.1, 0.1], r"output_sigmas\[0\] must be positive"),
        ("N", [1.0, 2.0], r"N must be a scalar or a sequence of 4"),
        ("N", [120, -1, 80, 65], r"N\[1\] must be positive"),
        ("K1", [-1.0, 1.0, 1.0, 1.0], r"K1\[0\] must be positive"),
        ("K2", [120.0, 2.4, 80.0, 65.0], r"K2\[1\] must be > K1\[1\]"),
        ("rules", (4, 3, 2, 1), r"rules must have 5 entries"),
        ("rules", (4, 3, 2, 1, 5), r"rules\[4\] must be an integer 0..4"),
        ("rules", (4, 3, 2.0, 1, 0), r"rules\[2\] must be an integer 0..4"),
        ("defuzzifier", "cog", r"defuzzifier must be one of \['centroid', 'weighted-average'\]"),
        ("grid_points", 10, r"grid_points must be an integer >= 51, got 10"),
        ("grid_points", 201.0, r"grid_points must be an integer >= 51"),
    ],
)
def test_validation_names_the_field(wavg, field, value, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(wavg, **{field: value})


def test_input_validation(wavg):
    with pytest.raises(ValueError, match=r"s_max\[0\] must be positive"):
        FuzzyGainScheduler.thesis(s_max=(-1.0, 1.0, 0.5, 1.0))
    with pytest.raises(ValueError, match=r"abs_s must be non-negative"):
        wavg.gain([0.1, -0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"abs_s must have shape \(4,\) or \(n, 4\)"):
        wavg.gain([0.1, 0.1])
    with pytest.raises(ValueError, match=r"abs_s contains NaN"):
        wavg.normalized_gain([np.nan, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ plots
def test_plots(wavg, tmp_path):
    figures = plot_membership_functions(wavg)
    assert len(figures) == 6
    for fig in figures[:5]:  # Figs. 4.2-4.5 (inputs) and 4.6 (output)
        (ax,) = fig.axes
        assert len(ax.lines) == 5
        assert [t.get_text() for t in ax.get_legend().get_texts()] == list(LABELS)
    assert len(figures[5].axes) == 4  # k_fuz per joint, both defuzzifiers
    for i, fig in enumerate(figures):
        path = tmp_path / f"fig{i}.png"
        fig.savefig(path)
        assert path.stat().st_size > 1000
    assert len(plot_membership_functions(wavg, gain_curves=False)) == 5
