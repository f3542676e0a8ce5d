"""Figures of the kit's three action classifiers on CMU (:mod:`actionkit.predict.recognition`).

- ``classifiers_confusion_cmu``: the predictor's recogniser, its skeleton classifier and
  ACTOR's evaluator, each one's test confusion matrix (summed over seeds, each row
  normalised to the true class's samples);
- ``classifiers_learning_curve_cmu``: test accuracy and balanced accuracy against the
  fraction of each class's training frames, mean ± 95 % CI over seeds, with the
  majority-class rate and chance.

Drawing either reads the committed ``results/classifiers_cmu.json`` when its fingerprint is
the checkout's (:mod:`actionkit.figures.committed`), else runs the report through the cache
(a first run trains every classifier, minutes); either way it writes
``results/classifiers_cmu.json`` and ``classifiers_tables_cmu.md`` beside the PNGs.
"""

from __future__ import annotations

from functools import partial

import numpy as np
from matplotlib.figure import Figure

from .committed import current
from .registry import FigureContext, register
from .style import TITLE_COLOR

PRESET = "default"
_REPORTS: dict = {}


def report_of(ctx: FigureContext) -> dict:
    """The report (once per process and cache), its files written to ``ctx.out_dir``."""
    key = id(ctx.cache)
    if key not in _REPORTS:
        from ..predict import recognition
        from . import committed

        report = None if ctx.force else committed.committed_report(PRESET)
        if report is not None:
            print("classifiers: the committed classifiers_cmu.json matches this checkout "
                  "(fingerprint); drawn from it, nothing trained", flush=True)
        else:
            report = recognition.classifier_report(cache=ctx.cache, preset=PRESET,
                                                   progress=True)  # fmt: skip
            meta = {**report["meta"], "fingerprint": committed.classifiers_fingerprint(PRESET)}
            report = {**report, "meta": meta}
        if ctx.out_dir is not None:
            recognition.write_report(report, ctx.out_dir)
        _REPORTS[key] = report
    return _REPORTS[key]


def _colors(n: int):
    from ..viz.palettes import categorical

    return categorical(n, lightness=0.6, chroma=0.14)


def draw_confusion(report: dict) -> Figure:
    """Three row-normalised confusion matrices side by side (true class down, answer across)."""
    from ..predict import recognition as R

    names = R.CLASSIFIERS
    fig = Figure(figsize=(15.0, 5.8), layout="constrained")
    axes = fig.subplots(1, len(names))
    seeds = len(report["meta"]["seeds"])
    for ax, name in zip(axes, names):
        counts = np.asarray(report["confusion"][name], np.float64)
        rows = counts.sum(1, keepdims=True)
        share = np.divide(counts, rows, out=np.full_like(counts, np.nan), where=rows > 0)
        classes = report["classes"][name]
        ax.imshow(np.nan_to_num(share), vmin=0.0, vmax=1.0, cmap="Blues")
        for i in range(len(classes)):
            for j in range(len(classes)):
                if np.isfinite(share[i, j]) and share[i, j] >= 0.005:
                    ax.text(j, i, f"{100 * share[i, j]:.0f}", ha="center", va="center",
                            fontsize=7, color="white" if share[i, j] > 0.6 else "#222222")
        ax.set_xticks(range(len(classes)), classes, rotation=60, fontsize=8)
        ax.set_yticks(range(len(classes)), classes, fontsize=8)
        ax.set_xlabel("answered class", fontsize=8)
        ax.set_ylabel("true class (row = 100 %)", fontsize=8)
        rec = R.summary(report["records"]).get((name, "accuracy"))
        bal = R.summary(report["records"]).get((name, "balanced_accuracy"))
        ax.set_title(f"{R.LABELS[name]}\naccuracy {R._pct(rec)} %, balanced {R._pct(bal)} %",
                     fontsize=9, loc="left", color=TITLE_COLOR)  # fmt: skip
    fig.suptitle(f"Three action classifiers on CMU's test split: rows normalised, "
                 f"counts summed over {seeds} seeds", x=0.01, ha="left", fontsize=12,
                 color=TITLE_COLOR)  # fmt: skip
    return fig


def draw_learning_curve(report: dict) -> Figure:
    """Test accuracy and balanced accuracy against the fraction of training frames."""
    from ..predict import recognition as R

    names = R.CLASSIFIERS
    colors = _colors(len(names))
    fig = Figure(figsize=(12.0, 4.4), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric in zip(axes, R.METRICS):
        for k, (name, color) in enumerate(zip(names, colors)):
            pts = R.curve_points(report, name, metric)
            x = np.array([p["fraction"] for p in pts]) + 0.008 * (k - 1)
            y = 100 * np.array([p["mean"] for p in pts])
            err = 100 * np.nan_to_num(np.array([p["ci95"] for p in pts]))
            ax.errorbar(x, y, yerr=err, color=color, lw=2, marker="o", ms=4, capsize=2,
                        label=R.LABELS[name])  # fmt: skip
            b = report["baselines"][name]["test"]
            floor = b["majority"] if metric == "accuracy" else b["chance"]
            ax.axhline(100 * floor, color=color, lw=1, ls="--", alpha=0.8)
        ax.set_xticks(report["meta"]["fractions"],
                      [f"{round(100 * f)} %" for f in report["meta"]["fractions"]])  # fmt: skip
        ax.set_xlabel("fraction of each class's training frames (contiguous, every class kept)")
        what = ("accuracy; dashed: each test set's majority-class rate" if metric == "accuracy"
                else "balanced accuracy (mean recall); dashed: chance, 1 / C")  # fmt: skip
        ax.set_ylabel(f"test {what.split(';')[0]} (%)")
        ax.set_title(what, fontsize=9, loc="left", color="0.35")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, frameon=False, loc="lower right")
    few, seeds = len(report["meta"]["curve_seeds"]), len(report["meta"]["seeds"])
    fig.suptitle(f"Would more CMU data help? Test accuracy against training data: {few} "
                 f"seed(s) per point, at 100 % mean ± 95 % CI over {seeds}", x=0.01,
                 ha="left", fontsize=12, color=TITLE_COLOR)  # fmt: skip
    return fig


@register("classifiers_confusion_cmu", title="Three action classifiers' test confusion on CMU",
          reused=partial(current, "classifiers"))
def classifiers_confusion_cmu(ctx: FigureContext) -> Figure:
    return draw_confusion(report_of(ctx))


@register("classifiers_learning_curve_cmu",
          title="Three action classifiers on CMU: accuracy against training data",
          reused=partial(current, "classifiers"))
def classifiers_learning_curve_cmu(ctx: FigureContext) -> Figure:
    return draw_learning_curve(report_of(ctx))
