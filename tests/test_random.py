"""The simulator's per-run noise generator (sim/_random.py): bit for bit NumPy's legacy
``RandomState(seed).standard_normal()`` (an independent implementation of MT19937 and the polar
method), one independent stream per lane, and the distribution against scipy.stats."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from scara_control import FuzzySMC, Perturbations, RigidBodyDynamics, Robot, SensorNoise, simulate, thesis_scenario
from scara_control.sim import _random as R


def draws(mt, aux, lane, n):
    return np.array([R.normal(mt, aux, lane) for _ in range(n)])


@pytest.mark.parametrize("seed", [0, 1, 7, 123456789, 2**32 - 1])
def test_stream_is_numpys_legacy_normal(seed):
    mt, aux = R.new_state(1)
    R.seed(mt, aux, 0, seed)
    # 3000 draws use ~7600 32-bit words: the state is regenerated (twisted) a dozen times
    np.testing.assert_array_equal(draws(mt, aux, 0, 3000), np.random.RandomState(seed).standard_normal(3000))


def test_lanes_are_independent_streams():
    mt, aux = R.new_state(3)
    for lane, seed in enumerate((5, 6, 5)):
        R.seed(mt, aux, lane, seed)
    a = [R.normal(mt, aux, 0) for _ in range(500)]
    b = [R.normal(mt, aux, 1) for _ in range(500)]
    c = draws(mt, aux, 2, 250)  # lane 2 interleaved with nothing: the same stream as lane 0
    np.testing.assert_array_equal(a, np.random.RandomState(5).standard_normal(500))
    np.testing.assert_array_equal(b, np.random.RandomState(6).standard_normal(500))
    np.testing.assert_array_equal(c, a[:250])


def test_distribution_is_standard_normal():
    mt, aux = R.new_state(1)
    R.seed(mt, aux, 0, 2024)
    x = draws(mt, aux, 0, 100_000)
    # Kolmogorov-Smirnov against N(0, 1); with a fixed seed the statistic is a fixed number, and a
    # p-value above 1e-3 rejects a wrong transform (e.g. Box-Muller without the sqrt) by far.
    assert stats.kstest(x, "norm").pvalue > 1e-3
    assert abs(x.mean()) < 5 / np.sqrt(x.size) and abs(x.std() - 1.0) < 0.01
    # consecutive pairs (the polar method returns them together) are uncorrelated
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 0.01


def test_a_run_draws_its_own_stream():
    """Sensor noise of a run is the stream of its seed: the measured q minus the true q, divided by
    the standard deviation, are NumPy's draws for that seed (q before qd, joint by joint)."""
    plant = RigidBodyDynamics(Robot.thesis())
    sc = thesis_scenario()
    std = 1e-6
    pert = Perturbations(sensor=SensorNoise(q_std=(std, 0.0, 0.0, 0.0)), seed=99)
    r = simulate(plant, FuzzySMC.thesis(plant), sc.reference, 0.01, perturbations=pert, backend="python")
    # the Python path lets us see the measurement: re-run the sensor model on the recorded states
    from scara_control.sim import _kernels as SK

    W, mt, aux = SK.scratch(1)
    SK.seed_noise(99, mt, aux)
    qm, qdm = np.empty(4), np.empty(4)
    noise = []
    for k in range(len(r.t)):
        SK.measure(pert.pack(), r.q[k], r.qd[k], qm, qdm, W, mt, aux)
        noise.append((qm[0] - r.q[k, 0]) / std)
    np.testing.assert_allclose(noise, np.random.RandomState(99).standard_normal(len(r.t)), rtol=0, atol=1e-8)
