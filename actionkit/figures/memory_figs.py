"""Figures of the action memory bank (taught in ``notebooks/03_memory_bank.ipynb``).

- what is in a bank: for four classes of each dataset, of each kind of item the
  largest cluster's exemplar and the item that moves most, as rows of rendered bodies
  (Sun et al.'s Figure 5);
- how many items each class keeps, and how many candidates each stands for;
- all candidate items in two dimensions, coloured by class, the exemplars marked;
- Affinity Propagation converging: exemplar count and net similarity per iteration.

The banks come from :func:`actionkit.memory.sources.cached_bank` through the
figure's cache, so they are built once for every figure and notebook.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .registry import FigureContext, register
from .style import TITLE_COLOR

SHOWN = {  # four clearly different classes of each dataset
    "synthetic": ("walk", "jump", "wave", "kick"),
    "cmu": ("walk", "run", "jump", "dance"),
}
ITEMS_TITLE = (
    "Memory items of four classes ({}): of each kind, the largest cluster and the most moving item"
)
SIZES_TITLE = "Items per class, and how many candidate items each stands for"
EMBED_TITLE = "Every candidate short-term item in 2-D (PCA), coloured by class; bank items ringed"
CONVERGE_TITLE = "Affinity Propagation converging on one class's short-term items"


def item_vertices(model, items) -> np.ndarray:
    """``[N, Δt, V, 3]``: items (canonical poses) on the mean body, at the origin."""
    from types import SimpleNamespace

    from ..viz.viewer import clip_vertices

    items = np.asarray(items, np.float32)
    n, dt = items.shape[:2]
    # every item's frames as one clip: the viewer's chunked pass compiles once
    frames = SimpleNamespace(pose=items.reshape(n * dt, -1), num_frames=n * dt,
                             betas=np.zeros(model.num_betas, np.float32),
                             transl=np.zeros((n * dt, 3), np.float32))  # fmt: skip
    verts, _ = clip_vertices(model, frames)
    return verts.reshape(n, dt, -1, 3)


def motion_of(items) -> np.ndarray:
    """``[N]`` how much each item moves: its mean absolute pose change per frame (radians)."""
    items = np.asarray(items, np.float64)
    return np.abs(np.diff(items, axis=1)).sum(-1).mean(-1)


def picked_items(memory) -> list[tuple[int, str]]:
    """Two items worth showing of a class: its largest cluster's exemplar, and the bank
    item that moves most (one-shot actions' largest clusters are often their still
    phases, standing before and after the action). ``[(index, why), ...]``."""
    if len(memory) == 0:
        return []
    largest = int(np.argmax(memory.counts))
    moving = int(np.argmax(motion_of(memory.items)))
    picks = [(largest, "largest cluster")]
    if moving != largest:
        picks.append((moving, "moves most"))
    return picks


def draw_memory_items(fig: Figure, bank, model, classes, *, frames: int = 4,
                      window=(110, 170), view="three_quarter") -> Figure:  # fmt: skip
    """One row per class: of each kind, the largest cluster's exemplar and the item that
    moves most, each a filmstrip of ``frames`` of its Δt frames (one scale per strip)."""
    from ..viz.render import render_filmstrip

    faces = np.asarray(model.faces)
    grid = fig.add_gridspec(len(classes), 4)
    for r, cls in enumerate(classes):
        for k, kind in enumerate(("short", "long")):
            mem = bank.memory(cls, kind)
            picks = picked_items(mem)
            verts = item_vertices(model, mem.items[[i for i, _ in picks]]) if picks else []
            for slot in range(2):
                ax = fig.add_subplot(grid[r, 2 * k + slot])
                ax.set_xticks([])
                ax.set_yticks([])
                for side in ax.spines.values():
                    side.set_visible(False)
                if k == 0 and slot == 0:
                    ax.set_ylabel(f"{cls}\n{len(bank.memory(cls, 'short'))} short, "
                                  f"{len(bank.memory(cls, 'long'))} long", rotation=0,
                                  ha="right", va="center", fontsize=9)  # fmt: skip
                if slot >= len(picks):
                    continue
                index, why = picks[slot]
                strip = render_filmstrip(verts[slot], faces, frames=frames, view=view,
                                         keep_translation=False, window_size=window,
                                         floor=True)  # fmt: skip
                ax.imshow(strip)
                ax.set_title(f"{kind}-term, {why} ({mem.counts[index]}/{mem.candidates})",
                             fontsize=8, color=TITLE_COLOR)  # fmt: skip
    return fig


def _bank(ctx: FigureContext, dataset: str, agnostic: bool = False):
    from ..memory.sources import cached_bank

    return cached_bank(dataset, agnostic=agnostic, cache=ctx.cache)


def _items_figure(ctx: FigureContext, dataset: str) -> Figure:
    from ..body.makehuman.build import load_body

    classes = SHOWN[dataset]
    bank = _bank(ctx, dataset)
    spec = bank.config.items
    fig = Figure(figsize=(12.5, 1.55 * len(classes) + 0.8), layout="constrained")
    fig.suptitle(ITEMS_TITLE.format(dataset) + f"\n4 of each item's {spec.dt} frames: short-term "
                 f"items span {spec.span('short')} frames, long-term {spec.span('long')} "
                 "(in brackets: the cluster's size / the class's candidates)", x=0.01,
                 ha="left", fontsize=11, color=TITLE_COLOR)  # fmt: skip
    return draw_memory_items(fig, bank, load_body(), classes)


@register("memory_items_synthetic", title=ITEMS_TITLE.format("synthetic"))
def memory_items_synthetic(ctx: FigureContext) -> Figure:
    """Sun et al.'s Figure 5 on the synthetic actions."""
    return _items_figure(ctx, "synthetic")


