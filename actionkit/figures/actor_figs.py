"""Figures of ACTOR (taught in ``notebooks/07_actor_vae`` and ``08_loss_weight_sweep``).

- the loss-weight sweep per dataset, drawn as the seed's Figure 2: one panel per metric,
  one bar per ``(λ_P, λ_V)``, the ``(1, 1)`` model outlined, the Real row as a band;
- Real vs Real* per dataset: the test motions as each estimator sees them, and ACTOR
  trained on each source, scored by the one evaluator;
- generated bodies: for every action, one sample at 40, 60, 80 and 100 frames as a
  filmstrip (plus a GIF of several samples per action beside the PNG);
- the left/right probe: which side the one-sided synthetic actions use, in the training
  crops and in the generated samples.

Each dataset's records are written once per process to ``results/actor_sweep_{dataset}
.json`` and ``results/actor_sources_{dataset}.json`` (the predictor's schema) and as
markdown to ``actor_tables_{dataset}.md`` (:mod:`~actionkit.figures.actor_tables`), with the
winners of each metric and the seed's claims checked. Everything comes from
:mod:`actionkit.actor.experiments` through the cache, or from the committed records when
their fingerprint is current.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from matplotlib.figure import Figure

from .actor_tables import (  # noqa: F401 (the notebooks read ARROWS, claims, ... here)
    ARROWS,
    SOURCE_LABELS,
    SOURCE_ROWS,
    cell_label,
    cells_of,
    claims,
    markdown,
    seeds_text,
    winners,
)
from .committed import copy_committed, current
from .registry import FigureContext, register, register_bound
from .style import TITLE_COLOR

PRESET = "default"
_RESULTS: dict = {}


def dataset_results(ctx: FigureContext, dataset: str) -> dict:
    """Every record of ``dataset`` (training what the cache lacks), written once per process
    to ``results/`` and as markdown in ``ctx.out_dir``."""
    key = (id(ctx.cache), dataset)
    if key in _RESULTS:
        return _RESULTS[key]
    from ..actor import committed
    from ..actor import experiments as X
    from ..predict import tables

    found = None if ctx.force else committed.committed_results(dataset, PRESET)
    if found is not None:
        print(f"ACTOR, {dataset}: the committed records in figures/results match this "
              f"checkout's code, config and data (fingerprint); drawn from them, nothing "
              f"trained (--force retrains)", flush=True)  # fmt: skip
        if ctx.out_dir is not None:
            copy_committed(ctx.out_dir / "results", committed.result_files(dataset),
                           committed.results_folder())  # fmt: skip
            _write_markdown(ctx, found, dataset)
        _RESULTS[key] = found
        return found
    out = X.run_dataset(dataset, PRESET, ctx.cache, progress=True)
    meta = {**out["meta"], "preset": PRESET,
            # what the numbers were computed from (config, data, code): a test keeps it main's
            "fingerprint": committed.fingerprint(dataset, PRESET),
            "ci": "mean over seeds ± Student t 95 % half-width, t(0.975, n-1) sd / sqrt(n); "
                  "a record's rep_ci95 is the same over its evaluation repetitions"}  # fmt: skip
    out = {**out, "meta": meta}
    if ctx.out_dir is not None:
        folder = ctx.out_dir / "results"
        folder.mkdir(parents=True, exist_ok=True)
        tables.write_results(folder / f"{X.SWEEP_TABLE}_{dataset}.json", out["sweep"], meta)
        tables.write_results(folder / f"{X.SOURCES_TABLE}_{dataset}.json", out["sources"], meta)
        from .. import curves
        from ..actor.fit import CURVES

        curves.write_curves(folder / f"actor_curves_{dataset}.json", out["curves"],
                            {k: v for k, v in meta.items() if k != "runs"},
                            {**CURVES, **X.VALIDATION_CURVES})  # fmt: skip
        _write_markdown(ctx, out, dataset)
    _RESULTS[key] = out
    return out


def _write_markdown(ctx: FigureContext, out: dict, dataset: str) -> None:
    from .._io import atomic_open

    with atomic_open(ctx.out_dir / f"actor_tables_{dataset}.md", "w", encoding="utf-8") as fh:
        fh.write(markdown(out, dataset))


# --- figures ---------------------------------------------------------------------------------


def curves_figure(ctx: FigureContext, dataset: str) -> Figure:
    """Every model's stopping criterion, generated accuracy, KL per sample and
    posterior-mean spread against the step (kept step marked; estimated sources dashed)."""
    import matplotlib as mpl

    out = dataset_results(ctx, dataset)
    runs = out["curves"]
    methods = list(dict.fromkeys(r["method"] for r in runs))
    colours = dict(zip(methods, mpl.colormaps["tab20"].colors))
    fig = Figure(figsize=(14, 4.2), layout="constrained")
    fig.suptitle(f"Training ACTOR on {dataset}: every model of every seed (kept step marked)",
                 x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)  # fmt: skip
    axes = fig.subplots(1, 4)
    panels = (("criterion", "validation FID (validation split), log", "the stopping criterion"),
              ("accuracy", "accuracy of samples (%)", "the evaluator on samples"),
              ("kl_per_sample", "KL per crop (nats), log", "what the latent carries"),
              ("mu_spread", "std of μ over crops", "posterior-mean spread"))  # fmt: skip
    for r in runs:
        c = r["curves"]
        style = dict(color=colours[r["method"]], lw=1,
                     ls="-" if r["method"].startswith("lp") else "--")  # fmt: skip
        label = r["method"] if r["seed"] == 0 else None
        for ax, (name, _, _) in zip(axes, panels):
            scale = 100.0 if name == "accuracy" else 1.0
            ax.plot(c["step"], scale * c[name], label=label, **style)
            i = r["best_epoch"] - 1
            ax.plot(c["step"][i], scale * c[name][i], "o", color=style["color"], ms=3)
    for ax, (name, ylabel, title) in zip(axes, panels):
        ax.set(xlabel="step", ylabel=ylabel, title=title)
        if name in ("criterion", "kl_per_sample"):
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    return fig


def _register_curves():
    for dataset in ("synthetic", "cmu"):
        register_bound(f"actor_curves_{dataset}", curves_figure, dataset, namespace=globals(),
                       title=f"Learning curves of ACTOR ({dataset})",
                       reused=partial(current, "actor", dataset))  # fmt: skip


_register_curves()


def _panel_style(ax, metric: str):
    from ..predict.tables import METRIC_LABELS

    word = {"↓": "lower is better", "↑": "higher is better", "→": "closer to Real"}[ARROWS[metric]]
    ax.set_title(f"{METRIC_LABELS[metric]} {ARROWS[metric]}\n{word}", fontsize=10,
                 color=TITLE_COLOR)  # fmt: skip
    ax.spines[["top", "right"]].set_visible(False)
    ax.tick_params(labelsize=8)


def _real_band(ax, row, scale: float, label: str = "Real"):
    m = row["mean"] * scale
    ci = row["ci95"] * scale if math.isfinite(row["ci95"]) else 0.0
    ax.axhspan(m - ci, m + ci, color="#999999", alpha=0.25, lw=0)
    ax.axhline(m, color="#555555", lw=1.2, ls="--", label=label)


def sweep_figure(ctx: FigureContext, dataset: str) -> Figure:
    """The seed's Figure 2 at toy scale: a panel per metric, a bar per ``(λ_P, λ_V)``."""
    out = dataset_results(ctx, dataset)
    meta = out["meta"]
    return draw_sweep(out["sweep"], dataset, meta["seeds"], meta.get("sweep_seeds"))


