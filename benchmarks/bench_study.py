"""Time of the shipped 1000-run study, ``studies/payload_and_disturbance.toml``, in one process.

Run: ``python benchmarks/bench_study.py [--repeats N] [--chunk-size N] [--kernels soa,scalar]``.

Every chunk of the study (runs of one controller) goes through
:meth:`~scara_control.experiments.sweep.definition.Sweep.run_chunk`, on all CPUs, as
``scara sweep --local`` runs it; the time is split into the simulation (the
:func:`~scara_control.sim.batch.simulate_batch` calls, their ``meta["wall_time_s"]``) and the rest
(building each run's experiment from the config, the rows). With ``--kernels soa,scalar`` each
repeat runs the whole study once with the vectorised batch kernel and once with the previous
scalar path (the single-run kernel on each run), so that the ratio of the two is measured in one
process, on the same mix of the shared host's phases. Medians of ``--repeats`` (default 3) after
a warm-up; the CPU model and the load are printed beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from unittest import mock

HERE = Path(__file__).resolve().parent
STUDY = HERE.parent / "studies" / "payload_and_disturbance.toml"
sys.path.insert(0, str(HERE))

from bench_latency import cpu_model  # noqa: E402  (the benchmarks' one lscpu reader)


def run_study(sweep, kernel: str) -> tuple[float, float]:
    """``(wall, simulation)`` seconds of every chunk of ``sweep`` run with batch ``kernel``."""
    from scara_control.sim import batch

    sim = [0.0]
    original = batch.simulate_batch

    def timed(*args, **kwargs):
        kwargs.setdefault("kernel", kernel)
        out = original(*args, **kwargs)
        sim[0] += out.meta["wall_time_s"]
        return out

    t = time.perf_counter()
    with mock.patch.object(batch, "simulate_batch", timed):
        for chunk in sweep.chunks():
            sweep.run_chunk(chunk.run_ids, n_threads=os.cpu_count())
    return time.perf_counter() - t, sim[0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk-size", type=int, default=None, help="override [sweep] chunk_size")
    ap.add_argument("--kernels", default="soa", help="comma-separated: soa, scalar")
    args = ap.parse_args(argv)
    from scara_control.experiments.sweep.definition import load_sweep

    overrides = {} if args.chunk_size is None else {"sweep.chunk_size": args.chunk_size}
    sweep = load_sweep(STUDY, overrides=overrides)
    kernels = [k.strip() for k in args.kernels.split(",") if k.strip()]
    print(f"machine: {cpu_model()}, {os.cpu_count()} CPUs; load {os.getloadavg()[0]:.2f}")
    print(f"study: {STUDY.name}, {sweep.n_runs} runs, {len(sweep.chunks())} chunks of <= {sweep.spec.chunk_size}")
    for k in kernels:  # warm-up: compile or load the kernels
        small = load_sweep(STUDY, overrides={**overrides, "sweep.samples": 2, "simulation.t_final": 0.01})
        run_study(small, k)
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in kernels}
    for i in range(args.repeats):
        for k in kernels:
            times[k].append(run_study(sweep, k))
        print(f"  repeat {i + 1}/{args.repeats} done", flush=True)
    med = {}
    for k in kernels:
        wall = statistics.median(w for w, _ in times[k])
        sim = statistics.median(s for _, s in times[k])
        med[k] = sim
        print(f"{k:7s} kernel: whole study {wall:.2f} s, of which simulation {sim:.2f} s "
              f"(fastest {min(s for _, s in times[k]):.2f} s), the rest {wall - sim:.2f} s")
    if "soa" in med and "scalar" in med:
        print(f"simulation, scalar / soa: {med['scalar'] / med['soa']:.2f}x")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
