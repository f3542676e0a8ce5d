"""How well the kit's three action classifiers name CMU's actions: a report.

Three classifiers read CMU motions, and the chapters lean on each:

- **the predictor's recogniser** (:class:`~actionkit.predict.classifiers.Recogniser`):
  the regressor's estimates of a window's 15 observed frames; its class picks the
  memory bank;
- **the skeleton classifier** ``φ`` (:class:`~actionkit.predict.classifiers.SkeletonClassifier`):
  30 frames of true joints of the mean shape (β = 0: with one subject per class, bone
  lengths would name the class); the action-constraint loss compares its answers;
- **ACTOR's evaluator** (:class:`~actionkit.actor.evaluate.Recogniser`, a GRU): 60 frames
  of true joints, β = 0; its accuracy and features score generated motions.

Each is trained (:func:`trained_probs`, cached) on the training split with class-balanced,
mirrored, re-timed crops (:mod:`actionkit.predict.augment`), its parameters chosen on
the validation split, and scored on the test split: every test window of the predictor
(45 frames, a start every 5th frame) and every 60-frame crop of ACTOR's test clips (a
start every :data:`TEST_STRIDE` th frame). Beside plain accuracy, the **class-balanced**
accuracy (the mean per-class recall); beside the whole test split, the **first-release**
test clips (:func:`actionkit.motion.splits.first_release_test`: the test set every number
before the 25 added clips was measured on); beside each, the **majority-class** rate (the
largest class share of that test set, the best constant answer) and **chance** (1 / C).
Every number is a mean over :attr:`ReportConfig.seeds` seeds with a Student-t 95 %
interval (:func:`actionkit.predict.tables.t_interval`).

The **learning curve** trains on the first ``fraction`` of each class's training frames
(:func:`actionkit.predict.augment.prefix_lengths`: contiguous, clips in name order, every
class kept, nested), so a reader sees whether more data of the same clips would help.

:func:`classifier_report` computes everything through the result cache; :func:`write_report`
writes ``figures/results/classifiers_cmu.json`` (the predictor's results layout, with a
``balanced_accuracy`` metric) and ``figures/classifiers_tables_cmu.md``; the figures
are in :mod:`actionkit.figures.classifier_figs`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import classifiers as C
from .classifier_runs import (  # noqa: F401  (the report's vocabulary, re-exported)
    CLASSIFIERS,
    DATASET,
    FRAMES,
    REPORT_PRESETS,
    TEST_STRIDE,
    ReportConfig,
    actor_inputs,
    predictor_inputs,
    report_config,
    trained_probs,
)

LABELS = {
    "recogniser": "Predictor's recogniser (regressor estimates, 15 frames)",
    "skeleton": "Skeleton classifier φ (true joints, β = 0, 30 frames)",
    "actor_evaluator": "ACTOR's evaluator (true joints, β = 0, 60 frames)",
}
SPLIT_TABLES = {"test": "classifiers", "first_release_test": "classifiers_first_release",
                "validation": "classifiers_validation"}  # fmt: skip
CURVE_TABLE = "classifiers_learning_curve"
METRICS = ("accuracy", "balanced_accuracy")
ACTOR_TARGET = 0.80  # ACTOR's evaluator on real test crops
MARGIN = 0.20  # every classifier: the majority-class rate + 20 points


# --- metrics ------------------------------------------------------------------------------


def majority_rate(labels) -> tuple[float, int]:
    """``(share, class)``: the largest class share of ``labels [N]`` and its class (the
    lowest on a tie): what always answering that class scores."""
    labels = np.asarray(labels)
    classes, counts = np.unique(labels, return_counts=True)
    k = int(np.argmax(counts))
    return float(counts[k] / len(labels)), int(classes[k])


def confusion(probs, labels, num_classes: int) -> np.ndarray:
    """``[C, C]`` counts, row ``i`` the true class, column ``j`` the top class of ``probs``."""
    top = np.argmax(np.asarray(probs), -1)
    flat = np.bincount(np.asarray(labels) * num_classes + top, minlength=num_classes**2)
    return flat.reshape(num_classes, num_classes)


def scores(probs, labels) -> dict[str, float]:
    """``{"accuracy", "balanced_accuracy"}`` of ``probs [N, C]`` against ``labels [N]``."""
    return {"accuracy": C.accuracy(probs, labels),
            "balanced_accuracy": C.balanced_accuracy(probs, labels)}  # fmt: skip

# --- the report ---------------------------------------------------------------------------


def _record(table, method, seed, metric, horizon, value, config_hash, **extra) -> dict:
    return {"table": table, "method": method, "dataset": DATASET, "seed": int(seed),
            "metric": metric, "horizon": int(horizon), "dtw": False, "value": float(value),
            "config_hash": config_hash, **extra}  # fmt: skip


def _split_sets(name: str, data: dict, first: set) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{split: (row index into the scored set, labels)}`` of the three scored sets."""
    if name == "actor_evaluator":
        test_y, clips, val_y = data["test"][1], data["test_clips"], data["validation"][1]
    else:
        test_y, clips, val_y = data[name]["test"][1], data["clips"]["test"], data[name][
            "validation"][1]
    mine = np.flatnonzero([c in first for c in clips])
    return {"test": (np.arange(len(test_y)), test_y), "first_release_test": (mine, test_y[mine]),
            "validation": (np.arange(len(val_y)), val_y)}  # fmt: skip


