"""The outputs of ``scara reproduce``: the tables (CSV, Markdown, JSON) and the HTML report.

Every sentence that says what a run used is generated from the run's :class:`~scara_control.metrics.cases.Case`;
every verdict and every number from the metrics. The abstract is computed from the verdicts.
"""

from __future__ import annotations

import csv
import html
import io
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.analysis.claims import (
    BETTER,
    CONTRADICTED,
    ERROR_WINDOWS,
    FAILS,
    HOLDS,
    HOLDS_IN_PART,
    NOT_TESTABLE,
    OFFSET,
    ON_REF,
    TIE_REL,
    VERDICTS,
    compare_outcome,
    loglog_slope,
)
from scara_control.analysis.report import FigureRef, Markup, Report, fmt_number, fmt_percent, fmt_quantity
from scara_control.experiments.reproduce.abstract import abstract_html
from scara_control.experiments.reproduce.cases import FSMC_VARIANTS, SINUSOID_REFERENCE, T_SS
from scara_control.metrics import metric_unit, metrics_table, table_to_csv, table_to_markdown
from scara_control.metrics.compute import METRIC_LABELS
from scara_control.model.params import JOINT_NAMES

__all__ = ["write_tables", "claims_json", "build_report", "KEY_METRICS", "VERDICT_CLASS"]

KEY_METRICS = ("max_abs_e", "max_abs_e_ss", "t_max_abs_e", "rmse", "max_abs_ed", "peak_abs_u", "control_energy",
               "tv_per_s", "hf_power_fraction", "reaching_time")
VERDICT_CLASS = {HOLDS: "holds", HOLDS_IN_PART: "part", FAILS: "fails", CONTRADICTED: "contra",
                 NOT_TESTABLE: "untestable"}
_PAIR_METRICS = ("max_abs_e", "rmse", "peak_abs_u", "control_energy")
_SENS_METRICS = ("max_abs_e", "max_abs_ed", "tv", "tv_per_s", "hf_power_fraction", "peak_abs_u")


_CONTROLLERS = ("SMC", "SMC-exp", "FSMC")


def _start_words(start: str) -> str:
    return "on-ref." if start == ON_REF else "offset"


# ============================================================================ files
def write_tables(out: Path, flat: dict, sens: dict, variants: dict, main: dict, labels: dict[str, str]) -> None:
    """metrics.csv, metrics.md, sensitivity.csv, alternatives.csv, robust_terms.csv."""
    (out / "metrics.csv").write_text(table_to_csv(metrics_table(flat)))
    (out / "metrics.md").write_text(table_to_markdown(flat, names=KEY_METRICS))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["case", "case_label", "controller", "control_dt", "dt", "metric", "joint", "value"])
    for key, per in sens.items():
        for name, items in per.items():
            for cdt, m in sorted(items, key=lambda x: x[0]):
                for metric in _SENS_METRICS:
                    for j, jn in enumerate(JOINT_NAMES):
                        w.writerow([key, labels.get(key, ""), name, f"{cdt:g}", f"{m.conditions['dt']:g}", metric, jn,
                                    f"{m[metric][j]:.6g}"])
    (out / "sensitivity.csv").write_text(buf.getvalue())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["variant", "case", "start", "controller", "case_label", "metric", "joint", "value"])
    for vname, per in variants.items():
        for (key, start), runs in per.items():
            for name, m in runs.items():
                for metric in ("max_abs_e", "max_abs_e_ss", "max_abs_ed", "peak_abs_u", "control_energy",
                               "hf_power_fraction"):
                    for j, jn in enumerate(JOINT_NAMES):
                        w.writerow([vname, key, start, name, m.conditions.get("case", ""), metric, jn,
                                    f"{m[metric][j]:.6g}"])
    (out / "alternatives.csv").write_text(buf.getvalue())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["case", "start", "controller", "quantity", "joint", "value"])
    for (key, start, name), r in main.items():
        if r.activity is None:
            continue
        for q, v in r.activity.items():
            for j, jn in enumerate(JOINT_NAMES):
                w.writerow([key, start, name, q, jn, f"{v[j]:.6g}"])
    (out / "robust_terms.csv").write_text(buf.getvalue())


