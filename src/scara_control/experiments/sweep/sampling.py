"""The parameter values of each sample of a sweep: a grid, a space-filling design, or i.i.d. draws.

A Monte Carlo sweep of ``d`` parameters and ``n`` samples draws its values through points ``u``
of the unit cube ``[0, 1)^d``, one column per parameter, mapped through each distribution's
inverse CDF ``F^-1`` (:meth:`Sampler.value`):

* ``uniform(a, b)``: ``a + u (b - a)``;
* ``loguniform(a, b)``: ``exp(ln a + u (ln b - ln a))``;
* ``normal(mu, sigma)``: ``mu + sigma Phi^-1(u)`` (``Phi^-1``: :func:`scipy.special.ndtri`);
* ``choice(v_0 .. v_{k-1})``: ``v_floor(k u)`` (each value with probability 1/k).

The points (``[sweep] sampler``):

* ``"sobol"`` (default): the first ``n`` points of a scrambled Sobol' sequence
  (:class:`scipy.stats.qmc.Sobol`, Owen scrambling seeded by the sweep seed). Space-filling:
  every parameter's range and every pair of ranges is covered evenly, so a small sweep does not
  by chance pair high payloads with low disturbances. The sequence is extensible: sample 7 is
  the same in a sweep of 10 or of 10 000 samples. (Its balance is best when ``n`` is a power
  of 2.)
* ``"lhs"``: a Latin hypercube of ``n`` points (:class:`scipy.stats.qmc.LatinHypercube`, seeded):
  each parameter's range cut into ``n`` equal strata, one point in each. The design is made for
  its ``n``: changing ``samples`` changes every sample.
* ``"random"``: independent draws, sample ``i`` from ``numpy.random.default_rng([seed, i, 0])``
  (the sampling of earlier versions; sample ``i`` depends on nothing else).

Every design is a function of ``(seed, n, parameters)`` alone: the same seed gives the same
samples, whatever the chunking and the scheduling. The noise seed of each sample
(``perturbations.seed``) is drawn apart, from ``SeedSequence([seed, i, 1])``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scara_control.experiments.sweep.spec import Parameter, SweepSpec

__all__ = ["Sampler", "inverse_cdf", "noise_seed"]

_DESIGN_STREAM = 2
"""Third entropy word of the design's seed: ``default_rng([seed, 0, 2])`` (0 and 1 are per-sample streams)."""
_EPS = 2.0**-53
"""Unit-cube points are clipped into [eps, 1 - eps], so that Phi^-1 stays finite."""


def inverse_cdf(p: Parameter, u: float) -> Any:
    """The value of parameter ``p`` at the unit-interval point ``u`` (module docstring)."""
    u = min(max(float(u), _EPS), 1.0 - _EPS)
    if p.distribution == "uniform":
        return p.low + u * (p.high - p.low)
    if p.distribution == "loguniform":
        return math.exp(math.log(p.low) + u * (math.log(p.high) - math.log(p.low)))
    if p.distribution == "normal":
        from scipy.special import ndtri

        return float(p.mean + p.std * ndtri(u))
    if p.distribution == "choice":
        return p.values[min(int(u * len(p.values)), len(p.values) - 1)]
    raise ValueError(f"{p.key}: a grid parameter has no distribution")


def _draw(p: Parameter, rng: np.random.Generator) -> Any:
    """One i.i.d. value of ``p`` (``sampler = "random"``); exactly one draw from ``rng``."""
    if p.distribution == "uniform":
        return float(rng.uniform(p.low, p.high))
    if p.distribution == "loguniform":
        return float(math.exp(rng.uniform(math.log(p.low), math.log(p.high))))
    if p.distribution == "normal":
        return float(rng.normal(p.mean, p.std))
    if p.distribution == "choice":
        return p.values[int(rng.integers(len(p.values)))]
    raise ValueError(f"{p.key}: a grid parameter is not drawn")


def noise_seed(seed: int, sample: int) -> int:
    """``perturbations.seed`` of sample ``sample``: the same for every controller (common random
    numbers), different between samples, a function of (sweep seed, sample) only."""
    return int(np.random.SeedSequence([seed, sample, 1]).generate_state(1, np.uint32)[0])


class Sampler:
    """The values of every sample of a sweep spec (module docstring). The design is computed once."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self._design: np.ndarray | None = None

    def design(self) -> np.ndarray:
        """The unit-cube points, shape ``(samples, parameters)`` (``"sobol"`` and ``"lhs"``)."""
        if self._design is None:
            spec = self.spec
            d, n = len(spec.parameters), spec.samples
            rng = np.random.default_rng([spec.seed, 0, _DESIGN_STREAM])
            if d == 0:
                self._design = np.empty((n, 0))
            else:
                from scipy.stats import qmc

                if spec.sampler == "sobol":
                    m = max(0, math.ceil(math.log2(n)))
                    self._design = qmc.Sobol(d, scramble=True, seed=rng).random_base2(m)[:n]
                else:
                    self._design = qmc.LatinHypercube(d, seed=rng).random(n)
        return self._design

    def values(self, sample: int) -> dict[str, Any]:
        """The swept values of parameter set ``sample`` (as in the tables), by key."""
        spec = self.spec
        if not 0 <= sample < spec.samples:
            raise ValueError(f"sample must be in 0..{spec.samples - 1}, got {sample}")
        params = spec.parameters
        if spec.mode == "grid":
            index = np.unravel_index(sample, spec.grid_shape)
            return {p.key: p.values[int(i)] for p, i in zip(params, index, strict=True)}
        if spec.sampler == "random":
            rng = np.random.default_rng([spec.seed, sample, 0])
            return {p.key: _draw(p, rng) for p in params}
        row = self.design()[sample]
        return {p.key: inverse_cdf(p, u) for p, u in zip(params, row, strict=True)}