def classifier_report(cache=None, preset: str | ReportConfig = "default", *,
                      progress: bool = False) -> dict:  # fmt: skip
    """Every number of the report (see the module docstring), training what the cache
    lacks: ``{"records", "curve", "confusion": {name: [C, C] counts over seeds},
    "classes": {name: classes}, "baselines": {name: {split: {...}}}, "meta"}``."""
    from .. import cache as cache_module
    from ..memory import sources
    from ..motion import splits
    from .tables import config_hash

    config = report_config(preset)
    cache = cache if cache is not None else cache_module.Cache()
    h = config_hash(config.to_json())
    _, plan = sources.dataset_clips(DATASET)
    first = set(splits.first_release_test(plan))
    pdata, adata = predictor_inputs(cache, progress=progress), actor_inputs(cache)
    records, curve, conf, classes, baselines, seconds = [], [], {}, {}, {}, {}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        total = len(CLASSIFIERS) * (len(config.seeds) + len(config.curve_seeds)
                                    * sum(f != 1.0 for f in config.fractions))  # fmt: skip
        bar = tqdm(total=total, desc="classifier report", unit="model")
    for name in CLASSIFIERS:
        data = adata if name == "actor_evaluator" else pdata
        classes[name] = list(data["classes"])
        n_cls = len(data["classes"])
        sets = _split_sets(name, data, first)
        frames = FRAMES[name]
        baselines[name] = {}
        for split, (_, y) in sets.items():
            share, cls = majority_rate(y)
            present = len(np.unique(y))
            baselines[name][split] = {"majority": share, "majority_class": data["classes"][cls],
                                      "chance": 1.0 / n_cls, "present": present, "n": len(y),
                                      "balanced_majority": 1.0 / present}  # fmt: skip
            for method, acc, bal in (("majority", share, 1.0 / present),
                                     ("chance", 1.0 / n_cls, 1.0 / n_cls)):  # fmt: skip
                for metric, v in (("accuracy", acc), ("balanced_accuracy", bal)):
                    records.append(_record(SPLIT_TABLES[split], method, 0, metric, frames, v, h,
                                           classifier=name, samples=len(y), classes=n_cls))
        conf[name] = np.zeros((n_cls, n_cls), np.int64)
        runs = [(s, 1.0) for s in config.seeds]
        runs += [(s, f) for f in config.fractions if f != 1.0 for s in config.curve_seeds]
        for seed, fraction in runs:
            out = trained_probs(name, data, config, seed, fraction, cache=cache)
            seconds[f"{name}/{seed}/{fraction:g}"] = float(out["seconds"])
            for split, (index, y) in sets.items():
                probs = out["validation" if split == "validation" else "test"][index]
                if fraction == 1.0 and seed in config.seeds:
                    for metric, v in scores(probs, y).items():
                        records.append(_record(SPLIT_TABLES[split], name, seed, metric, frames,
                                               v, h, classifier=name, samples=len(y),
                                               classes=n_cls))  # fmt: skip
                if split == "test" and (fraction == 1.0 or seed in config.curve_seeds):
                    for metric, v in scores(probs, y).items():
                        curve.append(_record(CURVE_TABLE, f"{name}_f{round(100 * fraction)}",
                                             seed, metric, frames, v, h, classifier=name,
                                             fraction=float(fraction), samples=len(y),
                                             classes=n_cls))  # fmt: skip
            if fraction == 1.0:
                conf[name] += confusion(out["test"], sets["test"][1], n_cls)
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    meta = {"dataset": DATASET, "preset": preset if isinstance(preset, str) else "custom",
            "config": config.to_json(), "config_hash": h, "seeds": list(config.seeds),
            "curve_seeds": list(config.curve_seeds), "fractions": list(config.fractions),
            "classes": classes, "baselines": baselines, "first_release_test": sorted(first),
            "test_stride": {"windows": 5, "actor_crops": TEST_STRIDE},
            "train_seconds": seconds,
            "confusion": {k: v.tolist() for k, v in conf.items()},
            "confusion_note": "test split, counts summed over the seeds; row = true class",
            "ci": "mean over seeds ± Student t 95 % half-width, t(0.975, n-1) sd / sqrt(n)",
            "fraction": "the first fraction of each class's training frames, clips in name "
                        "order, frames in time (contiguous; every class keeps one sample)"}
    return {"records": records, "curve": curve, "confusion": conf, "classes": classes,
            "baselines": baselines, "meta": meta}


