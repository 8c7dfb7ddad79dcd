"""Floating-point work of one step of the thesis FSMC simulation, the machine's peak, and where the
time of a step goes.

Run: ``python benchmarks/flops.py [--count] [--asm] [--callgrind] [--lackey] [--perf] [--out PATH]``.

Four estimates, each with its method:

1. **Hand count** (:func:`hand_count`): flops of every piece of one sample of the single-run kernel
   (``sim/_kernels.run``: one control step + one RK4 step; thesis plant, thesis FSMC with the
   thesis model, weighted-average fuzzy gain, no perturbations, dt = control_dt), read off the
   source of ``model/_kernels.py``, ``control/_kernels.py``, ``control/fuzzy.py``,
   ``control/reaching.py``, ``control/surfaces.py``, ``control/law.py``, ``sim/_kernels.py``,
   ``metrics/streaming.py`` and ``_fastmath.py``. The rules: one +, -, *, / = 1 flop (``x**2`` =
   1 multiply); abs, negation, comparisons, min/max, floor, selects and integer (bit) operations
   are not counted; the **path taken** is counted **as written**: an operation written twice
   counts twice, a conditional expression counts its taken arm only, an operation on constants
   alone (``0.0 ** 2``) is not counted. The polynomial ``sincos`` and ``exp`` of ``_fastmath``
   (which replaced libm's) are counted with their flops (43 and 39; an ``exp`` whose argument is
   below -745.2 returns 0 at once, 0 flops). Two parts of a step depend on the state:
   the nearest fuzzy set ``r*`` of ``|s|`` (``wavg_uniform`` multiplies ``E^|m|`` out) and whether
   ``exp(-alpha/|s|)`` underflows; :data:`STEADY_CASE` is the thesis run's, per joint.
2. **Count by execution** (``--count``, :func:`count_by_execution`): the same kernels run
   interpreted (``SCARA_DISABLE_JIT=1``, in a subprocess) on floats that count their arithmetic
   (:class:`Counted`), over one sample of the thesis run once it has settled; the hand count must
   equal it (``tests/test_flops.py``). It counts the same rules mechanically, so it checks the
   reading, not the compiler: LLVM may merge identical expressions (the control step's ``G(q)``
   repeats the sin/cos of its ``M(q)``; ``c1 c12`` and ``s1 s12`` appear in ``cp`` and ``cm``),
   fold ``x - 0.0``, and evaluate both arms of a select, and it drops the streaming metrics from
   ``run`` (they are stored only under ``on & False``); the instruction counts show what executes.
3. **Instruction counts**: ``--asm`` counts, in the assembly of ``run`` (single run) and
   ``run_block`` (the batch), the scalar and packed double instructions, FMA, and calls into
   libm; ``--callgrind`` runs ``valgrind --tool=callgrind`` on two processes that simulate
   different horizons: the difference of their instruction totals divided by the difference of
   their step counts is the instructions per step, split into compiled (JIT, not symbolised)
   code, libm and the rest. Numba code is compiled for ``NUMBA_CPU_NAME=haswell`` (AVX2) in a
   private cache, because valgrind does not emulate AVX-512 and would otherwise make numba
   recompile under valgrind (minutes); the scalar code is the same apart from instruction
   encoding. ``--lackey`` counts valgrind's floating-point IR operations per step.
4. **Microbenchmarks** (:func:`kernel_costs`): each kernel called through its current entry point
   in a compiled loop that replays the states of a recorded 4 s thesis run, its next input
   depending on the previous output (as in the simulation, where every stage waits for the
   previous one), median and fastest ns per call; the FSMC control step and its ablations
   (SMC-exp: no fuzzy gain; SMC: no exp(-alpha/|s|) either); the latencies of the polynomial
   sin+cos and exp (and libm's, for comparison), of a division, multiply and add; and the whole
   loop per step through ``run`` (recorded, what ``simulate`` runs), ``run_metrics`` (streaming
   metrics, the batch's scalar path) and ``run_block`` (16 runs in lock-step, vectorised).
   Compiled frames are not symbolised in ``perf`` (``--perf`` gives the split between compiled
   code and the rest), so this is how the step time is split between kernels.

Peak (:func:`machine_peak`): cores x nominal GHz (``cpu MHz`` of /proc/cpuinfo; the VM hides the
turbo clock) x flops per cycle. The single-run kernel is scalar double code without FMA (numba
without fastmath does not contract ``a*b + c``; ``--asm`` counts them), so its applicable peak
is 2 scalar FP operations per cycle per core (two FP execution ports). The batch kernel is
vectorised across runs, still without FMA: 2 ports x the vector width LLVM chose (``--asm``:
ymm = 4 doubles, zmm = 8). For reference the machine's FMA peaks are given too.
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

HERE = Path(__file__).resolve().parent

# ----------------------------------------------------------------------------- hand count
# Flops as written in the lane-major kernels of issue 15 (rules in the module docstring); redo the
# count when a kernel on the hot path changes (tests/test_flops.py compares it with the count by
# execution and fails until it is redone).
SINCOS = {  # _fastmath.sincos, one call gives sin and cos
    "y = x 2/pi + shift, n = y - shift": 3,
    "r = x - n (p1 + p2 + p3 + p3t), Cody-Waite in 4 parts": 8,
    "z = r^2": 1,
    "sin: r + r z P(z), P of degree 5 by Horner": 13,
    "hz = z/2, w = 1 - hz": 2,
    "cos: w + (((1 - w) - hz) + z^2 Q(z)), Q of degree 5 by Horner": 16,
}
EXP = {  # _fastmath.exp, argument >= -745.2 (below: returns 0, no flops)
    "y = x log2(e) + shift, k = y - shift": 3,
    "r = (x - k ln2_hi) - k ln2_lo": 4,
    "r^2, r^4": 2,
    "b0, b1, b2 (Estrin pairs of the degree-13 Taylor polynomial)": 18,
    "p = 1 + (r + r^2 ((b0 + b1 r^4) + b2 r^8))": 8,
    "normal result p 2^k1 2^k2": 2,
    "subnormal result p 2^m + 2^52": 2,
}
STRUCTURED_TERMS_THESIS = {  # model/_kernels.thesis_structured_terms after the two sincos
    "q0 + q1 (argument of the second sincos)": 1,
    "cp, cm, sm (cos q1, cos(2 q0 + q1), -sin q1 by products)": 9,
    "m11 = d0 + d1 cp": 2,
    "m12 = d2 + d3 cp + d4 cm": 4,
    "h0 = d8 sm qd0 qd1 + d9 sm qd1^2": 7,
    "h1 = (d10 s1 c12 + d11 sm) qd0^2": 6,
}
SOLVE_LDL = {  # model/_kernels.solve_ldl: 4 reciprocals
    "x2 = r2 (1/m22)": 2,
    "1/m00, l10, l30": 3,
    "d1, 1/d1, l31": 6,
    "d3 = m33 - l30 m03 - l31^2 d1": 5,
    "y1, y3": 6,
    "x3 = y3 (1/d3)": 2,
    "x1, x0": 8,
}
SOLVE_LDL_DIVISIONS = 4
METRICS_PER_JOINT = {  # metrics/streaming._update_joint
    "IAE += dt/2 (|e| + |e_prev|)": 4, "ISE += dt/2 (e^2 + e_prev^2)": 6,
    "ITAE += dt/2 (t |e| + t_prev |e_prev|)": 6, "energy += u_prev^2 dt": 3, "TV += |u - u_prev|": 2,
    "switch count (s s_prev, + 1)": 2, "outside and decreasing counts": 2, "sums of e^2, ed^2, u^2": 6,
}

STEADY_CASE = {"nearest": (0, 0, 2, 0), "smoothing": ("underflow", "underflow", "full", "underflow")}
"""The state-dependent branches of a settled thesis FSMC run, per joint: the nearest fuzzy set
``r*`` of ``|s|`` and ``exp(-alpha/|s|)`` ("underflow": 0 at once; "full": evaluated; "zero":
``s = 0``, not called). Joints 1, 2 and 4 track to ``|s| ~ 1e-12`` (set VS, the smoothing factor
underflows); joint 3, the quill, whose gravity the thesis controller does not compensate, holds
``|s| = 0.27`` (set M, ``r* = 2``, a full exp) from sample 385 on. :func:`count_by_execution`
finds the case from the state it counts at; the test checks that it is this one."""

UNSEEN_BY_COUNTER = {"loop: samples-done count i + 1.0 (an integer loop index)": 1}
"""Flops of the hand count that the count by execution cannot see (both operands are plain Python
numbers there)."""


def _rule_weights_flops(r_star: int) -> int:
    """Flops of the five ``_rule_weight`` calls of ``wavg_uniform`` around the nearest set ``r*``:
    ``m = k - r*`` (1 each), then ``b^|m|`` by ``_power`` (``b^2`` always, one more product for
    ``|m| = 3, 4`` and for ``m = 0``, whose ``b^m`` is computed and dropped) and ``E^|m| g_|m|``."""
    total = 0
    for k in range(5):
        m = abs(k - r_star)
        power = 1 + (1 if m in (0, 3, 4) else 0)
        total += 1 + power + (0 if m == 0 else 1)
    return total


def hand_count(nearest: tuple[int, ...] = STEADY_CASE["nearest"],
               smoothing: tuple[str, ...] = STEADY_CASE["smoothing"]) -> dict:
    """Flops of one sample of the single-run kernel (thesis plant and FSMC; module docstring), for
    the state-dependent case ``nearest``, ``smoothing`` (per joint, as in :data:`STEADY_CASE`)."""
    sincos, exp = sum(SINCOS.values()), sum(EXP.values())  # 43, 39
    st = sum(STRUCTURED_TERMS_THESIS.values()) + 2 * sincos  # 29 + 86
    st_gravity = st - 2  # G(q) = h(q, qd = 0): qd0^2 and qd1^2 are 0.0 ** 2, constants
    solve = sum(SOLVE_LDL.values())  # 32
    rows = []  # part, name, calls per step, flops, divisions, sincos, exp (full), exp (early return)

    def add(part, name, calls, flops, div=0, sc=0, ex=0, early=0):
        if calls:
            rows.append((part, name, calls, flops, div, sc, ex, early))

    add("loop", "loop: t = t0 + i Tc, samples done i + 1.0", 1, 3)
    add("loop", "loop: measure q + sigma n, qd + sigma n (zero noise), 4 joints", 1, 16)
    add("loop", "loop: actuate rate_max Tc (no limits), e and ed, 4 joints", 1, 12)
    add("control", "control: h, trapezoidal integral of e, super-twisting z", 1, 1 + 4 * 8)
    add("control", "control: PID surface s = ed + lam e + lam^2/4 I, 4 joints", 1, 4 * 8)
    # wavg_uniform: r* (3), z* (4), exp(d z*) (1 + exp), 1/E, weights, num (9), den (4), ratio; N k_f
    for r in sorted(set(nearest)):
        add("control", f"control: fuzzy k_fuz = N wavg_uniform(|s|), nearest set r* = {r}", nearest.count(r),
            3 + 4 + 1 + exp + 1 + _rule_weights_flops(r) + 9 + 4 + 1 + 1, 2, 0, 1)
    # errors (2), -alpha/|s| (1 if s != 0), exp, Q smooth sgn(s) + k s (4), v of the PID surface (5), a (2)
    for case in ("zero", "underflow", "full"):
        n_case = sum(1 for c in smoothing if c == case)
        div = 0 if case == "zero" else 1
        add("control", f"control: reaching Q exp(-alpha/|s|) sgn s + k s, a = qdd_d + v + r; exp {case}", n_case,
            2 + div + (exp if case == "full" else 0) + 4 + 5 + 2, div, 0, 1 if case == "full" else 0,
            1 if case == "underflow" else 0)
    # M a (16), + h (4), - G (7: sgn G3 is -1.0 * 0.0, constants)
    add("control", "control: model torque M a + C qd - G (M, h at qd and G at qd = 0)", 1,
        st + st_gravity + 16 + 4 + 7, 0, 4)
    add("plant", "plant stage: force u - (b qd + 0) + d (no Coulomb, no disturbance)", 4, 4 * 4)
    add("plant", "plant stage: structured_terms (thesis, derived coefficients)", 4, st, 0, 2)
    add("plant", "plant stage: f - h, solve_ldl (4 reciprocals)", 4, 4 + solve, SOLVE_LDL_DIVISIONS)
    add("plant", "RK4: stage sums and next stage state, 4 joints", 4, 4 * 10)
    add("plant", "RK4: t + sub dt, dt/6, x += dt/6 sum", 1, 2 + 1 + 16, 1)
    add("metrics", "streaming metrics update (run_metrics, run_block; compiled out of run)", 1,
        1 + 4 * sum(METRICS_PER_JOINT.values()) + 2)

    def total(col, parts=("loop", "control", "plant")):
        return sum(r[2] * r[col] for r in rows if r[0] in parts)

    sincos_calls, exp_full = total(5), total(6)
    flops = total(3)
    return {
        "rows": [{"part": p, "kernel": n, "calls_per_step": c, "flops_per_call": f, "flops_per_step": c * f,
                  "divisions_per_call": d, "sincos_per_call": s, "exp_per_call": e, "exp_early_return_per_call": x}
                 for p, n, c, f, d, s, e, x in rows],
        "case": {"nearest": list(nearest), "smoothing": list(smoothing)},
        "flops_per_step": flops,
        "flops_per_step_with_metrics": total(3, ("loop", "control", "plant", "metrics")),
        "flops_by_part": {p: total(3, (p,)) for p in ("loop", "control", "plant", "metrics")},
        "divisions_per_step": total(4),
        "sincos_pairs_per_step": sincos_calls,
        "exp_calls_per_step": exp_full,
        "exp_early_returns_per_step": total(7),
        "flops_in_polynomials_per_step": sincos_calls * sincos + exp_full * exp,
        "flops_outside_polynomials_per_step": flops - sincos_calls * sincos - exp_full * exp,
        "flops_per_sincos": sincos,
        "flops_per_exp": exp,
    }


# ----------------------------------------------------------------------------- count by execution
_TALLY: dict[str, int] = {}
_IN_POLY = [0]


def _tally(kind: str, value):
    if value is NotImplemented:
        return value
    key = ("poly_" if _IN_POLY[0] else "") + kind
    _TALLY[key] = _TALLY.get(key, 0) + 1
    return Counted(value)


class Counted(float):
    """A float that counts the +, -, *, / (and ``x**2``, as a multiply) it takes part in, by the
    rules of the hand count; abs, negation and comparisons are not counted. NumPy scalars defer to
    it (``__array_ufunc__ = None``), so an operation with a NumPy float is counted too. The four
    counted operators are attached below the class (:func:`_counting`)."""

    __slots__ = ()
    __array_ufunc__ = None

    def __pow__(self, o):
        if o != 2:
            raise TypeError(f"Counted ** {o!r}: only squares are counted (as one multiply)")
        return _tally("mul", float.__mul__(self, self))

    def __rpow__(self, o):
        raise TypeError("a power with a counted exponent is not counted")

    def __neg__(self):
        return Counted(float.__neg__(self))

    def __pos__(self):
        return self

    def __abs__(self):
        return Counted(float.__abs__(self))

    def __floordiv__(self, o):
        raise TypeError("// is not counted")

    __rfloordiv__ = __mod__ = __rmod__ = __floordiv__


def _counting(kind: str, method):
    def op(self, other):
        return _tally(kind, method(self, other))
    return op


for _kind, _names in (("add", ("__add__", "__radd__")), ("sub", ("__sub__", "__rsub__")),
                      ("mul", ("__mul__", "__rmul__")), ("div", ("__truediv__", "__rtruediv__"))):
    for _name in _names:
        setattr(Counted, _name, _counting(_kind, getattr(float, _name)))


def _counted(a):
    """An object array of :class:`Counted` with the values of the float array ``a``."""
    a = np.asarray(a, dtype=np.float64)
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape):
        out[idx] = Counted(a[idx])
    return out


def _count_child(sample: int) -> dict:
    """In a process with ``SCARA_DISABLE_JIT=1``: run the interpreted single-run kernel on counted
    floats for ``sample + 2`` samples of the thesis FSMC run and return the counts of sample
    ``sample`` (whole period, control step alone), of one RK4 step from its state, and its ``s``."""
    from scara_control import _jit

    if _jit.JIT_ENABLED:
        raise RuntimeError("the count by execution needs SCARA_DISABLE_JIT=1")
    from scara_control import FuzzySMC, Robot, ThesisDynamics, thesis_scenario
    from scara_control import _fastmath as fm
    from scara_control._lanes import at
    from scara_control.control import _kernels as CK
    from scara_control.control.controllers import ControllerPack
    from scara_control.metrics import streaming as MK
    from scara_control.sim import _kernels as SK
    from scara_control.sim.options import SimOptions
    from scara_control.sim.simulate import initial_state, prepare

    def snapshot():
        return dict(_TALLY)

    def diff(a, b):
        return {k: b.get(k, 0) - a.get(k, 0) for k in set(a) | set(b) if b.get(k, 0) != a.get(k, 0)}

    def polynomial(fn, name):
        def wrapped(x):
            before = sum(_TALLY.values())
            _IN_POLY[0] += 1
            try:
                out = fn(x)
            finally:
                _IN_POLY[0] -= 1
            key = name if sum(_TALLY.values()) > before else name + "_early_return"
            _TALLY[key] = _TALLY.get(key, 0) + 1
            return out
        return wrapped

    calls = []

    def controller_lanes(*args):
        before = snapshot()
        CK_controller_lanes(*args)
        calls.append((before, snapshot()))

    def metrics_init(W, L, r, mb):  # counted zeros (the kernel stores 0.0, a Python float)
        for k in range(MK.N_MB):
            W[at(mb + k, L, r)] = Counted(0.0)

    def floor(x):
        return Counted(math.floor(x)) if isinstance(x, Counted) else np_floor(x)

    CK_controller_lanes, np_floor = CK.controller_lanes, np.floor
    fm.exp, fm.sincos = polynomial(fm.exp, "exp"), polynomial(fm.sincos, "sincos")
    CK.controller_lanes, MK.metrics_init, np.floor = controller_lanes, metrics_init, floor

    plant, ctrl = ThesisDynamics(Robot.thesis()), FuzzySMC.thesis()
    opts = SimOptions(dt=1e-4)
    n = sample + 2
    pr = prepare(plant, thesis_scenario().reference, (n - 0.5) * opts.dt, opts)
    if pr.n != n or pr.n_sub != 1:
        raise RuntimeError(f"expected {n} samples and one plant step per sample, got {pr.n} and {pr.n_sub}")
    x0 = initial_state(plant, pr, None, None)
    pert = SK.neutral_perturbations()
    pack = ctrl.pack()
    cpack = ControllerPack(**{f: _counted(v) if isinstance(v, np.ndarray) and v.dtype == np.float64 else v
                              for f, v in pack._asdict().items()})
    timing = pr.timing()
    timing = timing._replace(dt=Counted(timing.dt), Tc=Counted(timing.Tc), t0=Counted(timing.t0))
    rec = SK.Record(np.full(n, np.nan), *(np.full((n, 4), np.nan) for _ in range(5)))
    spec, out = SK.no_metrics()
    status = np.zeros((1, 3))
    W = _counted(np.zeros(SK.N_W))
    _, mt, aux = SK.scratch(1)
    SK.run(SK.Plants(plant.kind, _counted(plant.params[None]), _counted(pert[None]), _counted(x0[None])), cpack,
           timing, pr.limits(), SK.Reference(*(_counted(a) for a in (pr.ref_q, pr.ref_qd, pr.ref_qdd))), spec, rec, out,
           status, W, mt, aux)
    if status[0, 0] != SK.STATUS_OK or len(calls) != n:
        raise RuntimeError(f"the counted run stopped: status {status[0].tolist()}, {len(calls)} control calls")
    period = diff(calls[sample][0], calls[sample + 1][0])
    control = diff(*calls[sample])
    # one RK4 step from the recorded state of the sample, with its torque
    q, qd, u = (_counted(a[sample]) for a in (rec.q, rec.qd, rec.u))
    before = snapshot()
    SK.integrate_interval(plant.kind, _counted(plant.params), _counted(pert), SK.INTEGRATOR_RK4,
                          Counted(pr.t_grid[sample]), Counted(pr.dt), 1, q, qd, u, _counted(np.zeros(4)),
                          _counted(np.zeros(SK.N_W)))
    plant_step = diff(before, snapshot())
    return {"sample": sample, "t": float(pr.t_grid[sample]), "s": rec.s[sample].tolist(),
            "alpha": pack.gains[0, 2].tolist(), "recurrence": pack.fz_recurrence[:, :2].tolist(),
            "period": period, "control": control, "plant_step": plant_step}


def case_of_state(s, alpha, recurrence) -> dict:
    """The state-dependent case of :func:`hand_count` at the sliding variables ``s`` (4,): the
    nearest set ``r* = clip(floor((|s| - c0)/h + 1/2), 0, 4)`` of ``wavg_uniform`` (``recurrence``
    rows ``(c0, 1/h, ...)``) and whether ``exp(-alpha/|s|)`` is 0 (its argument below -745.2)."""
    nearest, smoothing = [], []
    for sj, aj, (c0, inv_h) in zip(s, alpha, recurrence, strict=True):
        a = abs(sj)
        nearest.append(int(min(max(math.floor((a - c0) * inv_h + 0.5), 0), 4)))
        smoothing.append("zero" if a == 0.0 else ("underflow" if -aj / a < -745.2 else "full"))
    return {"nearest": tuple(nearest), "smoothing": tuple(smoothing)}


def _flops_of(counts: dict, prefix: str = "") -> int:
    return sum(counts.get(prefix + k, 0) for k in ("add", "sub", "mul", "div"))


def count_by_execution(sample: int = 500) -> dict:
    """Count the flops of sample ``sample`` of the thesis FSMC run by executing the kernels on
    counted floats (module docstring, method 2; a subprocess, about 10 s), beside the hand count
    for the case found at that sample. ``agrees``: both give the same control step, RK4 step and
    whole sample (with the streaming metrics: the interpreted kernel evaluates them, as
    ``run_metrics`` and ``run_block`` do; less :data:`UNSEEN_BY_COUNTER`), divisions, sincos and
    exp calls."""
    env = dict(os.environ, SCARA_DISABLE_JIT="1")
    code = (f"import json, sys; sys.path.insert(0, {str(HERE)!r}); import flops; "
            f"print(json.dumps(flops._count_child({sample})))")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"the count by execution failed:\n{p.stderr[-3000:]}")
    got = json.loads(p.stdout.strip().splitlines()[-1])
    case = case_of_state(got["s"], got["alpha"], got["recurrence"])
    hc = hand_count(case["nearest"], case["smoothing"])
    by_part = hc["flops_by_part"]

    def all_flops(c):
        return _flops_of(c) + _flops_of(c, "poly_")

    def divisions(c):
        return c.get("div", 0) + c.get("poly_div", 0)

    counted = {
        "control_step": all_flops(got["control"]),
        "rk4_step": all_flops(got["plant_step"]),
        "sample_with_metrics": all_flops(got["period"]) + sum(UNSEEN_BY_COUNTER.values()),
        "divisions_per_sample": divisions(got["period"]),
        "sincos_per_sample": got["period"].get("sincos", 0),
        "exp_per_sample": got["period"].get("exp", 0),
        "exp_early_returns_per_sample": got["period"].get("exp_early_return", 0),
        "polynomial_flops_per_sample": _flops_of(got["period"], "poly_"),
    }
    expected = {
        "control_step": by_part["control"],
        "rk4_step": by_part["plant"],
        "sample_with_metrics": hc["flops_per_step_with_metrics"],
        "divisions_per_sample": hc["divisions_per_step"],
        "sincos_per_sample": hc["sincos_pairs_per_step"],
        "exp_per_sample": hc["exp_calls_per_step"],
        "exp_early_returns_per_sample": hc["exp_early_returns_per_step"],
        "polynomial_flops_per_sample": hc["flops_in_polynomials_per_step"],
    }
    return {"sample": got["sample"], "t": got["t"], "s": got["s"], "case": {k: list(v) for k, v in case.items()},
            "counted": counted, "hand_count": expected, "agrees": counted == expected, "raw": got}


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


def machine_peak(ghz: float | None = None, vector_doubles: int | None = None) -> dict:
    """Peak double-precision rates of this machine (module docstring for the assumptions), at the
    nominal clock of /proc/cpuinfo or at ``ghz``; ``vector_doubles``: the vector width the batch
    kernel uses (default: the widest the CPU has)."""
    cpu = cpu_info()
    cores = os.cpu_count() or 1
    ghz = cpu["mhz"] / 1000.0 if ghz is None else float(ghz)
    flags = f" {cpu['flags']} "
    fma = 2 if " fma " in flags else 1
    widest = 8 if " avx512f " in flags else (4 if " avx " in flags else 2)
    vec = widest if vector_doubles is None else int(vector_doubles)
    return {
        "cores": cores,
        "ghz": ghz,
        "vector_doubles": vec,
        "scalar_no_fma_flops_per_cycle_per_core": 2,
        "vector_no_fma_flops_per_cycle_per_core": 2 * vec,
        "vector_fma_flops_per_cycle_per_core": 2 * widest * fma,
        "peak_scalar_gflops_per_core": 2 * ghz,
        "peak_scalar_gflops": 2 * ghz * cores,
        "peak_scalar_fma_gflops": 2 * fma * ghz * cores,
        "peak_vector_no_fma_gflops_per_core": 2 * vec * ghz,
        "peak_vector_no_fma_gflops": 2 * vec * ghz * cores,
        "peak_vector_fma_gflops": 2 * widest * fma * ghz * cores,
    }


# ----------------------------------------------------------------------------- microbenchmarks
TINY = 1e-30


def _harnesses():
    """Compiled loops around single kernels (not cached: compiled on first use, about a minute).

    Each loop replays the states of a recorded thesis run (``Q, QD, U`` and the reference), so the
    arguments are those of the simulation (the cost of ``exp`` depends on the argument: below
    -745.2 it returns 0 at once). Each output is fed back into the next input, ``x + 1e-30 * out``:
    a true dependency, as in the simulation where every stage waits for the previous one, with no
    visible change of the values.
    """
    import numba

    from scara_control import _fastmath as fm
    from scara_control._lanes import load13
    from scara_control.control import _kernels as CK
    from scara_control.control import _layout as CL
    from scara_control.control.fuzzy import wavg_general, wavg_uniform
    from scara_control.model import _kernels as dyn
    from scara_control.sim import _kernels as SK

    tiny = TINY
    jit = numba.njit(nogil=True, error_model="numpy", _nrt=False)  # scara_control._jit's options, no cache

    @jit
    def load(Q, QD, i, fb, q, qd):
        m = Q.shape[0]
        for j in range(4):
            q[j] = Q[i % m, j] + tiny * fb
            qd[j] = QD[i % m, j] + tiny * fb

    @jit
    def terms(kind, p, Q, QD, n):
        """dyn.structured_terms with the coefficients as a tuple in registers (as the plant stage)."""
        d = load13(p, 1, 0, dyn.N_BASE)
        m = Q.shape[0]
        acc = 0.0
        for i in range(n):
            k = i % m
            t = dyn.structured_terms(kind, d, Q[k, 0] + tiny * acc, Q[k, 1] + tiny * acc, QD[k, 0] + tiny * acc,
                                     QD[k, 1] + tiny * acc)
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
    def rhs(kind, p, pert, Q, QD, U, q, qd, dnoise, out, W, n):
        m = Q.shape[0]
        for i in range(n):
            load(Q, QD, i, out[0], q, qd)
            SK.rhs(kind, p, pert, (i % m) * 1e-4, q, qd, U[i % m], dnoise, out, W)
        return out[0]

    @jit
    def rk4(kind, p, pert, Q, QD, U, q, qd, dnoise, W, n_sub, n):
        m = Q.shape[0]
        for i in range(n):
            load(Q, QD, i, q[0], q, qd)
            SK.integrate_interval(kind, p, pert, SK.INTEGRATOR_RK4, (i % m) * 1e-4, 1e-4, n_sub, q, qd, U[i % m],
                                  dnoise, W)
        return q[0]

    @jit
    def control(pack, Q, QD, QR, QDR, QDDR, W, n):
        """The simulator's control sample: measured q, qd into the lane, controller_lanes, u out
        (gains loaded once, as in a run)."""
        m = Q.shape[0]
        CK.load_controller(W, 1, 0, 0, pack, 0)
        acc = 0.0
        for i in range(n):
            r = i % m
            if r == 0:  # restart the replay: the controller state of the recorded run at t = 0
                for k in range(CL.N_STATE):
                    W[CL.CB_STATE + k] = 0.0
            for j in range(4):
                W[CL.CB_QM + j] = Q[r, j] + tiny * acc
                W[CL.CB_QDM + j] = QD[r, j] + tiny * acc
            CK.controller_lanes(W, 1, 1, 0, pack, r * 1e-4, (QR[r, 0], QR[r, 1], QR[r, 2], QR[r, 3]),
                                (QDR[r, 0], QDR[r, 1], QDR[r, 2], QDR[r, 3]),
                                (QDDR[r, 0], QDDR[r, 1], QDDR[r, 2], QDDR[r, 3]))
            acc = W[CL.CB_U]
        return acc

    @jit
    def control_wrapper(pack, Q, QD, QR, QDR, QDDR, q, qd, state, u, s, k, W, n):
        """CK.control_step, the wrapper for one controller called from Python (copies the pack's
        row and the state in and out at every call)."""
        m = Q.shape[0]
        for i in range(n):
            r = i % m
            if r == 0:
                state[:] = 0.0
            load(Q, QD, i, u[0], q, qd)
            CK.control_step(pack, r * 1e-4, q, qd, QR[r], QDR[r], QDDR[r], state, u, s, k, W)
        return u[0]

    @jit
    def uniform(S, j, rc, peaks, n):
        rec = (rc[0], rc[1], rc[2], rc[3], rc[4], rc[5], rc[6], rc[7])
        pk = (peaks[0], peaks[1], peaks[2], peaks[3], peaks[4])
        acc = 0.0
        m = S.shape[0]
        for i in range(n):
            acc = wavg_uniform(abs(S[i % m, j]) + tiny * acc, rec, pk)
        return acc

    @jit
    def general(S, j, centers, inv_sigmas, peaks, n):
        c = (centers[0], centers[1], centers[2], centers[3], centers[4])
        iv = (inv_sigmas[0], inv_sigmas[1], inv_sigmas[2], inv_sigmas[3], inv_sigmas[4])
        pk = (peaks[0], peaks[1], peaks[2], peaks[3], peaks[4])
        acc = 0.0
        m = S.shape[0]
        for i in range(n):
            acc = wavg_general(abs(S[i % m, j]) + tiny * acc, c, iv, pk)
        return acc

    @jit
    def sincos(x0, n):
        acc = 0.0
        for _ in range(n):
            s, c = fm.sincos(x0 + tiny * acc)
            acc = s + c
        return acc

    @jit
    def sincos_libm(x0, n):
        acc = 0.0
        for _ in range(n):
            x = x0 + tiny * acc
            acc = math.sin(x) + math.cos(x)
        return acc

    @jit
    def exp(x0, n):
        acc = 0.0
        for _ in range(n):
            acc = fm.exp(x0 + tiny * acc)
        return acc

    @jit
    def exp_libm(x0, n):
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

    return {"terms": terms, "accel": accel, "rhs": rhs, "rk4": rk4, "control": control,
            "control_wrapper": control_wrapper, "uniform": uniform, "general": general, "sincos": sincos,
            "sincos_libm": sincos_libm, "exp": exp, "exp_libm": exp_libm, "div": div, "mul": mul, "add": add,
            "mul_add": mul_add}


RK4_STEPS_PER_CALL = 16
"""Steps per ``integrate_interval`` call of the RK4 microbenchmark (amortises its copy-in)."""


def kernel_costs(repeats: int = 9, n: int = 200_000) -> dict:
    """ns per call of the hot-path kernels, each in a dependent compiled loop replaying a recorded
    4 s thesis run (see :func:`_harnesses`), and the whole loop per step (:func:`loop_per_step`):
    the median of ``repeats`` timings (key ``median_ns``) and the fastest (``min_ns``; the machine
    is a shared VM whose speed drifts between phases, and the minimum is the least disturbed
    estimate).

    The pieces, through the kernels' current entry points: ``structured_terms`` (M and h, the
    coefficients in registers, as in a plant stage); ``accel`` (M^-1 (f - h), the model's
    ``forward``); ``integrate_interval`` with 16 RK4 steps per call, per step (the plant step of
    the simulator after its copy-in of parameters, perturbations and state, which a call pays
    once; no longer separable otherwise: the stage is inlined) and with 1 step per call (copy-in
    included); ``rhs`` (the Python path's right-hand side: copy-in, the disturbance at the three
    RK4 stage times, one stage); the control sample through ``controller_lanes`` with the gains
    loaded once (what a run does at each sample) for FSMC, SMC-exp (no fuzzy gain) and SMC (no
    exp(-alpha/|s|) either), and FSMC through ``control_step`` (the wrapper for one controller
    called from Python, which copies the controller in and out); the fuzzy gain by
    ``wavg_uniform`` (the controller's one-exp path for the thesis's equally spaced sets) and
    ``wavg_general`` (5 exp); latencies of the polynomial sin+cos and exp, libm's for comparison,
    a division, a multiply and an add.
    """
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
    from scara_control.control import _layout as CL
    from scara_control.sim import _kernels as SK

    h = _harnesses()
    robot = Robot.thesis()
    pert = SK.neutral_perturbations()
    ref = thesis_scenario().reference
    mins: dict[str, float] = {}
    med: dict[str, float] = {}

    def timed(key, fn, *args, per_call=1):
        fn(*args, 10)  # compile and warm up
        out = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn(*args, n)
            out.append((time.perf_counter() - t) / (n * per_call) * 1e9)
        med[key], mins[key] = statistics.median(out), min(out)

    def v4():
        return np.empty(4)

    for label, plant in (("thesis", ThesisDynamics(robot)), ("rigid", RigidBodyDynamics(robot))):
        ctrl = FuzzySMC.thesis() if label == "thesis" else FuzzySMC.thesis(plant)
        r = simulate(plant, ctrl, ref, 4.0)
        Q, QD, U = (np.ascontiguousarray(x) for x in (r.q, r.qd, r.u))
        QR, QDR, QDDR = (np.ascontiguousarray(x) for x in (r.q_ref, r.qd_ref, r.qdd_ref))
        k, p = plant.kind, plant.params

        def w_sim():
            return SK.scratch(1)[0]

        timed(f"structured_terms[{label}]", h["terms"], k, p, Q, QD)
        timed(f"accel[{label}]", h["accel"], k, p, Q, QD, U, v4(), v4())
        timed(f"RK4 step (integrate_interval, {RK4_STEPS_PER_CALL} steps per call)[{label}]", h["rk4"], k, p, pert,
              Q, QD, U, v4(), v4(), np.zeros(4), w_sim(), RK4_STEPS_PER_CALL, per_call=RK4_STEPS_PER_CALL)
        timed(f"integrate_interval, 1 RK4 step per call (copy-in included)[{label}]", h["rk4"], k, p, pert, Q, QD, U,
              v4(), v4(), np.zeros(4), w_sim(), 1)
        timed(f"rhs (Python path: copy-in, disturbance, one stage)[{label}]", h["rhs"], k, p, pert, Q, QD, U, v4(),
              v4(), np.zeros(4), v4(), w_sim())
        laws = [("FSMC", ctrl)]
        if label == "thesis":  # ablations of the law on the same recorded states
            laws += [("SMC-exp", ExponentialSMC.thesis()), ("SMC", SMC.thesis())]
        for name, c in laws:
            timed(f"control sample {name} (controller_lanes)[{label}]", h["control"], c.pack(), Q, QD, QR, QDR, QDDR,
                  np.zeros(CL.N_CB))
        timed(f"control_step FSMC (Python-call wrapper)[{label}]", h["control_wrapper"], ctrl.pack(), Q, QD, QR, QDR,
              QDDR, v4(), v4(), ctrl.initial_state(), np.zeros(4), v4(), v4(), np.zeros(CL.N_CB))
        if label == "thesis":
            pk = ctrl.pack()
            S = np.ascontiguousarray(r.s)
            for j in (0, 2):
                timed(f"fuzzy wavg_uniform (joint {j + 1}, recorded |s|)", h["uniform"], S, j,
                      np.ascontiguousarray(pk.fz_recurrence[j]), pk.fz_peaks)
            timed("fuzzy wavg_general (joint 1, recorded |s|)", h["general"], S, 0,
                  np.ascontiguousarray(pk.fz_centers[0]), np.ascontiguousarray(pk.fz_inv_sigmas[0]), pk.fz_peaks)
    timed("sin + cos, _fastmath.sincos (0.7 rad)", h["sincos"], 0.7)
    timed("sin + cos, libm (0.7 rad)", h["sincos_libm"], 0.7)
    timed("exp, _fastmath (-0.7)", h["exp"], -0.7)
    timed("exp, _fastmath (-8000, early return 0)", h["exp"], -8000.0)
    timed("exp, libm (-0.7)", h["exp_libm"], -0.7)
    timed("exp, libm (-8000, underflows to 0)", h["exp_libm"], -8000.0)
    timed("division (latency)", h["div"], 1.0000001)
    timed("multiply (latency)", h["mul"], 1.0000001)
    timed("add (latency)", h["add"], 1e-9)
    timed("multiply + add (latency)", h["mul_add"], 0.999)
    for label, plant in (("thesis", ThesisDynamics(robot)), ("rigid", RigidBodyDynamics(robot))):
        ctrl = FuzzySMC.thesis() if label == "thesis" else FuzzySMC.thesis(plant)
        for key, (m, b) in loop_per_step(plant, ctrl, repeats).items():
            med[f"{key}[{label}]"], mins[f"{key}[{label}]"] = m, b
    return {"median_ns": med, "min_ns": mins}


def loop_per_step(plant, ctrl, repeats: int, t_final: float = 4.0) -> dict[str, tuple[float, float]]:
    """ns per step (median, fastest of ``repeats``) of the compiled closed loop itself on the thesis
    scenario: ``run`` (one run, recorded: what ``simulate`` runs), ``run_metrics`` (one run, the
    streaming metrics, no recording: the batch's scalar path) and ``run_block`` (``LANES`` equal
    runs in lock-step on one thread, vectorised: per run-step)."""
    from scara_control import thesis_scenario
    from scara_control.control.controllers import stack_packs
    from scara_control.metrics import MetricOptions
    from scara_control.metrics import streaming as MK
    from scara_control.sim import _kernels as SK
    from scara_control.sim.options import SimOptions
    from scara_control.sim.simulate import initial_state, prepare

    pr = prepare(plant, thesis_scenario().reference, t_final, SimOptions(dt=1e-4))
    x0 = initial_state(plant, pr, None, None)
    pert = SK.neutral_perturbations()
    mopts = MetricOptions()
    spec = SK.MetricSpec(True, float(mopts.window_start(pr.t_grid[0], pr.t_grid[-1])),
                         np.ascontiguousarray(mopts.band_vector(), dtype=np.float64))
    n, lanes = pr.n, SK.LANES
    common = (pr.timing(), pr.limits(), pr.reference())
    one = SK.Plants(plant.kind, plant.params[None], pert[None], x0[None])
    block = SK.Plants(plant.kind, np.repeat(plant.params[None], lanes, 0), np.repeat(pert[None], lanes, 0),
                      np.repeat(x0[None], lanes, 0))
    record = SK.Record(np.empty(n), *(np.empty((n, 4)) for _ in range(5)))
    status1, status16 = np.zeros((1, 3)), np.zeros((lanes, 3))
    out1, out16 = np.zeros((1, MK.N_METRICS, 4)), np.zeros((lanes, MK.N_METRICS, 4))
    no_spec, no_out = SK.no_metrics()
    cases = {
        "whole loop per step, run (recorded)": (
            lambda: SK.run(one, ctrl.pack(), *common, no_spec, record, no_out, status1, *SK.scratch(1)), 1),
        "whole loop per step, run_metrics (streaming metrics)": (
            lambda: SK.run_metrics(one, ctrl.pack(), *common, spec, SK.no_record(), out1, status1, *SK.scratch(1)), 1),
        f"whole loop per run-step, run_block ({lanes} lanes, 1 thread)": (
            lambda: SK.run_block(block, stack_packs([ctrl.pack()] * lanes), *common, spec, SK.no_record(), out16,
                                 status16, *SK.scratch(lanes), 0, lanes), lanes),
    }
    res = {}
    for key, (fn, runs) in cases.items():
        times = []
        for _ in range(repeats + 1):  # the first call compiles or loads the kernel
            t = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t) / ((n - 1) * runs) * 1e9)
        ok = status1[0, 0] == SK.STATUS_OK if runs == 1 else bool((status16[:, 0] == SK.STATUS_OK).all())
        if not ok:
            raise RuntimeError(f"{key}: the run diverged")
        res[key] = (statistics.median(times[1:]), min(times[1:]))
    return res


_ASM_CHILD = r"""
import json, re
import numpy as np
from scara_control import FuzzySMC, Robot, ThesisDynamics, simulate, thesis_scenario
from scara_control.sim import _kernels as SK
from scara_control.sim.batch import simulate_batch
sc = thesis_scenario()
plant = ThesisDynamics(Robot.thesis())
simulate(plant, FuzzySMC.thesis(), sc.reference, 0.01)
simulate_batch(plant, [FuzzySMC.thesis()] * 2, sc.reference, 0.01)
ops = {"fma": r"\bvf(n)?m(add|sub)\w*", "scalar_double_arith": r"\bv?(add|sub|mul|div)sd\b",
       "scalar_double_div": r"\bv?divsd\b", "packed_double_arith": r"\bv?(add|sub|mul|div)pd\b",
       "packed_double_arith_xmm": r"\bv?(add|sub|mul|div)pd\s.*%xmm",
       "packed_double_arith_ymm": r"\bv?(add|sub|mul|div)pd\s.*%ymm",
       "packed_double_arith_zmm": r"\bv?(add|sub|mul|div)pd\s.*%zmm", "packed_double_div": r"\bv?divpd\b",
       "call_sites_sin": r"\$sin\b", "call_sites_cos": r"\$cos\b", "call_sites_sincos": r"\$sincos\b",
       "call_sites_exp": r"\$exp\b", "call_sites_numba_exp": r"numba_exp", "calls": r"^\s+call",
       "instructions": r"^\s+[a-z]"}
