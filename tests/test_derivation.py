"""Re-derive the rigid-body dynamics with sympy and compare with the checked-in generated kernels."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_q

sp = pytest.importorskip("sympy")

from scara_control.model import derivation  # noqa: E402
from scara_control.model.dynamics import RigidBodyDynamics  # noqa: E402


@pytest.fixture(scope="module")
def derived():
    return derivation.derive()


def test_checked_in_kernels_equal_a_fresh_derivation(derived, odd_robot, rng):
    M, C, G, syms = derived
    psyms = [syms["p"][n] for n in derivation._PARAM_NAMES]
    args = (*psyms, *syms["q"], *syms["qd"])
    fM = sp.lambdify(args, M, "numpy")
    fc = sp.lambdify(args, C * sp.Matrix(syms["qd"]), "numpy")
    fG = sp.lambdify(args, G, "numpy")
    dyn = RigidBodyDynamics(odd_robot)
    p = list(odd_robot.as_array())
    for q, qd in zip(random_q(odd_robot, rng, 100), rng.normal(0, 2, (100, 4)), strict=True):
        a = (*p, *q, *qd)
        np.testing.assert_allclose(dyn.mass_matrix(q), np.array(fM(*a), dtype=float), rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(dyn.coriolis(q, qd), np.array(fc(*a), dtype=float).ravel(), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(dyn.gravity(q), np.array(fG(*a), dtype=float).ravel(), rtol=1e-14)


def test_generated_source_is_reproducible():
    """Printing is deterministic: a fresh derivation writes the checked-in file byte for byte
    (if a future sympy prints differently, regenerate and review the diff)."""
    text = derivation.GENERATED_PATH.read_text()
    if f"printed by sympy {sp.__version__})" not in text:
        pytest.skip("generated with another sympy version; the numeric comparison above still applies")
    fresh = derivation.generate_source()
    if fresh != text:
        pytest.fail(
            f"{derivation.GENERATED_PATH.name} differs from a fresh derivation with sympy "
            f"{sp.__version__}; run `python -m scara_control.model.derivation` and review"
        )
