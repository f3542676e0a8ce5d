"""What every view shares: :class:`Frame`, the cylinder that fixes a view's camera
scale while the body moves or the camera turns, and the viewport base class with
the camera state, rendering, the draggable image widgets and display.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...body.skeleton import SMPL_PARENTS
from .. import render
from .mode import StaticView, _backend, png_bytes, viewer_mode

DRAG_DEG_PER_PX = 0.5  # camera turn per pixel dragged
ZOOM_RANGE = (0.5, 4.0)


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
