"""Off-screen renders of body meshes as ``[H, W, 3]`` uint8 images.

pyvista (VTK, off-screen through EGL) draws the images; where it cannot start
(no OpenGL), :func:`render_mesh` says so in one warning and draws with
matplotlib instead (:func:`render_mesh_matplotlib`: flat-shaded, painter's
algorithm, slower, but the same camera and so the same silhouette).

Conventions: metres, Y up, the body faces +Z. A view is named (:data:`VIEWS`)
or given as ``(azimuth, elevation)`` in degrees: azimuth 0 looks at the body's
front from +Z, -90 at its right side from -X (so a body walking along +Z
walks left to right), elevation 90 looks down. The camera fits the points it
is given (the vertices, or the corners of ``bounds``), so every image is
framed without tuning, and a filmstrip or GIF fits all its frames at once:
one scale, one camera.

pyvista is imported on first use, not with the module: ``import actionkit``
stays light. One off-screen plotter is created (~0.3 s) and reused; its actors
are removed after each image and it is closed at exit (:func:`close_plotter`).

Used by the notebooks that show bodies; images go to ``plt.imshow`` or
``IPython.display``, and a figure function may return one as is.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import subprocess
import sys
import threading
import warnings
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from .._io import atomic_open, atomic_path

# named views: (azimuth, elevation) in degrees, see the module docstring
VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, 0.0),
    "side": (-90.0, 0.0),
    "back": (180.0, 0.0),
    "top": (0.0, 90.0),
    "three_quarter": (-40.0, 15.0),
}
SKIN = (0.89, 0.70, 0.58)  # a warm clay: reads as skin without pretending to be a texture
BONE_COLOR = (0.25, 0.25, 0.28)  # bones and joints when no per-joint colours apply
SHADOW = 0.82  # floor-shadow grey level, mixed with the background
FOV = 30.0  # vertical field of view of the perspective camera, degrees
BACKEND_ENV = "ACTIONKIT_RENDER_BACKEND"  # "matplotlib" forces the fallback

# pyvista reads this when it first imports VTK: without it VTK opens an X window
# and prints a warning to stderr where there is no display (and strict notebook
# re-runs compare stderr). Setting it here is too late if VTK is already loaded.
_EGL = {"VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow"}


def _pyvista():
    for k, v in _EGL.items():
        os.environ.setdefault(k, v)
    with warnings.catch_warnings():
        # pyvista imports pooch, which imports tqdm.auto; in a Jupyter kernel
        # without ipywidgets that warns on stderr (and strict nbval compares stderr)
        warnings.filterwarnings("ignore", message="IProgress not found")
        import pyvista

    return pyvista


# --- camera: shared by both backends ------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Camera:
    """Where the camera looks from, fitted to a set of points.

    Attributes:
      center: ``[3]`` focal point (the middle of the framed points, on screen).
      direction: ``[3]`` unit vector from ``center`` towards the camera.
      up: ``[3]`` unit screen-up vector, orthogonal to ``direction``.
      half_height: half the visible height at the focal plane, metres.
      depth: half the points' extent along ``direction``.
      aspect: image width / height.
      projection: ``"orthographic"`` or ``"perspective"``.
    """

    center: np.ndarray
    direction: np.ndarray
    up: np.ndarray
    half_height: float
    depth: float
    aspect: float
    projection: str = "orthographic"

    @property
    def right(self) -> np.ndarray:
        return np.cross(self.up, self.direction)

    @property
    def distance(self) -> float:
        """Camera-to-centre distance; perspective puts the nearest points on the fitted plane."""
        if self.projection == "orthographic":
            return 4.0 * (self.depth + self.half_height) + 1.0  # far enough to clip nothing
        return self.depth + self.half_height / np.tan(np.radians(FOV) / 2)

    @property
    def position(self) -> np.ndarray:
        return self.center + self.distance * self.direction

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """``[..., 3]`` -> (``[..., 2]`` screen coordinates in [-1, 1] inside the image
        (x right, y up), ``[...]`` depth towards the camera)."""
        p = np.asarray(points, np.float64) - self.center
        x, y, z = p @ self.right, p @ self.up, p @ self.direction
        if self.projection == "perspective":
            # the fitted plane (at distance - depth... ) shows half_height at its top edge
            s = 1.0 / ((self.distance - z) * np.tan(np.radians(FOV) / 2))
        else:
            s = 1.0 / self.half_height
        return np.stack([x * s / self.aspect, y * s], axis=-1), z


def view_angles(view) -> tuple[float, float]:
    """A named view or ``(azimuth, elevation)`` -> ``(azimuth, elevation)`` in degrees."""
    if isinstance(view, str):
        if view not in VIEWS:
            raise ValueError(f"view: expected one of {sorted(VIEWS)} or (azimuth, elevation), "
                             f"got {view!r}")  # fmt: skip
        return VIEWS[view]
    az, el = (float(a) for a in view)
    return az, el


def fit_camera(
    points, view="front", window_size=(600, 800), *, projection="orthographic", margin=0.05
) -> Camera:
    """A camera looking from ``view`` that fits ``points [N, 3]`` into the image.

    ``margin`` is the fraction of the image left free on the tighter side.
    """
    if projection not in ("orthographic", "perspective"):
        raise ValueError(
            f"projection: expected 'orthographic' or 'perspective', got {projection!r}"
        )
    points = np.asarray(points, np.float64).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise ValueError("points: expected finite coordinates")
    az, el = np.radians(view_angles(view))
    direction = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    # d(direction)/d(elevation): screen-up that stays defined looking straight down
    up = np.array([-np.sin(el) * np.sin(az), np.cos(el), -np.sin(el) * np.cos(az)])
    right = np.cross(up, direction)
    coords = points @ np.stack([right, up, direction], axis=1)  # [N, 3]
    lo, hi = coords.min(0), coords.max(0)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    aspect = window_size[0] / window_size[1]
    half_height = max(half[1], half[0] / aspect, 1e-3) / (1.0 - 2 * margin)
    center = mid[0] * right + mid[1] * up + mid[2] * direction
    return Camera(center, direction, up, float(half_height), float(half[2]), aspect, projection)


# --- inputs --------------------------------------------------------------------------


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
        from .palettes import scalar_colors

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
        from .palettes import joint_colors as smpl_joint_colors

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


# --- the pyvista backend -------------------------------------------------------------


_PLOTTER = None
_LOCK = threading.RLock()  # one plotter, so one render at a time
_BUSY: list[bool] = []  # non-empty while a frame iterator holds the plotter


def close_plotter() -> None:
    """Close the shared off-screen plotter (a new one is made on the next render)."""
    global _PLOTTER
    with _LOCK:
        if _PLOTTER is not None:
            _PLOTTER.close()
            _PLOTTER = None


def _set_antialias(pl, on: bool) -> None:
    """Switch the shared plotter's SSAA, only when it changes (switching costs a pass)."""
    if getattr(pl, "_actionkit_ssaa", True) != on:
        if on:
            pl.enable_anti_aliasing("ssaa")
        else:
            pl.disable_anti_aliasing()
        pl._actionkit_ssaa = on


