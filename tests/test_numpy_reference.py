"""The compiled FSMC closed loop against an independent plain-NumPy implementation.

benchmarks/numpy_reference.py writes the thesis plant (appendix A1), the FSMC law (eq. 4.13 with
the fuzzy gain of eq. 4.10), the trapezoidal integral and RK4 again from the thesis text, with
``np.linalg.solve`` instead of our structured LDL^T solve. Only the reference trajectory is taken
from the package. Both compute the same arithmetic in a different order, so they differ by
rounding only: about 1e-16 relative per operation, carried through a stable closed loop (error
poles at -lam/2 = -15 .. -17.5 1/s damp what is injected). Measured over 0.2 s: below 1e-16 in q
and up to 1.3e-12 N m (1e-12 relative) in u. The tolerance on q, 1e-12 rad or m, is four orders
above that and well below the effect of a real difference: changing alpha by 1e-6 (relative) in
the reference moves q by 2.5e-9.

The closed loop alone cannot see a model error made identically in plant and controller (the
controller inverts the plant, so M cancels except through the uncompensated gravity), hence the
second test compares M, N and the fuzzy gain directly at random points.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from scara_control import FuzzySMC, Robot, ThesisDynamics, simulate, thesis_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import numpy_reference as ref_np  # noqa: E402

from scara_control import SimOptions

T, DT = 0.2, 1e-4
TOL_Q = 1e-12  # rad / m (module docstring)


@pytest.mark.parametrize("start", ["on-reference", "offset"])
def test_compiled_fsmc_matches_plain_numpy(start):
    scenario = thesis_scenario(start)
    q0, qd0 = scenario.initial_state()
    ours = simulate(ThesisDynamics(Robot.thesis()), FuzzySMC.thesis(), scenario.reference, T,
                    options=SimOptions(dt=DT), q0=q0, qd0=qd0, backend="compiled")
    assert ours.ok
    sample = scenario.reference.evaluate(ours.t)
    q, u = ref_np.simulate_fsmc(np.asarray(sample.q), np.asarray(sample.qd), np.asarray(sample.qdd), DT, q0, qd0)
    np.testing.assert_allclose(q, ours.q, rtol=0, atol=TOL_Q)
    np.testing.assert_allclose(u, ours.u, rtol=1e-12, atol=1e-9)


def test_reference_pieces_match_the_package():
    """Model and fuzzy gain separately, at points away from the reference run."""
    plant = ThesisDynamics(Robot.thesis())
    rng = np.random.default_rng(7)
    scheduler = FuzzySMC.thesis().scheduler
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 4)
        qd = rng.uniform(-2.0, 2.0, 4)
        np.testing.assert_allclose(ref_np.mass_matrix(q), plant.mass_matrix(q), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(ref_np.n_vector(q, qd), plant.coriolis(q, qd) + plant.gravity(q),
                                   rtol=1e-13, atol=1e-13)
        abs_s = rng.uniform(0.0, 3.0, 4)
        np.testing.assert_allclose(ref_np.fuzzy_gain(abs_s), scheduler.gain(abs_s), rtol=1e-13)
