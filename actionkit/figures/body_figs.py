"""Figures about the kit's body model: template, skinning weights, shape space,
pose blend shapes and a gallery of random bodies.

Every panel is an off-screen render (:func:`actionkit.viz.render.render_mesh`)
shown with ``imshow``. The body is the packaged MakeHuman-derived SMPL-format
model (:func:`actionkit.body.makehuman.build.load_body`): metres, Y up, facing +Z,
T-pose. In a front view the body's *left* side is on the image's right.
"""

from __future__ import annotations

import functools

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS
from ..viz import palettes
from .registry import FigureContext, register
from .style import TITLE_COLOR

TEMPLATE_TITLE = "The kit's body: template, 24 joints and bones"
WEIGHTS_TITLE = "Skinning weights: which joints move each vertex"
SHAPES_TITLE = "The 10 shape components at -3 and +3 standard deviations"
POSE_BLEND_TITLE = "The candy wrapper: a twisted forearm under LBS, LBS + pose correctives and DQS"
GALLERY_TITLE = (
    "Eight random bodies on one scale and floor: betas ~ N(0, I) (bars), "
    "poses from sample_poses(scale=0.35)"
)

# figure sizes in inches (the tests check the PNGs against these at the registry's dpi)
TEMPLATE_SIZE = (10.0, 4.3)
WEIGHTS_SIZE = (10.0, 7.6)
SHAPES_SIZE = (14.0, 4.1)
POSE_BLEND_SIZE = (12.0, 7.2)
GALLERY_SIZE = (10.0, 9.0)

WEIGHT_JOINTS = ("left_shoulder", "left_elbow", "left_knee")
GALLERY_POSE_SCALE = 0.35


@functools.lru_cache(maxsize=1)
def _body():
    """The packaged body, loaded once per process (~0.1 s, and every figure needs it)."""
    from ..body.makehuman.build import load_body

    return load_body()


def _np(x) -> np.ndarray:
    return np.asarray(x, np.float64)


def _rest_joints(model) -> np.ndarray:
    """``[24, 3]`` template joints, as the model's regressor places them."""
    return _np(model.J_regressor) @ _np(model.v_template)


def _box(points, pad: float = 0.0, square_xz: bool = False) -> np.ndarray:
    """``[2, 3]`` bounding box of ``points [..., 3]``, grown by ``pad`` metres.

    ``square_xz`` makes the depth span equal to the width span, so a front and a
    side view framed by the same box come out at one scale.
    """
    p = _np(points).reshape(-1, 3)
    lo, hi = p.min(0) - pad, p.max(0) + pad
    if square_xz:
        half = 0.5 * max(hi[0] - lo[0], hi[2] - lo[2])
        mid = 0.5 * (lo + hi)
        lo[[0, 2]], hi[[0, 2]] = mid[[0, 2]] - half, mid[[0, 2]] + half
    return np.stack([lo, hi])


def show_image(ax: Axes, img: np.ndarray, title: str = "", fontsize: float = 9.5) -> Axes:
    """``imshow`` a render on ``ax`` without ticks or frame, with a short title."""
    ax.imshow(img, interpolation="antialiased")
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=fontsize, color=TITLE_COLOR)
    return ax


def _figure(size, title: str, fontsize: float = 13) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    fig.suptitle(title, fontsize=fontsize, color=TITLE_COLOR, x=0.01, ha="left")
    return fig