def summary(records, table: str = "classifiers") -> dict[tuple[str, str], dict]:
    """``{(method, metric): {"mean", "ci95", "n", "classifier"}}`` of one table's records
    (majority and chance are keyed ``(f"majority/{classifier}", metric)``)."""
    from .tables import t_interval

    groups: dict[tuple[str, str], list] = {}
    for r in records:
        if r["table"] != table:
            continue
        method = r["method"]
        if method in ("majority", "chance"):
            method = f"{method}/{r['classifier']}"
        groups.setdefault((method, r["metric"]), []).append(r)
    out = {}
    for key, rs in groups.items():
        mean, ci, _, n = t_interval([r["value"] for r in rs])
        out[key] = {"mean": mean, "ci95": ci, "n": n, "classifier": rs[0]["classifier"],
                    "samples": rs[0]["samples"]}  # fmt: skip
    return out


# --- on disk --------------------------------------------------------------------------------


def check_record(record, where: str = "record") -> dict:
    """A report record, checked as every results record is
    (:func:`actionkit.predict.tables.check_record`: ``accuracy`` and ``balanced_accuracy``
    are fractions in ``[0, 1]``); the metric must be one of :data:`METRICS`."""
    from . import tables

    if not isinstance(record, dict) or record.get("metric") not in METRICS:
        got = record.get("metric") if isinstance(record, dict) else type(record).__name__
        raise ValueError(f"{where}: metric: expected one of {METRICS}, got {got!r}")
    return tables.check_record(record, where)


def write_results(path, records, meta) -> Path:
    """The report's records (each :func:`check_record`) through the predictor's writer
    (:func:`actionkit.predict.tables.write_results`, atomic); ``meta`` may nest."""
    from .tables import _json_value
    from .tables import write_results as write

    records = [check_record(r, f"records[{k}]") for k, r in enumerate(records)]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write(path, records, json.loads(json.dumps(dict(meta), default=_json_value)))


