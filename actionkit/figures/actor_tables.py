"""ACTOR's tables as text: reading the sweep and sources records, the winner of each metric,
the seed's five claims judged, and the markdown ``actor_tables_{dataset}.md`` that
:mod:`actionkit.figures.actor_figs` writes beside its figures. Pure functions of the records
and curves (no training, no plotting)."""

from __future__ import annotations

import math

import numpy as np

ARROWS = {"fid_train": "↓", "fid_test": "↓", "accuracy": "↑", "diversity": "→",
          "multimodality": "→"}  # fmt: skip
SOURCE_ROWS = ("real", "real*regressor", "real*refinement", "actor", "actor*regressor",
               "actor*refinement")  # fmt: skip
SOURCE_LABELS = {"real": "Real", "real*regressor": "Real* (regressor)",
                 "real*refinement": "Real* (refinement)", "actor": "ACTOR",
                 "actor*regressor": "ACTOR* (regressor)",
                 "actor*refinement": "ACTOR* (refinement)"}  # fmt: skip


# --- reading the records -------------------------------------------------------------------


def cells_of(records) -> dict:
    """``{(method, metric): aggregated row}`` of records (:func:`tables.aggregate`)."""
    from ..predict import tables

    return {(r["method"], r["metric"]): r for r in tables.aggregate(records)}


def winners(rows: dict, methods, real: str = "real") -> dict:
    """Per metric: the best method (FID lowest, accuracy highest, diversity and
    multimodality closest to the Real row) and whether its 95 % interval clears the
    runner-up's. ``{metric: {"best", "runner_up", "separated", "value", "real"}}``."""
    from ..actor.evaluate import SCORES

    out = {}
    for metric in SCORES:
        ref = rows[(real, metric)]["mean"]

        def badness(m, metric=metric, ref=ref):
            v = rows[(m, metric)]["mean"]
            if ARROWS[metric] == "↓":
                return v
            if ARROWS[metric] == "↑":
                return -v
            return abs(v - ref)

        ranked = sorted(methods, key=badness)
        a, b = rows[(ranked[0], metric)], rows[(ranked[1], metric)]
        ci_a = a["ci95"] if math.isfinite(a["ci95"]) else 0.0
        ci_b = b["ci95"] if math.isfinite(b["ci95"]) else 0.0
        overlap = abs(a["mean"] - b["mean"]) <= ci_a + ci_b
        out[metric] = {"best": ranked[0], "runner_up": ranked[1], "separated": not overlap,
                       "value": a["mean"], "real": ref}  # fmt: skip
    return out


def claims(win: dict) -> list[tuple[str, bool, bool]]:
    """The seed's five claims about the sweep, judged on :func:`winners`' output:
    ``[(claim, holds on the means, the winner's interval clear of the runner-up's)]``."""

    def weights(m):
        lp, lv = m[2:].split("_lv")
        return float(lp), float(lv)

    checks = [
        ("(2, 2) best on accuracy", "accuracy", lambda m: m == "lp2_lv2"),
        ("(2, 2) best on diversity", "diversity", lambda m: m == "lp2_lv2"),
        ("λ_P > λ_V best on multimodality", "multimodality",
         lambda m: weights(m)[0] > weights(m)[1]),
        ("(1, 1) best on FID (train)", "fid_train", lambda m: m == "lp1_lv1"),
        ("(1, 1) best on FID (test)", "fid_test", lambda m: m == "lp1_lv1"),
    ]  # fmt: skip
    return [(text, ok(win[metric]["best"]), bool(win[metric]["separated"]))
            for text, metric, ok in checks]  # fmt: skip


def cell_label(method: str) -> str:
    lp, lv = method[2:].split("_lv")
    return f"({lp}, {lv})"


def _fmt(row, metric: str) -> str:
    scale = 100.0 if metric == "accuracy" else 1.0
    ci = row["ci95"]
    digits = 1 if metric == "accuracy" else 2
    mean = f"{row['mean'] * scale:.{digits}f}"
    return mean if not math.isfinite(ci) else f"{mean} ± {ci * scale:.{digits}f}"


