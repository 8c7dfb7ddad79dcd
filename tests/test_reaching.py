"""Reaching laws: analytic reaching times (eqs. 3.15, 3.17) against an independent integration of
the scalar law with scipy's solve_ivp, and the exponential law's lack of finite-time reaching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from scara_control.control.reaching import (
    BoundaryLayer,
    ConstantProportional,
    ConstantRate,
    ExponentialSmoothed,
    PowerRate,
    SuperTwisting,
)
from scara_control.control.surfaces import SlidingSurface


def simulated_reaching_time(law, s0: float, t_max: float = 20.0) -> float:
    """Integrate s' = -r(s) for joint 0 until s crosses zero (event), by DOP853."""

    def f(t, y):
        s = np.array([y[0], 0.0, 0.0, 0.0])
        return [-law.rate(s)[0]]

    def hit(t, y):
        return y[0]

    hit.terminal = True
    hit.direction = -1 if s0 > 0 else 1
    sol = solve_ivp(f, (0.0, t_max), [s0], method="DOP853", events=hit, rtol=1e-12, atol=1e-14, max_step=0.01)
    return float(sol.t_events[0][0]) if sol.t_events[0].size else math.inf


@pytest.mark.parametrize("s0", [0.3, -2.0, 7.5])
def test_constant_rate_reaching_time(s0):
    law = ConstantRate(Q=(4.0, 1.0, 1.0, 1.0))
    assert law.reaching_time(s0)[0] == pytest.approx(abs(s0) / 4.0)
    assert simulated_reaching_time(law, s0) == pytest.approx(abs(s0) / 4.0, rel=1e-8)


@pytest.mark.parametrize(("Q", "K", "s0"), [(20.0, 60.0, 1.5), (15.0, 20.0, -0.4), (8.0, 11.0, 3.0)])
def test_constant_plus_proportional_reaching_time_eq_3_15(Q, K, s0):
    law = ConstantProportional(Q=(Q, 1, 1, 1), K=(K, 1, 1, 1))
    T = law.reaching_time(s0)[0]
    assert T == pytest.approx(math.log((K * abs(s0) + Q) / Q) / K)
    assert simulated_reaching_time(law, s0) == pytest.approx(T, rel=1e-8)


@pytest.mark.parametrize(("K", "alpha", "s0"), [(3.0, 0.5, 2.0), (10.0, 0.3, 0.7), (1.5, 0.8, -4.0)])
def test_power_rate_reaching_time_eq_3_17(K, alpha, s0):
    law = PowerRate(K=(K, 1, 1, 1), alpha=(alpha, 0.5, 0.5, 0.5))
    T = law.reaching_time(s0)[0]
    assert T == pytest.approx(abs(s0) ** (1 - alpha) / ((1 - alpha) * K))
    # T = int_0^|s0| ds / r(s), by adaptive quadrature of our rate function (integrable singularity)
    quad_T, _ = quad(lambda x: 1.0 / law.rate(np.array([x, 0, 0, 0]))[0], 0.0, abs(s0), limit=200)
    assert quad_T == pytest.approx(T, rel=1e-7)
    # The ODE solution s(t) = sgn(s0) (|s0|^(1-a) - (1-a) K t)^(1/(1-a)) before reaching: the event
    # time itself is ill-conditioned (s ~ (T - t)^(1/(1-a)) approaches 0 very flatly).
    sol = solve_ivp(lambda t, y: [-law.rate(np.array([y[0], 0, 0, 0]))[0]], (0, 0.7 * T), [s0], method="DOP853",
                    rtol=1e-12, atol=1e-14, dense_output=True)
    tt = np.linspace(0, 0.7 * T, 8)
    exact = np.sign(s0) * (abs(s0) ** (1 - alpha) - (1 - alpha) * K * tt) ** (1 / (1 - alpha))
    np.testing.assert_allclose(sol.sol(tt)[0], exact, rtol=1e-8)


def test_exponential_law_does_not_reach_in_finite_time():
    """Thesis Theorem 1 claims finite-time reaching with the exp(-alpha/|s|) law; near s = 0 the
    law is ~ -K s, so s decays exponentially and never reaches 0."""
    Q, K, alpha = 35.0, 20.0, 0.8
    law = ExponentialSmoothed(Q=(Q, 1, 1, 1), K=(K, 1, 1, 1), alpha=(alpha, 1, 1, 1))
    assert law.reaching_time(1.0)[0] == math.inf
    assert simulated_reaching_time(law, 1.0, t_max=3.0) == math.inf

    def f(t, y):
        return [-law.rate(np.array([y[0], 0, 0, 0]))[0]]

    sol = solve_ivp(f, (0, 3.0), [1.0], method="DOP853", rtol=1e-12, atol=1e-300, dense_output=True)
    t = np.array([2.0, 2.5, 3.0])
    slope = np.diff(np.log(sol.sol(t)[0])) / np.diff(t)
    np.testing.assert_allclose(slope, -K, rtol=1e-6)  # pure exponential decay at rate K