def _plotter(window_size):
    """The shared plotter, resized to ``window_size``; created on first use."""
    global _PLOTTER
    if _PLOTTER is None:
        pv = _pyvista()
        pl = pv.Plotter(off_screen=True, window_size=list(window_size), lighting="none")
        # soft light: a key light above-left of the camera, a fill, a rim from behind;
        # camera lights move with the camera, so every view is lit the same way
        # (positions in the camera's frame: x right, y up, z towards the viewer)
        for pos, intensity in (((-1, 1.2, 1.5), 0.9), ((1.5, 0.3, 1), 0.45), ((0.3, 1, -1.5), 0.4)):
            pl.add_light(pv.Light(position=pos, light_type="camera light", intensity=intensity))
        pl.enable_anti_aliasing("ssaa")  # MSAA changes nothing on EGL off-screen buffers here
        pl.enable_depth_peeling(number_of_peels=8)  # correct order for a see-through body
        if not _PLOTTER_CLOSED_AT_EXIT:
            atexit.register(close_plotter)
            _PLOTTER_CLOSED_AT_EXIT.append(True)
        _PLOTTER = pl
    elif tuple(_PLOTTER.window_size) != tuple(window_size):
        _PLOTTER.window_size = list(window_size)
    return _PLOTTER


_PLOTTER_CLOSED_AT_EXIT: list[bool] = []