def claims_json(verdicts, labels: dict[str, str], alt_verdicts: dict) -> dict[str, Any]:
    return {
        "cases": labels,
        "verdict_words": list(VERDICTS),
        "claims": [{"key": c.key, "title": c.title, "claim": c.text, "source": c.source, "rule": c.rule,
                    "window": c.window, "why": c.why,
                    "verdict": v.status, "per_case": v.per_case(), "measured": v.measured,
                    "explanation": v.explanation, "outcomes": [o.to_dict() for o in v.outcomes],
                    "alternatives": {name: dict((cc.key, vv.status) for cc, vv in alt)[c.key]
                                     for name, alt in alt_verdicts.items()}}
                   for c, v in verdicts],
    }


# ============================================================================ the report
def _verdict_table(rep: Report, verdicts, claim_keys: list[str], labels: dict[str, str]) -> None:
    rows, classes = [], []
    for c, v in verdicts:
        per = v.per_case()
        claim = Markup(f"<b>{html.escape(c.title[0].upper() + c.title[1:])}</b><br><small>"
                       f"{html.escape(c.text)}</small>")
        rows.append([claim, c.source, c.window, v.status] + [per.get(k, "-") for k in claim_keys])
        classes.append(["", "", "", VERDICT_CLASS[v.status]] +
                       [VERDICT_CLASS.get(per.get(k, ""), "") for k in claim_keys])
    rep.table(["Claim (the thesis's words below)", "Where", "Checked on", "Verdict", *[f"({k})" for k in claim_keys]],
              rows, classes=classes, caption="Cases: " + "; ".join(f"({k}) {labels[k]}" for k in claim_keys) +
              ". 'law': the reaching law alone (Theorem 1's setting).")


_RESULT_WORDS = {"yes": "holds", "no": "does not hold", BETTER: "better than claimed", "opposite": "opposite",
                 "tie": "indistinguishable"}
_MAX_LISTED = 12


def _breakdown(v) -> str:
    """Per case: its verdict, how many checks, and where the checks other than the commonest went."""
    lines = []
    for case in dict.fromkeys(o.case for o in v.outcomes):
        mine = [o for o in v.outcomes if o.case == case]
        counts: dict[str, list[str]] = {}
        for o in mine:
            counts.setdefault(o.result, []).append(o.where)
        common = max(counts, key=lambda r: len(counts[r]))
        if len(counts) == 1:
            lines.append(f"<li><b>({html.escape(case)}) {html.escape(v.per_case()[case])}</b> (all {len(mine)} "
                         f"checks: {html.escape(_RESULT_WORDS[common])})</li>")
            continue
        parts = [f"{_RESULT_WORDS[common]} in {len(counts[common])}"]
        for r, where in counts.items():
            if r == common:
                continue
            listed = ", ".join(where[:_MAX_LISTED]) + (f" and {len(where) - _MAX_LISTED} more"
                                                         if len(where) > _MAX_LISTED else "")
            parts.append(f"{_RESULT_WORDS[r]} in {len(where)}: {listed}")
        per = v.per_case()[case]
        lines.append(f"<li><b>({html.escape(case)}) {html.escape(per)}</b> ({len(mine)} checks: "
                     f"{html.escape('; '.join(parts))})</li>")
    return "<ul class='breakdown'>" + "".join(lines) + "</ul>" if lines else "no data"


def _details(rep: Report, verdicts) -> None:
    for c, v in verdicts:
        rep.raw(f'<h4 id="claim-{html.escape(c.key)}">{html.escape(c.title[0].upper() + c.title[1:])}: '
                f'<span class="{VERDICT_CLASS[v.status]}">{html.escape(v.status)}</span></h4>')
        rep.paragraph(f"<i>{html.escape(c.text)}</i> ({html.escape(c.source)}). Key <code>{html.escape(c.key)}</code>. "
                      f"Checked on: {html.escape(c.window)} ({html.escape(c.why)}).", raw=True)
        rule = v.explanation.split(" Breakdown:")[0]
        rep.paragraph(html.escape(rule) + _breakdown(v), raw=True)
        rep.details("Every measured value", v.measured)


def _metric_cell(v: float, name: str, j: int, digits: int = 3) -> str:
    return fmt_quantity(v, metric_unit(name, j), digits)


def _unit_words(metric: str) -> str:
    """The unit of a metric on the revolute joints, and on the quill where it differs."""
    rev, quill = metric_unit(metric, 0), metric_unit(metric, 2)
    rev = "-" if rev == "-" else rev
    return rev if rev == quill else f"{rev}; d3: {quill}"


