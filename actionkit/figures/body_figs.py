"""Figures about the kit's body model: template, skinning weights, shape space,
pose blend shapes and a gallery of random bodies.

Every panel is an off-screen render (:func:`actionkit.viz.render.render_mesh`)
shown with ``imshow``. The body is the packaged MakeHuman-derived SMPL-format
model (:func:`actionkit.body.makehuman.build.load_body`): metres, Y up, facing +Z,
T-pose. In a front view the body's *left* side is on the image's right.
"""

from __future__ import annotations

import dataclasses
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
POSE_BLEND_TITLE = (
    "Pose blend shapes on a bent, twisted left arm: distance to dual-quaternion skinning"
)
GALLERY_TITLE = "Eight random bodies: betas ~ N(0, I), poses from sample_poses(scale=0.35)"

# figure sizes in inches (the tests check the PNGs against these at the registry's dpi)
TEMPLATE_SIZE = (10.0, 4.3)
WEIGHTS_SIZE = (10.0, 7.6)
SHAPES_SIZE = (14.0, 3.7)
POSE_BLEND_SIZE = (11.0, 4.6)
GALLERY_SIZE = (10.0, 7.4)

WEIGHT_JOINTS = ("left_shoulder", "left_elbow", "left_knee")
ARM_JOINTS = ("left_collar", "left_shoulder", "left_elbow", "left_wrist", "left_hand")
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


def draw_shape_components(fig: Figure, sigma: float = 3.0, window=(240, 220)) -> Figure:
    """2 x S grid of front views, one shared box, columns labelled with explained variance."""
    from ..body.makehuman.build import load_report
    from ..viz.render import render_mesh

    model = _body()
    faces = np.asarray(model.faces)
    verts = shape_component_vertices(model, sigma)
    variance = load_report()["shape_space"]["explained_variance"]
    box = _box(verts, pad=0.01)  # shared by every panel, so sizes compare
    s = verts.shape[1]
    axes = fig.subplots(2, s, gridspec_kw=dict(wspace=0.0, hspace=0.0))
    for row, sign in enumerate(("-", "+")):
        for k in range(s):
            img = render_mesh(verts[row, k], faces, view="front", window_size=window,
                              bounds=box, margin=0.01)  # fmt: skip
            pct = 100 * variance[k]
            pct = f"{pct:.1f}%" if pct >= 1 else f"{pct:.2f}%"  # the tail is well under 1%
            title = rf"$\beta_{{{k + 1}}}$  {pct}" if row == 0 else ""
            show_image(axes[row, k], img, title, fontsize=9)
        # a row label where axis labels would sit (the axes are off, so use text)
        axes[row, 0].text(-0.04, 0.5, f"{sign}{sigma:g}σ", transform=axes[row, 0].transAxes,
                          rotation=90, ha="right", va="center", fontsize=10)  # fmt: skip
    return fig


@register("body_shape_components", title=SHAPES_TITLE)
def body_shape_components(ctx: FigureContext) -> Figure:
    """Each shape component at -3 and +3 sigma, on one scale, with its explained variance."""
    return draw_shape_components(_figure(SHAPES_SIZE, SHAPES_TITLE))


# --- 4. pose blend shapes ----------------------------------------------------------


def arm_stress_pose() -> np.ndarray:
    """``[72]`` axis-angle: left arm raised, elbow bent 110 deg, forearm twisted; knee bent.

    Axes are in the rest frame (the T-pose left arm lies along +X, the body
    faces +Z): about Z raises the arm in the frontal plane, about Y swings it
    forward, about X twists it along the bone. The whole arm stays roughly in
    the frontal plane, so a front view shows shoulder, elbow and twist at once.
    """
    pose = np.zeros((24, 3))
    j = SMPL_JOINT_NAMES.index
    pose[j("left_shoulder")] = [0.0, -0.35, 0.45]  # up ~25 deg, forward ~20 deg
    # forearm folds up 110 deg ("flexing") and twists 60 deg about its own axis
    pose[j("left_elbow")] = [np.radians(60), 0.0, np.radians(110)]
    pose[j("left_knee")] = [np.radians(80), 0.0, 0.0]  # shin swings back
    return pose.reshape(-1).astype(np.float32)


