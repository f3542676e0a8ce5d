"""Still images of one mesh: a render call's inputs checked into a job (:class:`_Job`)
that fits one camera and hands its frames to the chosen backend; :func:`render_mesh`,
:func:`render_mesh_matplotlib` and :func:`render_views` (several views, one scale).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np

from .backends import _choose_backend
from .camera import Camera, fit_camera
from .matplotlib_backend import _render_matplotlib
from .pyvista_backend import _render_pyvista
from .scene import SKIN, _check_mesh, _frame_points, _joint_colors, _rgb, _Style, _vertex_colors


@dataclasses.dataclass
class _Job:
    """One render call's checked inputs: ``[T, V, 3]`` frames, colours, joints and style."""

    vertices: np.ndarray  # [T, V, 3]
    faces: np.ndarray  # [F, 3]
    colors: np.ndarray | None  # [V, 3]
    joints: np.ndarray | None  # [T, J, 3]
    parents: tuple[int, ...] | None
    joint_colors: np.ndarray | None  # [J, 3]
    style: _Style
    projection: str
    bounds: np.ndarray | None  # [2, 3]
    margin: float
    backend: str

    def camera(self, view) -> Camera:
        """A camera from ``view`` that fits every frame (or ``bounds``)."""
        if self.bounds is not None:
            points = np.stack(np.meshgrid(*self.bounds.T, indexing="ij"), -1).reshape(-1, 3)
        else:
            points = _frame_points(self.vertices, self.joints, self.style.floor)
        return fit_camera(points, view, self.style.window_size, projection=self.projection,
                          margin=self.margin)  # fmt: skip

    def frames(self, cam: Camera) -> Iterator[np.ndarray]:
        """Render every frame with ``cam``: ``[H, W, 3]`` uint8 each, lazily."""
        kw = dict(colors=self.colors, parents=self.parents, joint_colors=self.joint_colors)
        if self.backend == "pyvista":
            yield from _render_pyvista(self.vertices, self.faces, cam, self.style,
                                       joints=self.joints, **kw)  # fmt: skip
            return
        for t, v in enumerate(self.vertices):
            j = None if self.joints is None else self.joints[t]
            yield _render_matplotlib(v, self.faces, cam, self.style, joints=j, **kw)


def _job(
    vertices,
    faces,
    *,
    colors=None,
    joints=None,
    parents=None,
    show_mesh_opacity: float | None = None,
    window_size: tuple[int, int] = (600, 800),
    background="white",
    color=SKIN,
    cmap="sequential",
    clim=None,
    projection: str = "orthographic",
    bounds=None,
    margin: float = 0.05,
    floor: bool | float = False,
    joint_radius: float | None = None,
    joint_colors=None,
    backend: str | None = None,
    antialias: bool = True,
) -> _Job:
    """Check and gather a render's inputs; ``vertices`` is ``[V, 3]`` or ``[T, V, 3]``."""
    v = np.asarray(vertices, np.float64)
    if v.ndim == 2:
        v = v[None]
    if v.ndim != 3 or v.shape[-1] != 3:
        raise ValueError(f"vertices: expected [V, 3] or [T, V, 3], got {np.shape(vertices)}")
    _, faces = _check_mesh(v[0], faces)
    if not np.isfinite(v).all():
        raise ValueError("vertices: expected finite coordinates")
    colors = _vertex_colors(colors, v.shape[1], cmap, clim)
    if parents is not None and joints is None:
        raise ValueError("parents: given without joints")
    if joints is not None:
        joints = np.asarray(joints, np.float64)
        joints = joints[None] if joints.ndim == 2 else joints
        if joints.ndim != 3 or joints.shape[-1] != 3 or len(joints) != len(v):
            raise ValueError(f"joints: expected [{len(v)}, J, 3] to match the vertices, "
                             f"got {joints.shape}")  # fmt: skip
        if parents is not None:
            parents = tuple(int(p) for p in parents)
            if len(parents) != joints.shape[1]:
                raise ValueError(f"parents: expected {joints.shape[1]} entries, got {len(parents)}")
        joint_colors = np.asarray(_joint_colors(joints.shape[1], joint_colors), np.float64)
    if show_mesh_opacity is None:
        show_mesh_opacity = 0.35 if joints is not None else 1.0
    if not 0 <= show_mesh_opacity <= 1:
        raise ValueError(f"show_mesh_opacity: expected a value in [0, 1], got {show_mesh_opacity}")
    w, h = (int(s) for s in window_size)
    if w < 1 or h < 1:
        raise ValueError(f"window_size: expected (width, height) >= 1, got {window_size}")
    if floor is True:
        floor = float(v[..., 1].min())
    if bounds is not None:
        bounds = np.asarray(bounds, np.float64)
        if bounds.shape != (2, 3):
            raise ValueError(f"bounds: expected [2, 3] (lower, upper corner), got {bounds.shape}")
    if joint_radius is None:  # ~2.5 cm on a 1.7 m body
        joint_radius = 0.015 * max(float(np.ptp(v[..., 1], axis=-1).max()), 0.1)
    style = _Style(
        window_size=(w, h),
        background=_rgb(background),
        color=_rgb(color),
        opacity=float(show_mesh_opacity),
        joint_radius=float(joint_radius),
        floor=None if floor is False or floor is None else float(floor),
        antialias=bool(antialias),
    )
    return _Job(v, faces, colors, joints, parents, joint_colors, style, projection, bounds,
                float(margin), _choose_backend(backend, (w, h)))  # fmt: skip


