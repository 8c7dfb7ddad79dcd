"""A tuning problem: the nominal experiment, the validated spec and the two uncertainty sets.

:func:`load_tuning` / :func:`load_tuning_text` read a tuning config (:mod:`.spec`) and return a
:class:`Tuning`. Its uncertainty sets are drawn by the sweep's Monte Carlo sampler
(:func:`scara_control.experiments.sweep.load_sweep_text` with ``[sweep] parameters`` = the
``[[uncertainty.parameters]]``): the training set with ``[uncertainty] seed``, the held-out set
with ``holdout_seed``. Sample ``s`` of a set is a function of (parameters, seed, s) alone, and
no held-out sample equals a training sample (checked when the sets are built). Without
``[uncertainty]`` the training set is the nominal experiment and there is no held-out set.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from scara_control.experiments.config import (
    ConfigError,
    Experiment,
    apply_overrides,
    build_experiment,
    plain_data,
    read_config_file,
)
from scara_control.experiments.config.schema import parse_toml, suggest
from scara_control.experiments.tune.objective import SampleSet
from scara_control.experiments.tune.spec import TuneSpec, read_spec

__all__ = ["Tuning", "load_tuning", "load_tuning_text", "TUNING_TABLES"]

TUNING_TABLES = ("tune", "uncertainty")
"""Top-level tables a tuning config adds to an experiment config."""


@dataclass(frozen=True, eq=False)
class Tuning:
    """A validated tuning problem.

    Attributes
    ----------
    source, text : str
        File it came from (error messages) and its text; ``overrides``: the ``--set`` changes.
    config : dict
        The parsed config after ``overrides``, ``[tune]`` and ``[uncertainty]`` included.
    base_raw : dict
        The experiment part (without ``[tune]`` and ``[uncertainty]``).
    nominal : Experiment
        The experiment as written: its one controller, with the configured gains, is the baseline.
    spec : TuneSpec
    """

    source: str
    text: str
    overrides: dict[str, Any]
    config: dict[str, Any]
    base_raw: dict[str, Any]
    nominal: Experiment
    spec: TuneSpec
    _sets: dict[str, SampleSet] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return self.nominal.name

    @property
    def controller(self) -> Any:
        """The baseline controller (nominal model)."""
        return self.nominal.controllers[0]

    def fingerprint(self) -> dict[str, Any]:
        """What identifies the study: the whole config after ``--set`` but ``tune.trials`` (the
        number of trials may grow when a study is resumed) and ``[output]``."""
        config = plain_data(self.config)
        config.pop("output", None)
        config.get("tune", {}).pop("trials", None)
        return config

    def training_set(self) -> SampleSet:
        """The training samples (built once)."""
        return self._set("training")

    def holdout_set(self) -> SampleSet | None:
        """The held-out samples (built once), or None without an uncertainty set."""
        return None if self.spec.uncertainty is None else self._set("held-out")

    def _set(self, which: str) -> SampleSet:
        if which not in self._sets:
            self._sets[which] = self._build_set(which)
            if which == "held-out":
                _check_disjoint(self.source, self._sets[which], self.training_set())
        return self._sets[which]

    def _build_set(self, which: str) -> SampleSet:
        unc = self.spec.uncertainty
        if unc is None:
            return SampleSet.build(which, self.nominal, [self.nominal], [{}])
        from scara_control.experiments.sweep import load_sweep_text

        samples, seed = (unc.samples, unc.seed) if which == "training" else (unc.holdout_samples, unc.holdout_seed)
        table: dict[str, Any] = {"mode": "monte-carlo", "samples": samples, "seed": seed,
                                 "parameters": [dict(p) for p in unc.parameters]}
        if unc.sampler is not None:
            table["sampler"] = unc.sampler
        raw = {**self.base_raw, "sweep": table}
        label = "uncertainty" if which == "training" else "uncertainty (held-out)"
        try:
            sweep = load_sweep_text(tomli_w.dumps(raw), self.source, check_samples=False)
            overrides = [sweep.sample_overrides(s) for s in range(samples)]
        except ConfigError as exc:
            raise ConfigError(_as_uncertainty(str(exc), self.source, label)) from None
        experiments = []
        for s, ov in enumerate(overrides):
            try:
                experiments.append(sweep.experiment_for(s))
            except ConfigError as exc:
                shown = ", ".join(f"{k} = {json.dumps(plain_data(v))}" for k, v in ov.items())
                message = str(exc).removeprefix(f"{self.source}: ")
                raise ConfigError(f"{self.source}: {label} sample {s} ({shown}): {message}") from None
        try:
            return SampleSet.build(which, self.nominal, experiments, overrides, seed=seed,
                                   labels=[f"{p.key} ~ {p.label()}" for p in sweep.spec.parameters],
                                   sampler=sweep.spec.sampler)
        except ValueError as exc:
            raise ConfigError(f"{self.source}: uncertainty: {exc}") from None


def _as_uncertainty(message: str, source: str, label: str) -> str:
    """A sweep loader's message about ``sweep.*`` as one about ``uncertainty.*``."""
    prefix = f"{source}: "
    body = message.removeprefix(prefix)
    for old, new in (("sweep.", "uncertainty."), ("sweep sample", f"{label} sample"), ("sweep:", "uncertainty:")):
        if body.startswith(old):
            body = new + body[len(old):]
            break
    return prefix + body


