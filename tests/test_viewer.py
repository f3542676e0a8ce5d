"""The notebook viewer: mode choice, re-posing on updates, widget wiring, static PNGs, fallback.

ipywidgets runs without a front-end, so setting a widget's ``.value`` here fires the
same callbacks a slider drag in JupyterLab does.
"""

import numpy as np
import pytest
from numerics import assert_close, assert_near

pytest.importorskip("ipywidgets")

from actionkit.body.smpl import smpl_forward  # noqa: E402
from actionkit.motion.clip import MotionClip  # noqa: E402
from actionkit.viz import render, viewer  # noqa: E402

SIZE = (120, 160)  # small images: the tests check wiring, not looks


@pytest.fixture(scope="module")
def body():
    from actionkit.body.makehuman.build import load_body

    return load_body()


@pytest.fixture(autouse=True)
def _reset_mode():
    viewer.set_viewer_mode(None)
    yield
    viewer.set_viewer_mode(None)


def _clip(name, action, seed, num_frames=12):
    rng = np.random.default_rng(seed)
    pose = (0.3 * rng.standard_normal((num_frames, 72))).astype(np.float32)
    transl = np.zeros((num_frames, 3), np.float32)
    transl[:, 2] = np.linspace(0, 0.5, num_frames)  # walks forward: the camera must not follow
    return MotionClip(
        name=name,
        action=action,
        subject="S1",
        fps=30.0,
        pose=pose,
        betas=(0.5 * rng.standard_normal(10)).astype(np.float32),
        transl=transl,
    )


# --- mode ---------------------------------------------------------------------------------


def test_mode_from_env_and_override(monkeypatch):
    monkeypatch.setenv(viewer.MODE_ENV, "interactive")
    assert viewer.viewer_mode() == "interactive"
    monkeypatch.setenv(viewer.MODE_ENV, "static")
    assert viewer.viewer_mode() == "static"
    viewer.set_viewer_mode("interactive")  # the override beats the environment
    assert viewer.viewer_mode() == "interactive"
    viewer.set_viewer_mode("auto")
    assert viewer.viewer_mode() == "static"
    monkeypatch.setenv(viewer.MODE_ENV, "bogus")
    with pytest.raises(ValueError, match="ACTIONKIT_VIEWER"):
        viewer.viewer_mode()
    with pytest.raises(ValueError, match="mode"):
        viewer.set_viewer_mode("fancy")


def test_auto_is_static_outside_a_kernel(monkeypatch):
    monkeypatch.delenv(viewer.MODE_ENV, raising=False)
    assert viewer.viewer_mode() == "static"  # pytest is not a Jupyter kernel
    monkeypatch.setattr(viewer.mode, "_in_kernel", lambda: True)
    assert viewer.viewer_mode() == "interactive"