def write_report(report: dict, out_dir) -> tuple[Path, Path]:
    """``results/classifiers_cmu.json`` and ``classifiers_tables_cmu.md`` in ``out_dir``."""
    from .._io import atomic_open

    out_dir = Path(out_dir)
    json_path = write_results(out_dir / "results" / f"classifiers_{DATASET}.json",
                              report["records"] + report["curve"], report["meta"])  # fmt: skip
    md_path = out_dir / f"classifiers_tables_{DATASET}.md"
    with atomic_open(md_path, "w", encoding="utf-8") as fh:
        fh.write(markdown(report))
    return json_path, md_path


# --- as text --------------------------------------------------------------------------------


def _pct(row) -> str:
    if row is None or not math.isfinite(row["mean"]):
        return "–"
    mean = f"{100 * row['mean']:.1f}"
    return mean if not math.isfinite(row["ci95"]) else f"{mean} ± {100 * row['ci95']:.1f}"


def target(name: str, baselines: dict) -> float:
    """The accuracy ``name`` aims at on the test split: the majority-class rate + 20
    points (ACTOR's evaluator also aims at :data:`ACTOR_TARGET` balanced accuracy,
    :func:`met`)."""
    return baselines[name]["test"]["majority"] + MARGIN


def met(name: str, rows: dict, baselines: dict) -> bool:
    """Whether ``name``'s mean test accuracy reaches :func:`target`, and for ACTOR's
    evaluator its balanced accuracy :data:`ACTOR_TARGET` too: ACTOR's Real row draws as
    many crops of every class, so its accuracy is, in expectation, a balanced accuracy."""
    acc, bal = rows.get((name, "accuracy")), rows.get((name, "balanced_accuracy"))
    if acc is None or not acc["mean"] >= target(name, baselines):
        return False
    return name != "actor_evaluator" or (bal is not None and bal["mean"] >= ACTOR_TARGET)