def _set_camera(pl, cam: Camera) -> None:
    pl.camera.position = tuple(cam.position)
    pl.camera.focal_point = tuple(cam.center)
    pl.camera.up = tuple(cam.up)
    if cam.projection == "orthographic":
        pl.camera.enable_parallel_projection()
        pl.camera.parallel_scale = cam.half_height
    else:
        pl.camera.disable_parallel_projection()
        pl.camera.view_angle = FOV


def _poly(pv, vertices, faces):
    cells = np.hstack([np.full((len(faces), 1), 3, np.int64), faces]).ravel()
    return pv.PolyData(np.asarray(vertices, np.float64), cells)


def _render_pyvista(
    vertices: Iterable[np.ndarray],
    faces: np.ndarray,
    cam: Camera,
    style: _Style,
    *,
    colors: np.ndarray | None = None,
    joints: Iterable[np.ndarray] | None = None,
    parents: Sequence[int] | None = None,
    joint_colors: np.ndarray | None = None,
) -> Iterator[np.ndarray]:
    """Render each ``[V, 3]`` of ``vertices`` (and ``[J, 3]`` of ``joints``) with one camera.

    The mesh actor is made once; later frames only move its points (the
    smooth-shading normals are a pipeline stage and follow).
    """
    pv = _pyvista()
    with _LOCK:
        if _BUSY:  # the same thread, inside another frame iterator: it would redraw our scene
            raise RuntimeError("render: one pyvista frame iterator at a time; finish or close "
                               "the other one first")  # fmt: skip
        _BUSY.append(True)
        pl = _plotter(style.window_size)
        pl.set_background(tuple(style.background))
        _set_antialias(pl, style.antialias)
        actors, skeleton = [], []
        mesh = shadow = None
        joints = iter(joints) if joints is not None else None
        try:
            for k, v in enumerate(vertices):
                if k == 0:
                    if style.opacity > 0:
                        mesh = _poly(pv, v, faces)
                        kw = dict(color=tuple(style.color))
                        if colors is not None:
                            mesh.point_data["rgb"] = colors
                            kw = dict(scalars="rgb", rgb=True)
                        actors.append(pl.add_mesh(
                            mesh, smooth_shading=True, opacity=style.opacity, ambient=0.2,
                            diffuse=0.85, specular=0.1, specular_power=12, render=False, **kw,
                        ))  # fmt: skip
                    if style.floor is not None:
                        shadow = _poly(pv, _shadow(v, style.floor), faces)
                        grey = SHADOW * style.background  # darker than the background, same hue
                        actors.append(
                            pl.add_mesh(shadow, color=tuple(grey), lighting=False, render=False)
                        )
                    _set_camera(pl, cam)
                else:
                    if mesh is not None:
                        mesh.points = np.asarray(v, np.float64)
                    if shadow is not None:
                        shadow.points = _shadow(v, style.floor)
                for a in skeleton:  # last frame's joints and bones
                    pl.remove_actor(a, render=False)
                skeleton = []
                if joints is not None:
                    skeleton = _add_skeleton(pv, pl, next(joints), parents, joint_colors, style)
                pl.renderer.reset_camera_clipping_range()  # near/far planes around what is drawn
                pl.render()  # after moving the camera or points, before the screenshot
                yield np.ascontiguousarray(pl.screenshot(return_img=True)[..., :3])
        finally:  # also when the consumer stops early: the next render starts from an empty scene
            for a in actors + skeleton:
                pl.remove_actor(a, render=False)
            _BUSY.clear()