def test_import_is_light():
    import subprocess
    import sys

    code = (
        "import sys, actionkit.viz.viewer; "
        "print([m for m in ('pyvista', 'vtk', 'ipywidgets', 'ipyevents') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --- one body -----------------------------------------------------------------------------


def test_update_changes_vertices_and_image(body):
    view = viewer.BodyView(body, window_size=SIZE)
    assert_close(view.vertices, np.asarray(body.v_template))  # the rest pose, jitted
    before = view.image.copy()
    assert before.shape == (SIZE[1], SIZE[0], 3) and before.dtype == np.uint8
    view.update(betas=[2.0, -1.5])
    want = np.asarray(smpl_forward(body, np.zeros(72), np.array([2.0, -1.5])).vertices)
    assert_close(view.vertices, want)  # jitted against plain: rounding only
    assert np.abs(view.vertices - np.asarray(body.v_template)).max() > 0.01
    assert (view.image != before).any()
    with pytest.raises(ValueError, match="betas"):
        view.update(betas=np.zeros(11))


def test_camera_scale_is_fixed_while_turning(body):
    """The body's height on screen stays put when the camera turns (no pumping)."""
    view = viewer.BodyView(body, window_size=SIZE, view=(0.0, 0.0))

    def height(img):
        rows = np.flatnonzero((img < 250).any(axis=(1, 2)))
        return rows[-1] - rows[0]

    h0 = height(view.image)
    view.set_camera(azimuth=45.0)
    assert_near(
        height(view.image),
        h0,
        atol=2,
        why="the fixed camera scale: turned 45 degrees, the height changes by <= 2 px",
    )
    view.set_camera(zoom=2.0)
    assert height(view.image) > 1.5 * h0


def test_sliders_drive_the_view(body):
    viewer.set_viewer_mode("interactive")
    view = viewer.BodyView(body, window_size=SIZE)
    controls = viewer.shape_pose_controls(view)
    sliders = [c for c in controls.children if hasattr(c, "value") and hasattr(c, "min")]
    betas = [s for s in sliders if "actionkit-beta-slider" in s._dom_classes]
    joints = [s for s in sliders if "actionkit-joint-slider" in s._dom_classes]
    assert len(betas) == 10 and len(joints) == len(viewer.DEFAULT_JOINTS)
    assert betas[0].continuous_update and (betas[0].min, betas[0].max) == (-3.0, 3.0)
    assert "actionkit-view" in view.widget._dom_classes
    png_before, v_before, img_before = view.widget.value, view.vertices.copy(), view.image.copy()

    betas[0].value = 2.5
    assert_close(view.betas[0], 2.5)
    assert np.abs(view.vertices - v_before).max() > 0.01
    assert (view.image != img_before).any()
    assert view.widget.value != png_before  # the new PNG reached the widget

    elbow = viewer.DEFAULT_JOINTS.index("left_elbow")
    j = 18  # left_elbow in SMPL's order
    joints[elbow].value = 60.0
    assert_close(view.pose[3 * j + viewer.JOINT_AXES["left_elbow"]], np.radians(60.0))
    want = np.asarray(smpl_forward(body, view.pose, view.betas).vertices)
    assert_close(view.vertices, want)


def test_drag_turns_the_camera(body):
    view = viewer.BodyView(body, window_size=SIZE, view=(0.0, 0.0))
    img = view.image.copy()
    view._on_mouse({"type": "mousedown", "clientX": 10, "clientY": 10})
    view._on_mouse({"type": "mousemove", "clientX": 70, "clientY": 10, "buttons": 1})
    assert_close(view.azimuth, 360 - 60 * viewer.DRAG_DEG_PER_PX, scale=360.0)
    assert (view.image != img).any()
    dragged = view.image.copy()  # drawn without supersampling while dragging
    view._on_mouse({"type": "mouseup"})
    released = view.image.copy()  # the release redraws at full quality
    assert not np.array_equal(dragged, released)
    still = viewer.BodyView(body, window_size=SIZE, view=view.view)
    np.testing.assert_array_equal(released, still.image)
    view._on_mouse({"type": "mousemove", "clientX": 200, "clientY": 10, "buttons": 0})
    assert_close(view.azimuth, 360 - 60 * viewer.DRAG_DEG_PER_PX, scale=360.0)  # not dragging


def test_static_display_is_deterministic_png(body):
    from IPython.display import Image

    viewer.set_viewer_mode("static")
    a = viewer.BodyView(body, window_size=SIZE, betas=[1.0]).static().display_object()
    b = viewer.BodyView(body, window_size=SIZE, betas=[1.0]).static().display_object()
    assert isinstance(a, Image) and a.data[:8] == b"\x89PNG\r\n\x1a\n"
    assert a.data == b.data
    shown = viewer.body_explorer(body, window_size=SIZE)
    assert isinstance(shown, viewer.StaticView) and "JupyterLab" in shown.note


# --- motions ------------------------------------------------------------------------------


def test_motion_player_seek_scrub_and_pick(body):
    viewer.set_viewer_mode("interactive")
    clips = [_clip("a", "walk", 0), _clip("b", "wave", 1, num_frames=70)]  # 70: two chunks
    player = viewer.MotionPlayer(body, clips, window_size=SIZE)
    player.seek(5)
    c = clips[0]
    want = smpl_forward(body, c.pose[5], c.betas, c.transl[5]).vertices
    assert_close(player.vertices, np.asarray(want))  # chunked and jitted against plain

    widget = player.widget
    assert widget is player.widget  # built once
    before = player.image.copy()
    player._play.value = 9  # pressing play moves this; the slider follows, the view re-renders
    assert player._slider.value == 9 and player.frame == 9
    assert (player.image != before).any()
    before = player.image.copy()
    player._slider.value = 2
    assert player.frame == 2 and (player.image != before).any()

    player._picker.value = 1
    assert player.clip is clips[1] and player.frame == 0 and player._slider.max == 69
    player.seek(65)
    want = smpl_forward(body, clips[1].pose[65], clips[1].betas, clips[1].transl[65]).vertices
    assert_close(player.vertices, np.asarray(want))

    player._action.value = "walk"  # the filter leaves only clip "a"
    assert player._picker.options == (("a", 0),) and player.clip is clips[0]


def test_player_static_filmstrip_and_side_by_side(body):
    viewer.set_viewer_mode("static")
    a, b = _clip("pred", "walk", 2), _clip("gt", "walk", 3)
    strip = viewer.MotionPlayer(body, a, window_size=SIZE).static()
    assert strip.image.shape == (SIZE[1] // 2, 6 * (SIZE[0] // 2), 3)

    pair = viewer.SideBySidePlayer(body, a, b, window_size=SIZE)
    assert pair.image.shape == (SIZE[1], 2 * SIZE[0], 3)
    pair.seek(4)
    assert_close(
        pair.vertices[1], np.asarray(smpl_forward(body, b.pose[4], b.betas, b.transl[4]).vertices)
    )
    viewer.set_viewer_mode("interactive")
    before = pair.image.copy()
    pair.widget  # noqa: B018 - builds the widgets
    pair._slider.value = 8
    assert pair.frame == 8 and (pair.image != before).any()


# --- fallback -----------------------------------------------------------------------------


def test_matplotlib_fallback_notice_once(body, monkeypatch, capsys):
    monkeypatch.setenv(render.BACKEND_ENV, "matplotlib")
    monkeypatch.setattr(render.backends, "_BACKEND", None)  # forget the cached probe
    monkeypatch.setattr(viewer.mode, "_NOTICE", [])
    view = viewer.BodyView(body, window_size=(60, 80))
    view.update(betas=[1.0])
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "matplotlib" in ln]
    assert lines == [f"3D view: {render.BACKEND_ENV}=matplotlib; drawing with matplotlib instead"]
    assert view.image.shape == (80, 60, 3) and (view.image < 200).any()  # a body was drawn


def test_player_follows_a_walker_so_it_stays_large(body):
    viewer.set_viewer_mode("interactive")
    walker = _clip("walk", "walk", 4, num_frames=12)
    walker.transl[:, 2] = np.linspace(0, 4.0, 12)  # four metres forward

    def body_height_px(player):
        img = player.seek(11).astype(int)
        rows = np.flatnonzero((np.abs(img - img[0, 0]).sum(-1) > 30).any(1))
        return rows.max() - rows.min()

    follow = viewer.MotionPlayer(body, walker, window_size=SIZE)
    whole = viewer.MotionPlayer(body, walker, window_size=SIZE, follow=False)
    assert follow.frame_box.radius < whole.frame_box.radius  # the scale fits the body only
    assert body_height_px(follow) > 1.5 * body_height_px(whole)
    assert_close(follow.vertices, whole.vertices)  # the same bodies, seen closer
