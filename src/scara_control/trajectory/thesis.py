"""The thesis scenario: the reference trajectory, horizon and initial state of ch. 5's experiments.

``scara_control.thesis_reference`` and ``scara_control.thesis_scenario`` are these; the ``[reference]
type = "thesis"`` and ``[initial] start`` of a config use them too.

The thesis gives no numbers for its reference; this is our reading of its text and figures
(docs/choices.md, "Thesis scenario"):

* joints 1, 2 and 4 (revolute): "smooth revolute motion", "the same desired trajectory for the
  first joint chosen for second", and a velocity peak "around 0.75 second" -> a rest-to-rest
  quintic from 0 to 1 rad over 0..1.5 s (peak velocity 1.25 rad/s at 0.75 s), then hold;
* joint 3 (prismatic): "a linear function ... because the motion of third joint is linear"
  -> ``d3 = 0.05 + 0.05 t`` m (from 5 cm below the top stop, 5 cm/s);
* 4 s horizon (the thesis's plots span a few seconds);
* the arm starts **on** the reference (``start="on-reference"``: q0 = q_d(0), qd0 = qd_d(0)),
  as the thesis's error plots suggest, or **off** it (``start="offset"``: errors of
  (0.05 rad, -0.05 rad, 0.01 m, 0.05 rad) at rest), which exercises the reaching phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scara_control.trajectory.base import JointSpaceTrajectory, Trajectory
from scara_control.trajectory.profiles import LinearRamp, Quintic

__all__ = ["Scenario", "thesis_reference", "thesis_scenario", "THESIS_OFFSET", "THESIS_T_FINAL", "START_MODES"]

THESIS_OFFSET = (0.05, -0.05, 0.01, 0.05)
"""Initial error of the "offset" start (q1, q2 rad; d3 m; q4 rad)."""
THESIS_T_FINAL = 4.0
"""Horizon of the thesis's experiments, s."""
START_MODES = ("on-reference", "offset")


def thesis_reference() -> JointSpaceTrajectory:
    """Quintic 0 -> 1 rad over 0..1.5 s on joints 1, 2, 4; ``d3 = 0.05 + 0.05 t`` m on joint 3."""
    revolute = Quintic(0.0, 1.0, 0.0, 1.5)
    return JointSpaceTrajectory([revolute, revolute, LinearRamp(0.05, 0.05), revolute])


@dataclass(frozen=True)
class Scenario:
    """A reference, a horizon and an initial state (None = on the reference)."""

    name: str
    reference: Trajectory
    t_final: float
    q0: tuple[float, ...] | None = None
    qd0: tuple[float, ...] | None = None

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q0, qd0)`` with the on-reference defaults filled in."""
        sample = self.reference.evaluate(0.0)
        q0 = sample.q if self.q0 is None else np.asarray(self.q0, dtype=float)
        qd0 = sample.qd if self.qd0 is None else np.asarray(self.qd0, dtype=float)
        return q0, qd0


def thesis_scenario(start: str = "on-reference", t_final: float = THESIS_T_FINAL) -> Scenario:
    """The thesis scenario (module docstring); ``start`` is "on-reference" or "offset"."""
    if start not in START_MODES:
        raise ValueError(f"start must be one of {START_MODES}, got {start!r}")
    ref = thesis_reference()
    if start == "on-reference":
        return Scenario("thesis", ref, t_final)
    q0 = tuple(float(v) for v in ref.evaluate(0.0).q + np.asarray(THESIS_OFFSET))
    return Scenario("thesis-offset", ref, t_final, q0=q0, qd0=(0.0, 0.0, 0.0, 0.0))
