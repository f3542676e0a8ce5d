"""ACTOR's motion format: a frame is 25 rows of 6 numbers.

Rows 0-23: each SMPL joint's local rotation in the 6D representation (the first two rows
of its matrix, Zhou et al. 2019, as the reference uses). Row 24: the root translation in
its first three numbers, zeros in the other three. Clips keep the absolute translation;
a crop subtracts its first frame's (:func:`actionkit.actor.data.crop`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..body.rotations import axis_angle_to_matrix, matrix_to_rotation_6d

ROWS_SHAPE = (25, 6)  # 24 joints in 6D + the translation row
IDENTITY_6D = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0], np.float32)


def motion_rows(pose, transl) -> np.ndarray:
    """A clip's ``pose [T, 72]`` axis-angle and ``transl [T, 3]`` -> rows ``[T, 25, 6]``
    (translation left absolute; crops subtract their first frame)."""
    pose = np.asarray(pose, np.float32)
    transl = np.asarray(transl, np.float32)
    if pose.ndim != 2 or pose.shape[1] != 72:
        raise ValueError(f"pose: expected [T, 72], got {pose.shape}")
    if transl.shape != (pose.shape[0], 3):
        raise ValueError(f"transl: expected [{pose.shape[0]}, 3], got {transl.shape}")
    rot = matrix_to_rotation_6d(axis_angle_to_matrix(jnp.asarray(pose).reshape(-1, 24, 3)))
    tr = np.concatenate([transl, np.zeros_like(transl)], axis=1)[:, None, :]
    return np.concatenate([np.asarray(rot, np.float32), tr], axis=1)


def safe_rows(x, mask):
    """Padded frames replaced by the identity pose at the origin, so 6D -> matrix never
    normalises a zero vector (whose gradient would be NaN even where it is masked out)."""
    ident = jnp.concatenate([jnp.broadcast_to(jnp.asarray(IDENTITY_6D), (24, 6)),
                             jnp.zeros((1, 6), jnp.float32)])  # fmt: skip
    return jnp.where(mask[..., None, None], x, ident)


def estimate_rows(pose, camera) -> np.ndarray:
    """An estimate's ``pose [T, 72]`` and camera ``[T, 3]`` -> rows ``[T, 25, 6]``. The
    estimators see no depth: the translation row is the camera's ``(tx, ty)``, where the
    body is in the image (relative to the panning camera), with depth 0."""
    camera = np.asarray(camera, np.float32)
    if camera.ndim != 2 or camera.shape[1] != 3:
        raise ValueError(f"camera: expected [T, 3] (s, tx, ty), got {camera.shape}")
    transl = np.concatenate([camera[:, 1:], np.zeros((len(camera), 1), np.float32)], axis=1)
    return motion_rows(pose, transl)


def rows_to_pose(x) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``[T, 25, 6]`` -> ``(pose [T, 72] axis-angle, transl [T, 3])``, NumPy: what
    :func:`~actionkit.body.smpl.smpl_forward` takes (the inverse of :func:`motion_rows`)."""
    from ..body.rotations import matrix_to_axis_angle, rotation_6d_to_matrix

    x = np.asarray(x, np.float32)
    if x.ndim != 3 or x.shape[1:] != ROWS_SHAPE:
        raise ValueError(f"x: expected [T, 25, 6] rows, got {x.shape}")
    aa = matrix_to_axis_angle(rotation_6d_to_matrix(jnp.asarray(x[:, :24])))
    return np.asarray(aa, np.float32).reshape(len(x), 72), x[:, 24, :3].copy()