def _split_table(report: dict, split: str, *, with_target: bool) -> list[str]:
    rows = summary(report["records"], SPLIT_TABLES[split])
    head = "| classifier | frames | samples | accuracy (%) | balanced accuracy (%) | " \
           "majority class (%) | chance (%) |"
    lines = [head + (" target (%) | met |" if with_target else ""),
             "|---|---:|---:|---:|---:|---:|---:|" + ("---:|---|" if with_target else "")]
    for name in CLASSIFIERS:
        b = report["baselines"][name][split]
        acc, bal = rows.get((name, "accuracy")), rows.get((name, "balanced_accuracy"))
        cells = [LABELS[name], str(FRAMES[name]), str(b["n"]), _pct(acc), _pct(bal),
                 f"{100 * b['majority']:.1f} ({b['majority_class']})", f"{100 * b['chance']:.1f}"]
        if with_target:
            goal = f"≥ {100 * target(name, report['baselines']):.1f}"
            if name == "actor_evaluator":
                goal += f"; balanced ≥ {round(100 * ACTOR_TARGET)}"
            cells += [goal, "yes" if met(name, rows, report["baselines"]) else "no"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def curve_table(report: dict) -> list[str]:
    """The learning curve as markdown rows: a row per classifier and metric."""
    fractions = report["meta"]["fractions"]
    rows = summary(report["curve"], CURVE_TABLE)
    lines = ["| classifier | metric | " + " | ".join(f"{round(100 * f)} %" for f in fractions)
             + " |", "|---|---|" + "---:|" * len(fractions)]  # fmt: skip
    for name in CLASSIFIERS:
        for metric in METRICS:
            cells = [_pct(rows.get((f"{name}_f{round(100 * f)}", metric))) for f in fractions]
            lines.append(f"| {LABELS[name]} | {metric.replace('_', ' ')} | "
                         + " | ".join(cells) + " |")  # fmt: skip
    return lines


def curve_points(report: dict, name: str, metric: str = "accuracy") -> list[dict]:
    """``[{"fraction", "mean", "ci95"}]`` of one classifier's learning curve."""
    rows = summary(report["curve"], CURVE_TABLE)
    out = []
    for f in report["meta"]["fractions"]:
        r = rows.get((f"{name}_f{round(100 * f)}", metric))
        if r is not None:
            out.append({"fraction": f, "mean": r["mean"], "ci95": r["ci95"]})
    return out


def _weakest(report: dict, name: str, k: int = 2) -> str:
    """The ``k`` classes of lowest test recall and what they are mistaken for."""
    counts = np.asarray(report["confusion"][name], np.float64)
    classes = report["classes"][name]
    recall = np.diag(counts) / np.maximum(counts.sum(1), 1)
    out = []
    for i in np.argsort(recall, kind="stable")[:k]:
        wrong = counts[i].copy()
        wrong[i] = 0
        out.append(f"{classes[i]} {100 * recall[i]:.0f} % (mostly taken for "
                   f"{classes[int(np.argmax(wrong))]})")  # fmt: skip
    return ", ".join(out)


def _verdicts(report: dict) -> list[str]:
    """Per classifier: the target met or not, what the learning curve says, and the
    classes it names worst."""
    rows = summary(report["records"], SPLIT_TABLES["test"])
    out = []
    for name in CLASSIFIERS:
        acc, bal = rows.get((name, "accuracy")), rows.get((name, "balanced_accuracy"))
        if acc is None:
            continue
        ok = met(name, rows, report["baselines"])
        goal = f"≥ {100 * target(name, report['baselines']):.1f} %"
        if name == "actor_evaluator":
            goal += f", balanced ≥ {round(100 * ACTOR_TARGET)} %"
        pts = curve_points(report, name, "balanced_accuracy")
        text = (f"- **{LABELS[name]}** {'meets' if ok else 'misses'} its target: "
                f"{_pct(acc)} % accuracy, {_pct(bal)} % balanced (target {goal}).")  # fmt: skip
        low = acc["mean"] - acc["ci95"]
        if ok and math.isfinite(low) and low < target(name, report["baselines"]):
            text += (f" It meets it on the mean over seeds only: the interval reaches down to "
                     f"{100 * low:.1f} %.")  # fmt: skip
        if len(pts) >= 2:
            rise = 100 * (pts[-1]["mean"] - pts[0]["mean"])
            text += (f" Its balanced accuracy moves {rise:+.1f} points from "
                     f"{round(100 * pts[0]['fraction'])} % to 100 % of the training frames: ")
            text += ("still rising, so more clips of these classes would likely help"
                     if rise > 2 else "flat, so more of the same clips is unlikely to help")
            text += "" if ok else "; with the data the kit has the target is not reached"
            text += "."
        text += f" Worst named: {_weakest(report, name)}."
        out.append(text)
    return out


# How the default settings were chosen: validation accuracy / balanced accuracy (%), the
# mean of seeds 0 and 1 (ACTOR: seed 0, its best checkpoint of every 200 steps), measured
# on the 60-clip data with the first release's synthetic-only regressor estimates.
CHOICES = """\
| classifier | settings (validation split) | accuracy | balanced |
|---|---|---:|---:|
| skeleton | before: uniform, no augmentation, 600 steps, no dropout (β = 0) | 87.6 | 69.6 |
| skeleton | **chosen**: balanced, mirror, tempo ≤ 1.25, 1500 steps, drop .3, wd .01 | 91.4 | 77.8 |
| skeleton | chosen, without mirroring | 89.7 | 76.0 |
| skeleton | chosen, without tempo | 90.5 | 76.8 |
| skeleton | chosen, uniform batches | 91.0 | 77.7 |
| recogniser | before (as the skeleton's) | 74.2 | 27.8 |
| recogniser | **chosen** (as the skeleton's) | 70.7 | 36.2 |
| recogniser | chosen, without mirroring | 69.8 | 31.3 |
| recogniser | chosen, without tempo | 67.0 | 36.2 |
| recogniser | chosen, uniform batches | 72.1 | 24.6 |
| recogniser | true poses in and out (upper bound; 2000 steps, no dropout) | 92.6 | 81.7 |
| ACTOR evaluator | its chapter's: 200 crops per class, 1500 steps of 64, last step | 81.5 | 61.1 |
| ACTOR evaluator | **chosen**: same crops, 1000 steps of 32, best validation step | 85.4 | 67.2 |
| ACTOR evaluator | chosen, mirrored | 78.5 | 60.2 |
| ACTOR evaluator | chosen, 400 crops per class at tempo 0.8–1.25 | 77.3 | 60.8 |
| ACTOR evaluator | chosen, 400 crops per class | 79.1 | 60.9 |
"""
NOTES: list[str] = [
    "- The first-release table scores the test clips every number before the 25 added "
    "clips was measured on; there the recogniser was right on 15–20 % of the windows, the "
    "skeleton classifier (true β) on 29.5 % and ACTOR's evaluator on 35.7 % of its "
    "class-balanced crops (compare the balanced column).",
    "- Every test class is one or two clips of one subject (the plan splits by clip, "
    "`splits.describe`), so a class's recall is mostly one clip's, and the intervals are "
    "wide; the validation split decides settings, never the test split.",
    "- The recogniser reads the regressor's estimates: on the validation split the same "
    "network trained and scored on the true poses reached 92.6 % (81.7 % balanced, the "
    "table below), so the estimates, not the classifier, are what limits it.",
]


def markdown(report: dict) -> str:
    """The report as markdown: the test split, the first-release test clips, the
    validation split, the learning curve, and a short reading of them."""
    meta = report["meta"]
    seeds = len(meta["seeds"])
    out = [
        f"# Three action classifiers on CMU (preset {meta['preset']})",
        "",
        "Each classifier is trained on the training split (class-balanced batches, mirrored "
        "and re-timed random crops), its parameters chosen on the validation split, and "
        f"scored on the test split: mean ± 95 % CI over {seeds} seeds (Student t). Samples: "
        "the predictor's test windows (a start every 5th frame) and every 60-frame crop of "
        f"ACTOR's test clips (a start every {TEST_STRIDE}th frame). Balanced accuracy is the "
        "mean per-class recall (a constant answer scores 1 / classes); the majority class is "
        "the largest class share of the test set (what always answering it scores). "
        "Classes: the predictor's " + ", ".join(report["classes"]["recogniser"])
        + "; ACTOR's " + ", ".join(report["classes"]["actor_evaluator"]) + ".",
        "",
        "## Test split",
        "",
        *_split_table(report, "test", with_target=True),
        "",
        "Targets: accuracy at the majority-class rate + 20 points; ACTOR's evaluator also "
        f"{round(100 * ACTOR_TARGET)} % balanced accuracy (its chapter's Real row draws as many "
        "crops of every class, so what that row calls accuracy is a balanced accuracy).",
        "",
        "## First-release test clips (the test set of the 35-clip release)",
        "",
        *_split_table(report, "first_release_test", with_target=False),
        "",
        "## Validation split (where the parameters were chosen: not a test)",
        "",
        *_split_table(report, "validation", with_target=False),
        "",
        f"## Learning curve (test split; {len(meta['curve_seeds'])} seed(s) per point below "
        f"100 %, {seeds} at 100 %)",
        "",
        "Each point trains on the first fraction of each class's training frames (clips in "
        "name order, frames in time: a contiguous part of each class, every class kept).",
        "",
        *curve_table(report),
        "",
        "## Reading",
        "",
        *_verdicts(report),
        *NOTES,
        "",
        "## How the settings were chosen (validation split only)",
        "",
        CHOICES,
    ]
    return "\n".join(out)