def _colorbar(fig: Figure, axes, kind: str, vmin: float, vmax: float, label: str, **kw):
    """A colour bar for per-vertex colours made by ``palettes.scalar_colors(kind)``."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    sm = ScalarMappable(Normalize(vmin, vmax), palettes.matplotlib_cmap(kind))
    cb = fig.colorbar(sm, ax=axes, shrink=0.8, **kw)
    cb.set_label(label, fontsize=9)
    cb.ax.tick_params(labelsize=8)
    return cb


# --- 1. template, joints and bones -------------------------------------------------


def draw_template_joints(fig: Figure, window=(380, 440)) -> Figure:
    """Front and side view with the skeleton over a see-through mesh, then the opaque template."""
    from ..viz.render import render_mesh

    model = _body()
    v, faces, joints = _np(model.v_template), np.asarray(model.faces), _rest_joints(model)
    # one box for all three panels: equal scale, and the side view is not stretched
    box = _box(v, pad=0.02, square_xz=True)
    common = dict(window_size=window, bounds=box, margin=0.02)
    panels = [
        ("front: joints and bones", dict(joints=joints, parents=SMPL_PARENTS, view="front")),
        ("side (from its right)", dict(joints=joints, parents=SMPL_PARENTS, view="side")),
        ("front: the mesh", dict(view="front")),
    ]
    axes = fig.subplots(1, len(panels))
    for ax, (title, kw) in zip(axes, panels):
        show_image(ax, render_mesh(v, faces, **common, **kw), title)
    return fig


@register("body_template_joints", title=TEMPLATE_TITLE)
def body_template_joints(ctx: FigureContext) -> Figure:
    """The template body with its 24 joints and bones (front, side) and opaque (front)."""
    return draw_template_joints(_figure(TEMPLATE_SIZE, TEMPLATE_TITLE))


# --- 2. skinning weights -----------------------------------------------------------


def blended_joint_colors(weights) -> np.ndarray:
    """``[V, 24] -> [V, 3]``: each vertex's joint colours mixed by its skinning weights.

    Where one joint dominates a vertex takes that joint's colour; a vertex shared
    between two joints shows the mix, so the blend zones read as gradients.
    """
    return np.clip(_np(weights) @ palettes.joint_colors(), 0.0, 1.0)


def draw_skinning_weights(fig: Figure, joints=WEIGHT_JOINTS, window=(400, 400)) -> Figure:
    """Top row: blended joint colours, front and back; bottom row: one joint's weights each."""
    from ..viz.render import render_mesh

    model = _body()
    v, faces, w = _np(model.v_template), np.asarray(model.faces), _np(model.weights)
    box = _box(v, pad=0.02)
    common = dict(window_size=window, bounds=box, margin=0.02)
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.0, 0.82])

    mixed = blended_joint_colors(w)
    top.suptitle("colour = weights @ joint colours", fontsize=10, color=TITLE_COLOR)
    for ax, view in zip(top.subplots(1, 2), ("front", "back")):
        show_image(ax, render_mesh(v, faces, colors=mixed, view=view, **common), view)

    bottom.suptitle("one joint's weight, 0 to 1", fontsize=10, color=TITLE_COLOR)
    axes = bottom.subplots(1, len(joints))
    for ax, name in zip(axes, joints):
        j = SMPL_JOINT_NAMES.index(name)
        colors = palettes.scalar_colors(w[:, j], "sequential", vmin=0.0, vmax=1.0)
        show_image(ax, render_mesh(v, faces, colors=colors, view="front", **common), name)
    _colorbar(bottom, axes, "sequential", 0.0, 1.0, "weight", location="right")
    return fig


@register("body_skinning_weights", title=WEIGHTS_TITLE)
def body_skinning_weights(ctx: FigureContext) -> Figure:
    """The template coloured by its skinning weights, blended and per joint."""
    return draw_skinning_weights(_figure(WEIGHTS_SIZE, WEIGHTS_TITLE))


# --- 3. shape components -----------------------------------------------------------


def shape_component_vertices(model, sigma: float = 3.0) -> np.ndarray:
    """``[2, S, V, 3]``: the template with beta_k = -sigma (row 0) and +sigma (row 1)."""
    from ..body.smpl import shape_blend

    s = model.num_betas
    betas = np.concatenate([-sigma * np.eye(s), sigma * np.eye(s)]).astype(np.float32)
    v = shape_blend(model.v_template, model.shapedirs, betas)  # [2S, V, 3]; no pose needed
    return _np(v).reshape(2, s, -1, 3)


