"""Renders: size, framing, colours, views, overlays, strips, GIFs, determinism, fallback."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh
from numerics import assert_near
from PIL import Image

from actionkit.viz import render

pyvista_ok, pyvista_reason = render.render_backend_available()
needs_pyvista = pytest.mark.skipif(not pyvista_ok, reason=pyvista_reason)

SIZE = (120, 160)  # (W, H): small, the tests are about geometry not detail
EXTENTS = (0.4, 1.7, 0.2)  # a body-sized ellipsoid: tall, twice as wide as it is deep


@pytest.fixture(scope="module")
def body():
    """An ellipsoid with the body's proportions: vertices ``[642, 3]``, faces ``[1280, 3]``."""
    m = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(m.vertices) * np.array(EXTENTS) / 2 + [0, 0.85, 0], np.asarray(m.faces)


def silhouette(img, tol=12):
    """``[H, W]`` bool: pixels that differ from the white background."""
    return np.any(np.abs(img.astype(int) - 255) > tol, axis=-1)


def bbox(mask):
    """(rows, cols) extent of the True pixels."""
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    return rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1


@needs_pyvista
def test_size_dtype_and_framing(body):
    img = render.render_mesh(*body, window_size=SIZE, backend="pyvista")
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    mask = silhouette(img)
    assert mask.mean() > 0.15
    h, w = bbox(mask)
    # the camera fits the height: 5% margin top and bottom; width in proportion
    assert 0.85 * SIZE[1] <= h <= 0.95 * SIZE[1]
    aspect = EXTENTS[0] / EXTENTS[1]
    assert_near(w / h, aspect, atol=0.15 * aspect,
                why="a silhouette's bounding box in whole pixels, edges shaded: 15 %")  # fmt: skip
    rows, cols = np.nonzero(mask)
    centred = "the camera centres the body: the silhouette's centroid within 3 px"
    assert_near(cols.mean(), SIZE[0] / 2, atol=3, why=centred)
    assert_near(rows.mean(), SIZE[1] / 2, atol=3, why=centred)


@needs_pyvista
def test_views_differ_and_match_their_angles(body):
    front = render.render_mesh(*body, window_size=SIZE, view="front")
    side = render.render_mesh(*body, window_size=SIZE, view="side")
    _, w_front = bbox(silhouette(front))
    _, w_side = bbox(silhouette(side))
    assert_near(w_front / w_side, EXTENTS[0] / EXTENTS[2], atol=0.15 * EXTENTS[0] / EXTENTS[2],
                why="widths of silhouettes in whole pixels, edges shaded: 15 %")  # fmt: skip
    assert np.array_equal(render.render_mesh(*body, window_size=SIZE, view=(-90, 0)), side)
    top = render.render_mesh(*body, window_size=SIZE, view="top")
    assert bbox(silhouette(top))[0] < 0.5 * SIZE[1]  # from above the tall body is short
    with pytest.raises(ValueError, match="view"):
        render.render_mesh(*body, view="diagonal")


@needs_pyvista
def test_vertex_colours_appear_on_the_right_side(body):
    v, f = body
    colors = np.where(v[:, :1] > 0, [[0.9, 0.1, 0.1]], [[0.1, 0.2, 0.9]])  # body's left red
    img = render.render_mesh(v, f, colors=colors, window_size=SIZE).astype(int)
    red = (img[..., 0] > img[..., 2] + 60) & silhouette(img)
    blue = (img[..., 2] > img[..., 0] + 60) & silhouette(img)
    assert red.sum() > 300 and blue.sum() > 300
    # the body's left (+x) is on the image's right when it faces the camera
    assert np.nonzero(red)[1].mean() > np.nonzero(blue)[1].mean() + 10


@needs_pyvista
def test_scalar_colours_follow_the_ramp(body):
    v, f = body
    img = render.render_mesh(v, f, colors=v[:, 1], window_size=SIZE).astype(float)
    lum = img.mean(-1)
    rows = np.nonzero(silhouette(img.astype(np.uint8)))[0]
    top, bottom = rows.min(), rows.max()
    # the sequential ramp runs dark (low) to light (high): the head end is lighter
    head, feet = lum[top + 10 : top + 30, 55:65], lum[bottom - 30 : bottom - 10, 55:65]
    assert head.mean() > feet.mean() + 60


@needs_pyvista
def test_skeleton_overlay(body):
    v, f = body
    joints = np.array([[0, 0.3, 0], [0, 0.85, 0], [0, 1.4, 0], [0.1, 1.2, 0.05]])
    parents = [-1, 0, 1, 1]
    plain = render.render_mesh(v, f, window_size=SIZE)
    over = render.render_mesh(v, f, joints=joints, parents=parents, window_size=SIZE)
    assert (plain != over).any(-1).mean() > 0.1  # see-through mesh, bones inside
    bones = render.render_mesh(v, f, joints=joints, parents=parents, show_mesh_opacity=0,
                               window_size=SIZE, joint_colors=(1, 0, 0))  # fmt: skip
    mask = silhouette(bones)
    assert 0.005 < mask.mean() < 0.1  # only the thin skeleton
    assert (bones[mask][:, 0].astype(int) - bones[mask][:, 2] > 40).mean() > 0.8  # red
    with pytest.raises(ValueError, match="parents"):
        render.render_mesh(v, f, joints=joints, parents=[-1, 0])


