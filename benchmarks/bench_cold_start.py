"""Cold start: import time, first-call compile time and cached-load time of the compiled kernels.

Run: ``python benchmarks/bench_cold_start.py [--repeats N] [--scenario NAME ...]``.

Every scenario runs in fresh subprocesses with ``NUMBA_CACHE_DIR`` set to a new temporary
directory: the first process finds the cache empty and compiles ("cold", what a fresh machine
sees), a second process with the same directory loads what the first one wrote ("cached", every
later run). Inside each process the timed call is made twice; the first call minus the second is
the compile (or cache-load) overhead, the second is the run itself.

Scenarios:

* ``simulate``: ``import numpy``, ``numba``, ``scara_control`` (timed apart), then a 4 s thesis
  FSMC run (thesis plant);
* ``compute_metrics``: a run (untimed), then ``compute_metrics`` of its result;
* ``simulate_batch``: a batch of 4 FSMC runs of 0.5 s, nothing compiled before it;
* ``reproduce-like``: SMC, SMC-exp and FSMC on the thesis plant, metrics of each, a batch, the
  dynamics model's array methods and the fuzzy gain, in one process;
* ``reproduce``: ``scara reproduce`` itself (``reproduce(tmp, quiet=True)``; its figure workers
  are forked processes, whose compiles are not in the main process's events).

Each cold process also records numba's ``numba:compile`` events, giving the compile time per
function, inclusive and self (callees inlined by numba compile inside their caller).

Where numba keeps its cache (numba 0.68, ``numba/core/caching.py``): the first of
``NUMBA_CACHE_DIR`` (if set), ``__pycache__`` next to the source file (if writable), the user-wide
cache directory (``~/.cache/numba`` on Linux). An index entry is keyed by the source file's
content, the function's signature and the CPU name and features, so a cache filled on another CPU
model is not used.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

_CHILD = r"""
import json, sys, time
scenario = sys.argv[1]
out = {}
t0 = time.perf_counter()
import numpy
t1 = time.perf_counter()
import numba
from numba.core import event
t2 = time.perf_counter()
import scara_control as sc
from scara_control.sim.batch import simulate_batch
t3 = time.perf_counter()
out.update(import_numpy_s=t1 - t0, import_numba_s=t2 - t1, import_scara_control_s=t3 - t2, import_total_s=t3 - t0)
recorder = event.install_recorder("numba:compile")
rec = recorder.__enter__()

def twice(name, fn):
    for k in ("first", "second"):
        t = time.perf_counter(); fn(); out[f"{name}_{k}_s"] = time.perf_counter() - t

robot = sc.Robot.thesis()
plant = sc.ThesisDynamics(robot)
scen = sc.thesis_scenario()
fsmc = sc.FuzzySMC.thesis()
if scenario == "simulate":
    twice("simulate", lambda: sc.simulate(plant, fsmc, scen.reference, 4.0))
elif scenario == "compute_metrics":
    r = sc.simulate(plant, fsmc, scen.reference, 4.0)
    twice("compute_metrics", lambda: sc.compute_metrics(r))
elif scenario == "simulate_batch":
    twice("simulate_batch", lambda: simulate_batch(plant, [fsmc] * 4, scen.reference, 0.5))
elif scenario == "reproduce-like":
    def everything():
        for c in (sc.SMC.thesis(), sc.ExponentialSMC.thesis(), fsmc):
            sc.compute_metrics(sc.simulate(plant, c, scen.reference, 4.0))
        simulate_batch(plant, [fsmc] * 4, scen.reference, 0.5)
        q = numpy.zeros((10, 4))
        for m in (plant, sc.RigidBodyDynamics(robot)):
            m.mass_matrix(q); m.coriolis(q, q); m.gravity(q); m.forward(q, q, q); m.inverse(q, q, q)
        fsmc.scheduler.gain(numpy.ones(4))
    twice("reproduce_like", everything)
elif scenario == "reproduce":
    import tempfile
    from scara_control.experiments.reproduce import reproduce
    twice("reproduce", lambda: reproduce(tempfile.mkdtemp(), quiet=True))