def _check_disjoint(source: str, holdout: SampleSet, training: SampleSet) -> None:
    """No held-out sample is a training sample (the same parameter values and noise seed)."""
    seen = {json.dumps(plain_data(ov), sort_keys=True): i for i, ov in enumerate(training.overrides)}
    for k, ov in enumerate(holdout.overrides):
        token = json.dumps(plain_data(ov), sort_keys=True)
        if token in seen:
            raise ConfigError(f"{source}: uncertainty: held-out sample {k} is training sample {seen[token]} "
                              "(a discrete uncertainty set without noise can repeat samples); add a continuous "
                              "parameter or a noise, or change holdout_seed")


def load_tuning_text(text: str, source: str = "<string>", *, overrides: Mapping[str, Any] | None = None) -> Tuning:
    """Read and validate a tuning config from TOML text (``source`` names it in error messages).

    ``overrides`` (``--set``) apply to the whole config, ``[tune]`` included
    (``{"tune.trials": 20}``). The uncertainty sets are built when first asked for.
    """
    raw = parse_toml(text, source)
    overrides = dict(overrides or {})
    if overrides:
        raw = apply_overrides(raw, overrides)
    for key in raw:
        if key not in TUNING_TABLES and suggest(key, TUNING_TABLES):
            raise ConfigError(f"{source}: {key}: unknown key{suggest(key, TUNING_TABLES)}")
    base_raw = {k: v for k, v in raw.items() if k not in TUNING_TABLES}
    default_name = Path(source).stem if source and not source.startswith("<") else "tuning"
    nominal = build_experiment(base_raw, source=source, default_name=default_name)
    n = len(nominal.controllers)
    if n != 1:
        raise ConfigError(f"{source}: controllers: a tuning config has exactly one [[controllers]] table (the law "
                          f"to tune, with its baseline gains), got {n}")
    if nominal.options.integrator == "adaptive":
        raise ConfigError(f"{source}: simulation.integrator: tuning needs a fixed-step integrator (\"rk4\" or "
                          "\"euler\"), got \"adaptive\"")
    spec = read_spec(source, raw, nominal)
    return Tuning(source=source, text=text, overrides=overrides, config=raw, base_raw=base_raw, nominal=nominal,
                  spec=spec)


def load_tuning(path: str | Path, *, overrides: Mapping[str, Any] | None = None) -> Tuning:
    """Read and validate the tuning config in the TOML file ``path`` (see :func:`load_tuning_text`)."""
    return load_tuning_text(read_config_file(path), str(path), overrides=overrides)