@needs_pyvista
def test_deterministic_and_no_leaks(body):
    import pyvista as pv

    a = render.render_mesh(*body, window_size=SIZE)
    n_plotters = len(pv.plotting.plotter._ALL_PLOTTERS)
    render.render_mesh(*body, window_size=(100, 100), view="side", floor=True,
                       joints=np.zeros((2, 3)), parents=[-1, 0])  # fmt: skip
    frames = render.render_filmstrip(np.stack([body[0]] * 3), body[1], window_size=SIZE)
    assert frames.shape == (SIZE[1], 3 * SIZE[0], 3)
    b = render.render_mesh(*body, window_size=SIZE)
    assert np.array_equal(a, b)  # same input, same pixels, whatever was drawn in between
    assert len(pv.plotting.plotter._ALL_PLOTTERS) == n_plotters  # one plotter, reused
    assert len(render.pyvista_backend._PLOTTER.renderer.actors) == 0  # nothing left in its scene


@needs_pyvista
def test_antialias_off_is_a_cheaper_preview(body):
    smooth = render.render_mesh(*body, window_size=SIZE)
    rough = render.render_mesh(*body, window_size=SIZE, antialias=False)
    assert rough.shape == smooth.shape and not np.array_equal(rough, smooth)
    # the same silhouette, only the edges differ
    a, b = silhouette(smooth), silhouette(rough)
    assert (a ^ b).mean() < 0.03 and b.mean() > 0.05  # measured 1.5 %: edge pixels
    assert np.array_equal(render.render_mesh(*body, window_size=SIZE), smooth)  # switched back


@needs_pyvista
def test_bounds_give_one_scale(body):
    v, f = body
    bounds = np.array([[-0.5, 0, -0.5], [0.5, 1.8, 0.5]])
    big = render.render_mesh(v, f, bounds=bounds, window_size=SIZE)
    small = render.render_mesh(v * [1, 0.5, 1], f, bounds=bounds, window_size=SIZE)
    h_big, h_small = bbox(silhouette(big))[0], bbox(silhouette(small))[0]
    assert_near(
        h_small / h_big,
        0.5,
        atol=0.05,
        why="heights of silhouettes in whole pixels (~70 and ~140 px), edges shaded",
    )


@needs_pyvista
def test_perspective_fits_too(body):
    img = render.render_mesh(
        *body, window_size=SIZE, projection="perspective", view="three_quarter"
    )
    h, w = bbox(silhouette(img))
    assert 0.7 * SIZE[1] < h <= SIZE[1] and w < h


def test_render_views_grid(body):
    grid = render.render_views(*body, window_size=SIZE)
    assert grid.shape == (SIZE[1], 3 * SIZE[0], 3) and grid.dtype == np.uint8
    panels = np.split(grid, 3, axis=1)
    assert not np.array_equal(panels[0], panels[1])
    two = render.render_views(*body, views=("front", "side", "top"), ncols=2, window_size=SIZE)
    assert two.shape == (2 * SIZE[1], 2 * SIZE[0], 3)
    assert (two[SIZE[1] :, SIZE[0] :] == 255).all()  # the empty fourth cell is background
    # one scale for all views: front and back are the same height
    assert bbox(silhouette(panels[0]))[0] == bbox(silhouette(panels[2]))[0]


def walk(body, num_frames=8, distance=1.0):
    """The ellipsoid sliding along +x: ``[T, V, 3]``."""
    v, _ = body
    shift = np.linspace(0, distance, num_frames)[:, None, None] * np.array([1.0, 0, 0])
    return v[None] + shift


def test_filmstrip_width_and_translation(body):
    frames = walk(body)
    strip = render.render_filmstrip(frames, body[1], frames=4, view="front", window_size=SIZE)
    assert strip.shape == (SIZE[1], 4 * SIZE[0], 3)
    centres = [np.nonzero(silhouette(p))[1].mean() for p in np.split(strip, 4, axis=1)]
    assert np.all(np.diff(centres) > 5)  # the body moves across the fixed frame
    still = render.render_filmstrip(frames, body[1], frames=[0, 3, 7], view="front",
                                    keep_translation=False, window_size=SIZE)  # fmt: skip
    assert still.shape == (SIZE[1], 3 * SIZE[0], 3)
    panels = np.split(still, 3, axis=1)
    assert np.array_equal(panels[0], panels[2])  # translation removed: the same picture
    assert render.frame_indices(8, 4).tolist() == [0, 2, 5, 7]


