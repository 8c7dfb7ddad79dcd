"""Floating-point work of one step of the thesis FSMC simulation, the machine's peak, and where the
time of a step goes.

Run: ``python benchmarks/flops.py [--callgrind] [--lackey] [--perf] [--asm] [--out PATH]``.

Three estimates, each with its method:

1. **Hand count** (:func:`hand_count`): flops per call of every kernel on the hot path of one
   control step + one RK4 step (thesis plant, thesis FSMC with the thesis model, weighted-average
   fuzzy gain, no perturbations), read off the source of ``model/_kernels.py``,
   ``control/_kernels.py``, ``control/fuzzy.py``, ``control/reaching.py``, ``control/surfaces.py``
   and ``sim/_kernels.py``. One +, -, *, / = 1 flop (``x**2`` = 1 multiply); abs, negation,
   comparisons, min/max and selects are not counted; sin/cos/exp are counted as calls, not flops.
   These are the operations **as written**: LLVM (no fastmath) may not reassociate and cannot
   hoist the parameter-only products out of the time loop (the parameter array could alias the
   state arrays), so the as-written count is close to what executes; the callgrind count checks it.
2. **Instruction count** (``--callgrind``): ``valgrind --tool=callgrind`` on two processes that
   simulate different horizons; the difference of their instruction totals divided by the
   difference of their step counts is the instructions per step, split into compiled (JIT, not
   symbolised) code, libm (``sincos``, ``exp``) and the rest. Numba code is compiled for
   ``NUMBA_CPU_NAME=haswell`` (AVX2) in a private cache, because valgrind does not emulate
   AVX-512 and would otherwise make numba recompile under valgrind (minutes); the scalar code is
   the same apart from instruction encoding.
3. **Microbenchmarks** (:func:`kernel_costs`): each kernel called in a compiled loop that replays
   the states of a recorded thesis run, its next input depending on the previous output (as in
   the simulation, where every stage waits for the previous one), median ns per call; also the
   controller without the fuzzy gain and without the exponential smoothing (ablations).
   Compiled frames are not symbolised in ``perf`` (``--perf`` gives the split between compiled
   code and libm), so this is how the step time is split between kernels.

Peak (:func:`machine_peak`): cores x nominal GHz (``cpu MHz`` of /proc/cpuinfo; the VM hides the
turbo clock) x flops per cycle. The kernels are scalar double code without FMA (numba without
fastmath does not contract a*b+c; checked in the assembly, ``--asm``), so the applicable peak is
2 scalar FP operations per cycle per core (two FP execution ports). For reference the same
machine's vector peak is 2 FMA ports x 8 doubles (AVX-512) x 2 = 32 flops per cycle per core.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# ----------------------------------------------------------------------------- hand count
# Flops per call as written in the kernels of commit 523b824 (see the module docstring for the
# rules); redo the count when a kernel on the hot path changes. Below: flops of the pieces of
# thesis_structured_terms and solve_structured; hand_count() adds up the rest per kernel.
STRUCTURED_TERMS_THESIS = {
    "q1 + q2": 1, "cp, cm, sm (cos q2, cos(2 q1 + q2), -sin q2 by products)": 9,
    "m11 (12 terms)": 43, "m12": 23, "m22": 11, "m33": 2, "b112": 13, "b122": 12, "b211": 15,
    "h0 = b112 qd1 qd2 + b122 qd2^2": 5, "h1 = b211 qd1^2": 2, "h2 = g (m3/2 + m4)": 3,
}
SOLVE_STRUCTURED = {"x2 = r2/m22": 1, "LDL^T of the 3x3 block (l10, l30, d1, l31, d3)": 11,
                    "forward/back substitution": 15}  # 7 divisions in all


def hand_count() -> dict:
    """Flops of one control step + one RK4 step (thesis plant and FSMC); see the module docstring."""
    st = sum(STRUCTURED_TERMS_THESIS.values())  # 139
    solve = sum(SOLVE_STRUCTURED.values())  # 27
    accel = st + 4 + solve  # f - h: 4
    rhs = 12 + accel  # friction b qd (1 mul) and u + d - f (2) per joint, with zero coefficients
    rk4_bookkeeping = 2 + 4 * 2 + 3 * 4 * 10 + 4 * 4 + 1 + 4 * 4  # t; t + c dt; stage sums; scale; update
    wavg = 5 * 4 + 5 + 9 + 4 + 1  # exponents; e_min - e_r; numerator; denominator; ratio
    per_joint = 2 + 6 + wavg + 1 + 5 + 7  # e, ed; s (PID); k_f; N k_f; reaching rate; a_j
    control = 1 + 4 * 8 + 4 * per_joint + (st + 16 + 4) + (3 + 8)  # h; integrals; joints; M a + h; - G
    loop = 2 + 8 + 4 + 8  # t; measure (q + 0); actuate (rate * Tc); e, ed
    rows = [
        # name, calls/step, flops/call, divisions/call, sincos pairs/call, exp/call
        ("sim rhs: structured_terms (thesis M, N)", 4, st, 0, 2, 0),
        ("sim rhs: f - h and solve_structured (LDL^T)", 4, 4 + solve, 7, 0, 0),
        ("sim rhs: friction/disturbance wrapper (zeros)", 4, 12, 0, 0, 0),
        ("RK4 bookkeeping (4 stages, 8 states)", 1, rk4_bookkeeping, 1, 0, 0),
        ("control_step: integrals, surface, reaching, a", 1, 1 + 4 * 8 + 4 * (per_joint - wavg), 4, 0, 4),
        ("control_step: fuzzy_gain_wavg x 4 joints", 4, wavg, 6, 0, 5),
        ("control_step: structured_terms + M a + h", 1, st + 20, 0, 2, 0),
        ("control_step: drop gravity (G and u - G)", 1, 11, 0, 0, 0),
        ("loop: measure, actuate, errors", 1, loop, 0, 0, 0),
    ]
    total = sum(c * f for _, c, f, *_ in rows)
    if total != 4 * rhs + rk4_bookkeeping + control + loop:  # the two ways of adding up must agree
        raise RuntimeError("hand count: per-kernel rows and per-stage sums disagree")
    divisions = sum(c * d for _, c, _, d, _, _ in rows)
    sincos = sum(c * s for _, c, _, _, s, _ in rows)
    exps = sum(c * e for _, c, _, _, _, e in rows)
    # Only q/qd-dependent work, parameter products precomputed once (what a hand-tuned kernel needs):
    # structured_terms ~ 29 flops instead of 139, in the 5 calls per step.
    minimal = total - 5 * (st - 29)
    return {
        "rows": [{"kernel": n, "calls_per_step": c, "flops_per_call": f, "flops_per_step": c * f,
                  "divisions_per_call": d, "sincos_pairs_per_call": s, "exp_per_call": e}
                 for n, c, f, d, s, e in rows],
        "flops_per_step": total,
        "divisions_per_step": divisions,
        "sincos_pairs_per_step": sincos,
        "exp_calls_per_step": exps,
        "flops_per_step_parameter_products_hoisted": minimal,
    }


# ----------------------------------------------------------------------------- machine
def cpu_info() -> dict:
    """CPU model, nominal MHz and flags from /proc/cpuinfo (Linux)."""
    info = {"model": "unknown", "mhz": float("nan"), "flags": ""}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return info
    for key, field, conv in (("model", "model name", str), ("mhz", "cpu MHz", float), ("flags", "flags", str)):
        m = re.search(rf"^{field}\s*:\s*(.*)$", text, re.M)
        if m:
            info[key] = conv(m.group(1).strip())
    return info


def machine_peak(ghz: float | None = None) -> dict:
    """Peak double-precision rates of this machine (module docstring for the assumptions), at the
    nominal clock of /proc/cpuinfo or at ``ghz``."""
    cpu = cpu_info()
    cores = os.cpu_count() or 1
    ghz = cpu["mhz"] / 1000.0 if ghz is None else float(ghz)
    avx512 = "avx512f" in cpu["flags"]
    fma = " fma" in f" {cpu['flags']}"
    vec = 8 if avx512 else (4 if "avx" in cpu["flags"] else 2)
    return {
        "cores": cores,
        "ghz": ghz,
        "scalar_no_fma_flops_per_cycle_per_core": 2,
        "scalar_fma_flops_per_cycle_per_core": 4 if fma else 2,
        "vector_fma_flops_per_cycle_per_core": 2 * vec * (2 if fma else 1),
        "peak_scalar_gflops_per_core": 2 * ghz,
        "peak_scalar_gflops": 2 * ghz * cores,
        "peak_scalar_fma_gflops": (4 if fma else 2) * ghz * cores,
        "peak_vector_fma_gflops": 2 * vec * (2 if fma else 1) * ghz * cores,
    }


# ----------------------------------------------------------------------------- microbenchmarks
def _harnesses():
    """Compiled loops around single kernels (not cached: compiled on first use, a few seconds).

    Each loop replays the states of a recorded thesis run (``Q, QD, U`` and the reference), so the
    arguments are those of the simulation (the cost of sin/cos and exp depends on the argument:
    large angles take a longer range reduction, an underflowing exp takes glibc's error path).
    Each output is fed back into the next input, ``x + 1e-30 * out``: a true dependency, as in the
    simulation where every stage waits for the previous one, with no visible change of the values.
    """
    import numba

    from scara_control.control import _kernels as CK
    from scara_control.control.fuzzy import fuzzy_gain_wavg
    from scara_control.model import _kernels as dyn
    from scara_control.sim import _kernels as SK

    tiny = 1e-30
    jit = numba.njit(nogil=True, error_model="numpy", _nrt=False)  # scara_control._jit's options, no cache

    @jit
    def load(Q, QD, i, fb, q, qd):
        m = Q.shape[0]
        for j in range(4):
            q[j] = Q[i % m, j] + tiny * fb
            qd[j] = QD[i % m, j] + tiny * fb

    @jit
    def terms(kind, p, Q, QD, q, qd, n):
        acc = 0.0
        for i in range(n):
            load(Q, QD, i, acc, q, qd)
            t = dyn.structured_terms(kind, p, q, qd)
            acc = t[0] + t[3] + t[7] + t[8]
        return acc

    @jit
    def accel(kind, p, Q, QD, U, q, qd, n):
        acc = 0.0
        m = Q.shape[0]
        for i in range(n):
            load(Q, QD, i, acc, q, qd)
            k = i % m
            x0, x1, x2, x3 = dyn.accel(kind, p, q, qd, U[k, 0], U[k, 1], U[k, 2], U[k, 3])
            acc = x0 + x1 + x2 + x3
        return acc

    @jit
    def rhs(kind, p, pert, Q, QD, U, q, qd, dnoise, out, n):
        m = Q.shape[0]
        for i in range(n):
            load(Q, QD, i, out[0], q, qd)
            SK.rhs(kind, p, pert, 0.0, q, qd, U[i % m], dnoise, out)
        return out[0]

    @jit
    def rk4(kind, p, pert, Q, QD, U, q, qd, dnoise, s1, s2, s3, s4, s5, n):
        m = Q.shape[0]
        for i in range(n):
            load(Q, QD, i, q[0], q, qd)
            SK.integrate_interval(kind, p, pert, SK.INTEGRATOR_RK4, (i % m) * 1e-4, 1e-4, 1, q, qd, U[i % m],
                                  dnoise, s1, s2, s3, s4, s5)
        return q[0]

    @jit
    def control(codes, gains, mp, c, sg, pk, grid, outmf, N, K1, K2, Q, QD, QR, QDR, QDDR, state0, q, qd, state,
                u, s, k, a, tmp, n):
        m = Q.shape[0]
        for i in range(n):
            if i % m == 0:  # restart the replay: the controller state of the recorded run at t = 0
                for j in range(state.shape[0]):
                    state[j] = state0[j]
            load(Q, QD, i, u[0], q, qd)
            r = i % m
            CK.control_step(codes, gains, mp, c, sg, pk, grid, outmf, N, K1, K2, r * 1e-4, q, qd, QR[r], QDR[r],
                            QDDR[r], state, u, s, k, a, tmp)
        return u[0]

    @jit
    def wavg(S, centers, sigmas, peaks, n):
        acc = 0.0
        m = S.shape[0]
        for i in range(n):
            acc = fuzzy_gain_wavg(abs(S[i % m, 0]) + tiny * acc, centers, sigmas, peaks)
        return acc

    @jit
    def sincos(x0, n):
        acc = 0.0
        for _ in range(n):
            x = x0 + tiny * acc
            acc = math.sin(x) + math.cos(x)
        return acc

    @jit
    def exp(x0, n):
        acc = 0.0
        for _ in range(n):
            acc = math.exp(x0 + tiny * acc)
        return acc

    @jit
    def div(x0, n):
        acc = 1.0
        for _ in range(n):
            acc = x0 / acc
        return acc

    @jit
    def mul(x0, n):
        acc = 1.0
        for _ in range(n):
            acc = acc * x0  # a chain of dependent multiplies: 4 cycles each on Intel cores since Skylake
        return acc

    @jit
    def add(x0, n):
        acc = 1.0
        for _ in range(n):
            acc = acc + x0  # a chain of dependent adds
        return acc

    @jit
    def mul_add(x0, n):
        acc = 1.0
        for _ in range(n):
            acc = acc * x0 + 1e-3  # one dependent multiply and add per iteration (no FMA)
        return acc

    return {"terms": terms, "accel": accel, "rhs": rhs, "rk4": rk4, "control": control, "wavg": wavg,
            "sincos": sincos, "exp": exp, "div": div, "mul": mul, "add": add, "mul_add": mul_add}


def kernel_costs(repeats: int = 9, n: int = 200_000) -> dict:
    """ns per call of the hot-path kernels, each in a dependent compiled loop replaying a recorded
    4 s thesis run (see :func:`_harnesses`): the median of ``repeats`` timings (key ``median_ns``)
    and the fastest (``min_ns``; the machine is a shared VM whose speed drifts between phases, and
    the minimum is the least disturbed estimate)."""
    from scara_control import (
        SMC,
        ExponentialSMC,
        FuzzySMC,
        RigidBodyDynamics,
        Robot,
        ThesisDynamics,
        simulate,
        thesis_scenario,
    )
    from scara_control.sim import _kernels as SK

    h = _harnesses()
    robot = Robot.thesis()
    pert = SK.neutral_perturbations()
    ref = thesis_scenario().reference
    mins: dict[str, float] = {}
    med: dict[str, float] = {}

    def timed(key, fn, *args):
        fn(*args, 10)  # compile and warm up
        out = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn(*args, n)
            out.append((time.perf_counter() - t) / n * 1e9)
        med[key], mins[key] = statistics.median(out), min(out)

    def v4():
        return np.empty(4)

    for label, plant in (("thesis", ThesisDynamics(robot)), ("rigid", RigidBodyDynamics(robot))):
        ctrl = FuzzySMC.thesis() if label == "thesis" else FuzzySMC.thesis(plant)
        r = simulate(plant, ctrl, ref, 4.0)
        Q, QD, U = (np.ascontiguousarray(x) for x in (r.q, r.qd, r.u))
        QR, QDR, QDDR = (np.ascontiguousarray(x) for x in (r.q_ref, r.qd_ref, r.qdd_ref))
        k, p = plant.kind, plant.params
        timed(f"structured_terms[{label}]", h["terms"], k, p, Q, QD, v4(), v4())
        timed(f"accel[{label}]", h["accel"], k, p, Q, QD, U, v4(), v4())
        timed(f"rhs[{label}]", h["rhs"], k, p, pert, Q, QD, U, v4(), v4(), np.zeros(4), v4())
        timed(f"integrate_interval 1 RK4 step[{label}]", h["rk4"], k, p, pert, Q, QD, U, v4(), v4(), np.zeros(4),
              *(v4() for _ in range(5)))
        timed(f"control_step FSMC[{label}]", h["control"], *ctrl.pack(), Q, QD, QR, QDR, QDDR, ctrl.initial_state(),
              v4(), v4(), ctrl.initial_state(), np.zeros(4), *(v4() for _ in range(4)))
        if label == "thesis":
            # ablations of the law on the same recorded states: without the fuzzy gain (SMC-exp,
            # constant K) and without exp(-alpha/|s|) as well (SMC, Q sgn(s) + K s)
            for name, other in (("SMC-exp", ExponentialSMC.thesis()), ("SMC", SMC.thesis())):
                timed(f"control_step {name}[thesis]", h["control"], *other.pack(), Q, QD, QR, QDR, QDDR,
                      other.initial_state(), v4(), v4(), other.initial_state(), np.zeros(4), *(v4() for _ in range(4)))
            sched = ctrl.scheduler.packed()
            S = np.ascontiguousarray(r.s)
            timed("fuzzy_gain_wavg (joint 1, recorded |s|)", h["wavg"], S, sched.centers[0], sched.sigmas[0],
                  sched.peaks_by_rule)
    timed("sin + cos (one angle, 0.7 rad)", h["sincos"], 0.7)
    timed("exp (-0.7)", h["exp"], -0.7)
    timed("exp (-8000, underflows to 0)", h["exp"], -8000.0)
    timed("division (latency)", h["div"], 1.0000001)
    timed("multiply (latency)", h["mul"], 1.0000001)
    timed("add (latency)", h["add"], 1e-9)
    timed("multiply + add (latency)", h["mul_add"], 0.999)
    for label, plant in (("thesis", ThesisDynamics(robot)), ("rigid", RigidBodyDynamics(robot))):
        ctrl = FuzzySMC.thesis() if label == "thesis" else FuzzySMC.thesis(plant)
        med[f"whole loop per step, no recording[{label}]"], mins[f"whole loop per step, no recording[{label}]"] = (
            _loop_per_step(plant, ctrl, repeats))
    return {"median_ns": med, "min_ns": mins}


def _loop_per_step(plant, ctrl, repeats: int) -> tuple[float, float]:
    """ns per step of the compiled single-run kernel itself (4 s thesis run, recording off)."""
    from scara_control import thesis_scenario
    from scara_control.sim import _kernels as SK
    from scara_control.sim.options import SimOptions
    from scara_control.sim.simulate import initial_state, prepare

    pr = prepare(plant, thesis_scenario().reference, 4.0, SimOptions(dt=1e-4), record=False)
    x0 = initial_state(plant, pr, None, None)
    pert = SK.neutral_perturbations()
    out = []
    for _ in range(repeats + 1):
        t = time.perf_counter()
        SK.run(plant.kind, plant.params, pert, SK.INTEGRATOR_RK4, pr.dt, pr.n_sub, pr.Tc, pr.t0, *ctrl.pack(),
               pr.ref_q, pr.ref_qd, pr.ref_qdd, x0, ctrl.initial_state(), pr.qlo, pr.qhi, pr.u_bound, np.empty(0),
               *(np.empty((0, 4)) for _ in range(5)), False, 0.0, np.zeros(4), np.zeros((1, 4)), np.zeros(3))
        out.append((time.perf_counter() - t) / (pr.n - 1) * 1e9)
    out = out[1:]
    return statistics.median(out), min(out)


_ASM_CHILD = r"""
import json, re
from scara_control import FuzzySMC, Robot, ThesisDynamics, simulate, thesis_scenario
from scara_control.sim import _kernels as SK
sc = thesis_scenario()
simulate(ThesisDynamics(Robot.thesis()), FuzzySMC.thesis(), sc.reference, 0.01)
asm = "\n".join(SK.run.inspect_asm().values())
ops = {"fma": r"\bvf(n)?m(add|sub)\w*", "scalar_double_arith": r"\bv?(add|sub|mul|div)sd\b",
       "scalar_double_div": r"\bv?divsd\b", "packed_double_arith": r"\bv?(add|sub|mul|div)pd\b",
       "call_sites_sin": r"\$sin\b", "call_sites_cos": r"\$cos\b", "call_sites_sincos": r"\$sincos\b",
       "call_sites_exp": r"\$exp\b", "instructions": r"^\s+[a-z]"}
print(json.dumps({k: len(re.findall(v, asm, re.M)) for k, v in ops.items()}))
"""


def fma_in_assembly() -> dict:
    """Static counts in the assembly of the compiled single-run kernel (FMA? scalar or packed?).

    Compiled afresh in a subprocess with a private cache: numba cannot show the assembly of code
    loaded from its cache. Static counts (each instruction once, whatever the loop trip counts).
    """
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        p = subprocess.run([sys.executable, "-c", _ASM_CHILD], env=env, capture_output=True, text=True, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- callgrind
_CHILD = """
import sys
from scara_control import FuzzySMC, Robot, ThesisDynamics, simulate, thesis_scenario
sc = thesis_scenario()
r = simulate(ThesisDynamics(Robot.thesis()), FuzzySMC.thesis(), sc.reference, float(sys.argv[1]))
assert r.ok
"""
_HASWELL = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+cx8,+f16c,+fma,+fxsr,+lzcnt,+mmx,+movbe,+popcnt,+sahf,"
            "+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")


def _callgrind_groups(path: str) -> dict[str, int]:
    out = subprocess.run(["callgrind_annotate", "--threshold=100", path], capture_output=True, text=True,
                         check=True).stdout
    groups = {"jit": 0, "libm_sincos": 0, "libm_exp": 0, "numba_helper": 0, "other": 0, "total": 0}
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([\s\d.]+%\)\s+(.*)$", line)
        if not m:
            continue
        ir, what = int(m.group(1).replace(",", "")), m.group(2)
        if "PROGRAM TOTALS" in what:
            groups["total"] = ir
            continue
        if what.endswith("[???]"):
            groups["jit"] += ir
        elif "sincos" in what or "s_sin.c" in what:
            groups["libm_sincos"] += ir
        elif "exp" in what and ("libm" in what or "e_exp" in what):
            groups["libm_exp"] += ir
        elif "_helperlib" in what:
            groups["numba_helper"] += ir
        else:
            groups["other"] += ir
    return groups


def _valgrind_env(tmp: str) -> dict:
    return dict(os.environ, NUMBA_CACHE_DIR=tmp, NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES=_HASWELL,
                OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")


def callgrind_per_step(t_short: float = 0.1, t_long: float = 0.6, dt: float = 1e-4) -> dict:
    """Instructions per simulation step by valgrind/callgrind (module docstring, method 2)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = _valgrind_env(tmp)
        subprocess.run([sys.executable, "-c", _CHILD, "0.01"], env=env, check=True)  # fill the cache natively
        runs = {}
        for label, horizon in (("short", t_short), ("long", t_long)):
            out = os.path.join(tmp, f"cg.{label}")
            subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-c",
                            _CHILD, str(horizon)], env=env, check=True, capture_output=True)
            runs[label] = _callgrind_groups(out)
    steps = round((t_long - t_short) / dt)
    per_step = {k: (runs["long"][k] - runs["short"][k]) / steps for k in runs["long"]}
    return {"steps_difference": steps, "instructions_per_step": per_step, "raw": runs}


