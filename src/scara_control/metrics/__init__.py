"""Metrics of closed-loop runs: one list of names (:data:`METRIC_NAMES`), one streaming kernel
(:mod:`~scara_control.metrics.streaming`, run inside the simulators and over recorded results),
:func:`compute_metrics` for a :class:`~scara_control.sim.result.Result`, and their tables.
Definitions: docs/metrics.md.

The names below are read from :mod:`~scara_control.metrics.compute` on first use, so that
:mod:`~scara_control.metrics.cases` (what a run used, for figure titles) loads no compiled kernel.
"""

from scara_control._lazy import lazy_exports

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

__getattr__, __dir__ = lazy_exports(__name__, {name: "scara_control.metrics.compute" for name in __all__})
