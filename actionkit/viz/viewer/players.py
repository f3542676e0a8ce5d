"""Motion players: :class:`MotionPlayer` plays, pauses and scrubs clips (picked from a
list, optionally by action); :class:`SideBySidePlayer` shows two clips on one frame
slider, one camera and one scale. Static mode shows filmstrips. Used by the motion
notebooks.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import render
from .forward import clip_vertices
from .mode import StaticView, _backend
from .viewport import Frame, _Viewport


class MotionPlayer(_Viewport):
    """Play, pause and scrub motion clips; pick one from a list (optionally by action).

    Args:
      model: the body model the clips are posed on.
      clips: one :class:`~actionkit.motion.clip.MotionClip` or a list.
      fps: playback rate (default: the clip's).
      window_size, view: as in :class:`BodyView` (default view from the body's right side).
      follow: the camera follows the pelvis over the ground (default), so a walk or a
        run stays large in the view; ``False`` frames the whole path instead, so the
        body is seen travelling (and small, for a long walk).

    Each clip's bodies are computed once (``[T, V, 3]``, cached) and every frame is
    rendered with one camera scale for the whole clip. Attributes:
    ``clip`` (the current one), ``frame`` (its index), ``vertices [V, 3]`` and
    ``image [H, W, 3]`` of that frame.
    """

    def __init__(self, model, clips, *, fps=None, window_size=(360, 480), view=(-60.0, 10.0),
                 show_joints: bool = False, follow: bool = True):  # fmt: skip
        self.follow = bool(follow)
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
            # following: the scale fits the body around its own pelvis, not the whole path
            fitted = v - self._ground(j)[:, None] if self.follow else v
            self._cache[index] = (v, j, Frame.around(fitted, pad=0.05))
        return self._cache[index]

    @staticmethod
    def _ground(joints) -> np.ndarray:
        """``[..., 3]`` the pelvis over the ground (its x and z; y kept at 0)."""
        return np.asarray(joints)[..., 0, :] * np.array([1.0, 0.0, 1.0])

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
        box = self.frame_box
        if self.follow:
            box = dataclasses.replace(box, center=box.center + self._ground(self.joints))
        self.image = self._render(self.vertices, self.joints, box)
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
