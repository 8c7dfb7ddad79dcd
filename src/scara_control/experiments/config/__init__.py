"""Experiments described in TOML: parsing and validation into ready-to-run objects.

:func:`load_config` reads a file, :func:`load_config_text` a string, :func:`load_preset` one of the
package presets (:data:`PRESETS`: the thesis's experiments) and :func:`build_experiment` an
already parsed dict. Each returns an :class:`Experiment` whose robot, plant, controllers (with
their own models), reference, initial state, perturbations and options are built and validated
when it is loaded, so a bad value fails before anything runs. :data:`EXAMPLE_CONFIG` (what
``scara init`` writes) documents every key.

Every problem raises :class:`ConfigError`, one line naming the file and the key path::

    config.toml: controllers[2].K: K[3] must be positive, got -1
    config.toml: controllers[0].lamda: unknown key (did you mean 'lam'?)

Types are checked here (numbers, 4-vectors, choices); values by the objects' own constructors,
whose ``ValueError`` is re-raised with the key path in front. Unknown keys are errors.
:func:`apply_overrides` changes dotted paths (``"controllers[*].gravity"``) of the raw dict
before validation. Running lives in :mod:`scara_control.experiments.run`.

Modules, one job each: :mod:`.schema` (typed reading, the error type), :mod:`.overrides` (the
``--set`` language), :mod:`.robot`, :mod:`.controllers`, :mod:`.reference` and :mod:`.sections`
(the builders of each table), :mod:`.experiment` (:class:`Experiment`), :mod:`.loading` (files,
presets, the example).
"""

from typing import TYPE_CHECKING

from scara_control._lazy import lazy_exports

_WHERE = {
    "ConfigError": "schema",
    "Experiment": "experiment",
    "build_experiment": "experiment",
    "file_stem": "experiment",
    "plain_data": "experiment",
    "EXAMPLE_CONFIG": "loading",
    "PRESETS": "loading",
    "load_config": "loading",
    "load_config_text": "loading",
    "load_preset": "loading",
    "read_config_file": "loading",
    "apply_overrides": "overrides",
    "parse_overrides": "overrides",
}
__all__ = [
    "ConfigError",
    "EXAMPLE_CONFIG",
    "Experiment",
    "PRESETS",
    "apply_overrides",
    "build_experiment",
    "file_stem",
    "load_config",
    "load_config_text",
    "load_preset",
    "parse_overrides",
    "plain_data",
    "read_config_file",
]
# Loaded on first use, so that a ConfigError or the --set parser costs no compiled kernels.
__getattr__, __dir__ = lazy_exports(__name__, {k: f"{__name__}.{v}" for k, v in _WHERE.items()})

if TYPE_CHECKING:  # the same names, for type checkers and editors
    from scara_control.experiments.config.experiment import Experiment, build_experiment, file_stem, plain_data
    from scara_control.experiments.config.loading import (
        EXAMPLE_CONFIG,
        PRESETS,
        load_config,
        load_config_text,
        load_preset,
        read_config_file,
    )
    from scara_control.experiments.config.overrides import apply_overrides, parse_overrides
    from scara_control.experiments.config.schema import ConfigError
