"""The matplotlib fallback, for where pyvista cannot render: flat-shaded triangles
sorted back to front (painter's algorithm) on an Agg canvas, through the same
camera as pyvista's, so the silhouette is the same.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .scene import SHADOW, _bones, _shadow, _Style


def _render_matplotlib(
    v: np.ndarray,
    faces: np.ndarray,
    cam: Camera,
    style: _Style,
    *,
    colors=None,
    joints=None,
    parents=None,
    joint_colors=None,
) -> np.ndarray:
    """One frame with matplotlib's Agg: depth-sorted flat-shaded triangles (painter's algorithm)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure

    w, h = style.window_size
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor=tuple(style.background))
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    px = 72.0 / dpi  # one pixel in points

    if style.floor is not None:
        xy, _ = cam.project(_shadow(v, style.floor))
        grey = tuple(SHADOW * style.background)
        ax.add_collection(
            PolyCollection(xy[faces], facecolors=grey, edgecolors=grey, linewidths=px)
        )
    if style.opacity > 0 and len(faces):
        xy, z = cam.project(v)
        # two-sided Lambert at the vertices from a key light above-left of the camera (as
        # in the pyvista scene), averaged per face: smoother than one normal per face
        light = cam.direction + 0.6 * cam.up - 0.5 * cam.right
        light /= np.linalg.norm(light)
        shade = (0.3 + 0.7 * np.abs(_vertex_normals(v, faces) @ light))[faces].mean(1)
        base = style.color[None] if colors is None else colors[faces].mean(1)
        rgb = np.clip(base * shade[:, None], 0, 1)
        order = np.argsort(z[faces].mean(1), kind="stable")  # far first
        rgba = np.concatenate([rgb, np.full((len(rgb), 1), style.opacity)], axis=1)[order]
        # edges in the face colour close the hairline seams anti-aliasing leaves between faces
        ax.add_collection(PolyCollection(
            xy[faces][order], facecolors=rgba, edgecolors=rgba if style.opacity == 1 else "none",
            linewidths=px * 0.5,
        ))  # fmt: skip
    if joints is not None:
        jxy, _ = cam.project(joints)
        r_pt = style.joint_radius / cam.half_height * h / 2 * px  # radius in points
        if parents is not None:
            child = [j for j, p in enumerate(parents) if p >= 0]
            seg = jxy[_bones(np.arange(len(jxy)), parents)]
            lw = 0.9 * r_pt
            ax.add_collection(LineCollection(seg, colors=joint_colors[child], linewidths=lw))
        ax.scatter(*jxy.T, s=(2 * r_pt) ** 2, c=joint_colors, edgecolors="none", zorder=3)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3]
    return np.ascontiguousarray(_fit_size(img, h, w, style.background))


def _vertex_normals(v, faces) -> np.ndarray:
    """``[V, 3]``, ``[F, 3]`` -> ``[V, 3]`` unit normals: area-weighted sums of face normals."""
    tri = v[faces]  # [F, 3, 3]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length = 2 * area
    # normals[v] = sum over the faces f at v of n[f], one bincount per axis
    idx = faces.ravel()
    out = np.stack([np.bincount(idx, np.repeat(n[:, c], 3), len(v)) for c in range(3)], -1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def _fit_size(img, h, w, background) -> np.ndarray:
    """Crop or pad to exactly ``[h, w, 3]`` (figure sizes round to whole pixels)."""
    img = img[:h, :w]
    if img.shape[:2] != (h, w):
        out = np.empty((h, w, 3), np.uint8)
        out[:] = np.round(np.asarray(background) * 255).astype(np.uint8)
        out[: img.shape[0], : img.shape[1]] = img
        img = out
    return img