def lackey_per_step(t_short: float = 0.1, t_long: float = 0.6, dt: float = 1e-4) -> dict:
    """Floating-point IR operations per step by ``valgrind --tool=lackey --detailed-counts=yes``.

    VEX (valgrind's IR) represents scalar SSE/AVX double arithmetic as 128-bit lane operations,
    so the "V128" ALU count holds the scalar double operations together with register moves,
    sign-bit and/or and shuffles; "F64" holds the rest (conversions, x87-style ops). Their sum is
    an upper bound of the floating-point operations executed, libm included. About 8 minutes.
    """
    with tempfile.TemporaryDirectory() as tmp:
        env = _valgrind_env(tmp)
        subprocess.run([sys.executable, "-c", _CHILD, "0.01"], env=env, check=True)
        runs = {}
        for label, horizon in (("short", t_short), ("long", t_long)):
            p = subprocess.run(["valgrind", "--tool=lackey", "--detailed-counts=yes", sys.executable, "-c", _CHILD,
                                str(horizon)], env=env, check=True, capture_output=True, text=True)
            counts = {}
            for line in p.stderr.splitlines():
                m = re.match(r"==\d+==\s+(F64|V128|V256|I64)\s+([\d,]+)\s+([\d,]+)\s+([\d,]+)", line)
                if m:
                    counts[m.group(1)] = [int(x.replace(",", "")) for x in m.groups()[1:]]
            runs[label] = counts
    steps = round((t_long - t_short) / dt)
    per_step = {f"{k}_{what}": (runs["long"][k][i] - runs["short"][k][i]) / steps
                for k in runs["long"] for i, what in enumerate(("loads", "stores", "alu"))}
    return {"steps_difference": steps, "per_step": per_step, "raw": runs}