def draw_sweep(records, dataset: str, seeds: int, sweep_seeds: int | None = None) -> Figure:
    """:func:`sweep_figure` from the sweep's records (e.g. read from ``results/``)."""
    from ..actor import experiments as X
    from ..actor.evaluate import SCORES
    from ..viz.palettes import sequential

    rows = cells_of(records)
    methods = [X.cell_name(c) for c in X.CELLS]
    colors = sequential(len(X.SWEEP_VALUES), lightness=(0.45, 0.8))
    fig = Figure(figsize=(13.5, 3.6), layout="constrained")
    axes = fig.subplots(1, len(SCORES))
    x = np.arange(len(methods))
    for ax, metric in zip(axes, SCORES):
        scale = 100.0 if metric == "accuracy" else 1.0
        mean = np.array([rows[(m, metric)]["mean"] for m in methods]) * scale
        ci = np.array([rows[(m, metric)]["ci95"] for m in methods]) * scale
        c = [colors[X.SWEEP_VALUES.index(lv)] for _, lv in X.CELLS]
        bars = ax.bar(x, mean, color=c, yerr=np.nan_to_num(ci), capsize=2,
                      error_kw={"elinewidth": 1, "ecolor": "#333333"})  # fmt: skip
        one = methods.index("lp1_lv1")
        bars[one].set_edgecolor("#c0392b")
        bars[one].set_linewidth(2.2)
        _real_band(ax, rows[("real", metric)], scale)
        ax.set_xticks(x, [cell_label(m) for m in methods], rotation=60, fontsize=7)
        _panel_style(ax, metric)
    axes[0].set_xlabel("(λ_P, λ_V); bar colour: λ_V", fontsize=8)
    axes[0].legend(fontsize=7, loc="lower right", frameon=False)
    fig.suptitle(f"ACTOR's loss weights on {dataset}: mean ± 95 % CI over "
                 f"{seeds_text(seeds, sweep_seeds)}, (1, 1) outlined in red, Real as a band",
                 x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)  # fmt: skip
    return fig