def _controller_groups(first: list[tuple[str, int]], names: tuple[str, ...]) -> tuple[list[str], list[tuple[str, int]]]:
    header = [h for h, _ in first] + [jn for _ in names for jn in JOINT_NAMES]
    return header, [(h, 1) for h, _ in first] + [(n, 4) for n in names]


def _case_tables(rep: Report, main: dict, key: str, start: str) -> None:
    """One compact table per case and start: a row per metric, the joints of each controller side by side."""
    names = tuple(n for n in _CONTROLLERS if (key, start, n) in main)
    names += tuple(n for (k, s_, n) in main if k == key and s_ == start and n not in names)
    if not names:
        return
    rows, classes = [], []
    for metric in KEY_METRICS:
        row = [METRIC_LABELS[metric], _unit_words(metric)]
        for n in names:
            row += [float(main[(key, start, n)].metrics[metric][j]) for j in range(4)]
        rows.append(row)
        classes.append(["", "unit"] + ["num"] * (4 * len(names)))
    run = main[(key, start, names[0])]
    header, groups = _controller_groups([("metric", 1), ("unit", 1)], names)
    groups[0], groups[1] = ("", 1), ("", 1)
    rep.table(header, rows, classes=classes, groups=groups, compact=True,
              caption=f"({key}) {run.case.label()}. 'steady': over t >= {run.metrics.conditions['t_ss']:g} s; "
                      "time of max |e|: when the whole-run peak occurs; reaching time: n/a where |s| is still "
                      "outside the band at the end.")


def _activity_table(rep: Report, main: dict, keys: list[str]) -> None:
    """The range of FSMC's k_fuz, and the shares of |u| from the switching and proportional terms."""
    k_rows, const = [], {}
    share_rows: dict[str, list[list[object]]] = {"switching_share": [], "proportional_share": []}
    for key in keys:
        for start in (ON_REF, OFFSET):
            where = f"({key}) {_start_words(start)}"
            acts = {n: main[(key, start, n)].activity for n in _CONTROLLERS if (key, start, n) in main}
            acts = {n: a for n, a in acts.items() if a is not None}
            if not acts:
                continue
            for n, a in acts.items():
                if np.all(a["k_min"] == a["k_max"]):
                    const.setdefault(n, set()).add(tuple(float(x) for x in a["k_min"]))
            f = acts.get("FSMC")
            if f is not None:
                span = (f["k_max"] - f["k_min"]) / np.maximum(f["k_max"], 1e-300)
                k_rows.append([where] + [f"{fmt_number(f['k_min'][j], 5)} - {fmt_number(f['k_max'][j], 5)}"
                                         for j in range(4)] + [fmt_percent(span[j], 2) for j in range(4)])
            for q, rows in share_rows.items():
                rows.append([where] + [fmt_percent(acts[n][q][j], 2) if n in acts else "-"
                                       for n in _CONTROLLERS for j in range(4)])
    consts = "; ".join(f"{n} K = ({', '.join(fmt_number(x, 3) for x in next(iter(v)))}) 1/s"
                       for n, v in const.items() if len(v) == 1)
    if k_rows:
        rep.table(["case, start", *JOINT_NAMES, *JOINT_NAMES], k_rows, compact=True,
                  classes=[[""] + ["num"] * 8] * len(k_rows),
                  groups=[("", 1), ("FSMC's k_fuz, min - max over the run [1/s]", 4),
                          ("variation, (max - min) / max", 4)],
                  caption="The fuzzy gain in use. " + (f"The other laws keep a constant gain: {consts}." if consts
                                                       else ""))
    n_col = 4 * len(_CONTROLLERS)
    for q, words in (("switching_share", "Share of |u| from the switching term Q exp(-alpha/|s|) sgn(s) (Q sgn(s) "
                                         "for SMC)"),
                     ("proportional_share", "Share of |u| from the proportional term k s")):
        rows = share_rows[q]
        if rows:
            header, groups = _controller_groups([("case, start", 1)], _CONTROLLERS)
            groups[0] = ("", 1)
            rep.table(header, rows, classes=[[""] + ["num"] * n_col] * len(rows), groups=groups, compact=True,
                      caption=f"{words}: sum_k |(M^(q_k) w_k)_j| / sum_k |u_kj|, w_k the term, M^ the controller's "
                              "model's mass matrix at the recorded position, u the applied torque. A share above "
                              "100 % means the other terms of the law oppose this one.")


