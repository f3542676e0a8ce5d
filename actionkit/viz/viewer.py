"""Interactive 3D views of bodies and motions in notebooks: drag to turn, sliders to shape.

The view is rendered on the server: each change re-poses the body with a
jitted forward pass, renders it off-screen with :func:`actionkit.viz.render.render_mesh`
(the same function that draws every figure) and sends the PNG to an
``ipywidgets.Image``; mouse drags on the image (``ipyevents``) turn the camera
and the wheel zooms. Why not a WebGL widget: this needs no WebGL, no trame
server and no JupyterLab extension beyond ipywidgets, works on remote and
headless kernels, and shows exactly the pixels of the figures.

Modes (:func:`viewer_mode`): ``"interactive"`` shows widgets, ``"static"`` a
PNG (a filmstrip for motions), so a notebook re-run outside a live kernel
gives the same deterministic output. ``ACTIONKIT_VIEWER`` = ``interactive`` /
``static`` / ``auto`` (default) picks it; ``auto`` is interactive only inside
an IPython kernel with ipywidgets installed. The notebook tests (strict nbval)
run with ``ACTIONKIT_VIEWER=static``. :func:`set_viewer_mode` overrides both
for this process.

Where pyvista cannot render (no OpenGL, or ``ACTIONKIT_RENDER_BACKEND=matplotlib``)
the views draw with matplotlib and say so in one printed line per process.

One update of a 6,892-vertex body (forward + render + PNG) takes ~35 ms at
360 x 480 with pyvista (``benchmarks/bench_viewer.py``). Neither pyvista nor
ipywidgets is imported with this module.

Used by ``notebooks/00_smpl_forward.ipynb`` (:func:`body_explorer`) and the
motion notebooks (:class:`MotionPlayer`, :class:`SideBySidePlayer`).
"""

from __future__ import annotations

import dataclasses
import io
import os
from collections.abc import Sequence

import jax
import numpy as np

from ..body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS
from ..body.smpl import smpl_forward
from . import render

MODE_ENV = "ACTIONKIT_VIEWER"
MODES = ("interactive", "static", "auto")
DEFAULT_JOINTS = ("left_shoulder", "left_elbow", "right_shoulder", "right_elbow",
                  "left_hip", "left_knee", "spine1", "neck")  # fmt: skip
# the axis (0 x, 1 y, 2 z, in SMPL's rest frames) each joint slider turns about:
# arms are along x in the T-pose, so z raises them and y bends the elbow forward;
# legs, spine and neck flex about x. Other joints default to x.
JOINT_AXES = {"left_shoulder": 2, "right_shoulder": 2, "left_collar": 2, "right_collar": 2,
              "left_elbow": 1, "right_elbow": 1, "left_wrist": 1, "right_wrist": 1}  # fmt: skip
DRAG_DEG_PER_PX = 0.5  # camera turn per pixel dragged
ZOOM_RANGE = (0.5, 4.0)
CHUNK = 64  # frames per forward call for a clip: one compile for every clip length

_MODE: list[str] = []  # set_viewer_mode's override, if any
_NOTICE: list[bool] = []  # the matplotlib fallback is announced once per process


# --- mode and backend ------------------------------------------------------------------


def set_viewer_mode(mode: str | None) -> None:
    """Force ``"interactive"`` or ``"static"`` for this process; ``"auto"``/``None`` undoes it."""
    if mode is not None and mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES} or None, got {mode!r}")
    _MODE.clear()
    if mode not in (None, "auto"):
        _MODE.append(mode)


