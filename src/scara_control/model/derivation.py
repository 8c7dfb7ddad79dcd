"""Symbolic Euler-Lagrange derivation of the SCARA rigid-body dynamics (thesis ch. 2), with sympy.

Run ``python -m scara_control.model.derivation`` to regenerate
``scara_control/model/_rigid_body_generated.py`` (checked in; sympy is only needed to re-derive,
``pip install scara-control[derive]``). ``tests/test_derivation.py`` re-derives and compares.

Model (docs/model.md):

* link i has mass ``m_i`` and moment of inertia ``I_i`` about the vertical axis through its centre
  of mass; all joint axes are vertical, so only these z-inertias enter;
* the centre of mass of link 1 is at distance ``r1`` from joint 1 along link 1, that of link 2 at
  ``r2`` from joint 2 along link 2; links 3 (quill) and 4 (tool) have theirs on the quill axis;
* link 3 rotates with link 2 (DH frame 3 = frame 2 translated), link 4 rotates by q4 relative to it;
* gravity ``g`` acts along -z and the quill points down: ``z = -d3`` (+ constants).

The derivation forms ``K = 1/2 qd^T M(q) qd`` from COM velocities and angular velocities
(eqs. 2.15-2.22), ``P = sum m_i g z_i`` (eq. 2.24), Christoffel symbols for ``C(q, qd)`` and
``G = dP/dq``; it then checks ``M qdd + C qd + G`` against ``d/dt dL/dqd - dL/dq`` (eq. 2.14)
symbolically before printing code.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["derive", "generate_source", "main", "GENERATED_PATH"]

GENERATED_PATH = Path(__file__).with_name("_rigid_body_generated.py")

_PARAM_NAMES = ("a1", "a2", "m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4", "r1", "r2", "g")


def derive():  # noqa: ANN201 - sympy objects
    """Derive ``(M, C, G, symbols)`` symbolically.

    Returns
    -------
    M : sympy.Matrix (4, 4)
    C : sympy.Matrix (4, 4), Christoffel form: ``C[k, j] = sum_i c_ijk qd_i``
    G : sympy.Matrix (4, 1)
    syms : dict with keys ``q``, ``qd``, ``qdd`` (lists of symbols) and ``p`` (dict name -> symbol)
    """
    import sympy as sp

    q = sp.symbols("q1 q2 d3 q4", real=True)
    qd = sp.symbols("q1d q2d d3d q4d", real=True)
    qdd = sp.symbols("q1dd q2dd d3dd q4dd", real=True)
    p = {n: sp.Symbol(n, real=True, positive=True) for n in _PARAM_NAMES}
    a1, a2, r1, r2, g = p["a1"], p["a2"], p["r1"], p["r2"], p["g"]
    q1, q2, d3, q4 = q
    q12 = q1 + q2

    # Centres of mass in the base frame (z offsets of links 1, 2 and the constant parts are
    # irrelevant to the dynamics).
    com = [
        sp.Matrix([r1 * sp.cos(q1), r1 * sp.sin(q1), 0]),
        sp.Matrix([a1 * sp.cos(q1) + r2 * sp.cos(q12), a1 * sp.sin(q1) + r2 * sp.sin(q12), 0]),
        sp.Matrix([a1 * sp.cos(q1) + a2 * sp.cos(q12), a1 * sp.sin(q1) + a2 * sp.sin(q12), -d3]),
        sp.Matrix([a1 * sp.cos(q1) + a2 * sp.cos(q12), a1 * sp.sin(q1) + a2 * sp.sin(q12), -d3]),
    ]
    # Angular velocity (z component) Jacobians, eq. 2.27: revolute joints contribute, prismatic not.
    jw = [
        sp.Matrix([[1, 0, 0, 0]]),
        sp.Matrix([[1, 1, 0, 0]]),
        sp.Matrix([[1, 1, 0, 0]]),
        sp.Matrix([[1, 1, 0, 1]]),
    ]
    masses = [p["m1"], p["m2"], p["m3"], p["m4"]]
    inertias = [p["I1"], p["I2"], p["I3"], p["I4"]]
    qv = sp.Matrix(q)
    M = sp.zeros(4, 4)
    P = sp.Integer(0)
    for pc, w, m, inertia in zip(com, jw, masses, inertias, strict=True):
        Jv = pc.jacobian(qv)  # eq. 2.26
        M += m * Jv.T * Jv + inertia * w.T * w  # eq. 2.22
        P += m * g * pc[2]  # eq. 2.24, gravity along -z
    M = M.applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))

    C = sp.zeros(4, 4)
    for k in range(4):
        for j in range(4):
            C[k, j] = sp.simplify(
                sum(
                    sp.Rational(1, 2)
                    * (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k]))
                    * qd[i]
                    for i in range(4)
                )
            )
    G = sp.Matrix([sp.simplify(sp.diff(P, qi)) for qi in q])

    # Self-check against the Lagrangian form (eq. 2.14): tau = d/dt dL/dqd - dL/dq.
    t = sp.Symbol("t")
    qt = [sp.Function(f"x{i}")(t) for i in range(4)]
    sub_t = {q[i]: qt[i] for i in range(4)}
    qdv = sp.Matrix(qd)
    K = (qdv.T * M * qdv)[0] / 2
    L = K - P
    tau_lagrange = []
    for i in range(4):
        dLdqd = sp.diff(L, qd[i]).subs(sub_t).subs({qd[j]: sp.diff(qt[j], t) for j in range(4)})
        term = sp.diff(dLdqd, t)
        back = {sp.diff(qt[j], t, 2): qdd[j] for j in range(4)}
        back.update({sp.diff(qt[j], t): qd[j] for j in range(4)})
        term = term.subs(back).subs({qt[j]: q[j] for j in range(4)})
        tau_lagrange.append(term - sp.diff(L, q[i]))
    tau_std = M * sp.Matrix(qdd) + C * qdv + G
    for i in range(4):
        if sp.simplify(sp.expand_trig(tau_lagrange[i] - tau_std[i])) != 0:
            raise RuntimeError(f"Euler-Lagrange self-check failed for joint {i + 1}")

    return M, C, G, {"q": list(q), "qd": list(qd), "qdd": list(qdd), "p": p}


STRUCTURED = ((0, 0), (0, 1), (0, 3), (1, 1), (1, 3), (2, 2), (3, 3))
"""The entries of M that can be non-zero (M is symmetric; M13 = M23 = M34 = 0 for a SCARA)."""


def _emit(name: str, doc: str, args: str, outputs: list[tuple[str, object]], syms: dict,
          returns: bool = False) -> list[str]:
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    printer = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})
    subs = {sym: sp.Symbol(f"p[{i}]") for i, sym in enumerate(syms["p"][n] for n in _PARAM_NAMES)}
    subs.update({s: sp.Symbol(f"q[{i}]") for i, s in enumerate(syms["q"])})
    subs.update({s: sp.Symbol(f"qd[{i}]") for i, s in enumerate(syms["qd"])})
    exprs = [sp.sympify(e).xreplace(subs) for _, e in outputs]
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations="basic")
    lines = ["@njit", f"def {name}({args}):", f'    """{doc}"""']
    for sym, expr in repl:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    if returns:
        lines.append("    return (")
        for expr in reduced:  # numbers as floats: the tuple is homogeneous (UniTuple(float64))
            text = f"{float(expr)!r}" if expr.is_Number else printer.doprint(expr)
            lines.append(f"        {text},")
        lines.append("    )")
        return lines
    for (target, _), expr in zip(outputs, reduced, strict=True):
        lines.append(f"    {target} = {printer.doprint(expr)}")
    return lines


N_BASE = len(_PARAM_NAMES)
"""Derived coefficients start at this index of the extended parameter vector."""


def _emit_structured(outputs: list, syms: dict) -> list[str]:
    """``derived_coefficients(p)`` (plain Python, run once per model) and ``structured_terms``.

    Every output is a polynomial in (cos q2, sin q2, qd) whose coefficients depend on the
    parameters only; the coefficients are computed once, stored after the base parameters
    (``p[N_BASE + k]``), and the hot path evaluates only the polynomials.
    """
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    printer = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})
    c2, s2 = sp.symbols("c2 s2")
    q, qd = syms["q"], syms["qd"]
    basis = [c2, s2, *qd]
    psub = {syms["p"][n]: sp.Symbol(f"p[{i}]") for i, n in enumerate(_PARAM_NAMES)}
    coeffs: list = []

    def index(expr) -> int:
        for k, c in enumerate(coeffs):
            if sp.simplify(c - expr) == 0:
                return k
        coeffs.append(expr)
        return len(coeffs) - 1

    polys = []
    for e in outputs:
        e = sp.expand(sp.expand_trig(e).subs({sp.cos(q[1]): c2, sp.sin(q[1]): s2}))
        if e.free_symbols & (set(q) | set(syms["qdd"])):
            raise RuntimeError(f"output depends on more than cos q2, sin q2 and qd: {e}")
        terms = []
        for monom, coeff in sp.Poly(e, *basis).terms():
            if coeff == 0:
                continue
            factors = []
            for sym, power in zip(["c2", "s2", "qd[0]", "qd[1]", "qd[2]", "qd[3]"], monom, strict=True):
                factors += [sym] * power
            terms.append((index(sp.factor(coeff)), factors))
        polys.append(terms)
    lines = [
        "def derived_coefficients(p):",
        '    """The parameter-only coefficients of :func:`structured_terms` (run once per model)."""',
        "    return [",
    ]
    for c in coeffs:
        lines.append(f"        {printer.doprint(c.xreplace(psub))},")
    lines += ["    ]", "", "", '@njit(forceinline=True)', "def structured_terms(d, c2, s2, qd):",
              '    """Non-zero entries of M (m00 m01 m03 m11 m13 m22 m33) and h = C qd + G (h0..h3), a tuple.',
              "",
              "    ``d``: the derived coefficients (:func:`derived_coefficients`, stored at "
              f"``p[{N_BASE}:]``); ``c2, s2``:",
              "    cos and sin of q2 (the caller evaluates them); ``qd``: the joint velocities.",
              '    """',
              "    return ("]
    for terms in polys:
        text = " + ".join("*".join([f"d[{k}]", *f]) for k, f in terms) if terms else "0.0"
        lines.append(f"        {text},")
    lines += ["    )", "", "", f"N_DERIVED = {len(coeffs)}"]
    return lines