_PERF_CHILD = """
from scara_control import FuzzySMC, Robot, ThesisDynamics, simulate, thesis_scenario
sc = thesis_scenario()
p, c = ThesisDynamics(Robot.thesis()), FuzzySMC.thesis()
for _ in range(100):
    simulate(p, c, sc.reference, 4.0)
"""


_EXP_PATH = ("__kernel_standard", "__math_uflow", "with_errno", "@plt", "fetestexcept")


def perf_profile() -> dict:
    """Where the kernel time goes by ``perf record -e cpu-clock`` (software clock sampling; the VM
    has no hardware counters) on 100 thesis FSMC runs: the share of the compiled code ("[JIT]",
    not symbolised), libm's sincos and exp, and numba's exp helper, among the samples in those."""
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "5000", "-o", data, sys.executable, "-c",
                        _PERF_CHILD], check=True, capture_output=True)
        rep = subprocess.run(["perf", "report", "-i", data, "--sort", "dso,sym", "--stdio"], check=True,
                             capture_output=True, text=True).stdout
    shares: dict[str, float] = {}
    for line in rep.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S.*?)\s+\[[.k]\]\s+(\S+)", line)
        if not m:
            continue
        pct, dso, sym = float(m.group(1)), m.group(2).strip(), m.group(3)
        if dso.startswith("[JIT]"):
            key = "jit"
        elif "libm" in dso and "sin" in sym:
            key = "libm sincos"
        elif "libm" in dso and ("exp" in sym or sym in _EXP_PATH):
            key = "libm exp (incl. wrapper, errno/underflow path)"
        elif "libm" in dso:
            key = "libm other"
        elif "_helperlib" in dso:
            key = "numba helper (numba_exp)"
        else:
            key = "rest (Python, NumPy, kernel, startup)"
        shares[key] = shares.get(key, 0.0) + pct
    kernel = sum(v for k, v in shares.items() if not k.startswith("rest"))
    return {"percent_of_samples": shares,
            "percent_of_kernel_samples": {k: 100 * v / kernel for k, v in shares.items() if not k.startswith("rest")}}