def _pairs_table(rep: Report, main: dict, keys: list[str]) -> None:
    rows = []
    pairs = (("FSMC", "SMC-exp"), ("FSMC", "SMC"), ("SMC-exp", "SMC"))
    for key in keys:
        for start in (ON_REF, OFFSET):
            for a, b in pairs:
                ra, rb = main.get((key, start, a)), main.get((key, start, b))
                if ra is None or rb is None:
                    continue
                cells = []
                for metric in _PAIR_METRICS:
                    if metric == "max_abs_e":  # the error claims' window: the steady one from the offset start
                        metric = dict(ERROR_WINDOWS)[start]
                    out = [compare_outcome(ra.metrics[metric][j], rb.metrics[metric][j]) for j in range(4)]
                    words = {"yes": a, "opposite": b, "tie": "="}
                    cells += [words[o] for o in out]
                rows.append([f"({key}) {_start_words(start)}", f"{a} vs {b}", *cells])
    header = ["case, start", "pair"] + [jn for _ in _PAIR_METRICS for jn in JOINT_NAMES]
    groups = [("", 1), ("", 1)] + [(f"lower {METRIC_LABELS[m]}" + (" (offset start: steady)" if m == "max_abs_e"
                                                                    else ""), 4) for m in _PAIR_METRICS]
    classes = [["", ""] + ["tie" if c == "=" else "" for c in r[2:]] for r in rows]
    rep.table(header, rows, groups=groups, classes=classes, compact=True,
              caption=f"Which controller has the lower value, per joint; '=' (shaded) where the two differ by less "
                      f"than {100 * TIE_REL:g} %: indistinguishable in that case.")


