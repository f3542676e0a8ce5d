"""Figures about motion data (taught in ``notebooks/02_motion_data.ipynb``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..body.skeleton import SMPL_JOINT_NAMES
from ..paths import DATA_DIR
from .registry import FigureContext, register

SYNTHETIC_TITLE = "Synthetic actions: one clip per class, five frames each"
CMU_TITLE = "CMU motion capture retargeted onto the kit's body: one clip per action"
ERROR_TITLE = "Retargeting error per joint over the 35 CMU clips"
CMU_DATA = DATA_DIR / "cmu"


def clip_vertices(model, clip, *, stride: int = 1) -> np.ndarray:
    """``[T', V, 3]`` posed vertices of a MotionClip (every ``stride``-th frame)."""
    from ..viz.viewer import clip_vertices as posed  # chunked: one compile for every clip length

    return posed(model, clip)[0][::stride]


def draw_filmstrips(fig: Figure, model, clips, *, frames: int = 5, view="side", window=(180, 260)):
    """One row per clip: a filmstrip of ``frames`` frames, its action as the row label."""
    from ..viz.render import render_filmstrip

    axes = fig.subplots(len(clips), 1)
    faces = np.asarray(model.faces)
    for ax, clip in zip(np.atleast_1d(axes), clips):
        verts = clip_vertices(model, clip)
        strip = render_filmstrip(verts, faces, frames=frames, keep_translation=False, view=view,
                                 window_size=window, floor=True)  # fmt: skip
        ax.imshow(strip)
        ax.set_xticks([])
        ax.set_yticks([])
        for side in ax.spines.values():
            side.set_visible(False)
        seconds = clip.num_frames / clip.fps
        ax.set_ylabel(f"{clip.action}\n{seconds:.1f} s", rotation=0, ha="right", va="center",
                      fontsize=10)  # fmt: skip
    return fig


def _figure(width: float, rows: int, title: str) -> Figure:
    fig = Figure(figsize=(width, 1.25 * rows + 0.5), layout="constrained")
    fig.suptitle(title, x=0.01, ha="left", fontsize=13, color="#222222")
    return fig


@register("synthetic_filmstrips", seed=0, title=SYNTHETIC_TITLE)
def synthetic_filmstrips(ctx: FigureContext) -> Figure:
    """Every synthetic action class for one training subject (side view)."""
    import jax

    from ..body.makehuman.build import load_body
    from ..motion import synthetic

    model = load_body()
    k_subject, k_clips = jax.random.split(ctx.key)
    subject = synthetic.sample_subject(k_subject, "S1")
    clips = [synthetic.generate_clip(jax.random.fold_in(k_clips, i), action, subject, model=model)
             for i, action in enumerate(synthetic.ACTIONS)]  # fmt: skip
    return draw_filmstrips(_figure(7.2, len(clips), SYNTHETIC_TITLE), model, clips)


def load_cmu(path=CMU_DATA):
    """The packaged retargeted CMU clips and their manifest."""
    from ..motion.clip import load_clips

    path = Path(path)
    return load_clips(path / "cmu_clips.npz"), json.loads((path / "MANIFEST.json").read_text())


@register("cmu_filmstrips", title=CMU_TITLE)
def cmu_filmstrips(ctx: FigureContext) -> Figure:
    """The first clip of each CMU action, first three seconds (side view)."""
    from ..body.makehuman.build import load_body

    model = load_body()
    clips, _ = load_cmu()
    first = {}
    for clip in clips:
        first.setdefault(clip.action, clip)
    picked = [c.slice(0, int(3 * c.fps)) for _, c in sorted(first.items())]
    return draw_filmstrips(_figure(7.2, len(picked), CMU_TITLE), model, picked)


def joint_errors(manifest) -> tuple[np.ndarray, np.ndarray]:
    """``[N, 24]`` per-clip mean and max joint error (mm) from the CMU manifest."""
    rows = manifest["clips"] if isinstance(manifest, dict) else manifest
    mean = np.array([[r["per_joint_mean_mm"][n] for n in SMPL_JOINT_NAMES] for r in rows])
    peak = np.array([[r["per_joint_max_mm"][n] for n in SMPL_JOINT_NAMES] for r in rows])
    return mean, peak


@register("retarget_error", title=ERROR_TITLE)
def retarget_error(ctx: FigureContext) -> Figure:
    """Per-joint mean (bars, over clips) and worst-clip max (ticks) retargeting error."""
    from ..viz import palettes

    _, manifest = load_cmu()
    mean, peak = joint_errors(manifest)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(SMPL_JOINT_NAMES))
    colors = palettes.joint_colors()
    ax.bar(x, mean.mean(0), color=colors, edgecolor="#333333", lw=0.5, label="mean over clips")
    ax.errorbar(x, mean.mean(0), yerr=[np.zeros(len(x)), mean.max(0) - mean.mean(0)], fmt="none",
                ecolor="#555555", capsize=3, lw=1, label="worst clip's mean")  # fmt: skip
    ax.plot(x, peak.max(0), "k_", ms=12, label="max over all frames")
    ax.set_xticks(x, SMPL_JOINT_NAMES, rotation=70, fontsize=9)
    ax.set_ylabel("joint position error (mm)")
    ax.set_yscale("log")
    ax.grid(axis="y", color="#e6e6e6", lw=0.8)
    ax.legend(frameon=False, fontsize=9, loc="upper left")
    overall = mean.mean()
    ax.set_title(f"{ERROR_TITLE} (overall mean {overall:.1f} mm)", loc="left", fontsize=12,
                 color="#222222")  # fmt: skip
    return fig
