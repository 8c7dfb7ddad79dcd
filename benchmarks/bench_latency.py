"""Interactive latency: start-up of the ``scara`` command and of the package, a short simulation
end to end, the fixed cost of one ``simulate()`` call, and (optionally) ``scara reproduce``.

Run: ``python benchmarks/bench_latency.py [--repeats N] [--reproduce [--reproduce-repeats N]] [--json FILE]
[--breakdown]``.

Every figure except ``simulate()`` is the median wall time of ``--repeats`` fresh processes (each
started with ``subprocess``, timed from the parent, so interpreter start-up and shutdown are
included), measured in one run beside ``python -c "import numpy"``, the unit of the "x numpy"
column; the commands take turns, one process of each per round:

* ``import numpy``: ``python -c "import numpy"``;
* ``scara --version``: the installed console script;
* ``import scara_control``: ``python -c "import scara_control"``;
* ``scara simulate`` (warm): a 0.1 s thesis FSMC run with ``--no-plots --quiet`` (and without
  ``--quiet``: the progress bar and summary table), its numba caches filled by an untimed run first;
* ``simulate()`` fixed cost: in one process, after a warm-up, the median of ``--calls`` calls of
  ``simulate(plant, FSMC, thesis_reference(), 0.001)`` (11 control samples);
* ``scara reproduce`` (with ``--reproduce``): cold (``NUMBA_CACHE_DIR`` a new, empty folder: every
  kernel compiled, as on a fresh install) and then warm (the same folder, filled), with
  ``--quiet`` into a temporary folder; ``--reproduce-repeats`` such pairs (a new folder each), the
  medians; then ``reproduce(t_final=0.5)`` in a fresh process, warm, its own stage times
  (simulations, and figures finished after the simulations), the medians of as many processes.

Child processes run with Python's bytecode cache on (``PYTHONDONTWRITEBYTECODE`` removed from
their environment), as after ``pip install``, which compiles every module: the sandbox this project
is developed in sets that variable, and each fresh process then compiles the package's sources
again (about 0.07 s of the warm ``scara simulate``, measured); the untimed first run writes the
caches of a checkout.

``--breakdown`` adds the largest cumulative imports of the warm ``scara simulate`` (``python -X
importtime``): what the remaining start-up is spent on. The CPU model (``lscpu``) and the load
average are printed with the table; the machine is shared, so compare ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FSMC_SHORT = """\
name = "latency"
[[controllers]]
type = "FSMC"
preset = "thesis"
[simulation]
t_final = 0.1
[output]
plots = []
"""

_SIMULATE_OVERHEAD = r"""
import json, sys, time, statistics
from scara_control import FuzzySMC, ThesisDynamics, Robot, simulate, thesis_reference
plant = ThesisDynamics(Robot.thesis())
ctrl = FuzzySMC.thesis(plant)
ref = thesis_reference()
for _ in range(20):
    simulate(plant, ctrl, ref, 0.001)
times = []
for _ in range(int(sys.argv[1])):
    t = time.perf_counter()
    simulate(plant, ctrl, ref, 0.001)
    times.append(time.perf_counter() - t)
print(json.dumps({"median_s": statistics.median(times), "min_s": min(times)}))
"""


_REPRODUCE_STAGES = r"""
import json, sys, tempfile
from scara_control.experiments.reproduce import reproduce
out = reproduce(tempfile.mkdtemp(), quiet=True, t_final=float(sys.argv[1]))
print(json.dumps(out.timings))
"""


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        m = re.search(r"Model name:\s*(.+)", out)
        if m:
            return m.group(1).strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def load_average() -> str:
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "unknown"


def scara_command() -> list[str]:
    script = Path(sys.executable).with_name("scara")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "scara_control.cli"]


def child_env(**extra: str) -> dict[str, str]:
    """The environment of a timed process: this one's, with the bytecode cache on."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, **extra}


def wall(cmd: list[str], *, env: dict[str, str] | None = None, cwd: str | None = None) -> float:
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=child_env() if env is None else env, cwd=cwd)
    elapsed = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    return elapsed


def median_walls(cmds: dict[str, list[str]], repeats: int) -> dict[str, float]:
    """The median wall time of each command, the commands taking turns (one of each per round):
    a host that slows down or speeds up during the run moves every figure alike, not one."""
    times: dict[str, list[float]] = {what: [] for what in cmds}
    for _ in range(repeats):
        for what, cmd in cmds.items():
            times[what].append(wall(cmd))
    return {what: statistics.median(ts) for what, ts in times.items()}