def test_rate_values_by_hand():
    s = np.array([0.5, -0.2, 0.0, 2.0])
    # Q sgn(s) + K s with Q = 1, K = 2: 1 + 1 = 2; -1 - 0.4 = -1.4; 0; 1 + 4 = 5
    np.testing.assert_allclose(ConstantProportional(Q=1.0, K=2.0).rate(s), [2.0, -1.4, 0.0, 5.0])
    # Q exp(-a/|s|) sgn(s) + K s with Q = 1, K = 0, a = 0.5 at s = 0.5: exp(-1)
    r = ExponentialSmoothed(Q=1.0, K=0.0, alpha=0.5).rate(s)
    np.testing.assert_allclose(r, [math.exp(-1), -math.exp(-2.5), 0.0, math.exp(-0.25)])
    # sat and tanh boundary layers with phi = 0.25, Q = 1, K = 0
    np.testing.assert_allclose(BoundaryLayer(Q=1.0, K=0.0, phi=0.25).rate(s), [1.0, -0.8, 0.0, 1.0])
    np.testing.assert_allclose(BoundaryLayer(Q=1.0, K=0.0, phi=0.25, shape="tanh").rate(s),
                               np.tanh(s / 0.25))
    # super-twisting k1 sqrt|s| sgn(s) + z with z = 0.1
    np.testing.assert_allclose(SuperTwisting(k1=2.0, k2=1.0).rate(s, z=0.1),
                               2 * np.sqrt(np.abs(s)) * np.sign(s) + 0.1)


def test_validation():
    with pytest.raises(ValueError, match=r"Q\[1\] must be positive"):
        ConstantRate(Q=(1, 0, 1, 1))
    with pytest.raises(ValueError, match=r"alpha\[0\] of the power-rate law must be in \(0, 1\)"):
        PowerRate(alpha=1.5)
    with pytest.raises(ValueError, match="shape must be 'sat' or 'tanh'"):
        BoundaryLayer(shape="sigmoid")
    with pytest.raises(ValueError, match="surface kind"):
        SlidingSurface("PIDD")
    with pytest.raises(ValueError, match=r"lam must be a scalar or a sequence of 4"):
        SlidingSurface("PID", (1, 2))


def test_surfaces_by_hand():
    e, ed, ie = np.array([0.1, 0, 0, 0]), np.array([0.2, 0, 0, 0]), np.array([0.05, 0, 0, 0])
    lam = (40.0, 40, 40, 40)
    assert SlidingSurface("PD", lam).value(e, ed, ie)[0] == pytest.approx(0.2 + 4.0)
    assert SlidingSurface("PI", lam).value(e, ed, ie)[0] == pytest.approx(4.0 + 400 * 0.05)
    assert SlidingSurface("PID", lam).value(e, ed, ie)[0] == pytest.approx(0.2 + 4.0 + 20.0)
    assert not SlidingSurface("PI", lam).relative_degree_one
    np.testing.assert_allclose(SlidingSurface("PID", lam).double_pole(), -20.0)


def test_controller_reaching_rate_is_its_reaching_law():
    """``reaching_rate`` (interpreted kernels) against the equations written out with numpy, and the
    fuzzy gain from the scheduler's vectorised compiled path."""
    from scara_control import SMC, ComputedTorque, ExponentialSMC, FuzzySMC, ThesisDynamics
    from scara_control.control.fuzzy import FuzzyGainScheduler
    from scara_control.model.params import Robot

    model = ThesisDynamics(Robot.thesis())
    smc, exp_smc = SMC.thesis(model), ExponentialSMC.thesis(model)
    s = np.array([-0.7, -1e-3, 2e-6, 0.05, 1.3])
    for j in range(4):
        got = [smc.reaching_rate(x, j) for x in s]
        np.testing.assert_allclose(got, smc.Q[j] * np.sign(s) + smc.K[j] * s, rtol=1e-15)
        got = [exp_smc.reaching_rate(x, j) for x in s]
        want = exp_smc.Q[j] * np.exp(-exp_smc.alpha / np.abs(s)) * np.sign(s) + exp_smc.K[j] * s
        np.testing.assert_allclose(got, want, rtol=1e-14)
    for defuzzifier in ("weighted-average", "centroid"):
        fsmc = FuzzySMC.thesis(model, scheduler=FuzzyGainScheduler.thesis(defuzzifier=defuzzifier))
        k = fsmc.scheduler.gain(np.tile(np.abs(s)[:, None], (1, 4)))
        for j in range(4):
            got = [fsmc.reaching_rate(x, j) for x in s]
            want = fsmc.Q[j] * np.exp(-fsmc.alpha / np.abs(s)) * np.sign(s) + k[:, j] * s
            np.testing.assert_allclose(got, want, rtol=1e-13)
    assert fsmc.reaching_rate(0.0, 0) == 0.0
    with pytest.raises(ValueError, match="CT has no sliding variable"):
        ComputedTorque(model).reaching_rate(0.1, 0)
    with pytest.raises(ValueError, match="joint must be 0..3"):
        smc.reaching_rate(0.1, 4)
