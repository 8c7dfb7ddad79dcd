"""``scara tune``: robust, multi-objective gain tuning on Optuna, resumable and parallel.

A tuning config is an experiment config with one controller plus ``[tune]`` (the gains' search
space, the objectives, constraints and sampler) and ``[uncertainty]`` (the uncertainty set, in
the sweep's parameter syntax). Every trial runs its gains on the whole training set in one
``simulate_batch`` call; the best trial and the Pareto set are re-run on held-out samples beside
the baseline gains. See docs/study_tuning.md.

* :mod:`.spec` reads and validates ``[tune]`` and ``[uncertainty]``;
  :mod:`.problem` builds the :class:`~.problem.Tuning` (the nominal experiment and both sample
  sets); :mod:`.objective` evaluates and scores gains; :mod:`.storage` opens the Optuna storage
  and tells stale trials; :mod:`.study` runs the Optuna study; :mod:`.validate` the Pareto set,
  the best trial and the held-out comparison; :mod:`.report` the files; :mod:`.cli` the command.

Optuna is imported only when a study runs, not by importing this package.
"""

from scara_control.experiments.tune.cli import add_tune_parser, cmd_tune

__all__ = ["add_tune_parser", "cmd_tune"]