def render_mesh(
    vertices,
    faces,
    *,
    colors=None,
    joints=None,
    parents=None,
    show_mesh_opacity: float | None = None,
    view="front",
    window_size: tuple[int, int] = (600, 800),
    background="white",
    color=SKIN,
    cmap="sequential",
    clim: tuple[float, float] | None = None,
    projection: str = "orthographic",
    bounds=None,
    margin: float = 0.05,
    floor: bool | float = False,
    joint_radius: float | None = None,
    joint_colors=None,
    backend: str | None = None,
    antialias: bool = True,
) -> np.ndarray:
    """Render one mesh, optionally with its skeleton: ``[H, W, 3]`` uint8.

    Args:
      vertices: ``[V, 3]`` positions, metres, Y up, the body facing +Z.
      faces: ``[F, 3]`` vertex indices.
      view: a name in :data:`VIEWS` or ``(azimuth, elevation)`` in degrees.

    Keyword args (shared by every ``render_*`` function):
      colors: ``[V, 3]`` RGB in [0, 1] (or uint8), or ``[V]`` scalars coloured
        by ``cmap`` over ``clim`` (default: the values' range). Default: ``color``.
      color: the mesh colour without ``colors`` (default :data:`SKIN`).
      cmap: ``"sequential"``, ``"diverging"`` or ``[n, 3]`` colours
        (:func:`actionkit.viz.palettes.scalar_colors`).
      joints: ``[J, 3]`` drawn as spheres; with ``parents`` (``J`` ints, -1 at
        the root) the bones too, as tubes. SMPL's 24 joints get the kit's limb
        colours (:func:`actionkit.viz.palettes.joint_colors`), others ``joint_colors``.
      show_mesh_opacity: the mesh's opacity in [0, 1]; default 0.35 with
        joints (the skeleton shows through), else 1; 0 draws no mesh.
      window_size: ``(W, H)`` pixels; the image is ``[H, W, 3]``. Default (600, 800).
      background: any matplotlib colour (default ``"white"``).
      projection: ``"orthographic"`` (true proportions, default) or ``"perspective"``.
      bounds: ``[2, 3]`` lower and upper corner of a box to frame instead of
        the vertices: images rendered with the same ``bounds`` share one scale.
      margin: fraction of the image left free at each side of the tighter axis.
      floor: ``True`` for a shadow on the floor under the lowest vertex, or
        the floor height in metres.
      joint_radius: sphere radius in metres (default 1.5% of the body's height).
      joint_colors: ``[J, 3]`` or one colour for joints and bones (a bone takes its child's).
      backend: ``"pyvista"``, ``"matplotlib"`` or ``None``: pyvista where it works.
      antialias: supersampling (default on). It is about two thirds of a render's
        time; a live view turns it off while the camera is dragged.
    """
    job = _job(
        vertices, faces, colors=colors, joints=joints, parents=parents,
        show_mesh_opacity=show_mesh_opacity, window_size=window_size, background=background,
        color=color, cmap=cmap, clim=clim, projection=projection, bounds=bounds, margin=margin,
        floor=floor, joint_radius=joint_radius, joint_colors=joint_colors, backend=backend,
        antialias=antialias,
    )  # fmt: skip
    if len(job.vertices) != 1:
        raise ValueError(f"vertices: expected [V, 3], got {np.shape(vertices)}")
    return _first(job.frames(job.camera(view)))


def _first(frames: Iterator[np.ndarray]) -> np.ndarray:
    """The first frame; closes the generator now, so the plotter is free again."""
    try:
        return next(frames)
    finally:
        frames.close()


def render_mesh_matplotlib(vertices, faces, *, view="front", **kwargs) -> np.ndarray:
    """:func:`render_mesh` drawn by matplotlib (no OpenGL needed): ``[H, W, 3]`` uint8.

    Flat-shaded triangles sorted back to front (painter's algorithm), the same
    camera as pyvista's; joints and bones are drawn over the mesh, not inside
    it. About 0.2 s for 27k faces at 600 x 800, twice pyvista's time.
    """
    return render_mesh(vertices, faces, view=view, **{**kwargs, "backend": "matplotlib"})


def render_views(
    vertices, faces, views=("front", "side", "back"), *, ncols: int | None = None, **kwargs
) -> np.ndarray:
    """One mesh from several views as a grid: ``[rows * H, ncols * W, 3]`` uint8.

    All views share one scale (the largest any of them needs), so sizes can be
    compared across panels. ``ncols`` defaults to one row; ``kwargs`` are
    :func:`render_mesh`'s.
    """
    from skimage.util import montage

    views = list(views)
    if not views:
        raise ValueError("views: expected at least one view")
    job = _job(vertices, faces, **kwargs)
    cams = [job.camera(vw) for vw in views]
    scale = max(c.half_height for c in cams)
    images = np.stack([_first(job.frames(dataclasses.replace(c, half_height=scale))) for c in cams])
    ncols = len(views) if ncols is None else int(ncols)
    fill = tuple(np.round(job.style.background * 255))
    grid = (-(-len(views) // ncols), ncols)
    return montage(images, fill=fill, grid_shape=grid, channel_axis=-1).astype(np.uint8)