def draw_shape_components(fig: Figure, sigma: float = 3.0, window=(240, 220), model=None,
                          variance=None) -> Figure:  # fmt: skip
    """2 x S grid of front views on one shared box and floor; each column is labelled
    with its explained variance (top) and its height and arm-span change (bottom).

    ``model`` defaults to the packaged body and ``variance`` (``[S]`` fractions) to its
    build report; pass both to draw another shape space (the notebook's small one).
    """
    from ..body.evaluate import shape_component_sizes
    from ..body.makehuman.build import load_report
    from ..viz.render import render_mesh

    model = _body() if model is None else model
    if variance is None:
        variance = load_report()["shape_space"]["explained_variance"]
    faces = np.asarray(model.faces)
    verts = shape_component_vertices(model, sigma)
    verts[..., 1] -= verts[..., 1].min(axis=-1)[..., None]  # every body on one floor, y = 0
    sizes = shape_component_sizes(model, sigma)
    box = _box(verts, pad=0.01)  # shared by every panel, so sizes compare
    s = verts.shape[1]
    axes = fig.subplots(2, s, gridspec_kw=dict(wspace=0.0, hspace=0.0), squeeze=False)
    for row, sign in enumerate(("-", "+")):
        for k in range(s):
            img = render_mesh(verts[row, k], faces, view="front", window_size=window,
                              bounds=box, margin=0.01, floor=0.0)  # fmt: skip
            pct = 100 * variance[k]
            pct = f"{pct:.1f}%" if pct >= 1 else f"{pct:.2f}%"  # the tail is well under 1%
            title = rf"$\beta_{{{k + 1}}}$  {pct}" if row == 0 else ""
            show_image(axes[row, k], img, title, fontsize=9)
            if row == 1:  # what +sigma does to the body's size
                # rounded first, so a change under 0.05 cm reads +0.0, not -0.0
                dh, ds = (round(float(sizes[key][k, 1]), 1) + 0.0
                          for key in ("height_cm", "arm_span_cm"))  # fmt: skip
                axes[row, k].text(0.5, -0.02, f"height {dh:+.1f} cm\nspan {ds:+.1f} cm",
                                  transform=axes[row, k].transAxes, ha="center", va="top",
                                  fontsize=7.5, color=TITLE_COLOR)  # fmt: skip
        # a row label where axis labels would sit (the axes are off, so use text)
        axes[row, 0].text(-0.04, 0.5, f"{sign}{sigma:g}σ", transform=axes[row, 0].transAxes,
                          rotation=90, ha="right", va="center", fontsize=10)  # fmt: skip
    return fig


@register("body_shape_components", title=SHAPES_TITLE)
def body_shape_components(ctx: FigureContext) -> Figure:
    """Each shape component at -3 and +3 sigma, on one scale, with its explained variance
    and what +3 sigma does to height and arm span."""
    return draw_shape_components(_figure(SHAPES_SIZE, SHAPES_TITLE))


# --- 4. the candy wrapper and the pose correctives ---------------------------------

METHOD_TITLES = {"lbs": "plain LBS", "corrected": "LBS + pose correctives", "dqs": "DQS"}


def twist_render_colors(sweep, method: str, num_vertices: int, angle: int = -1) -> np.ndarray:
    """``[V]`` radius lost in mm (rest radius minus posed, at least 0) at ``sweep``'s
    angle ``angle``; zero on the vertices the sweep does not measure."""
    lost = np.zeros(num_vertices)
    lost[sweep.vertices] = np.clip(sweep.vertex_rest_mm - sweep.vertex_radius_mm[method][angle],
                                   0.0, None)  # fmt: skip
    return lost