def _add_skeleton(pv, pl, joints, parents, colors, style: _Style) -> list:
    """Spheres at ``joints [J, 3]`` and tubes along the bones; returns the actors."""
    joints = np.asarray(joints, np.float64)
    r = style.joint_radius
    balls = pv.PolyData(joints)
    balls.point_data["rgb"] = colors
    sphere = pv.Sphere(radius=r, theta_resolution=20, phi_resolution=20)
    kw = dict(scalars="rgb", rgb=True, smooth_shading=True, ambient=0.3, specular=0.2, render=False)
    actors = [pl.add_mesh(balls.glyph(geom=sphere, scale=False, orient=False), **kw)]
    child = np.array([j for j, p in enumerate(parents or ()) if p >= 0], np.int64)
    seg = _bones(joints, parents) if len(child) else np.zeros((0, 2, 3))  # [B, 2, 3]
    keep = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1) > 1e-9  # a tube needs a length
    seg, child = seg[keep], child[keep]
    if len(seg):
        lines = pv.PolyData(seg.reshape(-1, 3))
        lines.lines = np.column_stack(
            [np.full(len(seg), 2), np.arange(0, 2 * len(seg), 2), np.arange(1, 2 * len(seg), 2)]
        ).ravel()
        lines.point_data["rgb"] = np.repeat(colors[child], 2, axis=0)  # a bone takes its child's
        actors.append(pl.add_mesh(lines.tube(radius=0.45 * r, n_sides=14), **kw))
    return actors


# --- the matplotlib fallback ---------------------------------------------------------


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


# --- backend choice ------------------------------------------------------------------

_PROBE = """
import numpy as np, pyvista as pv
pl = pv.Plotter(off_screen=True, window_size=(32, 32))
pl.add_mesh(pv.Sphere(), color="black")
img = pl.screenshot(return_img=True)
pl.close()
assert (img[..., :3] < 128).any(), "the probe render came back blank"
"""


_BACKEND: tuple[bool, str] | None = None  # the cached answer of render_backend_available


def render_backend_available() -> tuple[bool, str]:
    """Whether pyvista can render off-screen here, and why not: ``(ok, reason)``.

    Tried once per process, in a child process: a missing OpenGL can abort the
    process that tries it, and a notebook kernel should survive that. Set
    ``ACTIONKIT_RENDER_BACKEND=matplotlib`` to skip pyvista altogether.
    """
    global _BACKEND
    if _BACKEND is None:
        _BACKEND = _probe()
    return _BACKEND


def _probe() -> tuple[bool, str]:
    if os.environ.get(BACKEND_ENV, "").lower() == "matplotlib":
        return False, f"{BACKEND_ENV}=matplotlib"
    try:
        import importlib.util

        if importlib.util.find_spec("pyvista") is None:
            return False, "pyvista is not installed"
        env = {**_EGL, **os.environ}
        res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                             text=True, timeout=120)  # fmt: skip
    except (OSError, subprocess.SubprocessError) as err:
        return False, f"could not run the pyvista probe: {err}"
    if res.returncode != 0:
        lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
        return False, f"pyvista off-screen render failed: {lines[-1] if lines else res.returncode}"
    return True, "pyvista off-screen rendering works"


