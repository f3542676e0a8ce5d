"""Figures of the memory-guided predictor (taught in ``notebooks/05`` and ``06``).

- Tables 1-6 of Sun et al. at toy scale, per dataset: the error at future frames 1, 5,
  10, 20, 30 per method, mean and 95 % interval over seeds; each figure also writes its
  dataset's records to ``results/table{k}_{dataset}.json`` and every table as markdown to
  ``predictor_tables_{dataset}.md`` beside the PNGs;
- the Figure 4 analog: observed frames, then truth, the PHD-style baseline and the full
  model at future frames 1, 5, 10, 20, 30, for two classes per dataset;
- the read attention of the full model over its memory items for one window.

Everything comes from :mod:`actionkit.predict.experiments` through the cache; a first run
trains every variant for every seed (the ``default`` preset), unless the committed records
are current (their fingerprint is the checkout's): then the tables are drawn from them, and
the bodies and the read attention from ``results/predictor_shown.json``
(:mod:`~actionkit.figures.predict_shown`).
"""

from __future__ import annotations

from functools import partial

import numpy as np
from matplotlib.figure import Figure

from . import predict_claims
from .committed import copy_committed, current
from .registry import FigureContext, register, register_bound
from .style import TITLE_COLOR

PRESET = "default"
TABLE_TITLES = {
    "table1": "Table 1: all methods",
    "table2": "Table 2: the bank and the action loss, added one by one",
    "table3": "Table 3: one-hot action label vs the memory bank",
    "table4": "Table 4: action-agnostic vs action-specific bank (no action loss)",
    "table5": "Table 5: short-term memory only, and K = 2 … 5",
    "table6": "Table 6: the class that picks the bank",
    "decoding": "Decoding θ itself (the paper's) or its change since the last observed frame",
}
_RECORDS: dict = {}


def _stopping(tc) -> str:
    """The stopping rule of a predictor :class:`~actionkit.predict.train.TrainConfig`, in words."""
    if not tc.early_stop:
        return f"fixed {tc.max_epochs:g} stage-2 epochs, the last parameters kept"
    return (f"stage 2 stops when {tc.patience} epochs after the rate drop (epoch "
            f"{tc.drop_epoch:g}) have not lowered the best validation theta-only PA-MPJPE by "
            f"{100 * tc.min_improvement:g} %; cap {tc.max_epochs:g} epochs; the best epoch's "
            f"parameters are kept")  # fmt: skip


def method_labels() -> dict[str, str]:
    from ..predict import experiments as E

    labels = {k: v.label for k, v in E.VARIANTS.items()}
    labels.update(E.BASELINES)
    labels.update({"ground_truth": "Ground-truth label", "recogniser": "Recogniser as trained"})
    labels.update(
        {f"level_{round(100 * x)}": f"Recogniser at {round(100 * x)} %" for x in E.LEVELS}
    )
    return labels


def _methods(table: str) -> list[str]:
    from ..predict import experiments as E

    return list(E.TABLE6_ROWS) if table == "table6" else [m for m, _ in E.TABLES[table]]


def committed_records(dataset: str, folder=None):
    """``(records, accuracy, runs)`` from the committed files of ``dataset`` in ``folder``
    (default ``figures/results`` of the checkout) when every table's and the curves
    file's ``meta.fingerprint`` is the current one (:func:`actionkit.predict.experiments.
    fingerprint`); else ``None`` (missing, stale or unreadable: recompute)."""
    from .. import curves
    from ..paths import REPO_ROOT
    from ..predict import experiments as E
    from ..predict import tables

    folder = REPO_ROOT / "figures" / "results" if folder is None else folder
    want = E.fingerprint(dataset, PRESET)
    records, meta = {}, None
    try:
        for table in (*E.TABLES, "table6"):
            meta, records[table] = tables.load_results(folder / f"{table}_{dataset}.json")
            if meta.get("fingerprint") != want or "stale" in meta:
                return None
        doc = curves.load_curves(folder / f"predictor_curves_{dataset}.json")
    except (OSError, ValueError):
        return None
    if doc["meta"].get("fingerprint") != want:
        return None
    return records, list(meta["recogniser_test_accuracy"]), doc["runs"]


