"""Metrics of closed-loop runs: one list of names (:data:`METRIC_NAMES`), one streaming kernel
(:mod:`~scara_control.metrics.streaming`, run inside the simulators and over recorded results),
:func:`compute_metrics` for a :class:`~scara_control.sim.result.Result`, and their tables.
Definitions: docs/metrics.md.
"""

from scara_control.metrics.compute import (
    DEFAULT_BAND,
    DEFAULT_HF_CUTOFF,
    METRIC_INFO,
    METRIC_NAMES,
    MetricOptions,
    Metrics,
    SteadyWindowWarning,
    check_steady_window,
    compute_metrics,
    hf_power_fraction,
    metric_unit,
    metrics_table,
    table_to_csv,
    table_to_markdown,
)

__all__ = [
    "DEFAULT_BAND",
    "DEFAULT_HF_CUTOFF",
    "METRIC_INFO",
    "METRIC_NAMES",
    "MetricOptions",
    "Metrics",
    "SteadyWindowWarning",
    "check_steady_window",
    "compute_metrics",
    "hf_power_fraction",
    "metric_unit",
    "metrics_table",
    "table_to_csv",
    "table_to_markdown",
]