recorder.__exit__(None, None, None)
# compile profile: inclusive and self time per compiled function (events nest on one thread)
stack, prof = [], {}
for ts, ev in rec.buffer:
    d = ev.data.get("dispatcher")
    name = f"{d.py_func.__module__}.{d.py_func.__qualname__}" if d is not None else "?"
    if ev.is_start:
        stack.append([name, ts, 0.0])
    elif stack:
        name, t0, children = stack.pop()
        dur = ts - t0
        p = prof.setdefault(name, [0.0, 0.0])
        p[0] += dur
        p[1] += dur - children
        if stack:
            stack[-1][2] += dur
out["compile_profile"] = sorted(([k, v[0], v[1]] for k, v in prof.items()), key=lambda r: -r[2])[:12]
out["compile_total_s"] = sum(v[1] for v in prof.values())  # self times add up to the total
print(json.dumps(out))
"""

SCENARIOS = ("simulate", "compute_metrics", "simulate_batch", "reproduce-like", "reproduce")


def run_child(scenario: str, cache_dir: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _CHILD, scenario], env=env, capture_output=True, text=True, check=True)
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["process_s"] = time.perf_counter() - t
    return out


def summary(runs: list[dict], key: str) -> dict:
    """Medians over the repeats; ``overhead_s``: first call minus second call (compile or cache load)."""
    s = {n: statistics.median(r[n] for r in runs) for n in runs[0] if n != "compile_profile"}
    s["overhead_s"] = statistics.median(r[f"{key}_first_s"] - r[f"{key}_second_s"] for r in runs)
    return s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="First-call compile time vs cached load of the compiled kernels.")
    ap.add_argument("--repeats", type=int, default=3, help="fresh cache directories per scenario (default 3)")
    ap.add_argument("--scenario", nargs="+", choices=SCENARIOS, default=list(SCENARIOS),
                    help="scenarios to run (default: all); the others keep their stored results")
    ap.add_argument("--out", default=str(HERE / "results" / "latest.json"),
                    help="JSON file to update (key 'cold_start'; other keys are kept)")
    args = ap.parse_args(argv)
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    results: dict = {"repeats": args.repeats, "loadavg_before": list(os.getloadavg()), "scenarios": {}}
    for scenario in args.scenario:
        cold, cached = [], []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as d:
                cold.append(run_child(scenario, d))
                cached.append(run_child(scenario, d))
        key = scenario.replace("-", "_")
        results["scenarios"][scenario] = {"cold": summary(cold, key), "cached": summary(cached, key),
                                          "cold_all": cold, "cached_all": cached}
        c, w = results["scenarios"][scenario]["cold"], results["scenarios"][scenario]["cached"]
        print(f"{scenario:16s} import numpy+numba+scara_control {c['import_total_s']:.2f} s "
              f"(scara_control alone {c['import_scara_control_s']:.2f}; cached {w['import_total_s']:.2f}); "
              f"first call {c[key + '_first_s']:.2f} s cold, {w[key + '_first_s']:.2f} s cached, "
              f"second call {c[key + '_second_s']:.3f} s -> compile {c['overhead_s']:.2f} s, "
              f"cache load {w['overhead_s']:.2f} s; numba compile events {c['compile_total_s']:.2f} s; "
              f"process {c['process_s']:.1f} / {w['process_s']:.1f} s")
        prof = cold[0]["compile_profile"]
        if prof:
            print("    compile time by function (first cold process; self / inclusive s): "
                  + ", ".join(f"{name.removeprefix('scara_control.')} {self_s:.2f}/{incl:.2f}"
                              for name, incl, self_s in prof[:6]))
    results["loadavg_after"] = list(os.getloadavg())
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = json.loads(out.read_text()) if out.exists() else {}
    kept = {k: v for k, v in doc.get("cold_start", {}).get("scenarios", {}).items() if k not in args.scenario}
    results["scenarios"] = {**kept, **results["scenarios"]}
    doc["cold_start"] = results
    out.write_text(json.dumps(doc, indent=2))
    print(f"updated {out} (key 'cold_start')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