def sources_figure(ctx: FigureContext, dataset: str) -> Figure:
    """Real, Real* and ACTOR trained on each source, one panel per metric."""
    return draw_sources(dataset_results(ctx, dataset)["sources"], dataset)


def draw_sources(records, dataset: str) -> Figure:
    """:func:`sources_figure` from the sources' records."""
    from ..actor.evaluate import SCORES
    from ..viz.palettes import categorical

    rows = cells_of(records)
    shown = [r for r in SOURCE_ROWS if (r, SCORES[0]) in rows]
    pal = categorical(3)
    color = {"real": "#888888", "real*regressor": "#b5b5b5", "real*refinement": "#d0d0d0",
             "actor": pal[0], "actor*regressor": pal[1], "actor*refinement": pal[2]}  # fmt: skip
    fig = Figure(figsize=(13.5, 3.8), layout="constrained")
    axes = fig.subplots(1, len(SCORES))
    x = np.arange(len(shown))
    for ax, metric in zip(axes, SCORES):
        scale = 100.0 if metric == "accuracy" else 1.0
        mean = np.array([rows[(r, metric)]["mean"] for r in shown]) * scale
        ci = np.nan_to_num(np.array([rows[(r, metric)]["ci95"] for r in shown]) * scale)
        ax.bar(x, mean, yerr=ci, capsize=2, color=[color[r] for r in shown],
               error_kw={"elinewidth": 1, "ecolor": "#333333"})  # fmt: skip
        ax.set_xticks(x, [SOURCE_LABELS[r] for r in shown], rotation=60, ha="right", fontsize=7)
        _panel_style(ax, metric)
    fig.suptitle(f"What pose estimation costs ACTOR on {dataset}: Real / Real* (test motions as "
                 f"each estimator sees them) and ACTOR trained on each source",
                 x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)  # fmt: skip
    return fig


def _register_tables():
    for dataset in ("synthetic", "cmu"):
        for name, fn, title in (
            ("sweep", sweep_figure, "ACTOR's loss-weight sweep (the seed's Figure 2)"),
            ("sources", sources_figure, "Real vs Real*: ACTOR on true and estimated poses"),
        ):
            register_bound(f"actor_{name}_{dataset}", fn, dataset, namespace=globals(),
                           title=f"{title} ({dataset})",
                           reused=partial(current, "actor", dataset))  # fmt: skip


_register_tables()


# --- generated bodies ------------------------------------------------------------------------


def generated(ctx: FigureContext, dataset: str, labels, lengths, key, seed: int = 0):
    """Rows ``[n, max(lengths), 25, 6]`` from the ``(1, 1)`` true-pose model of ``seed``."""
    from ..actor import sources, train

    classes, _ = sources.true_motions(dataset, ctx.cache)
    model = shown_model(ctx, dataset) if seed == 0 else _trained_model(ctx, dataset, seed)
    return classes, train.generate(model, np.asarray(labels, np.int32), lengths, key)