def test_gif_round_trip(tmp_path, body):
    frames = np.zeros((5, 30, 40, 3), np.uint8)
    for t in range(5):
        frames[t, :, 8 * t : 8 * t + 8] = (200, 40, 40)  # distinct frames: Pillow merges equal ones
    path = render.save_gif(frames, tmp_path / "a.gif", fps=20)
    with Image.open(path) as im:
        assert im.n_frames == 5 and im.size == (40, 30)
        assert im.info["duration"] == 50 and im.info["loop"] == 0
        im.seek(2)
        assert np.asarray(im.convert("RGB"))[15, 20, 0] > 150
    render.save_gif(iter(frames), tmp_path / "b.gif")  # an iterator works too
    with Image.open(tmp_path / "b.gif") as im:
        assert im.n_frames == 5
    out = render.render_motion_gif(walk(body, 6), body[1], tmp_path / "walk.gif", fps=30,
                                   stride=2, view="front", window_size=(40, 60))  # fmt: skip
    with Image.open(out) as im:
        assert im.n_frames == 3 and im.size == (40, 60)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "b.gif", "walk.gif"]


def test_gif_failure_leaves_no_file(tmp_path):
    def frames():
        yield np.zeros((10, 10, 3), np.uint8)
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError, match="died"):
        render.save_gif(frames(), tmp_path / "x.gif")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(render.video_available(), reason="imageio-ffmpeg is installed")
def test_mp4_needs_imageio_ffmpeg(tmp_path):
    with pytest.raises(ImportError, match="imageio-ffmpeg"):
        render.save_mp4(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / "a.mp4")


def test_matplotlib_fallback(body):
    img = render.render_mesh_matplotlib(*body, window_size=SIZE, floor=True)
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    mask = silhouette(img)
    assert mask.mean() > 0.15
    h, w = bbox(mask)
    assert 0.85 * SIZE[1] <= h
    assert_near(w / h, EXTENTS[0] / EXTENTS[1], atol=0.2 * EXTENTS[0] / EXTENTS[1],
                why="matplotlib's polygons in whole pixels, no antialiasing: 20 %")  # fmt: skip
    odd = render.render_mesh_matplotlib(*body, window_size=(101, 77), joints=np.zeros((1, 3)))
    assert odd.shape == (77, 101, 3)
    if pyvista_ok:  # the same camera: the silhouettes overlap almost exactly
        pv_mask = silhouette(render.render_mesh(*body, window_size=SIZE, floor=True))
        assert (mask & pv_mask).sum() / (mask | pv_mask).sum() > 0.9


def test_fallback_is_automatic_and_warns_once(body, monkeypatch):
    monkeypatch.setattr(render.backends, "_BACKEND", (False, "no OpenGL in this test"))
    monkeypatch.setattr(render.backends, "_WARNED", [])
    with pytest.warns(RuntimeWarning, match="no OpenGL in this test"):
        img = render.render_mesh(*body, window_size=SIZE)
    assert silhouette(img).mean() > 0.15
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        render.render_mesh(*body, window_size=SIZE)  # no second warning


def test_fallback_when_this_process_cannot_make_a_plotter(body, monkeypatch):
    def no_gl(window_size):
        raise RuntimeError("EGL: no display")

    monkeypatch.setattr(render.backends, "_BACKEND", (True, "the probe passed"))
    monkeypatch.setattr(render.pyvista_backend, "_PLOTTER", None)
    monkeypatch.setattr(render.pyvista_backend, "_plotter", no_gl)
    monkeypatch.setattr(render.backends, "_WARNED", [])
    with pytest.warns(RuntimeWarning, match="EGL: no display"):
        img = render.render_mesh(*body, window_size=SIZE)
    assert silhouette(img).mean() > 0.15
    ok, reason = render.render_backend_available()
    assert not ok and reason == "pyvista failed: RuntimeError: EGL: no display"
    with pytest.raises(RuntimeError, match="EGL"):
        render.render_mesh(*body, backend="pyvista")  # asked for by name: no fallback


def test_crop_whitespace():
    img = np.full((50, 60, 3), 255, np.uint8)
    img[10:20, 30:35] = 0
    assert render.crop_whitespace(img, pad=2).shape == (14, 9, 3)
    assert render.crop_whitespace(img, pad=100).shape == img.shape
    assert render.crop_whitespace(np.full((5, 5, 3), 255, np.uint8)).shape == (5, 5, 3)


def test_bad_inputs(body):
    v, f = body
    with pytest.raises(ValueError, match="colors"):
        render.render_mesh(v, f, colors=np.zeros((3, 3)), backend="matplotlib")
    with pytest.raises(ValueError, match="faces"):
        render.render_mesh(v, f + len(v), backend="matplotlib")
    with pytest.raises(ValueError, match="vertices"):
        render.render_mesh(np.stack([v, v]), f, backend="matplotlib")


# a fresh interpreter without VTK_DEFAULT_OPENGL_WINDOW, as a notebook kernel starts
_SCRIPT = """
import sys, numpy as np, trimesh
import actionkit, actionkit.viz.render as r
assert "pyvista" not in sys.modules and "vtk" not in sys.modules, "imported eagerly"
m = trimesh.creation.icosphere(2)
img = r.render_mesh(m.vertices, m.faces, window_size=(64, 64))
assert img.shape == (64, 64, 3)
"""


def test_subprocess_render_writes_nothing_to_stderr():
    env = {k: v for k, v in os.environ.items() if k != "VTK_DEFAULT_OPENGL_WINDOW"}
    res = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
