"""Robot parameter validation and presets."""

from __future__ import annotations

import math

import pytest

from scara_control.model.params import Robot


def test_thesis_preset_matches_table_4_1():
    r = Robot.thesis()
    # Thesis Table 4.1 and eq. 2.31 (g = 10).
    assert (r.a1, r.a2) == (0.5, 0.4)
    assert (r.m1, r.m2, r.m3, r.m4) == (15.0, 12.0, 3.0, 3.0)
    assert r.I1 == pytest.approx(0.02087 * 15)
    assert r.I2 == pytest.approx(0.08 * 12)
    assert r.I3 == pytest.approx(0.05)
    assert r.I4 == pytest.approx(0.02 * 3)
    assert r.g == 10.0
    assert (r.r1, r.r2) == (0.25, 0.2)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("m1", 0.0, "m1 must be positive"),
        ("m3", -1.0, "m3 must be positive"),
        ("a2", -0.4, "a2 must be positive"),
        ("I4", float("nan"), "I4 must be finite"),
        ("a1", float("inf"), "a1 must be finite"),
        ("g", -9.81, "g must be non-negative"),
        ("r1", 0.9, "r1 .* must lie on its link"),
        ("m2", "heavy", "m2 must be a real number"),
    ],
)
def test_invalid_values_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        Robot(**{field: value})


def test_inverted_limits_rejected():
    with pytest.raises(ValueError, match=r"joint limits inverted for d3"):
        Robot(q_min=(-1, -1, 0.3, -1), q_max=(1, 1, 0.1, 1))
    with pytest.raises(ValueError, match=r"q_max must have 4 entries"):
        Robot(q_max=(1, 1, 1))
    with pytest.raises(ValueError, match=r"q_min\[1\] must be finite"):
        Robot(q_min=(-1, math.nan, 0, -1))
    with pytest.raises(ValueError, match=r"must not exceed 2\*pi"):
        Robot(q_min=(-4, -1, 0, -1), q_max=(4, 1, 0.3, 1))


def test_frozen_and_replace_revalidates():
    r = Robot.thesis()
    with pytest.raises(AttributeError):
        r.m1 = 3.0  # type: ignore[misc]
    assert r.replace(m1=2.0).m1 == 2.0
    with pytest.raises(ValueError, match="m1 must be positive"):
        r.replace(m1=0)


def test_payload_adds_to_link_4():
    r = Robot.thesis().with_payload(2.0, inertia=0.01)
    assert r.m4 == pytest.approx(5.0)
    assert r.I4 == pytest.approx(0.07)
    with pytest.raises(ValueError, match="payload mass"):
        Robot.thesis().with_payload(-1.0)


def test_packed_vector_is_read_only_and_ordered():
    r = Robot.thesis()
    p = r.as_array()
    assert p.flags.writeable is False
    assert list(p) == [r.a1, r.a2, r.m1, r.m2, r.m3, r.m4, r.I1, r.I2, r.I3, r.I4, r.r1, r.r2, r.g]
