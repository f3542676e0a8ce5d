"""The weak-perspective camera, in one place (taught in ``notebooks/02_motion_data.ipynb``).

``camera = (s, tx, ty)`` maps a 3D point to normalised image coordinates as
``s * (X_xy + (tx, ty))``: translate in metres, then scale (the HMR / human
dynamics convention, so ``(tx, ty)`` is a world-space offset). Image axes:
+x right, +y up, roughly in ``[-1, 1]``; depth is dropped.
"""

from __future__ import annotations

import numpy as np


def project_weak_perspective(joints, camera):
    """``joints [..., J, 3]``, ``camera [..., 3] (s, tx, ty)`` -> ``[..., J, 2]``."""
    joints, camera = np.asarray(joints), np.asarray(camera)
    scale, offset = camera[..., None, :1], camera[..., None, 1:]
    return scale * (joints[..., :2] + offset)
