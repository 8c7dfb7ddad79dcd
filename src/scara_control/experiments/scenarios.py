"""Moved to :mod:`scara_control.trajectory.thesis`; this name stays importable."""

from scara_control.trajectory.thesis import (
    START_MODES,
    THESIS_OFFSET,
    THESIS_T_FINAL,
    Scenario,
    thesis_reference,
    thesis_scenario,
)

__all__ = ["Scenario", "thesis_reference", "thesis_scenario", "THESIS_OFFSET", "THESIS_T_FINAL", "START_MODES"]