def _why(rep: Report, main: dict, verdicts, claim_keys: list[str], labels: dict[str, str], decay: dict,
         sens: dict) -> None:
    g_rows = []
    for pair in (("a", "d1"), ("c", "d2")):
        for key in pair:
            r = main.get((key, ON_REF, "FSMC"))
            if r is not None:
                g_rows.append([f"({key}) {r.case.short()}", *[_metric_cell(float(r.metrics['max_abs_e'][j]),
                                                                             "max_abs_e", j) for j in range(4)]])
    if g_rows:
        rep.paragraph(
            "Joint 3 (the quill) and gravity. The thesis's controllers multiply the gravity vector by zero "
            "(appendix A2, A4) while its plant keeps it (+45 N on the quill; the rigid-body plant has -60 N). "
            "The reaching law and the integral of the PID surface must absorb that force; with the exponential "
            "law the switching term vanishes near s = 0, so s settles where k s balances it. Putting the gravity "
            "term back (the diagnostic cases) removes the quill error. FSMC's max |e| over the whole run:")
        rep.table(["case", *JOINT_NAMES], g_rows, classes=[[""] + ["num"] * 4] * len(g_rows))
    b, c = main.get(("b", ON_REF, "FSMC")), main.get(("c", ON_REF, "FSMC"))
    if b is not None and c is not None:
        ratio = b.metrics["max_abs_e"] / np.maximum(c.metrics["max_abs_e"], 1e-300)
        rep.paragraph(
            f"The thesis's model on the real robot. In case (b) ({b.case.label()}) FSMC's max |e| is " +
            ", ".join(f"{JOINT_NAMES[j]} {_metric_cell(float(b.metrics['max_abs_e'][j]), 'max_abs_e', j)}"
                      for j in range(4)) +
            f": {', '.join(fmt_number(x) for x in ratio)} times that of case (c) ({c.case.label()}). The thesis's "
            "equations depart from rigid-body physics in ten ways (docs/model.md); a controller that inverts them "
            "leaves the difference to its reaching law.")
    better = [(c.title, o) for c, v in verdicts for o in v.outcomes if o.result == BETTER]
    if better:
        by_claim: dict[str, list[str]] = {}
        for title, o in better:
            by_claim.setdefault(title, []).append(f"({o.case}) {o.where} {o.value.split(' (')[0]}")
        rep.paragraph(
            "Better than claimed. " + f"{len(better)} checks measure errors more than half a decade below the "
            "thesis's stated order: " + "; ".join(
                f"'{t}' in {len(w)} ({', '.join(w[:4])}{', ...' if len(w) > 4 else ''})" for t, w in by_claim.items()) +
            ". With a perfect model and no disturbance the sliding-mode laws reduce to computed torque, whose error "
            "is set by the integrator and the sample period, not by the reaching law. The thesis's larger errors "
            "point to a setup of its own (a different reference, solver or model) that it does not state.")
    a = main.get((claim_keys[0], ON_REF, "FSMC"))
    if a is not None and a.activity is not None:
        act = a.activity
        span = (act["k_max"] - act["k_min"]) / np.maximum(act["k_max"], 1e-300)
        idle = [JOINT_NAMES[j] for j in range(4) if span[j] < TIE_REL and act["switching_share"][j] < TIE_REL]
        busy = [JOINT_NAMES[j] for j in range(4) if JOINT_NAMES[j] not in idle]
        rep.paragraph(
            f"Why the nominal case cannot tell SMC-exp from FSMC. In case ({claim_keys[0]}) FSMC's k_fuz stays "
            "within " + ", ".join(f"{JOINT_NAMES[j]} {fmt_number(act['k_min'][j], 5)} - "
                                  f"{fmt_number(act['k_max'][j], 5)}" for j in range(4)) +
            " 1/s and the switching term Q exp(-alpha/|s|) sgn(s) contributes " +
            ", ".join(f"{JOINT_NAMES[j]} {fmt_percent(act['switching_share'][j], 2)}" for j in range(4)) + " of |u|. " +
            (f"On {', '.join(idle)} k_fuz varies by less than {100 * TIE_REL:g} % and the switching term gives less "
             f"than {100 * TIE_REL:g} % of |u|: |s| stays far below alpha = 0.8, exp(-alpha/|s|) underflows, and "
             "FSMC acts as a fixed-gain linear law on the model's feedforward. 'Less effort' and 'FSMC best' there "
             "credit the fuzzy and exponential design for what the model feedforward does. " if idle else "") +
            (f"On {', '.join(busy)} the terms act (an unmodelled force: the dropped gravity term, or the model "
             "error). " if busy else "") +
            "The uncertainty scenario (u) is where they act on every joint (section Robust terms).")
    rate_rows = []
    for law, times in decay.items():
        rate_rows.append([law] + [" ".join("-" if not np.isfinite(x) else f"{x * 1e3:.3g}" for x in times[j])
                                  for j in range(4)])
    if rate_rows:
        rep.paragraph(
            "Theorem 1 (finite-time reaching). exp(-alpha/|s|) vanishes faster than any power of |s| as s -> 0, so "
            "near the surface s dot ~ -k s: s decays exponentially and never reaches 0 in finite time (V dot < 0 "
            "holds, but is not enough). The reaching laws with the thesis's gains, integrated exactly from |s| = "
            "1.5: time in ms to fall through each decade from 1 to 1e-8. FSMC's decade times settle to ln(10)/k_fuz "
            "(exponential); sign-SMC's shrink tenfold per decade (finite time, eq. 3.15):")
        rep.table(["law", *[f"{jn}: ms per decade" for jn in JOINT_NAMES]], rate_rows)
    slopes = []
    for key, per in sens.items():
        for name, items in per.items():
            items = sorted(items, key=lambda x: x[0])
            x = np.array([c for c, _ in items])
            slopes.append([f"({key})", name, *[float(loglog_slope(x, np.array([m["tv"][j] for _, m in items])))
                                                for j in range(4)]])
    if slopes:
        rep.paragraph(
            "Chattering and the control period. The total variation of sign-SMC's torque grows as 1/control_dt (a "
            "switching torque changes sign every few samples), that of SMC-exp and FSMC does not depend on the "
            "period: the ratio of the two is a property of the period, not of the laws, so the chattering claims are "
            "judged on the HF power fraction at every period and on these slopes. Fitted p in TV ~ control_dt^p:")
        rep.table(["case", "controller", *[f"p {jn}" for jn in JOINT_NAMES]], slopes, digits=2)


