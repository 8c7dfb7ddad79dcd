"""benchmarks/flops.py: the hand count of flops per step against a count by execution.

The hand count (``flops.hand_count``) is read off the kernels' source. The count by execution runs
the same kernels interpreted (``SCARA_DISABLE_JIT=1``) on floats that count the +, -, *, / they
take part in, over one sample of the thesis FSMC run, and reports the control step, one RK4 step
from the sample's state, the whole sample, the divisions and the sin/cos and exp calls. The two
are independent (a reading and an execution) and must agree exactly: a kernel change on the hot
path that the hand count has not followed makes this fail.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import flops  # noqa: E402


def test_counted_float_counts_by_the_hand_count_rules():
    """Hand-derived: (x + 2) * 3 / 4 - 1 is one of each; x**2 one multiply; a NumPy float operand
    is counted too; abs, negation and comparisons are not; constants alone are not."""
    flops._TALLY.clear()
    x = flops.Counted(1.5)
    y = (x + 2) * 3 / 4 - 1
    z = np.float64(2.0) * x  # NumPy defers to Counted
    w = -abs(x) ** 2
    _ = (x < 2.0, 0.5 * 0.25)
    assert isinstance(y, flops.Counted) and isinstance(z, flops.Counted) and isinstance(w, flops.Counted)
    assert float(y) == (1.5 + 2) * 3 / 4 - 1 and float(z) == 3.0 and float(w) == -2.25
    assert flops._TALLY == {"add": 1, "mul": 3, "div": 1, "sub": 1}
    with pytest.raises(TypeError):
        _ = x ** 3


def test_rule_weights_by_hand():
    """wavg_uniform around r* = 0: m = 0..4 cost (2, 2, 2, 3, 3) + 5 subtractions = 17; around
    r* = 2: |m| = 2, 1, 0, 1, 2 cost 2 each + 5 = 15."""
    assert flops._rule_weights_flops(0) == 17
    assert flops._rule_weights_flops(2) == 15
    assert flops._rule_weights_flops(4) == 17


@pytest.mark.parametrize("sample", [2, 500])
def test_hand_count_equals_count_by_execution(sample):
    got = flops.count_by_execution(sample)
    assert got["counted"] == got["hand_count"], (got["case"], got["counted"], got["hand_count"])
    assert got["agrees"]
    if sample == 500:  # the settled run: the case the headline count assumes
        assert tuple(got["case"]["nearest"]) == flops.STEADY_CASE["nearest"]
        assert tuple(got["case"]["smoothing"]) == flops.STEADY_CASE["smoothing"]
    else:  # just after the start, joint 3's |s| is 2.4e-3: its nearest set is still VS
        assert tuple(got["case"]["nearest"]) == (0, 0, 0, 0)


def test_hand_count_totals_add_up():
    hc = flops.hand_count()
    rows = hc["rows"]
    assert hc["flops_per_step"] == sum(r["flops_per_step"] for r in rows if r["part"] != "metrics")
    assert hc["flops_per_step_with_metrics"] == sum(r["flops_per_step"] for r in rows)
    assert hc["flops_in_polynomials_per_step"] + hc["flops_outside_polynomials_per_step"] == hc["flops_per_step"]
    # sin/cos: 2 per structured_terms call, 4 plant stages and the control step's M(q) and G(q)
    assert hc["sincos_pairs_per_step"] == 2 * 4 + 4