def _trained_model(ctx: FigureContext, dataset: str, seed: int):
    from ..actor import experiments as X

    return X.seed_models(dataset, seed, X.preset(PRESET), ctx.cache)[("true", (1.0, 1.0))]


def shown_model(ctx: FigureContext, dataset: str):
    """The ``(1, 1)`` true-pose model of seed 0: the committed ``actor_model_{dataset}.npz``
    when its fingerprint is current (not under ``--force``), else trained (what the cache
    lacks) and written beside the other results."""
    from ..actor import committed

    key = (id(ctx.cache), "model", dataset)
    if key in _RESULTS:
        return _RESULTS[key]
    model = None if ctx.force else committed.committed_model(dataset, PRESET)
    if model is not None:
        print(f"ACTOR, {dataset}: the committed actor_model_{dataset}.npz matches this "
              f"checkout (fingerprint); samples drawn from it, nothing trained", flush=True)
        if ctx.out_dir is not None:
            copy_committed(ctx.out_dir / "results", [committed.model_file(dataset).name],
                           committed.results_folder())  # fmt: skip
    else:
        model = _trained_model(ctx, dataset, 0)
        if ctx.out_dir is not None:
            committed.save_model(model, dataset, PRESET, ctx.out_dir / "results")
    _RESULTS[key] = model
    return model


def samples_figure(ctx: FigureContext, dataset: str) -> Figure:
    """For every action, one generated sample at 40, 60, 80 and 100 frames (five frames each,
    side view, moved back to its start so the strips line up), at each duration the action's
    training clips reach (CMU's walks are 85 frames at most: their 100-frame cell says so);
    a GIF of three samples per action at 100 frames, or the shortest action's longest
    training clip if less, goes beside the PNG."""
    import jax

    from ..actor import experiments as X
    from ..actor.rows import rows_to_pose
    from ..body.makehuman.build import load_body
    from ..body.smpl import smpl_forward
    from ..viz.render.motion import render_filmstrip

    model = load_body()
    faces = np.asarray(model.faces)
    k_strip, k_gif = jax.random.split(ctx.key)
    classes, longest = longest_clips(ctx, dataset)
    c = len(classes)
    durations = X.DURATIONS
    labels = np.repeat(np.arange(c), len(durations))
    lengths = np.tile(np.asarray(durations), c)
    _, x = generated(ctx, dataset, labels, lengths, k_strip)
    fig = Figure(figsize=(12.5, 1.15 * c + 0.8), layout="constrained")
    axes = fig.subplots(c, len(durations), squeeze=False)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
        for side in ax.spines.values():
            side.set_visible(False)
    for i, (y, n) in enumerate(zip(labels, lengths)):
        ax = axes[y, durations.index(int(n))]
        if durations.index(int(n)) == 0:
            ax.set_ylabel(classes[y], rotation=0, ha="right", va="center", fontsize=9)
        if y == 0:
            ax.set_title(f"{n} frames ({n / 30:.1f} s)", fontsize=10)
        if n > longest[y]:  # longer than anything the model saw of this action
            ax.text(0.5, 0.5, f"longest training clip:\n{longest[y]} frames", ha="center",
                    va="center", fontsize=8, color="#777777", transform=ax.transAxes)  # fmt: skip
            continue
        pose, transl = rows_to_pose(x[i, :n])
        verts = np.asarray(smpl_forward(model, pose, transl=transl).vertices)
        strip = render_filmstrip(verts, faces, frames=5, keep_translation=False, view="side",
                                 window_size=(150, 210), floor=True)  # fmt: skip
        ax.imshow(strip)
    fig.suptitle(f"ACTOR's samples on {dataset}, (λ_P, λ_V) = (1, 1), seed 0: one per action "
                 f"and duration", x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)  # fmt: skip
    if ctx.out_dir is not None:
        write_gif(ctx, dataset, classes, k_gif, frames=min(max(durations), min(longest)))
    return fig


def longest_clips(ctx: FigureContext, dataset: str):
    """``(classes, [C] ints)``: each action's longest true training clip, in frames."""
    from ..actor import sources

    classes, true = sources.true_motions(dataset, ctx.cache)
    lengths, labels = np.asarray(true["train"].lengths), np.asarray(true["train"].labels)
    return classes, [int(lengths[labels == i].max()) for i in range(len(classes))]


