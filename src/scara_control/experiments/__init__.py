"""Experiments: TOML configs made into runs, their files, sweeps and the thesis's reproduction.

Packages and modules, one job each: :mod:`.config` (reading, validating and building a config
into an :class:`~scara_control.experiments.config.Experiment`), :mod:`.run` (``scara simulate``'s
runs and files), :mod:`.sweep` (Monte Carlo and grid sweeps on Dask), :mod:`.reproduce`
(``scara reproduce``), :mod:`.catalog` (``scara presets``), :mod:`.demo`, :mod:`.interrupt`
(runs that Ctrl-C can stop). Nothing is imported here: each is loaded when used.
"""