def dataset_records(ctx: FigureContext, dataset: str) -> dict:
    """All tables' records of ``dataset``, written once per process to ``results/`` and
    markdown in ``ctx.out_dir``: the committed records when they are current
    (:func:`committed_records`; not under ``--force``), else trained (what the cache
    lacks)."""
    key = (id(ctx.cache), dataset)
    if key in _RECORDS:
        return _RECORDS[key]
    if not ctx.force:
        found = committed_records(dataset)
        if found is not None:
            print(f"predictor, {dataset}: the committed records in figures/results match this "
                  f"checkout's code, config and data (fingerprint); drawn from them, nothing "
                  f"trained (--force retrains)", flush=True)  # fmt: skip
            _RECORDS[key] = found
            if ctx.out_dir is not None:
                copy_committed(ctx.out_dir / "results", _result_files(dataset))
                _write_markdown(ctx, dataset, *found)
            return found
    import jax

    from ..predict import experiments as E
    from ..predict import results as R
    from ..predict import tables
    from ..predict import train as T

    jax.clear_caches()  # see results.table_records
    records = R.table_records(dataset, PRESET, cache=ctx.cache, progress=True)
    runs = R.run_summaries(dataset, PRESET, cache=ctx.cache)
    acc = [R.recogniser_accuracy(dataset, s, PRESET, cache=ctx.cache) for s in E.SEEDS]
    meta = {
        "dataset": dataset,
        "preset": PRESET,
        # what the numbers were computed from (config, data, code): a test keeps it main's
        "fingerprint": E.fingerprint(dataset, PRESET),
        "seeds": list(E.SEEDS),
        "seeds_per_method": {m: list(E.seeds_of(m)) for m in E.VARIANTS},
        "recogniser_test_accuracy": acc,
        "ci": "mean over seeds ± Student t 95 % half-width, t(0.975, n-1) sd / sqrt(n)",
        "stopping": _stopping(T.TRAIN_PRESETS[PRESET]),
        "runs": {
            f"{r['method']}/seed{r['seed']}": {
                "steps": r["steps"], "converged": r["converged"], "best_epoch": r["best_epoch"]
            }
            for r in runs
        },
    }  # fmt: skip
    if ctx.out_dir is not None:
        from .. import curves
        from ..predict.train import CURVES

        folder = ctx.out_dir / "results"
        folder.mkdir(parents=True, exist_ok=True)
        for table, recs in records.items():
            tables.write_results(folder / f"{table}_{dataset}.json", recs, meta)
        curves.write_curves(folder / f"predictor_curves_{dataset}.json", runs,
                            {k: v for k, v in meta.items() if k != "runs"}, CURVES)  # fmt: skip
        _write_markdown(ctx, dataset, records, acc, runs)
    _RECORDS[key] = (records, acc, runs)
    return _RECORDS[key]


def _result_files(dataset: str) -> list[str]:
    from ..predict import experiments as E

    return [f"{t}_{dataset}.json" for t in (*E.TABLES, "table6")] + [
        f"predictor_curves_{dataset}.json"
    ]


def _write_markdown(ctx: FigureContext, dataset: str, records, acc, runs) -> None:
    from .._io import atomic_open

    with atomic_open(ctx.out_dir / f"predictor_tables_{dataset}.md") as fh:
        fh.write(markdown(records, dataset, acc, runs))


def markdown(records: dict, dataset: str, accuracy, runs=()) -> str:
    """Every table of one dataset as markdown (PA-MPJPE and PCK; Table 1 with and without
    DTW; the ablations without, as the paper reports them)."""
    from ..predict import tables

    labels = method_labels()
    acc = ", ".join(f"{100 * a:.0f} %" for a in accuracy)
    out = [
        f"# The memory-guided predictor on {dataset} (preset {PRESET})",
        "",
        f"Recogniser test accuracy per seed: {acc}.",
        "",
    ]
    if runs:
        done = [r for r in runs if r["converged"]]
        steps = [sum(r["steps"]) for r in runs]
        out += [
            f"Training: {len(done)} of {len(runs)} runs stopped on the validation criterion "
            f"before the cap; steps per run {min(steps)}–{max(steps)} (curves: "
            f"`results/predictor_curves_{dataset}.json`, `predictor_curves_{dataset}.png`).",
            "",
        ]
    out += predict_claims.markdown(records, labels)
    for table, recs in records.items():
        rows = tables.aggregate(recs)
        for r in rows:
            r["method"] = labels.get(r["method"], r["method"])
        methods = [labels[m] for m in _methods(table)]
        for metric, unit in (("pa_mpjpe", "mm"), ("pck", "%")):
            for dtw in (False, True) if table == "table1" else (False,):
                title = f"{TABLE_TITLES[table]}: {metric.upper().replace('_', '-')}, " + (
                    "with DTW" if dtw else "without DTW"
                )
                out += [
                    tables.markdown_table(
                        rows, metric=metric, dtw=dtw, methods=methods, title=title, unit=unit
                    ),
                    "",
                ]
        if table == "table6":
            out += [
                "Levels at or above the recogniser's own accuracy are not reachable by "
                "relabelling and show –.",
                "",
            ]
    return "\n".join(out)


