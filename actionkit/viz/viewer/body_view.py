"""One body on screen: :class:`BodyView` re-poses the body with the jitted forward
pass and re-renders it on every :meth:`BodyView.update`; the view behind
:func:`~.controls.body_explorer`.
"""

from __future__ import annotations

import numpy as np

from ...body.skeleton import SMPL_PARENTS
from .forward import _forward
from .mode import StaticView
from .viewport import Frame, _Viewport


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