@register("memory_items_cmu", title=ITEMS_TITLE.format("CMU"))
def memory_items_cmu(ctx: FigureContext) -> Figure:
    """Sun et al.'s Figure 5 on the retargeted CMU clips."""
    return _items_figure(ctx, "cmu")


def plot_bank_sizes(ax, bank, *, colors=None):
    """Each class's items as dots at their cluster size (short: circles, long: triangles);
    the tick labels give the item counts (short / long). Returns ``ax``."""
    from matplotlib.ticker import LogLocator, ScalarFormatter

    from ..viz.palettes import action_colors

    colors = colors or action_colors(bank.classes)
    labels = []
    for x, cls in enumerate(bank.classes):
        for kind, marker, dx in (("short", "o", -0.15), ("long", "^", 0.15)):
            mem = bank.memory(cls, kind)
            jitter = np.linspace(-0.08, 0.08, max(len(mem), 1))[: len(mem)]
            ax.scatter(x + dx + jitter, mem.counts, s=12, marker=marker, color=colors[cls],
                       edgecolor="none", alpha=0.8)  # fmt: skip
        labels.append(f"{cls}\n{len(bank.memory(cls, 'short'))} / {len(bank.memory(cls, 'long'))}")
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter("")
    ax.set_xticks(range(len(bank.classes)), labels, fontsize=8)
    ax.set_ylabel("candidate items in the item's cluster")
    ax.scatter([], [], marker="o", color="0.4", label="short-term")
    ax.scatter([], [], marker="^", color="0.4", label="long-term")
    ax.legend(frameon=False, fontsize=8, loc="upper right")
    ax.set_title(f"{bank.name}: a dot per item; counts (short / long) under each class",
                 fontsize=10)  # fmt: skip
    return ax


