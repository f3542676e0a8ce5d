"""Figures of the 2D-to-3D stage (taught in ``notebooks/04_from_2d_to_3d.ipynb``).

- estimated against true bodies over one test clip of each dataset: the frozen
  regressor, the refinement and the truth, frame for frame;
- the error of every LSP joint, both estimators, both datasets' test splits;
- the pose prior's components drawn as bodies (their means), with their weights;
- the regressors compared on every test set (synthetic-only, mixed, refined), and on CMU
  per class; it also writes ``figures/results/estimation_{dataset}.json``.

Everything comes from :func:`actionkit.estimate.results.test_results` and
:func:`actionkit.estimate.prior.cached_prior` through the figures' cache, unless the
committed numbers in ``figures/results/`` (``estimate_shown.json``, ``estimation_*.json``)
carry the checkout's fingerprint (:mod:`actionkit.figures.committed`): then the bodies, the
joint errors and the comparison are drawn from them and nothing is trained. "The regressor"
is the one trained on synthetic and CMU training clips (:mod:`actionkit.estimate.mixed`),
whose estimates the later chapters read; the numbers beside the first release's
synthetic-only regressor are in ``figures/results/estimation_{dataset}.json``
(:func:`actionkit.estimate.report.estimation_report`).
"""

from __future__ import annotations

from functools import partial

import numpy as np
from matplotlib.figure import Figure

from .committed import current
from .registry import FigureContext, register
from .style import TITLE_COLOR

BODIES_TITLE = "Estimated and true bodies over a test clip: regressor, refinement, truth"
JOINTS_TITLE = "PA-MPJPE per joint on the test splits: the regressor and the refinement"
PRIOR_TITLE = "The pose prior: the mean pose of each of its 8 components, and its weight"
SHOWN_CLIP = {"synthetic": "kick", "cmu": "jump"}  # an action that moves the whole body
METHOD_COLORS = {"regressor": "#a5503b", "refinement": "#3b6ea5", "mean_pose": "0.6"}


def _posed(model, pose, betas) -> np.ndarray:
    """``[T, V, 3]`` vertices of poses ``[T, 72]`` with one shape ``betas [B]``, at the
    origin."""
    from types import SimpleNamespace

    from ..viz.viewer import clip_vertices

    t = len(pose)
    frames = SimpleNamespace(pose=np.asarray(pose, np.float32), num_frames=t,
                             betas=np.asarray(betas, np.float32),
                             transl=np.zeros((t, 3), np.float32))  # fmt: skip
    return clip_vertices(model, frames)[0]


def shown_clip(results: dict, dataset: str) -> int:
    """The index in ``results["clips"]`` of the clip the bodies figure shows."""
    names = results["clips"]
    action = SHOWN_CLIP[dataset]
    return next((i for i, n in enumerate(names) if f"/{action}/" in n), 0)


def draw_bodies(fig: Figure, model, shown: dict, *, window=(150, 210)) -> Figure:
    """Three rows (regressor, refinement, truth) of the picked frames of one clip
    (``shown``: one dataset of :func:`actionkit.figures.committed.shown_from_results`)."""
    from ..viz.render import render_filmstrip

    faces = np.asarray(model.faces)
    verts = {name: _posed(model, r["pose"], r["betas"]) for name, r in shown["rows"].items()}
    lows = np.min([v.min((0, 1)) for v in verts.values()], 0)
    highs = np.max([v.max((0, 1)) for v in verts.values()], 0)
    bounds = np.stack([lows, highs])  # [2, 3]: the lower and upper corner
    axes = fig.subplots(3, 1)
    for ax, (name, v) in zip(axes, verts.items()):
        strip = render_filmstrip(v, faces, frames=len(v), view="three_quarter",
                                 keep_translation=False, window_size=window, bounds=bounds,
                                 floor=True)  # fmt: skip
        ax.imshow(strip)
        ax.set_xticks([])
        ax.set_yticks([])
        for side in ax.spines.values():
            side.set_visible(False)
        err = shown["clip_error"].get(name)
        label = name if err is None else f"{name}\n{err:.1f} mm"
        ax.set_ylabel(label, rotation=0, ha="right", va="center", fontsize=9)
    axes[0].set_title(f"{shown['clip']}, frames {', '.join(str(p) for p in shown['picks'])} "
                      "(PA-MPJPE over the clip)", fontsize=9)  # fmt: skip
    return fig


def plot_keypoints(ax, clip, t: int):
    """Frame ``t`` of a clip as its camera sees it: the keypoints and bones, hidden joints
    as crosses (where the camera would have put them: the data keeps them, the
    estimators must not use them). Returns ``ax``."""
    from .motion_figs import plot_skeleton_2d

    vis = np.asarray(clip.visibility[t], bool)
    plot_skeleton_2d(clip.keypoints2d[t], visible=vis, ax=ax)
    ax.set(xlim=(-1, 1), ylim=(-1, 1), xlabel="image x", ylabel="image y")
    ax.set_title(f"{clip.name}, frame {t}: {int((~vis).sum())} of {vis.size} hidden",
                 fontsize=9)  # fmt: skip
    ax.legend(frameon=False, fontsize=8, loc="lower right")
    return ax