def import_breakdown(cmd: list[str], top: int = 12) -> list[tuple[str, float]]:
    """The ``top`` largest top-level cumulative imports (s) of ``cmd`` run under ``-X importtime``."""
    proc = subprocess.run([sys.executable, "-X", "importtime", *cmd], capture_output=True, text=True, env=child_env())
    rows = []
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \| ( *)(\S+)", line)
        if m and not m.group(2):  # imports made by the program itself (each with what it pulled in)
            rows.append((m.group(3), int(m.group(1)) / 1e6))
    return sorted(rows, key=lambda r: -r[1])[:top]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7, help="fresh processes per figure (default 7)")
    ap.add_argument("--calls", type=int, default=2000, help="simulate() calls for its fixed cost (default 2000)")
    ap.add_argument("--reproduce", action="store_true", help="also time scara reproduce, cold and warm (minutes)")
    ap.add_argument("--reproduce-repeats", type=int, default=3,
                    help="cold/warm pairs of scara reproduce, and stage-time processes at t_final 0.5 (default 3)")
    ap.add_argument("--breakdown", action="store_true", help="list the largest imports of scara simulate")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    args = ap.parse_args()

    scara = scara_command()
    py = sys.executable
    rows: list[tuple[str, float, str]] = []  # (what, seconds, how)
    with tempfile.TemporaryDirectory(prefix="scara-latency-") as tmp:
        cfg = Path(tmp) / "short.toml"
        cfg.write_text(FSMC_SHORT)
        sim = [*scara, "simulate", str(cfg), "--out", str(Path(tmp) / "out"), "--no-plots"]
        wall([*sim, "--quiet"])  # fill the numba caches (and check the command works)

        unit = 'python -c "import numpy"'
        medians = median_walls({
            unit: [py, "-c", "import numpy"],
            "scara --version": [*scara, "--version"],
            'python -c "import scara_control"': [py, "-c", "import scara_control"],
            "scara simulate, 0.1 s FSMC, --no-plots --quiet (warm)": [*sim, "--quiet"],
            "scara simulate, 0.1 s FSMC, --no-plots (warm, progress bar and table)": sim,
        }, args.repeats)
        numpy_s = medians[unit]
        rows.extend((what, seconds, "unit" if what == unit else "") for what, seconds in medians.items())
        proc = subprocess.run([py, "-c", _SIMULATE_OVERHEAD, str(args.calls)], capture_output=True, text=True,
                              check=True, env=child_env())
        overhead = json.loads(proc.stdout)
        rows.append(("simulate() fixed cost, t_final = 0.001 s (in-process, median of calls)",
                     overhead["median_s"], f"min {overhead['min_s'] * 1e6:.0f} us"))
        breakdown = import_breakdown([*sim[1:], "--quiet"] if scara[0] == py else
                                     ["-m", "scara_control.cli", *sim[1:], "--quiet"]) if args.breakdown else []
        if args.reproduce:
            cold, warm, stages = [], [], []
            n = args.reproduce_repeats
            for k in range(n):
                cache = Path(tmp) / f"numba-cache-{k}"
                cache.mkdir()
                env = child_env(NUMBA_CACHE_DIR=str(cache))
                rep = [*scara, "reproduce", "--quiet", "--out", str(Path(tmp) / "report")]
                cold.append(wall(rep, env=env))
                shutil.rmtree(Path(tmp) / "report")
                warm.append(wall(rep, env=env))
                shutil.rmtree(Path(tmp) / "report")
            for _ in range(n):  # the warm cache of the last pair
                proc = subprocess.run([py, "-c", _REPRODUCE_STAGES, "0.5"], capture_output=True, text=True, env=env,
                                      check=True)
                stages.append(json.loads(proc.stdout.strip().splitlines()[-1]))
            def spread(xs: list[float]) -> str:
                return f"median of {len(xs)}: " + ", ".join(f"{x:.1f}" for x in sorted(xs)) + " s"

            def med(key: str) -> float:
                return statistics.median(s[key] for s in stages)

            rows.append(("scara reproduce, cold (empty numba cache)", statistics.median(cold), spread(cold)))
            rows.append(("scara reproduce, warm (cache filled)", statistics.median(warm), spread(warm)))
            sim, fig = med("simulate"), med("figures")
            rows.append(("reproduce(t_final=0.5), warm: simulations stage", sim,
                         f"median of {n} processes; {med('simulate_cpu'):.1f} s CPU in the runs"))
            rows.append(("reproduce(t_final=0.5), warm: figures finished after the simulations", fig,
                         f"{fig / sim:.2f}x the simulations; {med('figures_cpu'):.1f} s CPU in the figures"))

    print(f"CPU: {cpu_model()}; load average {load_average()}; Python {platform.python_version()}; "
          f"{args.repeats} fresh processes per figure, bytecode cache on")
    print()
    print("| what | median | x import numpy | note |")
    print("|---|---:|---:|---|")
    out = []
    for what, seconds, how in rows:
        shown = f"{seconds * 1e6:.0f} us" if seconds < 0.01 else f"{seconds:.3f} s"
        print(f"| {what} | {shown} | {seconds / numpy_s:.2f} | {how} |")
        out.append({"what": what, "seconds": seconds, "x_numpy": seconds / numpy_s, "note": how})
    if breakdown:
        print()
        print("Largest imports of the warm scara simulate (cumulative, python -X importtime):")
        print()
        for name, seconds in breakdown:
            print(f"* {name}: {seconds:.3f} s")
    if args.json:
        args.json.write_text(json.dumps({"cpu": cpu_model(), "load": load_average(), "rows": out,
                                         "breakdown": breakdown}, indent=2) + "\n")


if __name__ == "__main__":
    main()