@register("memory_bank_sizes", title=SIZES_TITLE)
def memory_bank_sizes(ctx: FigureContext) -> Figure:
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    fig.suptitle(SIZES_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    axes = fig.subplots(1, 2, width_ratios=[12, 8])
    for ax, dataset in zip(axes, ("synthetic", "cmu")):
        plot_bank_sizes(ax, _bank(ctx, dataset))
    return fig


def candidate_items(dataset: str, kind: str = "short", config=None):
    """``(items [N, Δt, 72], classes [N] str)``: every candidate item of the training split."""
    from ..memory.bank import BankConfig
    from ..memory.dynamics import cut_items
    from ..memory.sources import training_clips

    config = config or BankConfig()
    items, labels = [], []
    for clip in training_clips(dataset):
        cut, _ = cut_items(clip.pose, config.items, kind)
        items.append(cut)
        labels += [clip.action] * len(cut)
    return np.concatenate(items), np.array(labels)


def plot_embedding(ax, items, labels, exemplars, *, key, max_points: int = 3000, colors=None):
    """Items in the plane of their two principal components; exemplars ringed."""
    import jax

    from ..viz.palettes import action_colors

    classes = sorted(set(labels))
    colors = colors or action_colors(classes)
    flat = items.reshape(len(items), -1).astype(np.float64)
    mean = flat.mean(0)
    _, _, vt = np.linalg.svd(flat - mean, full_matrices=False)
    basis = vt[:2].T
    shown = np.arange(len(flat))
    if len(flat) > max_points:
        shown = np.sort(np.asarray(jax.random.choice(key, len(flat), (max_points,),
                                                     replace=False)))  # fmt: skip
    xy = (flat[shown] - mean) @ basis
    for cls in classes:
        m = labels[shown] == cls
        ax.scatter(*xy[m].T, s=4, color=colors[cls], alpha=0.5, edgecolor="none", label=cls)
    ex = (exemplars.reshape(len(exemplars), -1) - mean) @ basis
    ax.scatter(*ex.T, s=26, facecolor="none", edgecolor="black", linewidth=0.7,
               label="bank items")  # fmt: skip
    ax.set_xlabel("first principal component")
    ax.set_ylabel("second principal component")
    ax.legend(frameon=False, fontsize=7, ncol=2, markerscale=2)
    return ax


@register("memory_embedding", title=EMBED_TITLE)
def memory_embedding(ctx: FigureContext) -> Figure:
    import jax

    fig = Figure(figsize=(12, 5.2), layout="constrained")
    fig.suptitle(EMBED_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    for i, (ax, dataset) in enumerate(zip(fig.subplots(1, 2), ("synthetic", "cmu"))):
        bank = _bank(ctx, dataset)
        items, labels = candidate_items(dataset, "short", bank.config)
        exemplars = np.concatenate([bank.memory(c, "short").items for c in bank.classes])
        plot_embedding(ax, items, labels, exemplars, key=jax.random.fold_in(ctx.key, i))
        ax.set_title(f"{dataset}: {len(items)} items, {len(exemplars)} in the bank", fontsize=10)
    return fig


def ap_run(dataset: str, cls: str, kind: str = "short", config=None, *, seed: int = 0):
    """Affinity Propagation on one class's candidate items, with its history (for plots)."""
    import jax

    from ..memory.affinity import APConfig, affinity_propagation, l1_similarity
    from ..memory.bank import BankConfig

    config = config or BankConfig()
    items, labels = candidate_items(dataset, kind, config)
    items = items[labels == cls][: config.max_items]
    sim = l1_similarity(items.reshape(len(items), -1), dtype=config.dtype)
    ap = APConfig(damping=config.damping, max_iter=config.max_iter,
                  convergence_iter=config.convergence_iter, dtype=config.dtype)  # fmt: skip
    return affinity_propagation(sim, ap, key=jax.random.key(seed)), len(items)


def plot_convergence(axes, result, *, label: str = ""):
    """Exemplar count and net similarity against iteration on two axes."""
    count, net = result.history["exemplars"], result.history["net_similarity"]
    it = np.arange(1, len(count) + 1)
    axes[0].plot(it, count, color="#3b6ea5", label=label)
    axes[0].set_ylabel("exemplars")
    axes[1].plot(it, net, color="#a5503b", label=label)
    axes[1].set_ylabel("net similarity")
    for ax in axes:
        ax.set_xlabel("iteration")
    return axes


@register("memory_ap_convergence", title=CONVERGE_TITLE)
def memory_ap_convergence(ctx: FigureContext) -> Figure:
    fig = Figure(figsize=(11, 3.8), layout="constrained")
    fig.suptitle(CONVERGE_TITLE, x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    axes = fig.subplots(1, 2)
    result, n = ap_run("synthetic", "walk", seed=ctx.seed)
    plot_convergence(axes, result)
    state = "converged" if result.converged else "did not converge"
    axes[0].set_title(f"synthetic walk, {n} items: {state} after {result.n_iter} iterations",
                      fontsize=10)  # fmt: skip
    axes[1].set_title(f"{len(result.exemplars)} exemplars at the end (before the 1 % rule)",
                      fontsize=10)  # fmt: skip
    return fig