def table_figure(ctx: FigureContext, table: str, dataset: str) -> Figure:
    from ..predict import tables

    records, acc, _ = dataset_records(ctx, dataset)
    labels = method_labels()
    rows = tables.aggregate(records[table])
    for r in rows:
        r["method"] = labels.get(r["method"], r["method"])
    methods = [labels[m] for m in _methods(table)]
    present = {r["method"] for r in rows}
    methods = [m for m in methods if m in present]
    title = f"{TABLE_TITLES[table]} ({dataset}, PA-MPJPE without DTW)"
    if table == "table6":
        title += f"; recogniser accuracy {np.mean(acc) * 100:.0f} %"
    return tables.table_figure(
        rows, metric="pa_mpjpe", dtw=False, methods=methods, title=title, unit="mm"
    )


def _register_tables():
    for table in TABLE_TITLES:
        for dataset in ("synthetic", "cmu"):
            register_bound(f"predictor_{table}_{dataset}", table_figure, table, dataset,
                           namespace=globals(), title=f"{TABLE_TITLES[table]} ({dataset})",
                           reused=partial(current, "predictor", dataset))  # fmt: skip


_register_tables()


def curves_figure(ctx: FigureContext, dataset: str) -> Figure:
    """Every run's validation error, training loss and clipped share per epoch."""
    import matplotlib as mpl

    from ..predict.train import TRAIN_PRESETS

    clip = TRAIN_PRESETS[PRESET].clip_norm
    _, _, runs = dataset_records(ctx, dataset)
    labels = method_labels()
    methods = list(dict.fromkeys(r["method"] for r in runs))
    colours = dict(zip(methods, mpl.colormaps["tab20"].colors[::1]))
    fig = Figure(figsize=(13, 4.6), layout="constrained")
    fig.suptitle(
        f"Training the predictor on {dataset}: every variant and seed (best epoch marked)",
        x=0.01, ha="left", fontsize=12, color=TITLE_COLOR,
    )  # fmt: skip
    val_ax, loss_ax, clip_ax = fig.subplots(1, 3)
    for r in runs:
        c = r["curves"]
        colour = colours[r["method"]]
        label = labels.get(r["method"], r["method"]) if r["seed"] == 0 else None
        two = c["stage"] == 2
        first = c["epoch"][c["stage"] == 1]
        offset = first[-1] if len(first) else 0.0
        x = np.where(two, c["epoch"] + offset, c["epoch"])
        val_ax.plot(c["epoch"][two], c["validation_pa_mpjpe"][two], color=colour, lw=1,
                    label=label)  # fmt: skip
        if r["best_epoch"] is not None:
            i = r["best_epoch"] - 1
            val_ax.plot(c["epoch"][two][i], c["validation_pa_mpjpe"][two][i], "o",
                        color=colour, ms=3)  # fmt: skip
        loss_ax.plot(x, c["train_loss"], color=colour, lw=1)
        clip_ax.plot(x, 100 * c["clipped"], color=colour, lw=1)
    val_ax.set(xlabel="stage-2 epoch", ylabel="validation θ-only PA-MPJPE (mm)",
               title="the stopping criterion")  # fmt: skip
    loss_ax.set(xlabel="epoch (stage 1, then 2)", ylabel="training loss", yscale="log",
                title="training loss (per-frame average)")  # fmt: skip
    clip_ax.set(xlabel="epoch (stage 1, then 2)", ylabel="% of steps clipped",
                title=f"steps the norm-{clip:g} clip shortened")  # fmt: skip
    val_ax.legend(fontsize=7, ncol=2)
    return fig


def _register_curves():
    for dataset in ("synthetic", "cmu"):
        register_bound(f"predictor_curves_{dataset}", curves_figure, dataset, namespace=globals(),
                       title=f"Learning curves of the predictor ({dataset})",
                       reused=partial(current, "predictor", dataset))  # fmt: skip


_register_curves()


# --- Figure 4 and the read attention -----------------------------------------------------


