"""Figures about SMPL's skeleton (taught in ``notebooks/00_smpl_forward.ipynb``)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS, depth, validate_parents
from ..viz import palettes
from .registry import FigureContext, register
from .style import titled_axes

KINEMATIC_TREE_TITLE = "SMPL's kinematic tree: 24 joints, each one below its parent"


def _side(name: str) -> int:
    """Sort key that puts left limbs left of the trunk and right limbs right of it."""
    return 0 if name.startswith("left") else 2 if name.startswith("right") else 1


def tree_layout(parents=SMPL_PARENTS, names=SMPL_JOINT_NAMES) -> np.ndarray:
    """Tidy tree layout: ``[J, 2]`` positions ``(x, depth)`` of the joints.

    Leaves take consecutive x slots (0, 1, 2, ...) in depth-first order and
    every parent sits centred over its first and last child, so no two
    subtrees overlap. Children are ordered left side, trunk, right side, which
    puts SMPL's spine in the middle column.
    """
    parents = validate_parents(parents)
    children: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents[1:], start=1):
        children[p].append(j)
    for kids in children:
        kids.sort(key=lambda j: (_side(names[j]), j))

    x = np.zeros(len(parents))
    next_leaf = 0
    # post-order without recursion: a parent is placed once all its children are
    stack = [(0, False)]
    while stack:
        j, expanded = stack.pop()
        if not children[j]:
            x[j], next_leaf = next_leaf, next_leaf + 1
        elif expanded:
            x[j] = 0.5 * (x[children[j][0]] + x[children[j][-1]])
        else:
            stack.append((j, True))
            stack.extend((c, False) for c in reversed(children[j]))
    return np.stack([x, np.array(depth(parents), np.float64)], axis=-1)


def _tint(rgb, amount: float) -> np.ndarray:
    """Mix ``rgb`` ``[3]`` with white (``amount`` 1 is white)."""
    return (1 - amount) * np.asarray(rgb) + amount


def plot_kinematic_tree(ax: Axes | None = None, *, fontsize: float = 9.0) -> Axes:
    """Draw SMPL's joint tree on ``ax``: root on top, one row per depth, coloured by limb.

    Each box shows a joint's index (its row in ``pose [24, 3]`` and in the
    output ``joints [24, 3]``) and its name from ``SMPL_JOINT_NAMES``.
    """
    if ax is None:
        ax = Figure(figsize=(10, 6), layout="constrained").add_subplot()
    pos = tree_layout()
    colors = palettes.joint_colors()
    limbs = palettes.limb_of_joints()
    ink = "#222222"

    # elbow connectors: down from the parent to mid-row, across, down to the child
    for j, p in enumerate(SMPL_PARENTS):
        if p < 0:
            continue
        (xp, yp), (xc, yc) = pos[p], pos[j]
        ym = 0.5 * (yp + yc)
        ax.plot(
            [xp, xp, xc, xc],
            [yp, ym, ym, yc],
            color=colors[j],
            lw=2.0,
            solid_joinstyle="round",
            solid_capstyle="round",
            zorder=1,
        )

    for j, name in enumerate(SMPL_JOINT_NAMES):
        ax.text(
            *pos[j],
            f"{j}  {name}",
            ha="center",
            va="center",
            fontsize=fontsize,
            color=ink,
            zorder=3,
            bbox={
                "boxstyle": "round,pad=0.35",
                "fc": _tint(colors[j], 0.55),
                "ec": colors[j],
                "lw": 1.4,
            },
        )

    limb_rgb = palettes.limb_colors()
    handles = [
        Patch(fc=_tint(limb_rgb[limb], 0.55), ec=limb_rgb[limb], lw=1.4, label=limb)
        for limb in palettes.LIMBS
        if limb in limbs
    ]
    ax.legend(
        handles=handles,
        title="limb chain",
        loc="lower left",
        fontsize=fontsize,
        title_fontsize=fontsize,
        facecolor="white",
        edgecolor="none",
        framealpha=1.0,
    )

    max_depth = int(pos[:, 1].max())
    ax.set_xlim(pos[:, 0].min() - 0.6, pos[:, 0].max() + 0.6)
    ax.set_ylim(max_depth + 0.6, -0.6)  # depth grows downward
    ax.set_yticks(range(max_depth + 1))
    ax.set_ylabel("depth (bones from the pelvis)", color=ink)
    ax.set_xticks([])
    ax.grid(axis="y", color="#e6e6e6", lw=0.8, zorder=0)
    ax.tick_params(axis="y", length=0, colors=ink)
    for side in ("top", "right", "bottom", "left"):
        ax.spines[side].set_visible(False)
    # a note in the empty corner under the right leg (the deepest leg ends at depth 4)
    ax.text(
        pos[:, 0].max() + 0.55,
        max_depth,
        "index = row of pose [24, 3]\nand of joints [24, 3];\n"
        "a joint's rotation moves\nevery joint below it",
        ha="right",
        va="bottom",
        fontsize=fontsize - 0.5,
        color="#555555",
        linespacing=1.4,
        bbox={"fc": "white", "ec": "none", "pad": 2.0},
    )
    return ax


@register("kinematic_tree", title=KINEMATIC_TREE_TITLE)
def kinematic_tree(ctx: FigureContext) -> Figure:
    """SMPL's 24-joint tree as a tree diagram (10 x 6 inches)."""
    fig, ax = titled_axes((10, 6), KINEMATIC_TREE_TITLE, fontsize=13)
    plot_kinematic_tree(ax)
    return fig