def _sweep_table(rep: Report, sens: dict) -> None:
    """Per case and control period: TV(SMC) / TV of each smooth law, per joint, and their largest HF fraction."""
    smooth = ("SMC-exp", "FSMC")
    rows = []
    for key, per in sens.items():
        if "SMC" not in per:
            continue
        base = dict(per["SMC"])
        others = {n: dict(per.get(n, [])) for n in smooth}
        for cdt in sorted(base):
            row: list[object] = [f"({key})", fmt_number(cdt)]
            for n in smooth:
                m = others[n].get(cdt)
                row += [float(x) for x in base[cdt]["tv"] / np.maximum(m["tv"], 1e-300)] if m else ["-"] * 4
            row += [float(np.nanmax(others[n][cdt]["hf_power_fraction"])) if cdt in others[n] else "-" for n in smooth]
            rows.append(row)
    if not rows:
        return
    header = ["case", "control_dt [s]", *JOINT_NAMES, *JOINT_NAMES, *smooth]
    groups = [("", 1), ("", 1), ("TV(SMC) / TV(SMC-exp)", 4), ("TV(SMC) / TV(FSMC)", 4), ("max HF fraction [-]", 2)]
    rep.table(header, rows, groups=groups, compact=True,
              caption="Ratio of the total variation of sign-SMC's torque to that of SMC-exp and FSMC, per control "
                      "period, on-reference start, over the sweep's horizon; it grows as 1/control_dt (slopes in "
                      "'Why some claims do not reproduce'). Last columns: the smooth laws' largest HF power fraction.")


def _alternatives(rep: Report, verdicts, alt_verdicts: dict) -> None:
    names = list(alt_verdicts)
    base = {c.key: v.status for c, v in alt_verdicts[names[0]]}
    rows, classes = [], []
    for c, _ in verdicts:
        row, cls = [c.title], [""]
        for name in names:
            st = dict((cc.key, vv.status) for cc, vv in alt_verdicts[name])[c.key]
            row.append(st)
            cls.append(VERDICT_CLASS[st] + (" changed" if st != base[c.key] else ""))
        rows.append(row)
        classes.append(cls)
    changed = sum("changed" in x for r in classes for x in r)
    rep.table(["claim", *names], rows, classes=classes,
              caption="Verdicts at the nominal control period (so that every column is judged on the same "
                      f"evidence); outlined: a verdict that differs from the first column ({changed} in all).")
    rep.paragraph("Variants: " + "; ".join(f"<b>{html.escape(k)}</b>: {html.escape(d)}" for k, (_, d) in
                                           FSMC_VARIANTS.items()) +
                  "; <b>sinusoid reference</b>: every controller on " + html.escape(_sinusoid_words()) + ".", raw=True)


def _sinusoid_words() -> str:
    js = SINUSOID_REFERENCE["joints"]
    return ", ".join(f"{jn} = {j['offset']:g} + {j['amplitude']:g} sin(2 pi {j['frequency_hz']:g} t)"
                     for jn, j in zip(JOINT_NAMES, js, strict=True)) + " (rad or m)"