def _choose_backend(backend, window_size) -> str:
    """``"pyvista"`` where asked for or where it works, else ``"matplotlib"`` (warned once)."""
    global _BACKEND
    if backend not in (None, "pyvista", "matplotlib"):
        raise ValueError(f"backend: expected 'pyvista', 'matplotlib' or None, got {backend!r}")
    if backend == "matplotlib":
        return backend
    ok, reason = render_backend_available() if backend is None else (True, "")
    if ok:
        try:
            with _LOCK:
                if _PLOTTER is None:  # make it now, so a failure can still fall back
                    _plotter(window_size)
            return "pyvista"
        except Exception as err:  # the probe passed, yet this process cannot make a plotter
            if backend == "pyvista":
                raise
            ok, reason = _BACKEND = False, f"pyvista failed: {type(err).__name__}: {err}"
    if not _WARNED:
        _WARNED.append(True)
        warnings.warn(f"render: pyvista unavailable ({reason}); drawing with matplotlib",
                      RuntimeWarning, stacklevel=4)  # fmt: skip
    return "matplotlib"


_WARNED: list[bool] = []  # the fallback is announced once per process


# --- public API ----------------------------------------------------------------------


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


def frame_indices(num_frames: int, frames) -> np.ndarray:
    """``frames`` as indices into ``num_frames``: a count -> evenly spaced, first and last kept."""
    if np.ndim(frames) == 0:
        k = int(frames)
        if k < 1:
            raise ValueError(f"frames: expected a count >= 1, got {k}")
        return np.unique(np.round(np.linspace(0, num_frames - 1, min(k, num_frames))).astype(int))
    idx = np.asarray(frames, np.int64)
    if idx.ndim != 1 or not len(idx) or idx.min() < -num_frames or idx.max() >= num_frames:
        raise ValueError(f"frames: expected indices in [0, {num_frames}), got {frames}")
    return idx % num_frames


def _strip_translation(vertices, joints):
    """Move every frame so its root (joint 0, else the vertex mean) keeps frame 0's x and z."""
    ref = joints[:, 0] if joints is not None else vertices.mean(1)  # [T, 3]
    shift = ref - ref[:1]
    shift[:, 1] = 0.0  # vertical motion (a jump, a crouch) stays
    return vertices - shift[:, None], None if joints is None else joints - shift[:, None]


def _motion_job(vertices, faces, frames, keep_translation, joints, kwargs) -> _Job:
    v = np.asarray(vertices, np.float64)
    if v.ndim != 3:
        raise ValueError(f"vertices: expected [T, V, 3], got {v.shape}")
    idx = frame_indices(len(v), frames)
    v = v[idx]
    j = None if joints is None else np.asarray(joints, np.float64)[idx]
    if not keep_translation:
        v, j = _strip_translation(v, j)
    return _job(v, faces, joints=j, **kwargs)


def render_filmstrip(
    vertices, faces, *, frames=5, keep_translation: bool = True, joints=None, view="side",
    **kwargs,
) -> np.ndarray:  # fmt: skip
    """Frames of a motion side by side: ``[H, k * W, 3]`` uint8, one camera for all.

    Args:
      vertices: ``[T, V, 3]``.
      frames: how many frames (evenly spaced, first and last included), or their indices.
      keep_translation: ``True`` shows the body moving through one fixed frame;
        ``False`` moves each frame back to frame 0's place on the floor (x, z).
      joints: ``[T, J, 3]`` to draw the skeleton too.
      view: as in :func:`render_mesh` (default ``"side"``: a walk along +Z goes
        left to right). Other ``kwargs`` are :func:`render_mesh`'s.
    """
    job = _motion_job(vertices, faces, frames, keep_translation, joints, kwargs)
    return np.concatenate(list(job.frames(job.camera(view))), axis=1)


def save_gif(frames, path, fps: float = 30, *, loop: int = 0):
    """Write ``frames`` (``[T, H, W, 3]`` uint8, or an iterable of ``[H, W, 3]``) as a GIF.

    Frames are streamed to Pillow, so an iterator is never held in memory at
    once; the file appears atomically. GIF stores delays in 1/100 s, so 30 fps
    plays at 1/0.03 = 33 fps; Pillow also merges identical consecutive frames
    into one longer frame. Returns the path.
    """
    from pathlib import Path

    from PIL import Image

    if fps <= 0:
        raise ValueError(f"fps: expected > 0, got {fps}")
    it = iter(frames)
    first = next(it, None)
    if first is None:
        raise ValueError("frames: expected at least one frame")

    def image(a):
        a = np.asarray(a)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[-1] not in (3, 4):
            raise ValueError(f"frames: expected [H, W, 3] uint8 images, got {a.shape} {a.dtype}")
        return Image.fromarray(np.ascontiguousarray(a[..., :3]))

    path = Path(path)
    with atomic_open(path, "wb") as fh:
        image(first).save(fh, format="GIF", save_all=True, append_images=(image(a) for a in it),
                          duration=round(1000 / fps), loop=loop, optimize=False)  # fmt: skip
    return path