def plot_radius_profiles(sweep, method: str, ax: Axes | None = None, *, ylim=None) -> Axes:
    """Mean cross-section radius along the bone per twist angle, over the rest radius
    (dashed), for one ``method`` of a :class:`~actionkit.body.evaluate.TwistSweep`."""
    if ax is None:
        ax = Figure(layout="constrained").add_subplot()
    shades = palettes.sequential(len(sweep.angles_deg), lightness=(0.75, 0.35))
    ax.plot(sweep.centres_cm, sweep.rest_mm, "--", color="0.45", lw=1.6, label="rest pose")
    for shade, angle, radius in zip(shades, sweep.angles_deg, sweep.radius_mm[method]):
        ax.plot(sweep.centres_cm, radius, "-", color=shade, lw=2.0, label=f"twist {angle:.0f}°")
    ax.axvline(0.0, color="0.7", lw=0.8, zorder=0)
    ax.text(0.4, 2, "elbow", fontsize=8, color="0.4", va="bottom")
    ratio, _ = sweep.narrowest(method)
    ax.set_title(f"{METHOD_TITLES[method]}: narrowest {100 * ratio[-1]:.0f}% of rest "
                 f"at {sweep.angles_deg[-1]:.0f}°", fontsize=10, color=TITLE_COLOR)  # fmt: skip
    ax.set_xlabel("along the forearm's bone (cm from the elbow)", fontsize=9)
    ax.set_ylim(ylim if ylim is not None else (0, 1.1 * np.nanmax(sweep.rest_mm)))
    ax.tick_params(labelsize=8)
    ax.spines[["top", "right"]].set_visible(False)
    return ax


def draw_pose_blend_shapes(fig: Figure, sweep=None, window=(460, 230), view=(0.0, 35.0),
                           model=None) -> Figure:  # fmt: skip
    """The candy wrapper on the real body: the left forearm twisted about its bone.

    Top: the arm at the sweep's largest twist, skinned three ways, coloured by how much
    radius each vertex lost. Bottom: the radius along the bone for every twist angle.
    ``sweep`` defaults to :func:`~actionkit.body.evaluate.twist_sweep` at 90, 135 and
    180 degrees (the notebook passes one measured with the student's radius function).
    """
    from ..body.evaluate import METHODS, bone_axis, skinnings, twist_pose, twist_sweep
    from ..viz.render import render_mesh

    model = _body() if model is None else model
    sweep = twist_sweep(model) if sweep is None else sweep
    faces = np.asarray(model.faces)
    out = skinnings(model, twist_pose(model, sweep.joint, np.radians(sweep.angles_deg[-1])))
    origin, _ = bone_axis(model, sweep.joint)
    lo, hi = sweep.centres_cm.min() / 100, sweep.centres_cm.max() / 100
    box = np.stack([origin + [lo - 0.03, -0.08, -0.08], origin + [hi + 0.03, 0.08, 0.08]])
    lost = {m: twist_render_colors(sweep, m, model.num_vertices) for m in METHODS}
    vmax = max(float(lost["lbs"].max()), 1.0)
    top, bottom = fig.subfigures(2, 1, height_ratios=[0.7, 1.0])
    top.suptitle(f"the left forearm twisted {sweep.angles_deg[-1]:.0f}° about its bone; "
                 "colour = radius lost", fontsize=10, color=TITLE_COLOR)  # fmt: skip
    axes = top.subplots(1, len(METHODS))
    for ax, m in zip(axes, METHODS):
        colors = palettes.scalar_colors(lost[m], "sequential", vmin=0.0, vmax=vmax)
        img = render_mesh(out[m], faces, colors=colors, view=view, window_size=window,
                          bounds=box, margin=0.02)  # fmt: skip
        most = f"up to {lost[m].max():.0f} mm lost" if lost[m].max() >= 0.5 else "no radius lost"
        show_image(ax, img, f"{METHOD_TITLES[m]}: {most}")
    _colorbar(top, axes, "sequential", 0.0, vmax, "radius lost (mm)", location="right")
    axes = bottom.subplots(1, len(METHODS), sharey=True)
    for ax, m in zip(axes, METHODS):
        plot_radius_profiles(sweep, m, ax)
    axes[0].set_ylabel("mean cross-section radius (mm)", fontsize=9)
    axes[0].legend(frameon=False, fontsize=8, loc="lower right")
    return fig


@register("body_pose_blend_shapes", title=POSE_BLEND_TITLE)
def body_pose_blend_shapes(ctx: FigureContext) -> Figure:
    """Plain LBS vs LBS + pose correctives vs DQS on a forearm twisted 90 to 180 degrees."""
    return draw_pose_blend_shapes(_figure(POSE_BLEND_SIZE, POSE_BLEND_TITLE, fontsize=12))