def skinning_comparison(model, pose) -> dict[str, np.ndarray]:
    """Posed template vertices by three skinning methods, with the posed joints.

    Returns ``{"lbs", "lbs_blend", "dqs": [V, 3], "joints": [24, 3]}``: plain LBS
    (posedirs zeroed), the model's LBS + pose blend shapes, and dual-quaternion
    skinning of the template with the same joint transforms (the fit's target).
    """
    import jax.numpy as jnp

    from ..body.kinematics import forward_kinematics
    from ..body.rotations import axis_angle_to_matrix
    from ..body.skinning import dual_quaternion_skinning
    from ..body.smpl import regress_joints, skinning_transforms, smpl_forward

    pose = jnp.asarray(pose, model.dtype)
    rotations = axis_angle_to_matrix(pose.reshape(model.num_joints, 3))
    rest = regress_joints(model.J_regressor, model.v_template)
    G = forward_kinematics(rotations, rest, model.parents)
    A = skinning_transforms(G, rest)
    plain = dataclasses.replace(model, posedirs=jnp.zeros_like(model.posedirs))
    return {
        "lbs": _np(smpl_forward(plain, pose).vertices),
        "lbs_blend": _np(smpl_forward(model, pose).vertices),
        "dqs": _np(dual_quaternion_skinning(model.weights, A, model.v_template)),
        "joints": _np(G[:, :3, 3]),
    }


def draw_pose_blend_shapes(fig: Figure, window=(420, 400), view=(15.0, 10.0)) -> Figure:
    """Three zoomed renders of the left arm, coloured by distance to DQS in mm, one scale."""
    from ..viz.render import render_mesh

    model = _body()
    faces = np.asarray(model.faces)
    out = skinning_comparison(model, arm_stress_pose())
    # the arm region: vertices whose dominant joint is on the left arm chain
    arm_ids = [SMPL_JOINT_NAMES.index(n) for n in ARM_JOINTS]
    region = np.isin(np.argmax(_np(model.weights), axis=1), arm_ids)
    box = _box(out["joints"][arm_ids], pad=0.2)
    dist = {k: 1000 * np.linalg.norm(out[k] - out["dqs"], axis=-1) for k in ("lbs", "lbs_blend")}
    # one colour scale for all panels, set by plain LBS's worst arm vertices (99th percentile)
    vmax = float(np.percentile(dist["lbs"][region], 99))
    panels = [
        ("LBS, no pose correctives", out["lbs"], dist["lbs"]),
        ("LBS + pose blend shapes", out["lbs_blend"], dist["lbs_blend"]),
        ("DQS, the target", out["dqs"], None),
    ]
    axes = fig.subplots(1, len(panels))
    for ax, (name, v, d) in zip(axes, panels):
        if d is None:  # the reference itself: zero distance by definition
            d, stats = np.zeros(model.num_vertices), "the reference: 0 mm"
        else:
            stats = f"arm mean {d[region].mean():.1f} mm, max {d[region].max():.0f} mm"
        colors = palettes.scalar_colors(d, "sequential", vmin=0.0, vmax=vmax)
        img = render_mesh(v, faces, colors=colors, view=view, window_size=window, bounds=box,
                          margin=0.02)  # fmt: skip
        show_image(ax, img, f"{name}\n{stats}")
    _colorbar(fig, axes, "sequential", 0.0, vmax, "distance to DQS (mm)", location="right")
    return fig


@register("body_pose_blend_shapes", title=POSE_BLEND_TITLE)
def body_pose_blend_shapes(ctx: FigureContext) -> Figure:
    """Plain LBS vs LBS + pose correctives vs DQS on a stressed left arm."""
    return draw_pose_blend_shapes(_figure(POSE_BLEND_SIZE, POSE_BLEND_TITLE, fontsize=12))


# --- 5. gallery --------------------------------------------------------------------


def gallery_bodies(key, num: int = 8, scale: float = GALLERY_POSE_SCALE):
    """Random bodies ``[num, V, 3]`` standing on y = 0, and their betas ``[num, S]``.

    All randomness comes from ``key``: one split for the shapes, one for the poses.
    """
    import jax

    from ..body.fitting import sample_poses
    from ..body.smpl import smpl_forward

    model = _body()
    k_shape, k_pose = jax.random.split(key)
    betas = jax.random.normal(k_shape, (num, model.num_betas), model.dtype)
    poses = sample_poses(k_pose, num, scale)
    v = _np(smpl_forward(model, poses, betas).vertices)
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


def draw_gallery(fig: Figure, key, window=(300, 420), view="three_quarter") -> Figure:
    """2 x 4 renders of random bodies, one scale and one floor, so sizes compare."""
    from ..viz.render import render_mesh

    faces = np.asarray(_body().faces)
    verts, betas = gallery_bodies(key)
    axes = fig.subplots(2, 4).ravel()
    for ax, v, b, box in zip(axes, verts, betas, gallery_boxes(verts)):
        img = render_mesh(v, faces, view=view, window_size=window, bounds=box, floor=0.0,
                          margin=0.01)  # fmt: skip
        show_image(ax, img, rf"$\beta_1$ = {b[0]:+.2f}, height {100 * np.ptp(v[:, 1]):.0f} cm")
    return fig


@register("body_gallery", title=GALLERY_TITLE)
def body_gallery(ctx: FigureContext) -> Figure:
    """Eight bodies with random shapes and poses drawn from ``ctx.key``."""
    return draw_gallery(_figure(GALLERY_SIZE, GALLERY_TITLE, fontsize=12), ctx.key)
