"""The paper's orderings, judged on the kit's records.

Sun et al. argue each table by an ordering at the long horizon: a component added, the
error drops. :data:`CLAIMS` lists those orderings as "``a`` below ``b``" in PA-MPJPE at
future frame 30 without DTW (the paper's Tables 2-6 report no DTW). :func:`judge` reads
them off a dataset's records: whether each holds on the means, and whether the two 95 %
intervals over seeds are apart (the difference larger than the sum of the half-widths,
the rule ACTOR's claims use); a deterministic baseline (Constant, Nearest Neighbor) has
no interval. The figures write the verdicts under the tables
(``predictor_tables_{dataset}.md``); ``notebooks/06_ablations`` reads them.
"""

from __future__ import annotations

import math

FRAME = 30
# (table, a, b, the claim): the paper finds a's error below b's
CLAIMS = (
    ("table1", "full", "phd", "Ours below the PHD-style model"),
    ("table1", "full", "constant", "Ours below Constant"),
    ("table1", "full", "nearest", "Ours below Nearest Neighbor"),
    ("table2", "full", "baseline", "Ours below the no-bank baseline"),
    ("table2", "bank_predict", "baseline", "reading the bank for prediction helps"),
    ("table2", "bank_decode", "bank_predict", "reading it for decoding helps more"),
    ("table2", "full", "bank_decode", "the action loss helps more"),
    ("table3", "onehot", "baseline", "a one-hot label helps"),
    ("table3", "bank_decode", "onehot", "the bank beats the one-hot label"),
    ("table4", "agnostic", "baseline", "an action-agnostic bank helps"),
    ("table4", "bank_decode", "agnostic", "the action-specific bank beats it"),
    ("table5", "k2", "short_only", "long-term items (K = 2) help"),
    ("table5", "full", "short_only", "long-term items (K = 3) help"),
    ("table5", "k4", "short_only", "long-term items (K = 4) help"),
    ("table5", "k5", "short_only", "long-term items (K = 5) help"),
    ("table6", "ground_truth", "recogniser", "the true label beats the recogniser's"),
)


def _rows(records: dict) -> dict:
    """``{method: aggregated row}`` at :data:`FRAME`, PA-MPJPE, no DTW, over every table
    (a method's runs are the same in each table that lists it)."""
    from ..predict import tables

    out = {}
    for recs in records.values():
        for r in tables.aggregate(recs):
            if r["metric"] == "pa_mpjpe" and not r["dtw"] and r["horizon"] == FRAME:
                out.setdefault(r["method"], r)
    return out


def judge(records: dict) -> list[dict]:
    """Each claim of :data:`CLAIMS` whose two methods the records hold: ``{"table",
    "claim", "a", "b", "mean_a", "mean_b", "ci_a", "ci_b", "holds", "apart"}`` (means and
    half-widths in mm; a half-width is 0 for one number)."""
    rows = _rows(records)
    out = []
    for table, a, b, claim in CLAIMS:
        if a not in rows or b not in rows:
            continue
        ra, rb = rows[a], rows[b]
        ci_a, ci_b = (r["ci95"] if math.isfinite(r["ci95"]) else 0.0 for r in (ra, rb))
        gap = rb["mean"] - ra["mean"]
        out.append({"table": table, "claim": claim, "a": a, "b": b, "mean_a": ra["mean"],
                    "mean_b": rb["mean"], "ci_a": ci_a, "ci_b": ci_b, "holds": gap > 0,
                    "apart": abs(gap) > ci_a + ci_b})  # fmt: skip
    return out


def verdict(j: dict) -> str:
    if j["holds"]:
        return "holds, the intervals apart" if j["apart"] else "holds on the means only"
    return "reversed, the intervals apart" if j["apart"] else "reversed on the means only"


def markdown(records: dict, labels: dict) -> list[str]:
    """The verdicts as a markdown table (lines), for ``predictor_tables_{dataset}.md``."""
    judged = judge(records)
    if not judged:
        return []

    def cell(mean, ci):
        return f"{mean:.1f}" + (f" ± {ci:.1f}" if ci else "")

    lines = [f"## The paper's orderings at future frame {FRAME} (PA-MPJPE, without DTW)", "",
             "Each row: the paper finds the first method's error below the second's. It holds "
             "here when the means agree; the intervals (95 % over seeds) are apart when the "
             "difference exceeds the sum of the half-widths.", "",
             "| table | the paper's claim | first (mm) | second (mm) | here |",
             "|---|---|---:|---:|---|"]  # fmt: skip
    for j in judged:
        first = f"{labels.get(j['a'], j['a'])}: {cell(j['mean_a'], j['ci_a'])}"
        second = f"{labels.get(j['b'], j['b'])}: {cell(j['mean_b'], j['ci_b'])}"
        lines.append(f"| {j['table'][-1]} | {j['claim']} | {first} | {second} | {verdict(j)} |")
    held = sum(j["holds"] for j in judged)
    apart = sum(j["holds"] and j["apart"] for j in judged)
    return [*lines, "", f"{held} of {len(judged)} orderings hold on the means, {apart} with "
            f"the intervals apart.", ""]  # fmt: skip
