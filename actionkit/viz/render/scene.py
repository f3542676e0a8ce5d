"""A render's inputs, checked and gathered: mesh and colour checks, per-vertex and
per-joint colours, bones as segments, the style of an image (:class:`_Style`) and
the floor shadow, shared by both backends.
"""

from __future__ import annotations

import dataclasses

import numpy as np

SKIN = (0.89, 0.70, 0.58)  # a warm clay: reads as skin without pretending to be a texture
BONE_COLOR = (0.25, 0.25, 0.28)  # bones and joints when no per-joint colours apply
SHADOW = 0.82  # floor-shadow grey level, mixed with the background


def _rgb(color) -> np.ndarray:
    """A matplotlib colour spec or an RGB triple -> ``[3]`` floats in [0, 1]."""
    from matplotlib.colors import to_rgb

    return np.asarray(to_rgb(color), np.float64)


def _vertex_colors(colors, num_vertices: int, cmap, clim) -> np.ndarray | None:
    """``None``, ``[V, 3|4]`` RGB(A) (float in [0, 1] or uint8) or ``[V]`` scalars -> ``[V, 3]``."""
    if colors is None:
        return None
    c = np.asarray(colors)
    if c.ndim not in (1, 2) or len(c) != num_vertices or c.shape[1:] not in ((), (3,), (4,)):
        raise ValueError(
            f"colors: expected [{num_vertices}, 3] RGB or [{num_vertices}] scalars, got {c.shape}"
        )
    if c.ndim == 1:
        from ..palettes import scalar_colors

        vmin, vmax = (None, None) if clim is None else clim
        return scalar_colors(c, cmap=cmap, vmin=vmin, vmax=vmax)
    c = c[:, :3]
    return c / 255.0 if c.dtype == np.uint8 else np.clip(c.astype(np.float64), 0.0, 1.0)


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices: expected [V, 3], got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces: expected [F, 3] integer indices, got {f.shape} {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces: indices must lie in [0, {len(v)}), got [{f.min()}, {f.max()}]")
    return v, f.astype(np.int64)


def _bones(joints, parents) -> np.ndarray:
    """``[J, 3]``, parents -> ``[J-1, 2, 3]`` segments (parent, child) for the non-root joints."""
    child = np.array([j for j, p in enumerate(parents) if p >= 0], np.int64)
    parent = np.array([parents[j] for j in child], np.int64)
    return np.stack([joints[parent], joints[child]], axis=1)


def _joint_colors(num_joints: int, joint_colors) -> np.ndarray:
    if joint_colors is not None:
        c = np.asarray(joint_colors, np.float64)
        return np.broadcast_to(c if c.ndim == 2 else _rgb(joint_colors), (num_joints, 3))
    if num_joints == 24:  # SMPL: one hue family per limb, as in the skeleton figures
        from ..palettes import joint_colors as smpl_joint_colors

        return smpl_joint_colors()
    return np.broadcast_to(np.asarray(BONE_COLOR), (num_joints, 3))


@dataclasses.dataclass(frozen=True)
class _Style:
    """Everything about a render except the geometry and the camera."""

    window_size: tuple[int, int]
    background: np.ndarray  # [3]
    color: np.ndarray  # [3] the mesh's colour where no per-vertex colours are given
    opacity: float
    joint_radius: float  # metres
    floor: float | None  # floor height for the shadow, None for no shadow
    antialias: bool = True  # SSAA: about 2/3 of a render's time; off for quick previews


def _shadow(vertices, floor: float) -> np.ndarray:
    """``[V, 3]`` squashed onto ``y = floor`` by a light from above and a little behind."""
    s = np.array(vertices, np.float64)
    height = np.maximum(s[:, 1] - floor, 0.0)
    # the light is above, behind and to the body's right: the shadow falls in front and
    # to its left, where the front and three-quarter cameras see it beside the feet
    s[:, 2] += 0.25 * height
    s[:, 1] = floor - 1e-3  # just under the lowest point, so the feet stand on it
    return s


def _frame_points(vertices, joints, floor) -> np.ndarray:
    """All points a camera has to fit: ``[T, V, 3]`` (+ joints, + shadow) -> ``[N, 3]``."""
    pts = [np.asarray(vertices, np.float64).reshape(-1, 3)]
    if joints is not None:
        pts.append(np.asarray(joints, np.float64).reshape(-1, 3))
    if floor is not None:
        pts.append(_shadow(pts[0], floor))
    return np.concatenate(pts)
