"""Figures about motion data, and the small measurements they show (taught in
``notebooks/02_motion_data.ipynb``).

- registered figures: synthetic and CMU filmstrips, the per-joint retargeting error;
- skeletons in 2D (:func:`plot_skeleton_2d`): BVH side views, camera keypoints;
- a jump's flight read at two frame rates (:func:`free_fall`, :func:`plot_free_fall`):
  how a wrong frame rate in a file header shows itself;
- the lateral path of a waving wrist in the body frame (:func:`wrist_lateral`,
  :func:`plot_wrist_lateral`): handedness mirrors one-handed actions;
- a twist about a bone that moves no joint (:func:`twist_bone`): what retargeting's
  pose prior decides.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS
from ..paths import DATA_DIR
from .registry import FigureContext, register

SYNTHETIC_TITLE = "Synthetic actions: one clip per class, five frames each"
CMU_TITLE = "CMU motion capture retargeted onto the kit's body: one clip per action"
ERROR_TITLE = "Retargeting error of the CMU clips, per joint and per clip"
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
    """The first clip of each CMU action: its first three seconds, or all of a shorter clip
    (side view)."""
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
    from ..motion.splits import FIRST_RELEASE
    from ..viz import palettes

    _, manifest = load_cmu()
    mean, peak = joint_errors(manifest)
    fig = Figure(figsize=(11, 7.6), layout="constrained")
    ax, ax_clip = fig.subplots(2, 1, height_ratios=[4.2, 3.0])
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
    ax.set_title(f"Retargeting error per joint over the {len(mean)} CMU clips "
                 f"(overall mean {overall:.1f} mm)", loc="left", fontsize=12,
                 color="#222222")  # fmt: skip
    # per clip: its mean over joints and frames, the first release's clips apart from the added
    rows = manifest["clips"]
    first = np.array([r["name"] in FIRST_RELEASE for r in rows])
    order = np.lexsort(([r["name"] for r in rows], ~first))
    per_clip = np.array([r["mean_mm"] for r in rows])[order]
    shade = np.where(first[order], "#8c8c8c", "#3b7dd8")
    ax_clip.bar(np.arange(len(rows)), per_clip, color=shade, edgecolor="#333333", lw=0.4)
    ax_clip.set_xticks(
        np.arange(len(rows)),
        [rows[i]["name"].removeprefix("cmu/") for i in order],
        rotation=90,
        fontsize=6,
    )
    ax_clip.set_ylabel("mean joint error (mm)")
    ax_clip.grid(axis="y", color="#e6e6e6", lw=0.8)
    ax_clip.set_title(f"per clip: the first release's {first.sum()} (grey, max "
                      f"{per_clip[: first.sum()].max():.1f} mm) and the {(~first).sum()} added "
                      f"(blue, max {per_clip[first.sum():].max() if (~first).any() else 0:.1f} mm)",
                      loc="left", fontsize=10, color="#222222")  # fmt: skip
    return fig


# --- skeletons in 2D ------------------------------------------------------------------------


def _axes(ax, figsize=(4, 4)):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=figsize)
    return ax


def plot_skeleton_2d(points, parents=SMPL_PARENTS, *, visible=None, ax=None, color="0.3",
                     joint_color="C3", xlabel=None, ylabel=None, title=None):  # fmt: skip
    """Bones (parent to child) and joints of one skeleton in a plane.

    Args:
      points: ``[J, 2]`` joint positions in the plane (e.g. a side view's (z, y), or
        image keypoints).
      parents: ``J`` parent indices (-1 for the root).
      visible: ``[J]`` bool; hidden joints are drawn as crosses, their bones dashed.
    Returns the Axes (equal aspect).
    """
    ax = _axes(ax)
    p = np.asarray(points, np.float64)
    vis = np.ones(len(p), bool) if visible is None else np.asarray(visible, bool)
    for j, parent in enumerate(parents):
        if parent >= 0:
            seen = vis[j] and vis[parent]
            ax.plot(p[[parent, j], 0], p[[parent, j], 1], color=color, lw=2 if seen else 1,
                    ls="-" if seen else "--", zorder=2)  # fmt: skip
    ax.scatter(*p[vis].T, s=12, c=joint_color, zorder=3, label="visible" if visible is not None
               else None)  # fmt: skip
    if not vis.all():
        ax.scatter(*p[~vis].T, s=36, marker="x", c="C0", zorder=3, label="hidden")
    ax.set_aspect("equal")
    for setter, text in ((ax.set_xlabel, xlabel), (ax.set_ylabel, ylabel), (ax.set_title, title)):
        if text:
            setter(text)
    return ax


# --- a jump read at two frame rates -------------------------------------------------------------


def root_and_feet(motion, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """``[T]`` heights of the root and of the lowest foot point (ankles, toes) of a CMU BVH
    motion (cgspeed or ASF joint names), in file units times ``scale``."""
    from ..motion.bvh import bvh_positions
    from ..motion.cmu import ASF_TO_CGSPEED

    names = [ASF_TO_CGSPEED.get(n, n) for n in motion.joint_names]
    feet = [names.index(n) for n in ("LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase")]
    y = bvh_positions(motion, scale=scale)[..., 1]  # [T, J]
    return y[:, names.index("Hips")], y[:, feet].min(axis=1)


def free_fall(height, feet, fps: float, *, clearance: float = 0.05) -> dict:
    """The longest flight of a jump and the vertical acceleration during it.

    Args:
      height: ``[T]`` height of a point on the body (the root), metres.
      feet: ``[T]`` height of the lowest foot point, metres.
      fps: the frame rate to read the frames at.
      clearance: a frame is airborne when the feet are this far above their median
        height (the floor, for a clip that mostly stands).
    Returns:
      ``{"start", "stop"}`` (the flight's frames ``[start, stop)``), ``"seconds"`` (its
      duration at ``fps``) and ``"acceleration"`` (m/s^2: twice the leading coefficient of
      a parabola fitted to ``height`` over the flight; free fall gives about -9.8).
    """
    feet = np.asarray(feet, np.float64)
    air = np.concatenate([[False], feet > np.median(feet) + clearance, [False]])
    edges = np.flatnonzero(np.diff(air.astype(int)))  # starts and stops, alternating
    if len(edges) < 2:
        raise ValueError("feet: no airborne frames (the feet never leave the floor)")
    starts, stops = edges[::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    start, stop = int(starts[k]), int(stops[k])
    if stop - start < 3:
        raise ValueError(f"feet: the longest flight has {stop - start} frames; a parabola needs 3")
    t = np.arange(start, stop) / fps
    curve = np.polyfit(t, np.asarray(height, np.float64)[start:stop], 2)
    return {"start": start, "stop": stop, "seconds": (stop - start) / fps,
            "acceleration": 2.0 * float(curve[0])}  # fmt: skip


def plot_free_fall(height, feet, rates: dict, *, ax=None):
    """The root's height through a jump's flight, read at each of ``rates`` (label -> fps),
    with the fitted parabola and its acceleration in the legend. Returns the Axes."""
    ax = _axes(ax, (6, 3))
    height = np.asarray(height, np.float64)
    for k, (label, fps) in enumerate(rates.items()):
        fit = free_fall(height, feet, fps)
        a, b = fit["start"], fit["stop"]
        t = np.arange(a, b) / fps
        curve = np.polyfit(t, height[a:b], 2)
        ax.plot(t - t[0], height[a:b], "o", ms=3, color=f"C{k}", alpha=0.6)
        ax.plot(t - t[0], np.polyval(curve, t), color=f"C{k}",
                label=f"{label}: {fit['seconds']:.2f} s in the air, "
                      f"a = {fit['acceleration']:.2f} m/s²")  # fmt: skip
    ax.set_xlabel("time since take-off (s)")
    ax.set_ylabel("root height (m)")
    ax.legend(frameon=False, fontsize=8, loc="lower center")
    return ax


# --- a waving wrist, right- and left-handed -----------------------------------------------------


def wrist_lateral(joints, heading: float, side: str) -> np.ndarray:
    """``[T]`` sideways offset (metres, +x = the body's left) of a wrist from the pelvis, in the
    body's own frame: ``joints [T, 24, 3]`` turned back by the clip's ``heading`` (radians
    about +y, as :func:`actionkit.motion.synthetic.generate_clip` stores it in ``meta``)."""
    from scipy.spatial.transform import Rotation

    joints = np.asarray(joints, np.float64)
    rel = joints[:, SMPL_JOINT_NAMES.index(f"{side}_wrist")] - joints[:, 0]  # [T, 3]
    return Rotation.from_euler("y", -heading).apply(rel)[:, 0]


def plot_wrist_lateral(curves: dict, fps: float, *, ax=None):
    """``curves``: label -> ``[T]`` lateral wrist offsets (:func:`wrist_lateral`), over time."""
    ax = _axes(ax, (7, 3))
    for label, x in curves.items():
        ax.plot(np.arange(len(x)) / fps, x, label=label)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("wrist, sideways from the pelvis (m)")
    ax.set_title("+ = the body's left, - = its right", fontsize=9)
    ax.legend(frameon=False, fontsize=8)
    return ax


# --- a twist that moves no joint ----------------------------------------------------------------


def twist_bone(pose, model, joint: str, degrees: float, betas=None) -> np.ndarray:
    """``pose [T, 72]`` with ``joint`` twisted about the bone to its child by ``degrees``
    and the child untwisted by as much, so that no joint moves (only the mesh would).

    In the joint's local frame the bone points along the child's rest offset ``u``;
    ``R_joint -> R_joint Rot(u, a)`` and ``R_child -> Rot(u, -a) R_child`` keep every
    joint's world transform from the child down, and ``Rot(u, a) u = u`` keeps the child
    where it was. Shape ``betas`` (default zeros) set the rest joints.
    """
    from scipy.spatial.transform import Rotation

    from ..motion.retarget import joint_model

    j, child = SMPL_JOINT_NAMES.index(joint), None
    children = [c for c, p in enumerate(model.parents) if p == j]
    if len(children) != 1:
        raise ValueError(f"{joint}: expected a joint with one child, got {len(children)}")
    child = children[0]
    j0, dirs = joint_model(model)
    betas = np.zeros(np.shape(dirs)[-1]) if betas is None else np.asarray(betas, np.float64)
    rest = np.asarray(j0, np.float64) + np.asarray(dirs, np.float64) @ betas  # [24, 3]
    u = rest[child] - rest[j]
    twist = Rotation.from_rotvec(np.radians(degrees) * u / np.linalg.norm(u))
    out = np.array(pose, np.float64).reshape(len(pose), -1, 3)
    out[:, j] = (Rotation.from_rotvec(out[:, j]) * twist).as_rotvec()
    out[:, child] = (twist.inv() * Rotation.from_rotvec(out[:, child])).as_rotvec()
    return out.reshape(len(pose), -1).astype(np.asarray(pose).dtype)