def write_gif(ctx: FigureContext, dataset: str, classes, key, per_class: int = 3,
              frames: int = 100):  # fmt: skip
    """``actor_samples_{dataset}.gif``: ``per_class`` samples of every action side by side
    (columns), the actions stacked (rows), all at ``frames`` frames, played at 30 fps."""
    from ..actor.rows import rows_to_pose
    from ..body.makehuman.build import load_body
    from ..body.smpl import smpl_forward
    from ..viz.render.motion import render_motion_gif

    model = load_body()
    faces = np.asarray(model.faces)
    c = len(classes)
    labels = np.repeat(np.arange(c), per_class)
    _, x = generated(ctx, dataset, labels, frames, key)
    bodies, tiled = [], []
    v = int(np.asarray(model.v_template).shape[0])
    for i, y in enumerate(labels):
        pose, transl = rows_to_pose(x[i])
        verts = np.asarray(smpl_forward(model, pose, transl=0 * transl).vertices)
        col, row = i % per_class, c - 1 - int(y)
        bodies.append(verts + np.array([1.2 * col, 2.1 * row, 0.0], np.float32))
        tiled.append(faces + v * i)
    render_motion_gif(np.concatenate(bodies, axis=1), np.concatenate(tiled), ctx.out_dir /
                      f"actor_samples_{dataset}.gif", fps=30, stride=3, view="front",
                      window_size=(90 * c + 40, 70 * per_class + 60))  # fmt: skip


for _dataset in ("synthetic", "cmu"):

    def _draw(ctx, dataset=_dataset):
        return samples_figure(ctx, dataset)

    _draw.__name__ = f"actor_samples_{_dataset}"
    _draw.__doc__ = samples_figure.__doc__
    globals()[_draw.__name__] = register(
        _draw.__name__, title=f"ACTOR's samples at 40-100 frames ({_dataset})",
        reused=partial(current, "actor_model", _dataset),
    )(_draw)


# --- the left/right probe --------------------------------------------------------------------


@register("actor_sides", title="Which side the one-sided synthetic actions use",
          reused=partial(current, "actor_sides"))
def actor_sides(ctx: FigureContext) -> Figure:
    """The share of left-sided motions among training crops and generated samples of each
    one-sided synthetic action (:func:`actionkit.actor.probes.side_shares`)."""
    from .._io import write_json
    from ..actor import committed, probes

    shares = None if ctx.force else committed.committed_sides(PRESET)
    if shares is not None:
        print("ACTOR: the committed actor_sides_synthetic.json matches this checkout "
              "(fingerprint); drawn from it, nothing trained", flush=True)
    else:
        shares = probes.cached_side_shares("synthetic", PRESET, ctx.cache)
    if ctx.out_dir is not None:
        (ctx.out_dir / "results").mkdir(parents=True, exist_ok=True)
        doc = {"schema": committed.SIDES_SCHEMA, "preset": PRESET,
               "fingerprint": committed.fingerprint("synthetic", PRESET), **shares}  # fmt: skip
        write_json(ctx.out_dir / "results" / "actor_sides_synthetic.json", doc)
    actions = list(shares["actions"])
    fig = Figure(figsize=(7.5, 3.4), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(actions))
    train = np.array(shares["train"]) * 100
    gen = np.array(shares["generated"]) * 100  # [seeds, actions]
    ax.bar(x - 0.2, train, 0.38, color="#999999", label="training crops")
    ax.bar(x + 0.2, gen.mean(0), 0.38, color="#3b7dd8", label="generated (mean of seeds)")
    for s in range(gen.shape[0]):
        ax.plot(x + 0.2, gen[s], "o", ms=3, color="#1b3d6d")
    ax.set_xticks(x, actions)
    ax.set_ylabel("left-sided (%)")
    ax.set_ylim(0, 100)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(frameon=False, fontsize=8)
    ax.set_title(f"Left vs right: {shares['per_class']} crops / samples per action, the side "
                 f"whose wrist (ankle for kick) travels further",
                 fontsize=9, color=TITLE_COLOR)  # fmt: skip
    return fig