def video_available() -> bool:
    """Whether MP4 output works here (it needs the optional ``imageio-ffmpeg``)."""
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("imageio", "imageio_ffmpeg"))


def save_mp4(frames, path, fps: float = 30):
    """Write ``frames`` (``[T, H, W, 3]`` uint8 or an iterable) as an H.264 MP4, atomically.

    Needs ``imageio-ffmpeg`` (not a dependency of the kit); raises ImportError without it.
    """
    from pathlib import Path

    if not video_available():
        raise ImportError("save_mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                          "save_gif needs nothing extra")  # fmt: skip
    import imageio

    path = Path(path)
    with atomic_path(path) as tmp, imageio.get_writer(tmp, fps=fps, format="FFMPEG",
                                                       macro_block_size=1) as w:  # fmt: skip
        for f in frames:
            w.append_data(np.asarray(f, np.uint8))
    return path


def render_motion_gif(
    vertices, faces, path, fps: float = 30, *, stride: int = 1, keep_translation: bool = True,
    joints=None, view="side", **kwargs,
):  # fmt: skip
    """Render ``vertices [T, V, 3]`` (every ``stride``-th frame) to a GIF (or ``.mp4``).

    One camera fits the whole motion. Frames are rendered while the file is
    written, never all held at once. ``fps`` is the motion's rate; the file
    plays at ``fps / stride`` so it lasts as long as the motion. Other
    arguments as in :func:`render_filmstrip`. Returns the path.
    """
    from pathlib import Path

    num = len(vertices)
    job = _motion_job(vertices, faces, np.arange(0, num, int(stride)), keep_translation, joints,
                      kwargs)  # fmt: skip
    frames = job.frames(job.camera(view))
    save = save_mp4 if Path(path).suffix.lower() == ".mp4" else save_gif
    return save(frames, path, fps / stride)


def crop_whitespace(img, pad: int = 8, background=None) -> np.ndarray:
    """Crop ``img [H, W, C]`` to what differs from ``background`` (default: its top-left
    pixel), leaving ``pad`` pixels around where the image has them. A blank image is
    returned whole."""
    img = np.asarray(img)
    bg = img[0, 0] if background is None else np.round(_rgb(background) * 255)
    mask = np.any(img[..., : len(bg)] != np.asarray(bg, img.dtype), axis=-1)
    if not mask.any():
        return img
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, img.shape[0])
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, img.shape[1])
    return img[r0:r1, c0:c1]


def show_images(images, titles=None, *, ncols: int | None = None, width: float = 3.2, fig=None):
    """Show rendered images side by side with matplotlib (for notebooks).

    ``images``: a sequence of ``[H, W, 3]`` uint8; ``titles``: one string each.
    Returns the matplotlib Figure (pyplot's, so notebooks display it inline).
    """
    import matplotlib.pyplot as plt

    images = list(images)
    ncols = ncols or len(images)
    nrows = -(-len(images) // ncols)
    aspect = images[0].shape[0] / images[0].shape[1]
    if fig is None:
        fig = plt.figure(figsize=(width * ncols, width * aspect * nrows + 0.3 * nrows))
    for i, img in enumerate(images):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        ax.imshow(img)
        ax.set_axis_off()
        if titles is not None:
            ax.set_title(titles[i], fontsize=10)
    fig.tight_layout()
    return fig
