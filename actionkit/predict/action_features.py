"""The per-frame features the predictor's two action classifiers read
(:mod:`actionkit.predict.classifiers`): the recogniser's joint rotations and tilt, the
skeleton classifier's heading-aligned root-relative joints, and either one's change per
second. Pure ``jax.numpy``, differentiable: the action loss takes gradients through
:func:`skeleton_features`.

Shapes: ``T`` frames, ``24`` joints; metres, Y up, axis-angle radians, 30 fps.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES

POSE_FEATURES = 9 * (NUM_JOINTS - 1) + 3  # 210: R_j - I of 23 body joints, the root's tilt
SKELETON_FEATURES = 3 * NUM_JOINTS  # 72: root-relative joints, heading-aligned
FPS = 30.0  # frame-to-frame changes are scaled to per-second rates
LEFT_HIP = SMPL_JOINT_NAMES.index("left_hip")
RIGHT_HIP = SMPL_JOINT_NAMES.index("right_hip")


def with_velocity(features):
    """``[..., T, D] -> [..., T, 2 D]``: each frame's features and their change from the
    frame before, per second (the first frame's change is 0)."""
    previous = jnp.concatenate([features[..., :1, :], features[..., :-1, :]], axis=-2)
    return jnp.concatenate([features, FPS * (features - previous)], axis=-1)


def pose_features(pose):
    """The recogniser's per-frame features: ``pose [..., T, 72]`` -> ``[..., T, 210]``.

    ``R_j - I`` of the 23 body joints (207; zero at the rest pose) and the root's tilt
    ``R_0^T e_y`` (3; row 1 of ``R_0``), which a turn of the whole body about the
    vertical Y axis leaves unchanged.
    """
    lead = pose.shape[:-1]
    rot = axis_angle_to_matrix(pose.reshape(lead + (NUM_JOINTS, 3)))  # [..., T, 24, 3, 3]
    body = rot[..., 1:, :, :] - jnp.broadcast_to(jnp.eye(3, dtype=rot.dtype),
                                                  rot[..., 1:, :, :].shape)  # fmt: skip
    tilt = rot[..., 0, 1, :]  # [..., T, 3]: (R_0^T e_y)_k = R_0[1, k]
    return jnp.concatenate([body.reshape(lead + (9 * (NUM_JOINTS - 1),)), tilt], axis=-1)


def skeleton_features(joints):
    """The skeleton classifier's per-frame features: ``joints [..., T, 24, 3]`` ->
    ``[..., T, 72]``.

    Each frame's joints minus its root joint (so where the body stands does not
    matter), then every frame turned about Y by one angle per window, the one that
    points the first frame's hip axis (right hip -> left hip, projected on the ground
    plane) along +X (so where the body faces does not matter either). Smooth in
    ``joints`` wherever that hip axis is not vertical.
    """
    rel = joints - joints[..., :1, :]  # [..., T, 24, 3], root at 0 in every frame
    hips = rel[..., 0, LEFT_HIP, :] - rel[..., 0, RIGHT_HIP, :]  # [..., 3], first frame
    norm = jnp.sqrt(jnp.square(hips[..., 0]) + jnp.square(hips[..., 2]) + 1e-12)
    c = (hips[..., 0] / norm)[..., None, None]  # [..., 1, 1], cos of the heading
    s = (hips[..., 2] / norm)[..., None, None]
    x, y, z = rel[..., 0], rel[..., 1], rel[..., 2]  # [..., T, 24] each
    # rotation about Y taking (c, s) in the XZ plane to (1, 0): x' = c x + s z, z' = c z - s x
    turned = jnp.stack([c * x + s * z, y, c * z - s * x], axis=-1)  # [..., T, 24, 3]
    return turned.reshape(joints.shape[:-2] + (SKELETON_FEATURES,))