@register("predictor_bodies", title="Predicted bodies: truth, the PHD-style baseline, ours",
          reused=partial(current, "predictor_shown"))
def predictor_bodies(ctx: FigureContext) -> Figure:
    from ..body.makehuman.build import load_body
    from ..body.smpl import smpl_forward
    from ..viz.render import render_mesh
    from .predict_shown import SHOWN, shown

    data = shown(ctx)
    model = load_body()
    faces = np.asarray(model.faces)
    fig = Figure(figsize=(13, 15), layout="constrained")
    fig.suptitle(
        "Sun et al.'s Figure 4 at toy scale: observed frames 1, 8, 15, then future "
        "frames 1, 5, 10, 20, 30",
        x=0.01,
        ha="left",
        fontsize=12,
        color=TITLE_COLOR,
    )
    subs = iter(fig.subfigures(sum(len(c) for c in SHOWN.values()), 1))
    for dataset in SHOWN:
        classes = data[dataset]["classes"]
        for window in data[dataset]["windows"]:
            sub = next(subs)
            panels = [("observed", window["obs_pose"], window["obs_betas"])]
            panels += [(name, r["pose"], r["betas"]) for name, r in window["rows"].items()]
            verts = [np.asarray(smpl_forward(model, p, b).vertices) for _, p, b in panels]
            allv = np.concatenate([v.reshape(-1, 3) for v in verts])
            bounds = np.stack([allv.min(0), allv.max(0)])
            axes = sub.subplots(len(panels), 5)
            for r, ((name, _, _), v) in enumerate(zip(panels, verts)):
                for c in range(5):
                    ax = axes[r, c]
                    ax.set_axis_off()
                    if c < len(v):
                        ax.imshow(
                            render_mesh(
                                v[c] - v[c].mean(0) + bounds.mean(0),
                                faces,
                                view="three_quarter",
                                window_size=(120, 160),
                                bounds=bounds,
                            )
                        )
                    if c == 0:
                        ax.set_title(name, fontsize=8, loc="left")
            sub.suptitle(f"{dataset}: {classes[window['label']]} (recognised as "
                         f"{classes[window['recognised']]})", fontsize=10)  # fmt: skip
    return fig


@register("predictor_attention", title="Where the full model reads: weights over memory items",
          reused=partial(current, "predictor_shown"))
def predictor_attention(ctx: FigureContext) -> Figure:
    from ..body.makehuman.build import load_body
    from ..body.skeleton import SMPL_PARENTS
    from .predict_shown import shown

    data = shown(ctx)
    att = data["attention"]
    classes = data[att["dataset"]]["classes"]
    weights = att["weights"]  # [T-1, n]: the recognised class's n items
    n = weights.shape[1]
    fig = Figure(figsize=(12, 5), layout="constrained")
    fig.suptitle(
        f"Read weights of the short-term memory (Eq. 4) over one "
        f"{classes[att['label']]} "
        "test window, and the three items read most",
        x=0.01,
        ha="left",
        fontsize=12,
        color=TITLE_COLOR,
    )
    ax, *item_axes = fig.subplots(1, 4, width_ratios=[3, 1, 1, 1])
    im = ax.imshow(
        weights.T,
        aspect="auto",
        cmap="magma",
        origin="lower",
        extent=(1.5, weights.shape[0] + 1.5, -0.5, n - 0.5),
    )
    ax.axvline(15.5, color="white", lw=1, ls="--")
    ax.set_xlabel("frame predicted (observed up to the dashed line, then rolled out)")
    ax.set_ylabel("memory item of the recognised class")
    fig.colorbar(im, ax=ax, label="read weight")
    from ..estimate.train import joint_basis, pose_joints

    basis = joint_basis(load_body())
    best, items = att["best"], att["items"]  # the three items read most, [3, Δt, 72]
    joints = np.asarray(pose_joints(basis, items, np.zeros((3, 8, 10), np.float32)))
    for a, j, b in zip(item_axes, joints, best):
        for t, frame in enumerate(j):
            colour = (0.2 + 0.6 * t / len(j),) * 3
            for c, p in enumerate(SMPL_PARENTS):
                if p >= 0:
                    a.plot(
                        [frame[c, 0] + 0.25 * t, frame[p, 0] + 0.25 * t],
                        [frame[c, 1], frame[p, 1]],
                        color=colour,
                        lw=1,
                    )
        a.set_aspect("equal")
        a.set_axis_off()
        a.set_title(f"item {b}: total weight {weights[:, b].sum():.1f}", fontsize=9)
    return fig