# --- 5. gallery --------------------------------------------------------------------


def gallery_bodies(key, num: int = 8, scale: float = GALLERY_POSE_SCALE, model=None):
    """Random bodies ``[num, V, 3]`` standing on y = 0, and their betas ``[num, S]``.

    All randomness comes from ``key``: one split for the shapes, one for the poses.
    """
    import jax

    from ..body.fitting import sample_poses
    from ..body.smpl import smpl_forward

    model = _body() if model is None else model
    k_shape, k_pose = jax.random.split(key)
    betas = jax.random.normal(k_shape, (num, model.num_betas), model.dtype)
    poses = sample_poses(k_pose, num, scale)
    v = _np(jax.jit(smpl_forward)(model, poses, betas).vertices)  # one compile, not one per op
    # one shared floor: drop every body onto it, whatever its pose did to its lowest point
    v[..., 1] -= v[..., 1].min(axis=1)[:, None]
    return v, _np(betas)


def gallery_boxes(verts, pad: float = 0.03) -> np.ndarray:
    """``[N, 2, 3]`` one box per body, all the same size, each centred on its body.

    Boxes of equal size give every panel one scale, and they all start at the
    floor (y = 0), so heights compare; centring each on its own body keeps the
    frames tight where one box around all of them would shrink every body.
    """
    lo, hi = verts.min(axis=1), verts.max(axis=1)  # [N, 3]
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo).max(axis=0) + pad  # [3]: the largest extent per axis
    lower = mid - half[None, :]
    upper = mid + half[None, :]
    lower[:, 1], upper[:, 1] = -pad, (hi[:, 1].max() + pad)
    return np.stack([lower, upper], axis=1)


def plot_betas(betas, ax: Axes | None = None, *, limit: float = 3.0) -> Axes:
    """One body's betas as bars (``beta_1`` left), on a fixed ``[-limit, limit]`` scale."""
    if ax is None:
        ax = Figure(layout="constrained").add_subplot()
    betas = _np(betas)
    k = np.arange(1, len(betas) + 1)
    ax.bar(k, betas, color=np.where(betas >= 0, "#c6907a", "#7a9cc6"), width=0.75)
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.set_ylim(-limit, limit)
    ax.set_xticks(k, [str(i) for i in k], fontsize=6.5)
    ax.set_yticks([-2, 0, 2], ["-2", "0", "2"], fontsize=6.5)
    ax.tick_params(length=2, pad=1)
    ax.set_xlabel("β index", fontsize=7, labelpad=1)
    ax.spines[["top", "right"]].set_visible(False)
    return ax


def draw_gallery(fig: Figure, key, num: int = 8, ncols: int = 4, window=(300, 420),
                 view="three_quarter", model=None) -> Figure:  # fmt: skip
    """Random bodies on one scale and one floor, each over a bar chart of all its betas
    and titled with its stature (height standing in the T-pose, not posed)."""
    from ..body.evaluate import statures
    from ..viz.render import render_mesh

    model = _body() if model is None else model
    faces = np.asarray(model.faces)
    verts, betas = gallery_bodies(key, num, model=model)
    heights = statures(model, betas)
    nrows = -(-num // ncols)
    grid = fig.add_gridspec(2 * nrows, ncols, height_ratios=[4.0, 1.0] * nrows)
    for i, (v, b, box) in enumerate(zip(verts, betas, gallery_boxes(verts))):
        r, c = divmod(i, ncols)
        img = render_mesh(v, faces, view=view, window_size=window, bounds=box, floor=0.0,
                          margin=0.01)  # fmt: skip
        show_image(fig.add_subplot(grid[2 * r, c]), img, f"stature {100 * heights[i]:.0f} cm")
        plot_betas(b, fig.add_subplot(grid[2 * r + 1, c]))
    return fig


@register("body_gallery", title=GALLERY_TITLE)
def body_gallery(ctx: FigureContext) -> Figure:
    """Eight bodies with random shapes and poses drawn from ``ctx.key``, betas shown."""
    return draw_gallery(_figure(GALLERY_SIZE, GALLERY_TITLE, fontsize=12), ctx.key)