# ----------------------------------------------------------------------------- report
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--callgrind", action="store_true", help="also count instructions per step (about 2 min)")
    ap.add_argument("--lackey", action="store_true", help="also count FP operations per step (about 8 min)")
    ap.add_argument("--perf", action="store_true", help="also profile 100 runs with perf record (about 10 s)")
    ap.add_argument("--asm", action="store_true", help="count FMA and double instructions in the compiled loop")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "latest.json"),
                    help="JSON file to update (key 'flops_detail', merged; other keys are kept)")
    args = ap.parse_args(argv)

    hc = hand_count()
    peak = machine_peak()
    print("Hand count, thesis FSMC, one control step + one RK4 step:")
    print(f"  {'kernel':52s} {'calls':>5s} {'flops':>6s} {'total':>6s}")
    for r in hc["rows"]:
        print(f"  {r['kernel']:52s} {r['calls_per_step']:5d} {r['flops_per_call']:6d} {r['flops_per_step']:6d}")
    print(f"  total {hc['flops_per_step']} flops ({hc['divisions_per_step']} divisions), "
          f"{hc['sincos_pairs_per_step']} sin+cos pairs, {hc['exp_calls_per_step']} exp; "
          f"{hc['flops_per_step_parameter_products_hoisted']} with parameter products hoisted")
    kc = kernel_costs()
    costs = kc["median_ns"]
    print("Kernel microbenchmarks (dependent compiled loop, ns per call, median and min):")
    for name, ns in costs.items():
        print(f"  {name:48s} {ns:8.2f} {kc['min_ns'][name]:8.2f}")
    out = {"hand_count": hc, "kernel_ns": kc}
    # The VM hides the core clock (no cycle counter; cpu MHz is the 2.6 GHz TSC). A dependent double
    # multiply takes 4 cycles on Intel cores since Skylake, so the multiply chain bounds the clock
    # from above; the peak is quoted at the nominal clock and at that bound.
    out["clock_bound_ghz_from_4_cycle_multiply"] = 4.0 / kc["min_ns"]["multiply (latency)"]
    for label, ghz in (("nominal", None), ("upper", out["clock_bound_ghz_from_4_cycle_multiply"])):
        peak = machine_peak(ghz)
        t_min = hc["flops_per_step"] / (peak["peak_scalar_gflops_per_core"] * 1e9) * 1e6
        out[f"peak_{label}"] = peak
        out[f"scalar_peak_time_per_step_us_{label}"] = t_min
        print(f"Peak at the {label} clock, {peak['cores']} cores x {peak['ghz']:.2f} GHz: scalar "
              f"{peak['peak_scalar_gflops']:.1f} GFLOP/s ({peak['peak_scalar_gflops_per_core']:.1f} per core), "
              f"scalar FMA {peak['peak_scalar_fma_gflops']:.1f}, vector FMA {peak['peak_vector_fma_gflops']:.1f}; "
              f"the hand-counted flops of one step take {t_min:.3f} us on one core at scalar peak")
    if args.asm:
        out["asm_counts"] = fma_in_assembly()
        print("Compiled loop assembly:", out["asm_counts"])
    if args.callgrind:
        cg = callgrind_per_step()
        out["callgrind"] = cg
        ps = cg["instructions_per_step"]
        print(f"Callgrind, instructions per step (difference of {cg['steps_difference']} steps): "
              + ", ".join(f"{k} {v:.0f}" for k, v in ps.items()))
    if args.perf:
        pp = perf_profile()
        out["perf"] = pp
        print("perf, share of the kernel's samples:",
              ", ".join(f"{k} {v:.1f} %" for k, v in pp["percent_of_kernel_samples"].items()))
    if args.lackey:
        lk = lackey_per_step()
        out["lackey"] = lk
        ps = lk["per_step"]
        print(f"Lackey, IR operations per step: F64 alu {ps['F64_alu']:.0f}, V128 alu {ps['V128_alu']:.0f}, "
              f"V256 alu {ps['V256_alu']:.0f}, I64 alu {ps['I64_alu']:.0f}")
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = json.loads(path.read_text()) if path.exists() else {}
    doc.setdefault("flops_detail", {}).update(out)  # keeps the parts of an earlier run not redone now
    path.write_text(json.dumps(doc, indent=2))
    print(f"updated {path} (key 'flops_detail')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