_SHOWN: dict = {}


def shown(ctx: FigureContext) -> dict:
    """What the bodies and joint-error figures draw of both datasets: the committed
    ``results/estimate_shown.json`` when current (not under ``--force``), else computed
    from the test results (training what the cache lacks); written beside the PNGs."""
    from . import committed

    key = id(ctx.cache)
    if key in _SHOWN:
        return _SHOWN[key]
    found = None if ctx.force else committed.committed_shown()
    if found is not None:
        print("estimation: the committed estimate_shown.json matches this checkout's code, "
              "config and data (fingerprint); drawn from it, nothing trained", flush=True)
    else:
        from ..estimate.results import test_results

        found = {d: committed.shown_from_results(test_results(d, cache=ctx.cache), d)
                 for d in ("synthetic", "cmu")}  # fmt: skip
    if ctx.out_dir is not None:
        (ctx.out_dir / "results").mkdir(parents=True, exist_ok=True)
        committed.write_shown(ctx.out_dir / "results" / committed.SHOWN_FILE, found,
                              committed.estimation_fingerprint())  # fmt: skip
    _SHOWN[key] = found
    return found


@register("estimate_bodies", title=BODIES_TITLE, reused=partial(current, "estimate_shown"))
def estimate_bodies(ctx: FigureContext) -> Figure:
    from ..body.makehuman.build import load_body

    model = load_body()
    found = shown(ctx)
    fig = Figure(figsize=(12, 9.5), layout="constrained")
    fig.suptitle(BODIES_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    for sub, dataset in zip(fig.subfigures(2, 1), ("synthetic", "cmu")):
        draw_bodies(sub, model, found[dataset])
    return fig


def plot_joint_errors(ax, shown: dict, *, title: str = ""):
    """Mean error of each LSP joint (mm) after Procrustes, for both estimators (``shown``:
    one dataset of :func:`actionkit.figures.committed.shown_from_results`)."""
    from ..metrics import LSP_NAMES

    x = np.arange(len(LSP_NAMES))
    for k, method in enumerate(("regressor", "refinement")):
        ax.bar(x + (k - 0.5) * 0.4, shown["joints"][method], 0.4, color=METHOD_COLORS[method],
               label=f"{method}: PA-MPJPE {shown['mean_error'][method]:.1f} mm")  # fmt: skip
    base = shown["mean_error"]["mean_pose"]
    ax.axhline(base, color=METHOD_COLORS["mean_pose"], lw=1, ls="--",
               label=f"mean pose every frame: {base:.1f} mm")  # fmt: skip
    ax.set_xticks(x, [n.replace("_", " ") for n in LSP_NAMES], rotation=45, ha="right",
                  fontsize=8)  # fmt: skip
    ax.set_ylabel("mean error after alignment (mm)")
    ax.set_title(title, fontsize=10)
    ax.legend(frameon=False, fontsize=8)
    return ax


@register("estimate_joint_errors", title=JOINTS_TITLE, reused=partial(current, "estimate_shown"))
def estimate_joint_errors(ctx: FigureContext) -> Figure:
    found = shown(ctx)
    fig = Figure(figsize=(12, 4.4), layout="constrained")
    fig.suptitle(JOINTS_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    for ax, dataset in zip(fig.subplots(1, 2, sharey=True), ("synthetic", "cmu")):
        s = found[dataset]
        plot_joint_errors(ax, s, title=f"{dataset}: {s['clips']} test clips, "
                                       f"{s['frames']} frames scored")  # fmt: skip
    return fig


def draw_prior_components(fig: Figure, model, prior, *, window=(150, 230)) -> Figure:
    """One body per component: its mean pose (root upright), titled with its weight."""
    from ..body.smpl import smpl_forward
    from ..viz.render import render_mesh

    order = np.argsort(-np.asarray(prior.weights))
    poses = np.zeros((prior.components, 72), np.float32)
    poses[:, 3:] = np.asarray(prior.means)[order]
    verts = np.asarray(smpl_forward(model, poses).vertices)
    bounds = np.stack([verts.min((0, 1)), verts.max((0, 1))])  # [2, 3]
    axes = fig.subplots(1, prior.components)
    for ax, v, c in zip(axes, verts, order):
        ax.imshow(render_mesh(v, np.asarray(model.faces), view="three_quarter",
                              window_size=window, bounds=bounds, floor=True))  # fmt: skip
        ax.set_axis_off()
        ax.set_title(f"weight {float(prior.weights[c]):.2f}", fontsize=9)
    return fig


@register("estimate_prior_components", title=PRIOR_TITLE)
def estimate_prior_components(ctx: FigureContext) -> Figure:
    from ..body.makehuman.build import load_body
    from ..estimate.prior import cached_prior

    model = load_body()
    fig = Figure(figsize=(12, 5.6), layout="constrained")
    fig.suptitle(PRIOR_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    for sub, dataset in zip(fig.subfigures(2, 1), ("synthetic", "cmu")):
        prior = cached_prior(dataset, cache=ctx.cache)
        draw_prior_components(sub, model, prior)
        sub.suptitle(f"{dataset} training poses", fontsize=10)
    return fig


# --- the regressors compared: what seeing real motion buys --------------------------------

COMPARE_TITLE = "The regressors on each test set: synthetic-only, mixed (synthetic + CMU), refined"
COMPARE_METHODS = {"mean_pose": "mean pose", "regressor_synthetic": "synthetic-only",
                   "regressor_mixed": "mixed", "refinement": "mixed + refinement"}  # fmt: skip
COMPARE_COLORS = {"mean_pose": "0.6", "regressor_synthetic": "#d9a03b",
                  "regressor_mixed": "#a5503b", "refinement": "#3b6ea5"}  # fmt: skip
_ESTIMATION: dict = {}


def estimation_records(ctx: FigureContext) -> dict:
    """``{dataset: (records, per_class)}`` of :mod:`actionkit.estimate.report` (once per
    process and cache): the committed ``estimation_*.json`` when current (not under
    ``--force``), else computed; written to ``ctx.out_dir / "results"`` with the
    fingerprint."""
    from . import committed

    key = id(ctx.cache)
    if key in _ESTIMATION:
        return _ESTIMATION[key]
    from ..estimate import report
    from ..predict import tables

    folder = None if ctx.out_dir is None else ctx.out_dir / "results"
    found = None if ctx.force else committed.committed_estimation()
    if found is not None:
        print("estimation: the committed estimation_*.json match this checkout (fingerprint); "
              "drawn from them, nothing trained", flush=True)  # fmt: skip
        if folder is not None:
            committed.copy_committed(folder, [f"estimation_{d}.json" for d in found])
    elif folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        paths = report.estimation_report(cache=ctx.cache, folder=folder, progress=True)
        found = {}
        for dataset, path in paths.items():
            meta, records = tables.load_results(path)
            # stamped after writing: the report is computed by the code it hashes
            meta = {**meta, "fingerprint": committed.estimation_fingerprint()}
            tables.write_results(path, records, meta)
            found[dataset] = (records, meta["pa_mpjpe_per_class"])
    else:
        found = {d: report.dataset_records(d, report.dataset_errors(d, cache=ctx.cache))
                 for d in ("synthetic", "cmu")}  # fmt: skip
    _ESTIMATION[key] = found
    return found


def draw_regressor_comparison(fig: Figure, found: dict) -> Figure:
    """PA-MPJPE and MPJPE of every method on each test set (bars), and CMU per class."""
    groups = [("synthetic", "test", "synthetic test"), ("cmu", "test", "CMU test"),
              ("cmu", "test_first_release", "CMU first-release test")]  # fmt: skip
    axes = fig.subplots(1, 3, width_ratios=(1, 1, 1.6))
    width = 0.8 / len(COMPARE_METHODS)
    for ax, metric in zip(axes[:2], ("pa_mpjpe", "mpjpe")):
        for k, method in enumerate(COMPARE_METHODS):
            values = []
            for dataset, split, _ in groups:
                recs = found[dataset][0]
                values.append(next(r["value"] for r in recs if r["method"] == method
                                   and r["metric"] == metric and r["split"] == split))  # fmt: skip
            bars = ax.bar(np.arange(len(groups)) + (k - 1.5) * width, values, width,
                          color=COMPARE_COLORS[method], label=COMPARE_METHODS[method])  # fmt: skip
            ax.bar_label(bars, fmt="%.0f", fontsize=7)
        ax.set_xticks(np.arange(len(groups)), [g[2] for g in groups], fontsize=8)
        ax.set_ylabel(f"{'PA-MPJPE' if metric == 'pa_mpjpe' else 'MPJPE'} (mm)")
    axes[0].axhline(80, color="0.3", lw=0.8, ls=":")
    axes[0].text(2.45, 81, "CMU target 80 mm", ha="right", va="bottom", fontsize=7, color="0.3")
    axes[0].set_title("after Procrustes", fontsize=10)
    axes[1].set_title("pelvis aligned only", fontsize=10)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper right", ncols=4,
               frameon=False, fontsize=8)  # fmt: skip
    per_class = found["cmu"][1]
    classes = sorted(per_class["regressor_mixed"])
    x = np.arange(len(classes))
    for k, method in enumerate(COMPARE_METHODS):
        v = [np.nan if per_class[method][c] is None else per_class[method][c] for c in classes]
        axes[2].bar(x + (k - 1.5) * width, v, width, color=COMPARE_COLORS[method])
    axes[2].set_xticks(x, classes, rotation=30, ha="right", fontsize=8)
    axes[2].set(ylabel="PA-MPJPE (mm)", title="CMU test, per class")
    return fig


@register("estimate_regressors", title=COMPARE_TITLE, reused=partial(current, "estimation"))
def estimate_regressors(ctx: FigureContext) -> Figure:
    fig = Figure(figsize=(14, 4.2), layout="constrained")
    fig.suptitle(COMPARE_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    return draw_regressor_comparison(fig, estimation_records(ctx))
