"""Monte Carlo and grid sweeps of an experiment: many runs, in chunks, resumable, on Dask.

A sweep config is an experiment config (:mod:`scara_control.experiments.config`) plus a
``[sweep]`` table that names the parameters to vary (any dotted override path, e.g.
``robot.payload``, ``controllers[*].model_error.m2``) and how: space-filling or random draws
(``mode = "monte-carlo"``, ``sampler = "sobol" | "lhs" | "random"``) or the Cartesian product of
value lists (``mode = "grid"``). Every controller of the experiment runs every parameter set
("sample"); run ``controller * n_samples + sample`` is ``run_id``.

* :func:`load_sweep` / :func:`load_sweep_text` read and validate it (one-line
  :class:`~scara_control.experiments.config.ConfigError` naming the key).
* The samples are a function of (config, seed) alone (:mod:`.sampling`), independent of
  chunking and scheduling.
* :func:`run_chunk` is the unit of work; :func:`run_sweep` runs the chunks (on a Dask cluster, or
  in this process), writes each one atomically as it finishes into a locked folder
  (:mod:`.storage`), and at the end the tables, figures and report (:mod:`.report`).

Modules: :mod:`.spec` (the ``[sweep]`` table), :mod:`.sampling`, :mod:`.definition` (:class:`Sweep`,
loading), :mod:`.storage` (chunks, manifest, lock), :mod:`.runner` (Dask), :mod:`.report`.
"""

from typing import TYPE_CHECKING

from scara_control._lazy import lazy_exports

_WHERE = {
    "DEFAULT_METRICS": "spec",
    "DISTRIBUTIONS": "spec",
    "SAMPLERS": "spec",
    "SWEEP_MODES": "spec",
    "TABLE_METRICS": "spec",
    "Parameter": "spec",
    "SweepSpec": "spec",
    "Chunk": "definition",
    "Sweep": "definition",
    "load_sweep": "definition",
    "load_sweep_text": "definition",
    "SweepLock": "storage",
    "SweepOutput": "runner",
    "run_chunk": "runner",
    "run_sweep": "runner",
}
__all__ = [
    "Chunk",
    "DEFAULT_METRICS",
    "DISTRIBUTIONS",
    "Parameter",
    "SAMPLERS",
    "SWEEP_MODES",
    "Sweep",
    "SweepLock",
    "SweepOutput",
    "SweepSpec",
    "TABLE_METRICS",
    "load_sweep",
    "load_sweep_text",
    "run_chunk",
    "run_sweep",
]
# Loaded on first use: the CLI's argument parsing needs none of it.
__getattr__, __dir__ = lazy_exports(__name__, {k: f"{__name__}.{v}" for k, v in _WHERE.items()})

if TYPE_CHECKING:  # the same names, for type checkers and editors
    from scara_control.experiments.sweep.definition import Chunk, Sweep, load_sweep, load_sweep_text
    from scara_control.experiments.sweep.runner import SweepOutput, run_chunk, run_sweep
    from scara_control.experiments.sweep.spec import (
        DEFAULT_METRICS,
        DISTRIBUTIONS,
        SAMPLERS,
        SWEEP_MODES,
        TABLE_METRICS,
        Parameter,
        SweepSpec,
    )
    from scara_control.experiments.sweep.storage import SweepLock
