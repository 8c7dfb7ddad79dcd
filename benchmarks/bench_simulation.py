"""Speed of the thesis FSMC simulation, compiled and against its baselines, in one process.

Run: ``python benchmarks/bench_simulation.py [--quick] [--repeats N] [--out PATH]``.

Every case runs once to warm up (compilation, caches), then ``--repeats`` rounds (default 7, at
least 5) in which every single-run case runs once (the compiled runs three times), so that all
cases see the same mix of the shared host's fast and slow phases; the median is reported, and the
fastest repeat beside it. Cases (thesis scenario: start on the reference, dt = control_dt = 1e-4
s, RK4, torque held over the step):

a. compiled single FSMC run, ``simulate(...)``, 4 s = 40 000 RK4 steps, thesis plant (appendix A1,
   controller with the thesis model) and rigid-body plant (controller with the rigid-body model);
   kernel time (``result.meta["wall_time_s"]``) and the whole call (validation, reference
   evaluation, result assembly);
b. our Python path (``backend="python"``): the same kernels called step by step from Python;
c. the plain-NumPy reference (benchmarks/numpy_reference.py) on a shorter horizon (0.5 s, quick
   0.2 s), scaled per step; the reference trajectory is evaluated before the timed loop;
d. MuJoCo stepped from Python (exported MJCF, RK4, rigid-body physics): with our FSMC's
   ``step()`` (loop: controller.step -> data.ctrl -> mj_step, reference precomputed), with a
   constant torque (MuJoCo's own cost plus the Python loop), and ``mj_step(..., nstep)`` in C;
e. ``simulate_batch`` of FSMC runs with gains lam, Q and N drawn within +-20 % of the thesis
   values, thesis plant: the vectorised kernel (``kernel="soa"``) for 256 and 1000 runs (quick: 32
   and 100) on 1 thread and on all CPUs, and the previous scalar path (``kernel="scalar"``, the
   single-run kernel on each run) for 256 runs on all CPUs, whose ratio to the vectorised kernel
   is the speed-up of vectorising across runs;
f. ratios, all from this process.

Per step means per RK4 step (one controller call each); the controller is also called at the
final sample, which is included in the time. Results go to benchmarks/results/latest.json with
the machine's description and load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import flops  # noqa: E402
import numpy_reference as ref_np  # noqa: E402

from scara_control import (  # noqa: E402
    FuzzyGainScheduler,
    FuzzySMC,
    RigidBodyDynamics,
    Robot,
    SimOptions,
    ThesisDynamics,
    simulate,
    thesis_scenario,
)
from scara_control.sim.batch import simulate_batch  # noqa: E402

DT = 1e-4
T_FULL = 4.0
TARGETS = {"us_per_step": 0.4, "ratio_numpy": 200.0, "ratio_mujoco": 35.0, "batch_run_steps_per_s": 1e7,
           "batch_1000_runs_s": 4.0}


def machine_info() -> dict:
    import numba

    cpu = flops.cpu_info()
    try:
        up = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        up = ""
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpu_count": os.cpu_count(),
            "cpu_model": cpu["model"], "cpu_mhz": cpu["mhz"], "numba": numba.__version__, "numpy": np.__version__,
            "loadavg": list(os.getloadavg()), "uptime": up}
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:
        info["mujoco"] = None
    return info


def med(xs: list[float]) -> float:
    return float(statistics.median(xs))


class Case:
    """One single-run benchmark: ``once()`` returns the seconds measured (and may record more)."""

    def __init__(self, name: str, steps: int, once, t_final: float, per_round: int = 1) -> None:
        self.name, self.steps, self.once, self.t_final, self.per_round = name, steps, once, t_final, per_round
        self.times: list[float] = []
        self.extra: dict[str, list[float]] = {}

    def run(self) -> None:
        for _ in range(self.per_round):
            out = self.once()
            if isinstance(out, dict):
                self.times.append(out.pop("s"))
                for k, v in out.items():
                    self.extra.setdefault(k, []).append(v)
            else:
                self.times.append(out)

    def summary(self) -> dict:
        d = {"steps": self.steps, "t_final": self.t_final, "repeats": len(self.times), "s": med(self.times),
             "s_all": self.times, "us_per_step": med(self.times) / self.steps * 1e6,
             "us_per_step_min": min(self.times) / self.steps * 1e6}
        for k, v in self.extra.items():
            d[k] = med(v)
            d[f"us_per_step_{k.removesuffix('_s')}"] = med(v) / self.steps * 1e6
        return d


def compiled_case(name, plant, controller, reference, t_final, per_round) -> Case:
    steps = round(t_final / DT)

    def once() -> dict:
        t = time.perf_counter()
        r = simulate(plant, controller, reference, t_final, options=SimOptions(dt=DT), backend="compiled")
        w = time.perf_counter() - t
        if not r.ok or len(r.t) - 1 != steps:
            raise RuntimeError(f"benchmark run failed: {r.meta['status_message']}")
        return {"s": r.meta["wall_time_s"], "call_s": w}

    return Case(name, steps, once, t_final, per_round)


def python_path_case(plant, controller, reference, t_final) -> Case:
    def once() -> float:
        return simulate(plant, controller, reference, t_final, options=SimOptions(dt=DT),
                        backend="python").meta["wall_time_s"]

    return Case("python_path_thesis", round(t_final / DT), once, t_final)


def numpy_case(reference, t_final) -> Case:
    t_grid = np.arange(round(t_final / DT) + 1) * DT
    s = reference.evaluate(t_grid)
    q_d, qd_d, qdd_d = (np.ascontiguousarray(x) for x in (s.q, s.qd, s.qdd))

    def once() -> float:
        t = time.perf_counter()
        ref_np.simulate_fsmc(q_d, qd_d, qdd_d, DT)
        return time.perf_counter() - t

    return Case("numpy_reference_thesis", len(t_grid) - 1, once, t_final)


def mujoco_cases(robot, controller, reference, t_final, q_check) -> list[Case]:
    try:
        import mujoco
    except ImportError:
        return []
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf(timestep=DT, integrator="RK4"))
    data = mujoco.MjData(model)
    n = round(t_final / DT) + 1
    s = reference.evaluate(np.arange(n) * DT)
    q_d, qd_d, qdd_d = (np.ascontiguousarray(x) for x in (s.q, s.qd, s.qdd))
    refs = [(q_d[i], qd_d[i], qdd_d[i]) for i in range(n)]
    u_hold = np.array([0.0, 0.0, -(robot.m3 + robot.m4) * robot.g, 0.0])  # holds the quill up

    def reset() -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = q_d[0]
        data.qvel[:] = qd_d[0]

    def with_controller() -> dict:
        reset()
        state = controller.initial_state()
        step = controller.step
        t0 = time.perf_counter()
        for i in range(n):
            out = step(i * DT, data.qpos.copy(), data.qvel.copy(), refs[i], state)
            state = out.state
            if i == n - 1:
                break
            data.ctrl[:] = out.u
            mujoco.mj_step(model, data)
        w = time.perf_counter() - t0
        return {"s": w, "max_abs_q_diff_vs_compiled_at_end": float(np.abs(data.qpos - q_check).max())}

    def constant_torque() -> float:
        reset()
        t0 = time.perf_counter()
        for _ in range(n - 1):
            data.ctrl[:] = u_hold
            mujoco.mj_step(model, data)
        return time.perf_counter() - t0

    def c_loop() -> float:
        reset()
        data.ctrl[:] = u_hold
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=n - 1)
        return time.perf_counter() - t0

    return [Case("mujoco_fsmc_step_python", n - 1, with_controller, t_final),
            Case("mujoco_constant_torque_python", n - 1, constant_torque, t_final),
            Case("mujoco_mj_step_nstep_c", n - 1, c_loop, t_final)]


def batch_controllers(n: int, seed: int = 0) -> list[FuzzySMC]:
    rng = np.random.default_rng(seed)
    base = FuzzySMC.thesis()
    n_base = np.asarray(base.scheduler.N)
    out = []
    for _ in range(n):
        f = rng.uniform(0.8, 1.2, (3, 4))
        sched = FuzzyGainScheduler.thesis(N=tuple(n_base * f[2]))
        out.append(base.replace(lam=tuple(np.asarray(base.lam) * f[0]), Q=tuple(np.asarray(base.Q) * f[1]),
                                scheduler=sched))
    return out


def batch_case(name, plant, controllers, reference, t_final, n_threads=None, kernel="soa") -> Case:
    n = len(controllers)
    steps = round(t_final / DT)

    def once() -> dict:
        t = time.perf_counter()
        b = simulate_batch(plant, controllers, reference, t_final, options=SimOptions(dt=DT), n_threads=n_threads,
                           kernel=kernel)
        w = time.perf_counter() - t
        if int(b.ok.sum()) != n:
            raise RuntimeError(f"{n - int(b.ok.sum())} batch runs diverged")
        return {"s": b.meta["wall_time_s"], "call_s": w}

    # warm-up on a tiny batch (compilation); the Case's own warm-up then runs the full batch
    simulate_batch(plant, controllers[:2], reference, 0.01, options=SimOptions(dt=DT), n_threads=n_threads,
                   kernel=kernel)
    return Case(name, n * steps, once, t_final)


def batch_summary(case: Case, n_runs: int, n_threads: int | None, kernel: str) -> dict:
    d = case.summary()
    threads = n_threads or os.cpu_count() or 1
    d.update({"kernel": kernel, "n_runs": n_runs, "steps_per_run": case.steps // n_runs, "n_threads": threads,
              "runs_ok": n_runs,
              "run_steps_per_s": case.steps / d["s"], "run_steps_per_s_best": case.steps / min(case.times),
              "run_steps_per_s_call": case.steps / d["call_s"],
              "us_per_run_step_per_thread": d["s"] * threads / case.steps * 1e6})
    return d


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Speed of the thesis FSMC simulation and its baselines.")
    ap.add_argument("--quick", action="store_true", help="shorter baselines, 100-run batch")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats per case (>= 5; default 7)")
    ap.add_argument("--out", default=str(HERE / "results" / "latest.json"))
    ap.add_argument("--no-kernels", action="store_true", help="skip the kernel microbenchmarks")
    args = ap.parse_args(argv)
    repeats = max(5, args.repeats)
    quick = args.quick

    info_before = machine_info()
    print(f"machine: {info_before['cpu_model']}, {info_before['cpu_count']} CPUs, {info_before['platform']}")
    print(f"numba {info_before['numba']}, numpy {info_before['numpy']}, mujoco {info_before['mujoco']}; "
          f"{info_before['uptime']}")
    robot = Robot.thesis()
    scenario = thesis_scenario()
    ref = scenario.reference
    thesis_plant, rigid_plant = ThesisDynamics(robot), RigidBodyDynamics(robot)
    thesis_ctrl, rigid_ctrl = FuzzySMC.thesis(), FuzzySMC.thesis(rigid_plant)
    res: dict = {"mode": "quick" if quick else "full", "repeats": repeats, "dt": DT, "machine": info_before}

    print("(a)-(d) single runs, interleaved: each round runs every case once (compiled: 3 times) ...", flush=True)
    t_short = 0.5 if quick else T_FULL  # python path and MuJoCo
    q_check = simulate(rigid_plant, rigid_ctrl, ref, t_short, options=SimOptions(dt=DT)).q[-1]
    cases = [compiled_case("compiled_thesis", thesis_plant, thesis_ctrl, ref, T_FULL, 3),
             compiled_case("compiled_rigid", rigid_plant, rigid_ctrl, ref, T_FULL, 3),
             python_path_case(thesis_plant, thesis_ctrl, ref, t_short),
             numpy_case(ref, 0.2 if quick else 0.5),
             *mujoco_cases(robot, rigid_ctrl, ref, t_short, q_check)]
    for c in cases:  # warm-up (compilation, caches); not recorded
        c.once()
    for k in range(repeats):
        for c in cases:
            c.run()
        print(f"  round {k + 1}/{repeats} done", flush=True)
    for c in cases:
        res[c.name] = c.summary()
    mj_names = ("mujoco_fsmc_step_python", "mujoco_constant_torque_python", "mujoco_mj_step_nstep_c")
    mj = {n.removeprefix("mujoco_"): res[n] for n in mj_names if n in res}
    print("(e) batch ...", flush=True)
    n_big = 100 if quick else 1000
    n_small = 32 if quick else 256
    ctrls = batch_controllers(n_big)
    threads = os.cpu_count() or 1
    # (name, runs, threads, kernel): the vectorised kernel at two sizes on 1 and all threads, and the
    # previous scalar path (the single-run kernel on each run) at the smaller size on all threads
    plan = [(f"batch_soa_{n}_runs_{th}_thread{'s' if th > 1 else ''}", n, th, "soa")
            for n in (n_small, n_big) for th in sorted({1, threads})]
    plan.append((f"batch_scalar_{n_small}_runs_{threads}_threads", n_small, threads, "scalar"))
    bcases = [batch_case(name, thesis_plant, ctrls[:n], ref, T_FULL, n_threads=th, kernel=k)
              for name, n, th, k in plan]
    for c in bcases:
        c.once()
    for k in range(repeats):  # interleaved, as above
        for c in bcases:
            c.run()
        print(f"  round {k + 1}/{repeats} done", flush=True)
    for (name, n, th, kern), c in zip(plan, bcases, strict=True):
        res[name] = batch_summary(c, n, th, kern)
    big = f"batch_soa_{n_big}_runs_{threads}_thread{'s' if threads > 1 else ''}"
    one = f"batch_soa_{n_big}_runs_1_thread"
    scalar = f"batch_scalar_{n_small}_runs_{threads}_threads"
    same_size = f"batch_soa_{n_small}_runs_{threads}_thread{'s' if threads > 1 else ''}"

    hc = flops.hand_count()
    peak = flops.machine_peak()
    res["flops"] = {"hand_count_per_step": hc["flops_per_step"], "divisions_per_step": hc["divisions_per_step"],
                    "sincos_pairs_per_step": hc["sincos_pairs_per_step"], "exp_per_step": hc["exp_calls_per_step"],
                    "peak": peak}
    if not args.no_kernels:
        print("kernel microbenchmarks ...", flush=True)
        res["kernel_ns"] = flops.kernel_costs(repeats=max(repeats, 9))

    # ------------------------------------------------------------------ ratios and report
    ct, cr = res["compiled_thesis"]["us_per_step"], res["compiled_rigid"]["us_per_step"]
    ratios = {
        "compiled_thesis_vs_numpy": res["numpy_reference_thesis"]["us_per_step"] / ct,
        "compiled_thesis_vs_python_path": res["python_path_thesis"]["us_per_step"] / ct,
    }
    for key, d in mj.items():
        ratios[f"compiled_rigid_vs_mujoco_{key}"] = d["us_per_step"] / cr
        ratios[f"compiled_thesis_vs_mujoco_{key}"] = d["us_per_step"] / ct
    b = res[big]
    b1 = res[one]
    ratios["batch_parallel_speedup_vs_1_thread"] = b["run_steps_per_s"] / b1["run_steps_per_s"]
    ratios["batch_vs_single_run_steps_per_s"] = b["run_steps_per_s"] / (1e6 / ct)
    ratios["batch_soa_vs_scalar_path"] = res[same_size]["run_steps_per_s"] / res[scalar]["run_steps_per_s"]
    res["ratios"] = ratios
    # the same ratios from the fastest repeat of each case (the least disturbed by the shared host)
    bt, br = res["compiled_thesis"]["us_per_step_min"], res["compiled_rigid"]["us_per_step_min"]
    best = {"compiled_thesis_vs_numpy": res["numpy_reference_thesis"]["us_per_step_min"] / bt,
            "compiled_thesis_vs_python_path": res["python_path_thesis"]["us_per_step_min"] / bt}
    for key, d in mj.items():
        best[f"compiled_rigid_vs_mujoco_{key}"] = d["us_per_step_min"] / br
        best[f"compiled_thesis_vs_mujoco_{key}"] = d["us_per_step_min"] / bt
    res["ratios_from_fastest_repeats"] = best
    gflops = hc["flops_per_step"] / (ct * 1e-6) / 1e9
    res["flops"]["achieved_gflops_single_run"] = gflops
    res["flops"]["achieved_gflops_batch"] = hc["flops_per_step_with_metrics"] * b["run_steps_per_s"] / 1e9
    res["targets"] = {
        "us_per_step<=0.4": {"measured": ct, "met": ct <= TARGETS["us_per_step"]},
        "numpy_ratio>=200": {"measured": ratios["compiled_thesis_vs_numpy"],
                             "met": ratios["compiled_thesis_vs_numpy"] >= TARGETS["ratio_numpy"]},
        "batch_run_steps_per_s>=1e7": {"measured": b["run_steps_per_s"],
                                       "met": b["run_steps_per_s"] >= TARGETS["batch_run_steps_per_s"]},
        f"batch_{n_big}_runs_s<=4": {"measured": b["s"] * 1000 / n_big,
                                     "met": b["s"] * 1000 / n_big <= TARGETS["batch_1000_runs_s"]},
    }
    if mj:
        r_mj = ratios["compiled_thesis_vs_mujoco_fsmc_step_python"]
        res["targets"]["mujoco_ratio>=35"] = {"measured": r_mj, "met": r_mj >= TARGETS["ratio_mujoco"],
                                              "rigid_plant": ratios["compiled_rigid_vs_mujoco_fsmc_step_python"]}
    res["machine_after"] = {"loadavg": list(os.getloadavg())}

    print()
    print(f"{'case':58s} {'us/step':>10s} {'min':>8s} {'steps/s':>10s}")

    def row(name, d, key="us_per_step"):
        us = d[key]
        best = d.get("us_per_step_min", float("nan")) if key == "us_per_step" else float("nan")
        print(f"{name:58s} {us:10.3f} {best:8.3f} {1e6 / us:10.3g}")

    row("compiled, thesis plant (kernel)", res["compiled_thesis"])
    row("compiled, thesis plant (whole simulate call)", res["compiled_thesis"], "us_per_step_call")
    row("compiled, rigid-body plant (kernel)", res["compiled_rigid"])
    row("compiled, rigid-body plant (whole simulate call)", res["compiled_rigid"], "us_per_step_call")
    row(f"python path, thesis plant ({res['python_path_thesis']['t_final']} s)", res["python_path_thesis"])
    row(f"plain NumPy reference, thesis plant ({res['numpy_reference_thesis']['t_final']} s)",
        res["numpy_reference_thesis"])
    if mj:
        row(f"MuJoCo + our FSMC step() from Python ({t_short} s)", mj["fsmc_step_python"])
        row("MuJoCo + constant torque, Python loop", mj["constant_torque_python"])
        row("MuJoCo mj_step(nstep) in C", mj["mj_step_nstep_c"])
    for name, *_ in plan:
        bb = res[name]
        print(f"batch ({bb['kernel']}) {bb['n_runs']} runs x {bb['steps_per_run']} steps, {bb['n_threads']} thread(s): "
              f"{bb['s']:.2f} s, {bb['run_steps_per_s']:.3g} run-steps/s, "
              f"{bb['us_per_run_step_per_thread']:.3f} us per run-step per thread; best "
              f"{bb['run_steps_per_s_best']:.3g} run-steps/s; {bb['runs_ok']} ok")
    print("ratios (medians):", ", ".join(f"{k} {v:.1f}" for k, v in ratios.items()))
    print("ratios (fastest repeats):", ", ".join(f"{k} {v:.1f}" for k, v in best.items()))
    print(f"flops: {hc['flops_per_step']} per step, {hc['flops_per_step_with_metrics']} with the metrics "
          f"(hand count) -> {gflops:.2f} GFLOP/s single run, "
          f"{res['flops']['achieved_gflops_batch']:.2f} GFLOP/s batch; scalar peak {peak['peak_scalar_gflops']:.1f} "
          f"GFLOP/s ({peak['peak_scalar_gflops_per_core']:.1f} per core)")
    if "kernel_ns" in res:
        print("kernel ns per call (median):",
              ", ".join(f"{k} {v:.1f}" for k, v in res["kernel_ns"]["median_ns"].items()))
    for name, t in res["targets"].items():
        print(f"target {name}: measured {t['measured']:.4g} -> {'met' if t['met'] else 'NOT met'}")
    print(f"load after: {res['machine_after']['loadavg']}")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    old = json.loads(out.read_text()) if out.exists() else {}
    for key in ("cold_start", "flops_detail"):  # written by bench_cold_start.py and flops.py
        if key in old:
            res[key] = old[key]
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
