"""Evaluating gains on an uncertainty set in one ``simulate_batch`` call, and scoring the runs.

* :class:`SampleSet`: the experiments of the samples of one uncertainty set (plant, controller
  model, perturbations and start per sample), which share the reference, the timing, the metric
  window and the control law - so that every evaluation is one
  :func:`~scara_control.sim.batch.simulate_batch` call.
* :meth:`SampleSet.controllers`: the controller of every sample with given gains. The gains go
  through the config layer (:meth:`~scara_control.experiments.config.Experiment.with_overrides`
  on the nominal experiment), and each sample's controller is that controller with the sample's
  own model. This is exact when the samples differ from the nominal experiment only in the
  controller's model, which :meth:`SampleSet.build` checks (the compiled arrays of every sample's
  baseline controller must equal those of the nominal one given that sample's model); otherwise
  each sample's controller is built through the config layer.
* :class:`Scorer`: objectives and constraints of :mod:`.spec` applied to an :class:`Evaluation`,
  giving a :class:`Score` (objective values, per-sample values, feasibility and its reason).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_control.experiments.config import ConfigError, Experiment
from scara_control.model.params import JOINT_NAMES

__all__ = ["Evaluation", "SampleSet", "Score", "Scorer", "INFEASIBLE_VALUE", "baseline_means"]

INFEASIBLE_VALUE = 1e30
"""The objective value reported to Optuna for a trial whose runs diverged or whose gains were
refused (its metrics mean nothing). TPE and NSGA-II rank such trials by their constraint values
instead; CMA-ES, which has no constraint handling in Optuna, sees this penalty."""


@dataclass(frozen=True)
class Evaluation:
    """The runs of one set of gains on every sample of a :class:`SampleSet`.

    ``metrics[i, m, j]``: sample i, metric ``names[m]``, joint j. ``error`` is the config layer's
    message when the gains were refused (then there are no runs and the arrays are empty).
    """

    metrics: np.ndarray
    names: tuple[str, ...]
    ok: np.ndarray
    fail_time: np.ndarray
    messages: tuple[str, ...]
    error: str = ""

    def metric(self, name: str) -> np.ndarray:
        """Values of one metric, shape (n_samples, 4)."""
        return self.metrics[:, self.names.index(name), :]

    def failure(self) -> str:
        """Why the evaluation is unusable (gains refused, runs diverged), or an empty string."""
        if self.error:
            return f"gains refused: {self.error}"
        bad = np.flatnonzero(~self.ok)
        if not bad.size:
            return ""
        i = int(bad[0])
        return (f"{bad.size} of {self.ok.size} runs diverged; first: sample {i} at t = {self.fail_time[i]:.4g} s "
                f"({self.messages[i]})")


def _same_pack(a: Any, b: Any) -> bool:
    pa, pb = a.pack(), b.pack()
    return all(np.array_equal(x, y) for x, y in zip(pa, pb, strict=True))


@dataclass(frozen=True, eq=False)
class SampleSet:
    """The samples of one uncertainty set, ready for one batch per evaluation (module docstring).

    Attributes
    ----------
    name : str
        ``"training"`` or ``"held-out"``.
    nominal : Experiment
        The experiment as written (its controller holds the baseline gains).
    experiments : tuple of Experiment
        One per sample.
    overrides : tuple of dict
        The config changes of each sample (:meth:`~scara_control.experiments.sweep.Sweep.sample_overrides`).
    model_only : bool
        The samples differ from the nominal experiment only in the controller's model (the fast path).
    seed : int or None
        The seed the samples were drawn with (None: the nominal case alone).
    labels : tuple of str
        What varies: ``key ~ distribution`` per uncertain parameter.
    sampler : str or None
        How the samples were drawn (``[sweep] sampler``; None: the nominal case alone).
    """

    name: str
    nominal: Experiment
    experiments: tuple[Experiment, ...]
    overrides: tuple[dict[str, Any], ...]
    model_only: bool
    seed: int | None = None
    labels: tuple[str, ...] = ()
    sampler: str | None = None

    @classmethod
    def build(cls, name: str, nominal: Experiment, experiments: Sequence[Experiment],
              overrides: Sequence[Mapping[str, Any]], *, seed: int | None = None,
              labels: Sequence[str] = (), sampler: str | None = None) -> SampleSet:
        """Check that the samples can share one batch and whether the fast path applies.

        Raises ``ValueError`` naming the first sample that changes the reference, the timing, the
        metric window, the plant kind, the joint limits or the control law.
        """
        base = nominal.controllers[0]
        lo, hi = nominal.plant.robot.limits
        checks = (
            ("t_final (simulation.t_final)", lambda e: e.t_final == nominal.t_final),
            ("timing ([simulation])", lambda e: e.options == nominal.options),
            ("metric window ([metrics])", lambda e: e.metrics == nominal.metrics),
            ("reference ([reference])", lambda e: e.raw.get("reference") == nominal.raw.get("reference")),
            ("plant model (plant.model)", lambda e: e.plant.kind == nominal.plant.kind),
            ("joint limits (robot.q_min, robot.q_max)",
             lambda e: np.array_equal(e.plant.robot.limits[0], lo) and np.array_equal(e.plant.robot.limits[1], hi)),
            ("control law", lambda e: e.controllers[0].law_signature() == base.law_signature()),
        )
        for i, e in enumerate(experiments):
            for what, same in checks:
                if not same(e):
                    raise ValueError(f"{name} sample {i} changes the {what}; the samples of a tuning run must "
                                     "share the reference, the timing, the metric window and the control law "
                                     "(every trial is one simulate_batch call)")
        model_only = all(_same_pack(base.replace(model=e.controllers[0].model), e.controllers[0])
                         for e in experiments)
        return cls(name, nominal, tuple(experiments), tuple(dict(o) for o in overrides), model_only, seed,
                   tuple(labels), sampler)

    def __len__(self) -> int:
        return len(self.experiments)

    def controllers(self, overrides: Mapping[str, Any]) -> list[Any]:
        """The controller of every sample with the gains ``overrides`` (config paths); raises
        :class:`~scara_control.experiments.config.ConfigError` if the config layer refuses them."""
        if self.model_only:
            c0 = self.nominal.with_overrides(overrides).controllers[0] if overrides else self.nominal.controllers[0]
            return [c0.replace(model=e.controllers[0].model) for e in self.experiments]
        return [e.with_overrides(overrides).controllers[0] if overrides else e.controllers[0]
                for e in self.experiments]

    def evaluate(self, candidates: Sequence[Mapping[str, Any]], *, n_threads: int | None = None) -> list[Evaluation]:
        """Run every candidate (config changes of the gains; ``{}`` is the baseline) on every sample,
        all in one :func:`~scara_control.sim.batch.simulate_batch` call."""
        from scara_control.sim.batch import simulate_batch

        built: list[list[Any] | str] = []
        for ov in candidates:
            try:
                built.append(self.controllers(ov))
            except ConfigError as exc:
                built.append(str(exc).removeprefix(f"{self.nominal.source}: "))
        valid = [b for b in built if not isinstance(b, str)]
        n = len(self)
        br = None
        if valid:
            e0 = self.nominal
            k = len(valid)
            br = simulate_batch([e.plant for e in self.experiments] * k, [c for b in valid for c in b], e0.reference,
                                e0.t_final, options=e0.options, metrics=e0.metrics,
                                q0=np.array([e.q0 for e in self.experiments] * k),
                                qd0=np.array([e.qd0 for e in self.experiments] * k),
                                perturbations=[e.perturbations for e in self.experiments] * k, n_threads=n_threads)
            messages = br.status_messages()
        out: list[Evaluation] = []
        slot = 0
        for b in built:
            if isinstance(b, str):
                out.append(Evaluation(np.empty((0, 0, 4)), (), np.empty(0, bool), np.empty(0), (), error=b))
                continue
            rows = slice(slot * n, (slot + 1) * n)
            slot += 1
            out.append(Evaluation(br.metrics[rows].copy(), tuple(br.names), br.ok[rows].copy(),
                                  br.fail_time[rows].copy(), tuple(messages[rows])))
        return out


def baseline_means(evaluation: Evaluation, objectives: Sequence[Any]) -> list[np.ndarray | None]:
    """Per objective, the baseline's per-joint mean of its metric over the completed training runs
    (the normalisation ``r_j`` of :class:`~.spec.Objective`), or None when not normalised.

    Raises ``ValueError`` (naming the objective and joint) when a weighted joint's mean is not a
    positive finite number: the objective could not be normalised by it.
    """
    out: list[np.ndarray | None] = []
    if evaluation.error:
        raise ValueError(f"the baseline's gains are refused: {evaluation.error}")
    if not evaluation.ok.any():
        raise ValueError(f"the baseline diverged on every training sample ({evaluation.failure()}); a normalised "
                         "objective needs its values: set normalize = false in tune.objectives")
    for k, o in enumerate(objectives):
        if not o.normalize:
            out.append(None)
            continue
        m = evaluation.metric(o.metric)[evaluation.ok]
        ref = np.mean(m, axis=0)
        for j, w in enumerate(o.weights):
            if w != 0 and not (math.isfinite(ref[j]) and ref[j] > 0):
                raise ValueError(f"tune.objectives[{k}] ({o.name}): the baseline's mean {o.metric} on "
                                 f"{JOINT_NAMES[j]} is {ref[j]:.4g}, so the objective cannot be normalised by it; "
                                 "set normalize = false (and weights), or a weight of 0 for that joint")
        out.append(ref)
    return out


@dataclass(frozen=True)
class Score:
    """An evaluation scored.

    Attributes
    ----------
    values : tuple of float
        The objectives (:data:`INFEASIBLE_VALUE`, signed by the direction, when the runs diverged
        or the gains were refused).
    per_sample : tuple of ndarray
        Per objective, its value on each sample (``v_i``; empty without runs).
    feasible : bool
    reason : str
        Why the trial is infeasible (empty when feasible).
    constraints : tuple of float
        Optuna's constraint values (feasible when all <= 0): gains refused (1 or 0), fraction of
        diverged runs, a NaN objective (1 or 0), then each ``[[tune.constraints]]``'s largest
        relative excess.
    """

    values: tuple[float, ...]
    per_sample: tuple[np.ndarray, ...]
    feasible: bool
    reason: str
    constraints: tuple[float, ...]


@dataclass(frozen=True)
class Scorer:
    """Objectives and constraints (:mod:`.spec`) with the baseline's normalisation ``refs``."""

    objectives: tuple[Any, ...]
    constraints: tuple[Any, ...]
    refs: tuple[np.ndarray | None, ...]

    def constraint_names(self) -> tuple[str, ...]:
        """Names of the values of :attr:`Score.constraints`."""
        return ("gains_refused", "diverged_fraction", "nan_objective",
                *(f"constraint{k}_{c.metric}" for k, c in enumerate(self.constraints)))

    def _penalty(self) -> tuple[float, ...]:
        return tuple(INFEASIBLE_VALUE if o.direction == "minimize" else -INFEASIBLE_VALUE for o in self.objectives)

    def score(self, ev: Evaluation) -> Score:
        n_c = len(self.constraints)
        if ev.error:
            return Score(self._penalty(), tuple(np.empty(0) for _ in self.objectives), False, ev.failure(),
                         (1.0, 1.0, 1.0) + (1.0,) * n_c)
        per = tuple(o.per_sample(ev.metric(o.metric), ref) for o, ref in zip(self.objectives, self.refs, strict=True))
        diverged = float(np.mean(~ev.ok))
        reasons = [ev.failure()] if diverged > 0 else []
        values = tuple(float(o.aggregate(v)) for o, v in zip(self.objectives, per, strict=True))
        nan_objective = 0.0
        if not diverged:
            for o, v, x in zip(self.objectives, per, values, strict=True):
                if not math.isfinite(x):
                    bad = int(np.flatnonzero(~np.isfinite(v))[0]) if np.any(~np.isfinite(v)) else 0
                    reasons.append(f"objective {o.name} is {x} ({o.metric} is not finite on sample {bad})")
                    nan_objective = 1.0
        limits = []
        for c in self.constraints:
            excess, why = c.check(ev.metric(c.metric))
            limits.append(excess)
            if why:
                reasons.append(why)
        feasible = not reasons
        if diverged or nan_objective:
            values = self._penalty()
        return Score(values, per, feasible, "; ".join(reasons), (0.0, diverged, nan_objective, *limits))