out = {}
for name, disp in (("run", SK.run), ("run_block", SK.run_block)):
    asm = "\n".join(disp.inspect_asm().values())
    out[name] = {k: len(re.findall(v, asm, re.M)) for k, v in ops.items()}
print(json.dumps(out))
"""


def fma_in_assembly() -> dict:
    """Static counts in the assembly of the compiled single-run kernel ``run`` and the batch kernel
    ``run_block`` (FMA? scalar or packed, which width? calls into libm?).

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
    ap.add_argument("--count", action="store_true", help="also count the flops by execution (about 10 s)")
    ap.add_argument("--callgrind", action="store_true", help="also count instructions per step (about 2 min)")
    ap.add_argument("--lackey", action="store_true", help="also count FP operations per step (about 8 min)")
    ap.add_argument("--perf", action="store_true", help="also profile 100 runs with perf record (about 10 s)")
    ap.add_argument("--asm", action="store_true", help="count FMA and double instructions in the compiled loops")
    ap.add_argument("--repeats", type=int, default=9, help="timed repeats per microbenchmark (default 9)")
    ap.add_argument("--out", default=str(HERE / "results" / "latest.json"),
                    help="JSON file to update (key 'flops_detail', merged; other keys are kept)")
    args = ap.parse_args(argv)

    print(f"CPU {cpu_info()['model']}, load {os.getloadavg()}")
    hc = hand_count()
    print("Hand count, thesis FSMC, one sample of the single-run kernel (control step + RK4 step), "
          f"case {hc['case']}:")
    print(f"  {'kernel':84s} {'calls':>5s} {'flops':>6s} {'total':>6s}")
    for r in hc["rows"]:
        print(f"  {r['kernel']:84s} {r['calls_per_step']:5d} {r['flops_per_call']:6d} {r['flops_per_step']:6d}")
    print(f"  total {hc['flops_per_step']} flops per step without the streaming metrics (run), "
          f"{hc['flops_per_step_with_metrics']} with them (run_metrics, run_block); {hc['divisions_per_step']} "
          f"divisions, {hc['sincos_pairs_per_step']} sincos ({hc['flops_per_sincos']} flops each), "
          f"{hc['exp_calls_per_step']} exp ({hc['flops_per_exp']} flops each) and {hc['exp_early_returns_per_step']} "
          f"exp returning 0 at once; {hc['flops_in_polynomials_per_step']} flops in the polynomials, "
          f"{hc['flops_outside_polynomials_per_step']} outside")
    out: dict = {"hand_count": hc, "cpu": cpu_info()["model"], "loadavg_before": list(os.getloadavg())}
    if args.count:
        cb = count_by_execution()
        out["count_by_execution"] = cb
        print(f"Count by execution at sample {cb['sample']} (t = {cb['t']:.4f} s, case {cb['case']}): "
              + ", ".join(f"{k} {v} (hand {cb['hand_count'][k]})" for k, v in cb["counted"].items())
              + (" -> agrees" if cb["agrees"] else " -> DISAGREES"))
    kc = kernel_costs(repeats=args.repeats)
    print("Kernel microbenchmarks (dependent compiled loop, ns per call, median and min):")
    for name, ns in kc["median_ns"].items():
        print(f"  {name:76s} {ns:8.2f} {kc['min_ns'][name]:8.2f}")
    out["kernel_ns"] = kc
    if args.asm:
        out["asm_counts"] = fma_in_assembly()
        for name, counts in out["asm_counts"].items():
            print(f"Assembly of {name}:", counts)
    # The VM hides the core clock (no cycle counter; cpu MHz is the 2.6 GHz TSC). A dependent double
    # multiply takes 4 cycles on Intel cores since Skylake, so the multiply chain bounds the clock
    # from above; the peak is quoted at the nominal clock and at that bound.
    out["clock_bound_ghz_from_4_cycle_multiply"] = 4.0 / kc["min_ns"]["multiply (latency)"]
    asm_block = out.get("asm_counts", {}).get("run_block", {})
    vec = 8 if asm_block.get("packed_double_arith_zmm", 0) > asm_block.get("packed_double_arith_ymm", 0) else (
        4 if asm_block.get("packed_double_arith_ymm", 0) else None)
    width_from = "run_block's assembly" if vec else "the CPU's widest; --asm gives the width run_block uses"
    for label, ghz in (("nominal", None), ("upper", out["clock_bound_ghz_from_4_cycle_multiply"])):
        peak = machine_peak(ghz, vec)
        peak["vector_doubles_from"] = width_from
        t_min = hc["flops_per_step"] / (peak["peak_scalar_gflops_per_core"] * 1e9) * 1e6
        t_vec = hc["flops_per_step_with_metrics"] / (peak["peak_vector_no_fma_gflops_per_core"] * 1e9) * 1e9
        out[f"peak_{label}"] = peak
        out[f"scalar_peak_time_per_step_us_{label}"] = t_min
        out[f"vector_peak_time_per_run_step_ns_{label}"] = t_vec
        print(f"Peak at the {label} clock, {peak['cores']} cores x {peak['ghz']:.2f} GHz: scalar "
              f"{peak['peak_scalar_gflops']:.1f} GFLOP/s ({peak['peak_scalar_gflops_per_core']:.1f} per core), "
              f"vector without FMA ({peak['vector_doubles']} doubles: {width_from}) "
              f"{peak['peak_vector_no_fma_gflops']:.1f}, "
              f"vector FMA {peak['peak_vector_fma_gflops']:.1f}; the hand-counted flops of one step take "
              f"{t_min:.3f} us on one core at scalar peak, of one run-step with metrics {t_vec:.1f} ns at vector peak")
    med = kc["median_ns"]
    with_metrics = hc["flops_per_step_with_metrics"]
    for key, flops in (("whole loop per step, run (recorded)[thesis]", hc["flops_per_step"]),
                       ("whole loop per step, run_metrics (streaming metrics)[thesis]", with_metrics),
                       ("whole loop per run-step, run_block (16 lanes, 1 thread)[thesis]", with_metrics)):
        if key in med:
            out.setdefault("achieved_gflops_one_core", {})[key] = flops / med[key]
            print(f"  {key}: {med[key]:.1f} ns -> {flops / med[key]:.2f} GFLOP/s (hand count {flops} flops)")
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
    out["loadavg_after"] = list(os.getloadavg())
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = json.loads(path.read_text()) if path.exists() else {}
    doc.setdefault("flops_detail", {}).update(out)  # keeps the parts of an earlier run not redone now
    path.write_text(json.dumps(doc, indent=2))
    print(f"updated {path} (key 'flops_detail')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
