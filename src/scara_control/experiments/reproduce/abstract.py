"""The computed abstract of the ``scara reproduce`` report: the verdicts in three sentences, and a
second paragraph with the detail.

Nothing is typed in: the sentences are generated from the verdicts (:mod:`scara_control.analysis.claims`,
by each claim's :attr:`~scara_control.analysis.claims.Claim.title`), the runs' metrics, the robust
terms' activity (:func:`~scara_control.experiments.reproduce.runs.robust_activity`) and each case's
objects (:class:`~scara_control.metrics.cases.Case`: which plant, which controller model, which
perturbations). A changed metric or verdict changes the sentence (tests/test_reproduce.py).

1. Which claims hold in every case, which in part, which not at all (by title).
2. The accuracy claim on the thesis's own equations and on the real robot: FSMC's max |e| per
   joint group (revolute joints, quill) against the claimed order, in decades.
3. What the robust terms (the switching term and the fuzzy gain) do in the nominal cases (the
   controller's model is the plant, nothing perturbs it) and under uncertainty, and what that
   means for FSMC against SMC.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from scara_control.analysis.claims import (
    BETTER,
    CONTRADICTED,
    ERROR_WINDOWS,
    FAILS,
    FSMC_ORDERS,
    HALF_DECADE,
    HOLDS,
    HOLDS_IN_PART,
    NOT_TESTABLE,
    ON_REF,
    OPPOSITE,
    REVOLUTE,
    VERDICTS,
    YES,
    compare_outcome,
)
from scara_control.analysis.report import fmt_number, fmt_percent
from scara_control.model.params import JOINT_UNITS

__all__ = ["abstract", "abstract_html", "is_nominal", "verdict_sentence", "accuracy_sentence", "robust_sentence",
           "detail_paragraph"]

QUILL = (2,)

_COUNT_VERB = {HOLDS: ("holds", "hold"), HOLDS_IN_PART: ("holds in part", "hold in part"),
               FAILS: ("does not hold", "do not hold"), CONTRADICTED: ("is contradicted", "are contradicted"),
               NOT_TESTABLE: ("is not testable", "are not testable")}

_VERB = {HOLDS: ("holds in every case", "hold in every case"), HOLDS_IN_PART: ("holds in part", "hold in part"),
         FAILS: ("does not hold", "do not hold"), CONTRADICTED: ("is contradicted", "are contradicted"),
         NOT_TESTABLE: ("is not testable", "are not testable")}


def _join(items: Sequence[str], last: str = "and") -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {last} " + items[-1]


def _keys(keys: Sequence[str]) -> str:
    return _join([f"({k})" for k in keys])


def is_nominal(case: Any) -> bool:
    """A nominal case: the controller's model is the plant's (same equations, no parameter error)
    and nothing perturbs the loop."""
    return (case.controller_model == case.plant_model and not case.model_error and not case.perturbations)


def _plain(text: str) -> str:
    return text


def verdict_sentence(verdicts: Sequence[tuple[Any, Any]], n_cases: int, *, text: Callable[[str], str] = _plain,
                     strong: Callable[[str], str] = _plain) -> str:
    """Sentence 1: the claims by verdict, each named by its title. ``text`` and ``strong`` render
    plain and emphasised pieces (identity for plain text; escaping and ``<b>`` for HTML)."""
    by: dict[str, list[str]] = {w: [] for w in VERDICTS}
    for c, v in verdicts:
        by[v.status].append(c.title)
    parts = [strong(f"{len(by[w])} {_VERB[w][len(by[w]) != 1]}") + text(f" ({'; '.join(by[w])})")
             for w in VERDICTS if by[w]]
    if len(parts) > 1:
        parts[-1] = text("and ") + parts[-1]
    return text(f"Of the thesis's {len(verdicts)} claims, checked on {n_cases} cases from two starts each, ") + \
        text(", ").join(parts) + text(".")


def _group_max(values: np.ndarray, joints: Sequence[int]) -> tuple[float, int]:
    j = max(joints, key=lambda i: values[i] if np.isfinite(values[i]) else -math.inf)
    return float(values[j]), j


def _decades_words(x: float, order: float) -> str:
    if not (x > 0 and math.isfinite(x)):
        return "not measured"
    d = math.log10(x) - order
    if abs(d) <= HALF_DECADE:
        return "as claimed"
    return f"{abs(d):.1f} decades {'better' if d < 0 else 'worse'}"


def _plant_words(case: Any) -> str:
    return {"thesis": "on the thesis's own equations", "rigid-body": "on the real robot"}.get(
        case.plant_model, f"on the {case.plant_model} plant")


def accuracy_sentence(main: Mapping[tuple[str, str, str], Any], claim_keys: Sequence[str]) -> str:
    """Sentence 2: FSMC's max |e| per joint group against the claimed order, on the thesis's
    equations and on the rigid-body robot, both with the thesis's equations as the controller's
    model and nothing else perturbing (cases (a) and (b) of the matrix, found from their objects)."""
    parts = []
    for key in claim_keys:
        run = main.get((key, ON_REF, "FSMC"))
        if run is None:
            continue
        case = run.case
        if case.controller_model != "thesis" or case.model_error or case.perturbations:
            continue
        e = run.metrics["max_abs_e"]
        groups = []
        for joints, name in ((REVOLUTE, "revolute joints"), (QUILL, "quill")):
            x, j = _group_max(e, joints)
            words = _decades_words(x, FSMC_ORDERS[j])
            groups.append(f"{fmt_number(x, 2, sci=True)} {JOINT_UNITS[j]} on the {name} ({words})")
        parts.append(f"{_plant_words(case)} ({key}), {_join(groups)}")
    if not parts:
        return ""
    claimed = _join([f"1e{FSMC_ORDERS[j]:g} {JOINT_UNITS[j]}" for j in (REVOLUTE[0], QUILL[0])])
    return (f"Against the claimed accuracy (FSMC's errors of order {claimed}), FSMC's largest error from the "
            f"on-reference start is, {'; '.join(parts)}.")


def _fsmc_vs_smc(main: Mapping[tuple[str, str, str], Any], keys: Sequence[str]) -> tuple[int, int, int]:
    """(FSMC lower, SMC lower, indistinguishable) over the error windows and joints of ``keys``."""
    counts = {YES: 0, OPPOSITE: 0, "tie": 0}
    for key in keys:
        for start, metric in ERROR_WINDOWS:
            a, b = main.get((key, start, "FSMC")), main.get((key, start, "SMC"))
            if a is None or b is None:
                continue
            for j in range(4):
                x, y = float(a.metrics[metric][j]), float(b.metrics[metric][j])
                if np.isfinite(x) and np.isfinite(y):
                    counts[compare_outcome(x, y)] += 1
    return counts[YES], counts[OPPOSITE], counts["tie"]


def _activity(main: Mapping[tuple[str, str, str], Any], keys: Sequence[str], joints: Sequence[int]
              ) -> tuple[float, float]:
    """Largest switching share of |u| (SMC-exp, FSMC) and largest relative k_fuz variation (FSMC)
    on ``joints`` over the on-reference runs of ``keys``; NaN when absent."""
    share, span = math.nan, math.nan
    for key in keys:
        for name in ("SMC-exp", "FSMC"):
            run = main.get((key, ON_REF, name))
            if run is None or run.activity is None:
                continue
            a = run.activity
            share = np.nanmax([share, float(np.max(a["switching_share"][list(joints)]))])
            if name == "FSMC":
                var = (a["k_max"] - a["k_min"]) / np.maximum(a["k_max"], 1e-300)
                span = np.nanmax([span, float(np.max(var[list(joints)]))])
    return float(share), float(span)


def robust_sentence(main: Mapping[tuple[str, str, str], Any], claim_keys: Sequence[str]) -> str:
    """Sentence 3: the robust terms in the nominal cases and under uncertainty, and FSMC vs SMC."""
    cases = {k: main[(k, ON_REF, "FSMC")].case for k in claim_keys if (k, ON_REF, "FSMC") in main}
    nominal = [k for k, c in cases.items() if is_nominal(c)]
    uncertain = [k for k, c in cases.items() if not is_nominal(c)]
    out = []
    if nominal:
        share, span = _activity(main, nominal, REVOLUTE)
        lo, hi, tie = _fsmc_vs_smc(main, nominal)
        # a share of exactly 0: the switching term was 0 at every step (exp(-alpha/|s|) underflows)
        switching = "is exactly zero at every step" if share == 0.0 else f"gives at most {fmt_percent(share, 2)} of |u|"
        s = (f"in the nominal cases {_keys(nominal)} (the controller's model is the plant, nothing perturbs it) the "
             f"robust terms barely act on the revolute joints (the switching term {switching}, k_fuz varies by at "
             f"most {fmt_percent(span, 2)}; on the quill the dropped gravity term makes them act), so FSMC is a "
             "fixed-gain law on its model's feedforward")
        if lo:
            s += (f", and where its max |e| is below SMC's ({lo} of {lo + hi + tie} checks) that is the "
                  "feedforward's doing, not the fuzzy design's")
        out.append(s)
    if uncertain:
        share, span = _activity(main, uncertain, REVOLUTE)
        lo, hi, tie = _fsmc_vs_smc(main, uncertain)
        n = lo + hi + tie
        s = (f"under model error or disturbance {_keys(uncertain)} the switching term gives up to "
             f"{fmt_percent(share, 2)} of |u| on the revolute joints and k_fuz varies by up to {fmt_percent(span, 2)}, "
             "and ")
        if hi > lo:
            s += f"sign-SMC tracks better than FSMC ({hi} of {n} max |e| checks)"
        elif lo > hi:
            s += f"FSMC tracks better than sign-SMC ({lo} of {n} max |e| checks)"
        else:
            s += f"neither FSMC nor sign-SMC tracks better ({lo} checks each way, {tie} indistinguishable)"
        out.append(s)
    if not out:
        return ""
    text = "; ".join(out) + "."
    return text[0].upper() + text[1:]


def detail_paragraph(verdicts: Sequence[tuple[Any, Any]], short: Mapping[str, str], claim_keys: Sequence[str]) -> str:
    """The second paragraph: the verdict counts per case and the checks better than claimed."""
    parts = []
    for key in claim_keys:
        counts = dict.fromkeys(VERDICTS, 0)
        for _, v in verdicts:
            st = v.per_case().get(key)
            if st:
                counts[st] += 1
        parts.append(f"({key}) {short[key]}: " + ", ".join(f"{k} {_COUNT_VERB[w][k != 1]}" for w, k in counts.items()
                                                            if k))
    n_run = sum(any(o.case in claim_keys for o in v.outcomes) for _, v in verdicts)
    text = f"Per case (the {n_run} claims checked on runs): " + "; ".join(parts) + "."
    better = [(c, o) for c, v in verdicts for o in v.outcomes if o.result == BETTER]
    if better:
        titles = list(dict.fromkeys(c.title for c, _ in better))
        keys = list(dict.fromkeys(o.case for _, o in better))
        text += (f" {len(better)} checks come out better than claimed by more than half a decade ({'; '.join(titles)}; "
                 f"cases {_keys(keys)}): not passes, but a sign that the thesis's setup differs from ours.")
    return text


def abstract(verdicts: Sequence[tuple[Any, Any]], main: Mapping[tuple[str, str, str], Any],
             claim_keys: Sequence[str], short: Mapping[str, str]) -> tuple[list[str], str]:
    """The three sentences (empty ones left out) and the detail paragraph, as plain text."""
    sentences = [verdict_sentence(verdicts, len(claim_keys)), accuracy_sentence(main, claim_keys),
                 robust_sentence(main, claim_keys)]
    return [s for s in sentences if s], detail_paragraph(verdicts, short, claim_keys)


def abstract_html(verdicts: Sequence[tuple[Any, Any]], main: Mapping[tuple[str, str, str], Any],
                  claim_keys: Sequence[str], short: Mapping[str, str]) -> str:
    """:func:`abstract` as HTML: the verdict counts in bold, the detail paragraph apart."""
    import html

    first = verdict_sentence(verdicts, len(claim_keys), text=html.escape, strong=lambda t: f"<b>{html.escape(t)}</b>")
    rest = [s for s in (accuracy_sentence(main, claim_keys), robust_sentence(main, claim_keys)) if s]
    detail = detail_paragraph(verdicts, short, claim_keys)
    return (f"<p>{' '.join([first, *map(html.escape, rest)])}</p>"
            f"<p class='detail'>{html.escape(detail)}</p>")