def build_report(*, verdicts, alt_verdicts, main, sens, specs, exps, labels, decay, figs, state, anim,
                 timings, sweep_t: float, saved: int) -> Report:
    import numba
    import scipy

    from scara_control import __version__

    claim_keys = [s.key for s in specs if s.role == "claims"]
    diag_keys = [s.key for s in specs if s.role == "diagnostic"]
    first = exps[(claim_keys[0], ON_REF)]
    opts = first.options
    rep = Report("scara-control: the thesis's claims, reproduced and checked")
    short = {k: main[(k, ON_REF, first.controllers[0].name)].case.without_start().short() for k in claim_keys}
    rep.abstract(abstract_html(verdicts, main, claim_keys, short), raw=True)

    rep.heading("Verdicts", anchor="verdicts")
    rep.paragraph(
        "Every verdict is computed from the metrics by the rule shown under Details; nothing is typed in. Verdict "
        "words: holds (everywhere), holds in part (the breakdown lists where), does not hold, contradicted (the "
        "opposite is measured in most checks), not testable (no data, or indistinguishable everywhere). 'Of order "
        "10^k' means within half a decade of 10^k; a value below that range is reported as better than claimed and "
        "flagged, not passed.")
    _verdict_table(rep, verdicts, claim_keys, labels)

    rep.heading("Cases and conditions", anchor="cases")
    rows = [[f"({s.key})", labels[s.key], s.role, s.preset] for s in specs]
    rep.table(["case", "what it is (generated from the built objects)", "role", "preset"], rows)
    rep.paragraph(
        f"Each case runs from two starts: on the reference (q0 = q_d(0), qd0 = qd_d(0)) and with "
        f"{main[(claim_keys[0], OFFSET, first.controllers[0].name)].case.start} at rest. dt = {opts.dt:g} s "
        f"({opts.integrator}), control_dt = {opts.sample_period:g} s (zero-order hold), t_final = {first.t_final:g} s; "
        f"steady window t >= {first.metrics.window_start(0.0, first.t_final):g} s (the quintic ends at 1.5 s; "
        f"default {T_SS:g} s); reference: {main[(claim_keys[0], ON_REF, first.controllers[0].name)].case.reference}. "
        "Controllers with the thesis's gains (ch. 5). Where the thesis is silent, our choices are documented in "
        "docs/choices.md, docs/fuzzy.md and docs/model.md.", cls="note")

    rep.heading("Why some claims do not reproduce", anchor="why")
    _why(rep, main, verdicts, claim_keys, labels, decay, {k: sens[k] for k in claim_keys if k in sens})
    rep.figures(figs.get("why", []))

    rep.heading("Robust terms: how much the switching and fuzzy parts act", anchor="robust")
    _activity_table(rep, main, claim_keys + diag_keys)
    rep.figures(figs.get("robust", []))
    rep.heading("Indistinguishable controllers", level=3, anchor="pairs")
    _pairs_table(rep, main, claim_keys)

    rep.heading("Metrics per case: transient and steady state", anchor="metrics")
    for key in claim_keys + diag_keys:
        rep.heading(f"Case ({key})", level=3, anchor=f"case-{key}")
        for start in (ON_REF, OFFSET):
            _case_tables(rep, main, key, start)
    rep.heading("Comparison figures", level=3, anchor="compare")
    rep.figures(figs.get("compare", []))

    rep.heading("Chattering and the control period", anchor="sensitivity")
    if sens:
        periods = sorted({c for per in sens.values() for items in per.values() for c, _ in items})
        rep.paragraph(
            f"Every controller of cases {', '.join(f'({k})' for k in sens)} at control periods "
            f"{', '.join(fmt_number(c) for c in periods)} s (plant step 1e-4 s where the period is a multiple of "
            f"it, else the period), on-reference start, over the first {sweep_t:g} s: the whole motion of the "
            "reference and the start of the rest, where the peak errors and the switching that makes sign-SMC's TV "
            "grow as 1/control_dt both lie. The finest periods cost 10x and 5x a nominal run; the rest of the "
            "main runs adds nothing to how the measures scale (docs/choices.md).")
    _sweep_table(rep, sens)
    rep.figures(figs.get("sensitivity", []))

    rep.heading("Sensitivity to what the thesis leaves open", anchor="alternatives")
    _alternatives(rep, verdicts, alt_verdicts)

    rep.heading("Thesis figure equivalents", anchor="figures")
    rep.paragraph(f"Chapter 5 figures, case ({claim_keys[0]}): {labels[claim_keys[0]]}, on-reference start.")
    rep.figures(figs.get("thesis", []))
    rep.heading("Fuzzy gain", level=3, anchor="fuzzy")
    rep.figures(figs.get("fuzzy", []))
    if anim is not None:
        rep.figures([FigureRef(anim, "FSMC, top and side views", wide=True)])

    rep.heading("Details of every verdict", anchor="details")
    _details(rep, verdicts)

    rep.heading("Reproducibility", anchor="repro")
    rep.paragraph(
        f"scara-control {__version__}, numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}, "
        f"Python {platform.python_version()}, {platform.machine()}. Command: <code>scara reproduce</code>. Configs: "
        "the package presets " + ", ".join(f"<code>{html.escape(p)}.toml</code>" for p in
                                           dict.fromkeys(s.preset for s in specs)) +
        ". Raw data next to this file: metrics.csv, sensitivity.csv, alternatives.csv, robust_terms.csv, "
        "claims.json" + (f", runs/*.npz ({saved} runs: <code>scara reproduce --save-runs all</code> writes every run "
                         "of the case matrix)" if saved else " (no runs/*.npz: --save-runs none)") +
        f". Time, on {os.cpu_count()} CPUs: build {timings.get('build', 0):.1f} s; simulations "
        f"{timings.get('simulate', 0):.1f} s of wall time ({timings.get('simulate_cpu', 0):.1f} s of CPU in the runs, "
        f"in this process and its workers; {timings.get('runs', 0):.1f} s writing runs/ while the workers finish); "
        f"tables {timings.get('tables', 0):.1f} s; {timings.get('n_figures', 0):.0f} figures "
        f"({timings.get('figures_cpu', 0):.1f} s of CPU), drawn in worker processes as soon as their data were "
        f"there, finished {timings.get('figures', 0):.1f} s after the simulations.", raw=True)
    return rep