def markdown(out: dict, dataset: str) -> str:
    """The sweep and the sources tables of one dataset, with each metric's winner and the
    seed's claims checked."""
    from ..actor import experiments as X
    from ..actor.evaluate import SCORES

    meta = out["meta"]
    heads = " | ".join(f"{m} {ARROWS[m]}" for m in SCORES)
    lines = [
        f"# ACTOR on {dataset} (preset {meta['preset']})", "",
        f"Classes: {', '.join(meta['classes'])}. Each cell: the mean over training "
        f"{seeds_text(meta['seeds'], meta.get('sweep_seeds'))} ± the Student-t 95 % "
        f"half-width over seeds (it covers training and "
        f"evaluation noise); each seed's value is the mean of {meta['repetitions']} "
        f"evaluations of {meta['generated_per_class']} generated motions per class at "
        f"{meta['frames']} frames (the Real rows: as many random real test crops). FID "
        f"compares with {meta['reference_per_class']} fixed real crops per class of each "
        f"split; accuracy in %; → : closer to Real is better.", "",
        *_training_lines(meta, dataset),
        *_latent_lines(out.get("curves") or []),
        "## The loss-weight sweep (λ_P, λ_V)", "",
        f"| (λ_P, λ_V) | {heads} |", "|---|" + "---:|" * len(SCORES),
    ]  # fmt: skip
    rows = cells_of(out["sweep"])
    methods = [X.cell_name(c) for c in X.CELLS]
    lines.append("| Real | " + " | ".join(_fmt(rows[("real", m)], m) for m in SCORES) + " |")
    for m in methods:
        label = f"**{cell_label(m)}** (the reference's)" if m == "lp1_lv1" else cell_label(m)
        lines.append(f"| {label} | "
                     + " | ".join(_fmt(rows[(m, s)], s) for s in SCORES) + " |")  # fmt: skip
    win = winners(rows, methods)
    lines += ["", "Winners (→ metrics: closest to Real):", ""]
    for s in SCORES:
        w = win[s]
        sep = ("its interval clears the runner-up's" if w["separated"]
               else "within the intervals of the runner-up")  # fmt: skip
        lines.append(f"- {s}: {cell_label(w['best'])} ({sep}, {cell_label(w['runner_up'])})")
    lines += ["", "The seed's claims:", ""]
    for c, ok, sep in claims(win):
        verdict = ("holds, its interval clear of the runner-up's" if ok and sep
                   else "holds on the means, within the runner-up's interval" if ok
                   else "does not hold")  # fmt: skip
        lines.append(f"- {c}: {verdict} here")
    src = cells_of(out["sources"])
    present = [r for r in SOURCE_ROWS if (r, SCORES[0]) in src]
    if present:
        lines += ["", "## Real vs Real*: what estimation costs", "",
                  f"| row | {heads} |", "|---|" + "---:|" * len(SCORES)]  # fmt: skip
        for r in present:
            lines.append(f"| {SOURCE_LABELS[r]} | "
                         + " | ".join(_fmt(src[(r, s)], s) for s in SCORES) + " |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _training_lines(meta: dict, dataset: str) -> list[str]:
    runs = meta.get("runs") or []
    if not runs:
        return []
    done = [r for r in runs if r["converged"]]
    steps = [r["steps"] for r in runs]
    best = [r["best_step"] for r in runs]
    return [f"Training ({meta['stopping']}): {len(done)} of {len(runs)} models stopped on the "
            f"criterion before the cap; steps {min(steps)}–{max(steps)}, kept step "
            f"{min(best)}–{max(best)} (curves: `results/actor_curves_{dataset}.json`, "
            f"`actor_curves_{dataset}.png`).", ""]  # fmt: skip


LATENT_COLUMNS = (("kl_per_sample", "KL per crop (nats)", 1.0, 1),
                  ("mu_spread", "μ spread", 1.0, 3),
                  ("accuracy", "samples' accuracy (%)", 100.0, 1),
                  ("accuracy_mu", "decoded from μ (%)", 100.0, 1),
                  ("accuracy_z0", "z = 0 (%)", 100.0, 1))  # fmt: skip


def kept_values(runs) -> dict:
    """``{method: {curve: [value at each seed's kept validation]}}`` of curves-file runs."""
    out: dict = {}
    for r in runs:
        i = r["best_epoch"] - 1
        row = out.setdefault(r["method"], {})
        for name, *_ in LATENT_COLUMNS:
            if name in r["curves"]:
                row.setdefault(name, []).append(float(r["curves"][name][i]))
    return out


def _latent_lines(runs) -> list[str]:
    """What the latent carries at each model's kept step (validation split), mean over the
    seeds that trained it: KL per crop and the spread of μ, the evaluator's accuracy on
    samples, on crops decoded from their own μ and on z = 0 with each crop's label."""
    kept = kept_values(runs)
    if not kept:
        return []
    lines = ["## What the latent carries (at each model's kept step, validation split)", "",
             "Under-training shows as little KL and μ spread with samples that the evaluator "
             "does not recognise; a collapsed posterior as little KL and spread with accuracy "
             "from μ no better than at z = 0 (the label alone). Mean over the seeds that "
             "trained each model.", "",
             "| model | seeds | " + " | ".join(c[1] for c in LATENT_COLUMNS) + " |",
             "|---|---:|" + "---:|" * len(LATENT_COLUMNS)]  # fmt: skip
    for method, row in kept.items():
        cells = [f"{scale * np.mean(row[name]):.{digits}f}" if name in row else "–"
                 for name, _, scale, digits in LATENT_COLUMNS]  # fmt: skip
        n = max(len(v) for v in row.values())
        label = cell_label(method) if method.startswith("lp") else SOURCE_LABELS[method]
        lines.append(f"| {label} | {n} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def seeds_text(seeds: int, sweep_seeds: int | None = None) -> str:
    """``"3 seeds"``, or ``"3 seeds (2 for the cells off (1, 1))"`` when fewer seeds train
    the rest of the sweep."""
    if sweep_seeds is None or sweep_seeds == seeds:
        return f"{seeds} seeds"
    return f"{seeds} seeds ({sweep_seeds} for the cells off (1, 1))"
