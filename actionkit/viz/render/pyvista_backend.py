"""The pyvista backend: one shared off-screen plotter (VTK through EGL), created on
first use, reused under a lock and closed at exit (:func:`close_plotter`), and the
frame iterator that draws a mesh, its shadow and its skeleton with it. pyvista is
imported on first use, not with this module. This module owns the plotter's state.
"""

from __future__ import annotations

import atexit
import os
import threading
import warnings
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from .camera import FOV, Camera
from .scene import SHADOW, _bones, _shadow, _Style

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