def viewer_mode() -> str:
    """``"interactive"`` or ``"static"``: from :func:`set_viewer_mode`, else
    ``ACTIONKIT_VIEWER``, else auto (interactive inside a kernel with ipywidgets)."""
    if _MODE:
        return _MODE[0]
    mode = os.environ.get(MODE_ENV, "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise ValueError(f"{MODE_ENV}: expected one of {MODES}, got {mode!r}")
    if mode != "auto":
        return mode
    return "interactive" if _in_kernel() and _has_ipywidgets() else "static"


def _in_kernel() -> bool:
    """Inside an IPython kernel (Jupyter), not a terminal IPython or plain Python."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    return hasattr(get_ipython(), "kernel")


def _has_ipywidgets() -> bool:
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def _backend() -> str | None:
    """``None`` (pyvista, render's choice) or ``"matplotlib"`` where pyvista cannot render.

    Asking for matplotlib explicitly keeps render's own warning off stderr: the
    notice here is one line on stdout, printed once.
    """
    ok, reason = render.render_backend_available()
    if ok:
        return None
    if not _NOTICE:
        _NOTICE.append(True)
        print(f"3D view: {reason}; drawing with matplotlib instead")
    return "matplotlib"


def png_bytes(image) -> bytes:
    """``[H, W, 3]`` uint8 -> PNG bytes; fast, low compression (for live updates), deterministic."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG", optimize=False,
                                                       compress_level=1)  # fmt: skip
    return buf.getvalue()


@dataclasses.dataclass
class StaticView:
    """What static mode displays: a PNG and an optional line of text under it."""

    image: np.ndarray  # [H, W, 3] uint8
    note: str | None = None

    def display_object(self):
        from IPython.display import Image

        return Image(data=png_bytes(self.image), format="png")

    def _ipython_display_(self):
        from IPython.display import display

        display(self.display_object())
        if self.note:
            print(self.note)


# --- forward passes ----------------------------------------------------------------------


@jax.jit
def _forward(model, pose, betas, transl):
    """``[..., 72]`` pose, ``[..., S]`` betas, ``[..., 3]`` transl -> (vertices, joints)."""
    out = smpl_forward(model, pose, betas, transl)
    return out.vertices, out.joints


def clip_vertices(model, clip) -> tuple[np.ndarray, np.ndarray]:
    """A clip's bodies: (vertices ``[T, V, 3]``, joints ``[T, 24, 3]``) as float32 numpy.

    Run in chunks of :data:`CHUNK` frames (the last one padded) so clips of any
    length share one compiled forward pass.
    """
    t = clip.num_frames
    pad = -t % CHUNK
    pose = np.pad(np.asarray(clip.pose, np.float32), ((0, pad), (0, 0)))  # [T + pad, 72]
    transl = np.pad(np.asarray(clip.transl, np.float32), ((0, pad), (0, 0)))  # [T + pad, 3]
    betas = np.broadcast_to(np.asarray(clip.betas, np.float32), (CHUNK, len(clip.betas)))
    verts, joints = [], []
    for s in range(0, t + pad, CHUNK):
        v, j = _forward(model, pose[s : s + CHUNK], betas, transl[s : s + CHUNK])
        verts.append(np.asarray(v))
        joints.append(np.asarray(j))
    return np.concatenate(verts)[:t], np.concatenate(joints)[:t]


# --- camera framing ---------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Frame:
    """A vertical cylinder every frame fits in: the camera's scale and centre.

    Fitting the camera to a cylinder (not the current vertices) keeps the scale
    fixed while the body changes shape or moves and while the camera turns
    around it, so a taller body looks taller and nothing pumps as you drag.
    """

    center: np.ndarray  # [3]
    half_height: float  # metres, along Y
    radius: float  # metres, in the XZ plane

    @classmethod
    def around(cls, vertices, pad: float = 0.1) -> Frame:
        """Fit ``vertices [..., V, 3]``, ``pad`` (fraction) larger on every side."""
        p = np.asarray(vertices, np.float64).reshape(-1, 3)
        lo, hi = p.min(0), p.max(0)
        center = (lo + hi) / 2
        radius = np.linalg.norm(p[:, [0, 2]] - center[[0, 2]], axis=1).max()
        return cls(center, float((hi[1] - lo[1]) / 2 * (1 + pad)), float(radius * (1 + pad)))

    def bounds(self) -> np.ndarray:
        """``[2, 3]`` lower and upper corner of the box around the cylinder."""
        half = np.array([self.radius, self.half_height, self.radius])
        return np.stack([self.center - half, self.center + half])

    def union(self, other: Frame) -> Frame:
        """A frame that holds both (slightly larger than needed: it fits their boxes)."""
        return Frame.around(np.concatenate([self.bounds(), other.bounds()]), pad=0.0)

    def render_kwargs(self, view, window_size, zoom: float = 1.0) -> dict:
        """``bounds`` and ``margin`` for :func:`render.render_mesh` that give this frame's scale.

        render fits its camera to the corners of ``bounds``, whose outline
        changes as the camera turns; the margin rescales that fit to the
        cylinder's (constant) outline, divided by ``zoom``.
        """
        bounds = self.bounds()
        corners = np.stack(np.meshgrid(*bounds.T, indexing="ij"), -1).reshape(-1, 3)
        fitted = render.fit_camera(corners, view, window_size, margin=0.0).half_height
        el = np.radians(abs(render.view_angles(view)[1]))
        aspect = window_size[0] / window_size[1]
        # the cylinder seen from elevation el: height h cos(el) + r sin(el), width 2 r
        target = max(self.half_height * np.cos(el) + self.radius * np.sin(el),
                     self.radius / aspect) / zoom  # fmt: skip
        # render's half_height = fitted / (1 - 2 margin) = target
        return dict(bounds=bounds, margin=0.5 * (1.0 - fitted / target))


# --- the shared viewport ------------------------------------------------------------------


class _Viewport:
    """Camera state, rendering and the draggable image widgets of a view.

    Subclasses set ``model``, ``window_size``, ``azimuth``, ``elevation``,
    ``zoom`` and implement ``_redraw()`` (render and push) and ``_build()``.
    """

    show_joints = False
    _widget = None

    def _setup_camera(self, model, window_size, view):
        self.model = model
        self.faces = np.asarray(model.faces)
        self.window_size = (int(window_size[0]), int(window_size[1]))
        self.azimuth, self.elevation = render.view_angles(view)
        self.zoom = 1.0
        self._images = []  # the ipywidgets.Image of each panel, once built
        self._drag = None

    @property
    def view(self) -> tuple[float, float]:
        """``(azimuth, elevation)`` in degrees."""
        return self.azimuth, self.elevation

    def set_camera(self, *, azimuth=None, elevation=None, zoom=None) -> None:
        """Turn or zoom the camera and re-render (what dragging and the wheel do)."""
        if azimuth is not None:
            self.azimuth = float(azimuth) % 360.0
        if elevation is not None:
            self.elevation = float(np.clip(elevation, -85.0, 85.0))  # over the pole flips "up"
        if zoom is not None:
            self.zoom = float(np.clip(zoom, *ZOOM_RANGE))
        self._redraw()

    def _render(self, vertices, joints, frame: Frame) -> np.ndarray:
        """One ``[H, W, 3]`` uint8 image of ``vertices [V, 3]`` with this view's camera."""
        kw = frame.render_kwargs(self.view, self.window_size, self.zoom)
        if self.show_joints:
            kw.update(joints=joints, parents=SMPL_PARENTS)
        # while the camera is dragged, skip supersampling (3x faster); the release redraws
        return render.render_mesh(vertices, self.faces, view=self.view, backend=_backend(),
                                  window_size=self.window_size, antialias=self._drag is None,
                                  **kw)  # fmt: skip

    def _push(self, k: int, image) -> None:
        """Send ``image`` to panel ``k``'s widget, if the widgets exist."""
        if k < len(self._images):
            self._images[k].value = png_bytes(image)

    def _image_widget(self, image):
        """A new ``ipywidgets.Image`` showing ``image``, turned by drags and zoomed by the wheel."""
        import ipywidgets as w

        img = w.Image(value=png_bytes(image), format="png", width=self.window_size[0],
                      height=self.window_size[1])  # fmt: skip
        img.add_class("actionkit-view")
        self._images.append(img)
        try:
            from ipyevents import Event
        except ImportError:  # the sliders still work; the camera stays put
            return img
        # presses unthrottled (a dropped mouseup would leave the drag stuck on),
        # moves and wheel throttled so the kernel is not flooded faster than it renders
        clicks = Event(source=img, watched_events=["mousedown", "mouseup", "mouseleave"],
                       prevent_default_action=True)  # fmt: skip
        moves = Event(source=img, watched_events=["mousemove", "wheel"], wait=30,
                      throttle_or_debounce="throttle", prevent_default_action=True)  # fmt: skip
        clicks.on_dom_event(self._on_mouse)
        moves.on_dom_event(self._on_mouse)
        img._actionkit_events = (clicks, moves)  # keep them alive with the image
        return img

    def _on_mouse(self, event: dict) -> None:
        """Drag: turn the camera as if grabbing the body; wheel: zoom."""
        kind = event.get("type")
        if kind == "mousedown":
            self._drag = (event["clientX"], event["clientY"], self.azimuth, self.elevation)
        elif kind in ("mouseup", "mouseleave"):
            if self._drag is not None:
                self._drag = None
                self._redraw()  # the full-quality image once the drag ends
        elif kind == "mousemove" and self._drag is not None and event.get("buttons", 1):
            x0, y0, az0, el0 = self._drag
            dx, dy = event["clientX"] - x0, event["clientY"] - y0
            self.set_camera(azimuth=az0 - DRAG_DEG_PER_PX * dx,
                            elevation=el0 + DRAG_DEG_PER_PX * dy)  # fmt: skip
        elif kind == "wheel":
            self.set_camera(zoom=self.zoom * 1.1 ** -np.sign(event.get("deltaY", 0)))

    @property
    def widget(self):
        """The ipywidgets layout (built on first use)."""
        if self._widget is None:
            self._widget = self._build()
        return self._widget

    def static(self) -> StaticView:  # pragma: no cover - overridden
        raise NotImplementedError

    def show(self):
        """Display the widget (interactive mode) or a PNG (static mode)."""
        from IPython.display import display

        display(self.widget if viewer_mode() == "interactive" else self.static())

    def _ipython_display_(self):
        self.show()


# --- one body -----------------------------------------------------------------------------


class BodyView(_Viewport):
    """One body, re-posed and re-rendered on every :meth:`update`.

    Args:
      model: an :class:`~actionkit.body.smpl.SMPLModel` (e.g. ``load_body()``).
      betas: ``[S']`` shape, ``S' <= S`` (default zeros); pose ``[72]`` axis-angle
        (default the rest pose); transl ``[3]`` metres (default zeros).
      window_size: ``(W, H)`` pixels of the image.
      view: a name in :data:`actionkit.viz.render.VIEWS` or ``(azimuth, elevation)`` degrees.
      show_joints: draw the skeleton through a see-through body.

    Attributes: ``betas [S]``, ``pose [72]``, ``transl [3]`` (numpy float32),
    ``vertices [V, 3]``, ``joints [24, 3]``, ``image [H, W, 3]`` uint8: the latest.
    """

    def __init__(self, model, *, betas=None, pose=None, transl=None, window_size=(360, 480),
                 view=(-30.0, 10.0), show_joints: bool = False):  # fmt: skip
        self._setup_camera(model, window_size, view)
        self.show_joints = bool(show_joints)
        self.betas = np.zeros(model.num_betas, np.float32)
        self.pose = np.zeros(3 * len(SMPL_PARENTS), np.float32)
        self.transl = np.zeros(3, np.float32)
        # one scale for every shape and pose: the template, padded for taller bodies and
        # raised arms; padding 25% up and down covers +-3 on the height beta
        self.frame = Frame.around(np.asarray(model.v_template), pad=0.25)
        self.update(betas=betas, pose=pose, transl=transl)  # compiles the forward pass now

    def update(self, *, betas=None, pose=None, transl=None) -> np.ndarray:
        """Set any of ``betas [S']``, ``pose [72]``, ``transl [3]``; re-pose, re-render.

        Returns the new image ``[H, W, 3]`` uint8 (also pushed to the widget).
        """
        if betas is not None:
            b = np.asarray(betas, np.float32).ravel()
            if len(b) > len(self.betas):
                raise ValueError(f"betas: expected at most {len(self.betas)} values, got {len(b)}")
            self.betas = np.zeros_like(self.betas)
            self.betas[: len(b)] = b  # fewer betas: the rest are zero
        if pose is not None:
            self.pose = np.array(pose, np.float32).reshape(len(self.pose))
        if transl is not None:
            self.transl = np.array(transl, np.float32).reshape(3)
        v, j = _forward(self.model, self.pose, self.betas, self.transl)
        self.vertices, self.joints = np.asarray(v), np.asarray(j)
        self._redraw()
        return self.image

    def _redraw(self) -> None:
        self.image = self._render(self.vertices, self.joints, self.frame)
        self._push(0, self.image)

    def _build(self):
        return self._image_widget(self.image)

    def static(self) -> StaticView:
        return StaticView(self.image)


def shape_pose_controls(view: BodyView, *, betas: int = 10, joints: Sequence[str] = DEFAULT_JOINTS):
    """Sliders for ``view``: ``betas`` shape sliders and one rotation slider per joint.

    Beta sliders (``beta_1`` ...) span -3..3; a joint slider turns the joint
    by -90..90 degrees about its :data:`JOINT_AXES` axis (the pose's other
    components for that joint are set to zero). Each slider calls
    ``view.update`` on every change. Returns an ``ipywidgets.VBox``.
    """
    import ipywidgets as w

    num = min(int(betas), len(view.betas))
    style = {"description_width": "7em"}
    beta_sliders = []
    for i in range(num):
        s = w.FloatSlider(value=float(view.betas[i]), min=-3.0, max=3.0, step=0.1, style=style,
                          description=f"beta_{i + 1}", continuous_update=True)  # fmt: skip
        s.add_class("actionkit-beta-slider")
        beta_sliders.append(s)

    def on_beta(_change):
        view.update(betas=[s.value for s in beta_sliders])

    joint_sliders = []
    for name in joints:
        j = SMPL_JOINT_NAMES.index(name)
        axis = JOINT_AXES.get(name, 0)
        s = w.FloatSlider(value=float(np.degrees(view.pose[3 * j + axis])), min=-90.0, max=90.0,
                          step=1.0, description=name, continuous_update=True,
                          style=style)  # fmt: skip
        s.add_class("actionkit-joint-slider")

        def on_joint(change, j=j, axis=axis):
            pose = view.pose.copy()
            pose[3 * j : 3 * j + 3] = 0.0
            pose[3 * j + axis] = np.radians(change["new"])
            view.update(pose=pose)

        s.observe(on_joint, names="value")
        joint_sliders.append(s)
    for s in beta_sliders:
        s.observe(on_beta, names="value")
    return w.VBox([w.HTML("<b>shape</b>"), *beta_sliders, w.HTML("<b>pose</b>"), *joint_sliders])


def body_explorer(model, **kwargs):
    """A body with shape and pose sliders beside it (taught in ``00_smpl_forward.ipynb``).

    Interactive mode: an ``ipywidgets.HBox`` (view | sliders). Static mode: a
    :class:`StaticView` of the body and a line saying where the sliders appear.
    ``kwargs`` go to :class:`BodyView`.
    """
    view = BodyView(model, **kwargs)
    if viewer_mode() == "static":
        return StaticView(view.image, "(drag to turn and shape sliders appear in a live "
                                      "JupyterLab kernel)")  # fmt: skip
    import ipywidgets as w

    box = w.HBox([view.widget, shape_pose_controls(view)])
    box.view = view  # so code can reach the BodyView behind the widget
    return box


# --- motions ------------------------------------------------------------------------------


class MotionPlayer(_Viewport):
    """Play, pause and scrub motion clips; pick one from a list (optionally by action).

    Args:
      model: the body model the clips are posed on.
      clips: one :class:`~actionkit.motion.clip.MotionClip` or a list.
      fps: playback rate (default: the clip's).
      window_size, view: as in :class:`BodyView` (default view from the body's right side).

    Each clip's bodies are computed once (``[T, V, 3]``, cached) and every frame is
    rendered with one camera scale that fits the whole clip. Attributes:
    ``clip`` (the current one), ``frame`` (its index), ``vertices [V, 3]`` and
    ``image [H, W, 3]`` of that frame.
    """

    def __init__(self, model, clips, *, fps=None, window_size=(360, 480), view=(-60.0, 10.0),
                 show_joints: bool = False):  # fmt: skip
        self._setup_camera(model, window_size, view)
        self.clips = [clips] if hasattr(clips, "pose") else list(clips)
        if not self.clips:
            raise ValueError("clips: expected at least one clip")
        self.fps = fps
        self.show_joints = bool(show_joints)
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, Frame]] = {}
        self._quiet = False  # True while code moves the widgets, so they don't re-render
        self.select(0)

    def _bodies(self, index: int):
        """(vertices ``[T, V, 3]``, joints ``[T, 24, 3]``, Frame) of clip ``index``, cached."""
        if index not in self._cache:
            v, j = clip_vertices(self.model, self.clips[index])
            self._cache[index] = (v, j, Frame.around(v, pad=0.05))
        return self._cache[index]

    @property
    def num_frames(self) -> int:
        return self.clip.num_frames

    def select(self, index: int) -> None:
        """Show clip ``index`` of :attr:`clips`, from frame 0."""
        self.index = int(index)
        self.clip = self.clips[self.index]
        self._clip_vertices, self._clip_joints, self.frame_box = self._bodies(self.index)
        if self._widget is not None:
            self._quiet = True
            try:
                self._play.interval = round(1000 / (self.fps or self.clip.fps))
                self._slider.max = self._play.max = self.num_frames - 1
                self._slider.value = self._play.value = 0
                self._picker.value = self.index
            finally:
                self._quiet = False
        self.seek(0)

    def seek(self, frame: int) -> np.ndarray:
        """Render frame ``frame`` (clipped to the clip) and return its image ``[H, W, 3]``."""
        self.frame = int(np.clip(frame, 0, self.num_frames - 1))
        self.vertices = self._clip_vertices[self.frame]
        self.joints = self._clip_joints[self.frame]
        if self._widget is not None and self._slider.value != self.frame:
            self._quiet = True
            self._slider.value = self.frame
            self._quiet = False
        self._redraw()
        return self.image

    def _redraw(self) -> None:
        self.image = self._render(self.vertices, self.joints, self.frame_box)
        self._push(0, self.image)

    def _transport(self, num_frames: int, fps: float):
        """Play + frame slider, linked in the browser (playing needs no kernel round trip)."""
        import ipywidgets as w

        play = w.Play(value=0, min=0, max=num_frames - 1, step=1, interval=round(1000 / fps))
        slider = w.IntSlider(value=0, min=0, max=num_frames - 1, description="frame",
                             continuous_update=True)  # fmt: skip
        w.jslink((play, "value"), (slider, "value"))
        # jslink only syncs the front-end; from code (tests) the kernel keeps them in step
        play.observe(lambda c: setattr(slider, "value", c["new"]), names="value")
        return play, slider

    def _build(self):
        import ipywidgets as w

        self._play, self._slider = self._transport(self.num_frames, self.fps or self.clip.fps)
        self._slider.observe(lambda c: None if self._quiet else self.seek(c["new"]), names="value")
        self._picker = w.Dropdown(options=[(c.name, i) for i, c in enumerate(self.clips)],
                                  value=self.index, description="clip")  # fmt: skip
        self._picker.observe(lambda c: None if self._quiet else self.select(c["new"]),
                             names="value")  # fmt: skip
        controls = [self._play, self._slider, self._picker]
        actions = sorted({c.action for c in self.clips})
        if len(actions) > 1:
            self._action = w.Dropdown(options=["all", *actions], value="all", description="action")
            self._action.observe(self._filter, names="value")
            controls.insert(2, self._action)
        image = self._image_widget(self.image)
        return w.VBox([image, w.HBox(controls[:2]), w.HBox(controls[2:])])

    def _filter(self, change) -> None:
        """Keep only the clips of the chosen action in the clip dropdown; show the first."""
        keep = [(c.name, i) for i, c in enumerate(self.clips) if change["new"] in ("all", c.action)]
        self._quiet = True
        self._picker.options = keep
        self._quiet = False
        if self.index not in [i for _, i in keep]:
            self.select(keep[0][1])
        else:
            self._quiet = True
            self._picker.value = self.index
            self._quiet = False

    def static(self) -> StaticView:
        """A filmstrip of the current clip (6 frames, one camera)."""
        w, h = self.window_size
        strip = render.render_filmstrip(self._clip_vertices, self.faces, frames=6,
                                        view=self.view, window_size=(w // 2, h // 2),
                                        backend=_backend())  # fmt: skip
        return StaticView(strip, f"{self.clip.name} ({self.clip.action}, "
                                 f"{self.num_frames} frames)")  # fmt: skip


class SideBySidePlayer(_Viewport):
    """Two clips side by side on one frame slider, e.g. a prediction and its ground truth.

    Both panels share one camera (drag either) and one scale, fitted to both
    clips. Frames run to the shorter clip's end. Attributes: ``frame``,
    ``vertices`` (a pair of ``[V, 3]``) and ``image`` (the two panels side by
    side, ``[H, 2 W, 3]``).
    """

    def __init__(self, model, clip_a, clip_b, titles=("prediction", "ground truth"), *,
                 fps=None, window_size=(300, 400), view=(-60.0, 10.0)):  # fmt: skip
        self._setup_camera(model, window_size, view)
        self.clips, self.titles = (clip_a, clip_b), tuple(titles)
        self.fps = fps or clip_a.fps
        self._bodies = [clip_vertices(model, c) for c in self.clips]  # [(V [T,V,3], J [T,24,3])]
        self.num_frames = min(clip_a.num_frames, clip_b.num_frames)
        self.frame_box = Frame.around(self._bodies[0][0], 0.05).union(
            Frame.around(self._bodies[1][0], 0.05)
        )
        self.seek(0)

    def seek(self, frame: int) -> np.ndarray:
        """Render frame ``frame`` of both clips; returns ``[H, 2 W, 3]``."""
        self.frame = int(np.clip(frame, 0, self.num_frames - 1))
        self.vertices = tuple(v[self.frame] for v, _ in self._bodies)
        if self._widget is not None and self._slider.value != self.frame:
            self._slider.value = self.frame  # its observer re-renders
            return self.image
        self._redraw()
        return self.image

    def _redraw(self) -> None:
        panels = [self._render(v[self.frame], j[self.frame], self.frame_box)
                  for v, j in self._bodies]  # fmt: skip
        for k, p in enumerate(panels):
            self._push(k, p)
        self.image = np.concatenate(panels, axis=1)

    def _build(self):
        import ipywidgets as w

        play, self._slider = MotionPlayer._transport(self, self.num_frames, self.fps)
        self._slider.observe(lambda c: self.seek(c["new"]), names="value")
        wd = self.window_size[0]
        panels = [w.VBox([w.HTML(f"<center><b>{t}</b></center>"),
                          self._image_widget(self.image[:, k * wd : (k + 1) * wd])])
                  for k, t in enumerate(self.titles)]  # fmt: skip
        return w.VBox([w.HBox(panels), w.HBox([play, self._slider])])

    def static(self) -> StaticView:
        """The two clips' filmstrips, one above the other, on one scale."""
        bounds = self.frame_box.bounds()
        w, h = self.window_size
        strips = [render.render_filmstrip(v[: self.num_frames], self.faces, frames=6,
                                          view=self.view, window_size=(w // 2, h // 2),
                                          bounds=bounds, backend=_backend())
                  for v, _ in self._bodies]  # fmt: skip
        return StaticView(
            np.concatenate(strips, axis=0), f"top: {self.titles[0]}, bottom: {self.titles[1]}"
        )
