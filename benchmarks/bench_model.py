"""Cost of one dynamics call from Python: ``mass_matrix`` and ``forward``, single state and a
batch of 1000, for both models.

Run: ``python benchmarks/bench_model.py``. Medians of 7 repeats of ``timeit`` loops, in us per call
(and per state for the batch). A single call's cost is mostly Python: argument validation and the
numba dispatch; the batch shows the compiled cost per state.
"""

from __future__ import annotations

import os
import statistics
import timeit

import numpy as np

from scara_control import RigidBodyDynamics, Robot, ThesisDynamics


def per_call(stmt, number: int) -> float:
    times = timeit.repeat(stmt, number=number, repeat=7)
    return statistics.median(times) / number * 1e6


def main() -> None:
    rng = np.random.default_rng(0)
    robot = Robot.thesis()
    lo, hi = robot.limits
    q1 = rng.uniform(lo, hi)
    Q = rng.uniform(lo, hi, (1000, 4))
    QD = rng.normal(0, 1, (1000, 4))
    TAU = rng.normal(0, 10, (1000, 4))
    print(f"load {os.getloadavg()[0]:.2f}; us per call (batch: per call and per state)")
    for model in (RigidBodyDynamics(robot), ThesisDynamics(robot)):
        model.mass_matrix(Q)
        model.forward(Q, QD, TAU)
        mm1 = per_call(lambda m=model: m.mass_matrix(q1), 20000)
        fw1 = per_call(lambda m=model: m.forward(q1, QD[0], TAU[0]), 20000)
        mmb = per_call(lambda m=model: m.mass_matrix(Q), 200)
        fwb = per_call(lambda m=model: m.forward(Q, QD, TAU), 200)
        for what, single, batch in (("mass_matrix", mm1, mmb), ("forward", fw1, fwb)):
            print(f"{model.name:10s} {what:11s} single {single:6.2f} us | batch(1000) {batch:7.1f} us = "
                  f"{batch:5.1f} ns/state")


if __name__ == "__main__":
    main()