def generate_source() -> str:
    """Return the text of ``_rigid_body_generated.py`` (deterministic for a given sympy)."""
    import sympy as sp

    M, C, G, syms = derive()
    qd = sp.Matrix(syms["qd"])
    cvec = (C * qd).applyfunc(sp.simplify)
    head = [
        '"""Rigid-body SCARA dynamics kernels GENERATED by scara_control.model.derivation. Do not edit.',
        "",
        f"Regenerate with ``python -m scara_control.model.derivation`` (printed by sympy {sp.__version__}).",
        "Parameter vector layout:",
        f"p = ({', '.join(_PARAM_NAMES)}); q = (q1, q2, d3, q4).",
        '"""',
        "",
        "import math",
        "",
        "from scara_control._jit import njit",
        "",
        "__all__ = ['mass_matrix', 'coriolis', 'coriolis_matrix', 'gravity', 'derived_coefficients', "
        "'structured_terms', 'N_DERIVED']",
        "",
    ]
    body: list[str] = []
    body += _emit(
        "mass_matrix",
        "Write the joint-space inertia matrix M(q) (4, 4) into ``out``.",
        "p, q, out",
        [(f"out[{i}, {j}]", M[i, j]) for i in range(4) for j in range(4)],
        syms,
    )
    body += ["", ""]
    body += _emit(
        "coriolis",
        "Write the Coriolis and centrifugal torques C(q, qd) qd (4,) into ``out``.",
        "p, q, qd, out",
        [(f"out[{i}]", cvec[i]) for i in range(4)],
        syms,
    )
    body += ["", ""]
    body += _emit(
        "coriolis_matrix",
        "Write the Christoffel-form Coriolis matrix C(q, qd) (4, 4) into ``out``.",
        "p, q, qd, out",
        [(f"out[{i}, {j}]", C[i, j]) for i in range(4) for j in range(4)],
        syms,
    )
    body += ["", ""]
    body += _emit(
        "gravity",
        "Write the gravity torques G(q) = dP/dq (4,) into ``out``.",
        "p, q, out",
        [(f"out[{i}]", G[i]) for i in range(4)],
        syms,
    )
    zero = [(i, j) for i in range(4) for j in range(4) if (min(i, j), max(i, j)) not in STRUCTURED]
    if any(sp.simplify(M[i, j]) != 0 for i, j in zero):
        raise RuntimeError("M has non-zero entries outside the SCARA structure; update STRUCTURED")
    body += ["", ""]
    body += _emit_structured([M[i, j] for i, j in STRUCTURED] + [cvec[i] + G[i] for i in range(4)], syms)
    return "\n".join(head + ["", *body, ""])


def main(argv: list[str] | None = None) -> int:
    """Regenerate the checked-in kernels (``--check`` only compares and reports)."""
    argv = sys.argv[1:] if argv is None else argv
    src = generate_source()
    if "--check" in argv:
        same = GENERATED_PATH.read_text() == src
        print("up to date" if same else "differs from a fresh derivation")
        return 0 if same else 1
    GENERATED_PATH.write_text(src)
    print(f"wrote {GENERATED_PATH}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
