"""How a clip is seen: a slowly drifting weak-perspective camera that follows the
subject, 2D keypoints with noise, and visibility (joints hidden behind the torso,
random dropout).
"""

from __future__ import annotations

import jax
import numpy as np

from ...body.skeleton import NUM_JOINTS
from ..camera import project_weak_perspective
from .angles import _J
from .noise import _slow_noise

_TORSO = [_J[n] for n in ("pelvis", "left_hip", "right_hip", "spine1", "spine2", "spine3",
                          "neck", "left_collar", "right_collar", "left_shoulder",
                          "right_shoulder")]  # fmt: skip


KEYPOINT_NOISE = 0.01  # 0.5% of the 2-unit-wide image
DROPOUT = 0.02


def project(camera, joints):
    """Weak perspective (:mod:`actionkit.motion.camera`): ``s * (X_xy + (tx, ty))``.

    ``camera [..., 3]``, ``joints [..., J, 3]`` -> ``[..., J, 2]`` (+x right, +y up).
    """
    return project_weak_perspective(joints, camera)


MIN_FRAMES_DRAWN = 64  # per-frame draws are made for T rounded up to a power of two >= this


def _per_frame(draw, key, *args, shape):
    """``draw(key, *args, shape)`` as NumPy, for a ``shape`` whose first axis is frames.

    The draw is made with that axis rounded up to a power of two (at least
    :data:`MIN_FRAMES_DRAWN`) and cut back, so a handful of compiled draws serve every
    clip length (each new shape costs a compilation, ~0.3 s; the 35 CMU clips have 30
    lengths). The values are those of the unpadded draw: JAX's (default) partitionable
    threefry gives each element the bits of its flat index, so a longer first axis only
    appends elements (the tests check it).
    """
    frames = shape[0]
    drawn = max(MIN_FRAMES_DRAWN, 1 << max(frames - 1, 0).bit_length())
    return np.asarray(draw(key, *args, (drawn,) + tuple(shape[1:])))[:frames]  # cut in NumPy


def _observe(k_cam, k_vis, joints, t, fps):
    """A slowly drifting camera that follows the subject, noisy keypoints, visibility.

    ``joints [T, 24, 3]`` world, ``t [T]`` seconds -> camera ``[T, 3]``,
    keypoints ``[T, 24, 2]``, visibility ``[T, 24]`` bool.
    """
    num_frames = len(t)
    ks, kd = jax.random.split(k_cam)
    s0 = float(jax.random.uniform(ks, minval=0.45, maxval=0.6))  # ~1.7 m body -> ~0.9 units
    drift = _slow_noise(kd, num_frames, fps, (3,), sigma=1.0, freqs=(0.05, 0.25))
    s = s0 * (1.0 + 0.05 * drift[:, 0])
    # the camera pans with the subject: a straight-line fit of the pelvis, so it stays smooth
    pelvis = joints[:, 0, :2]
    a = np.stack([np.ones_like(t), t - t.mean()], -1)
    fit = a @ np.linalg.lstsq(a, pelvis, rcond=None)[0]  # [T, 2]
    centre = fit + np.array([0.0, 0.1]) * np.ones((num_frames, 1))  # the chest, roughly
    # (tx, ty) is a world offset in metres (translate, then scale): it brings the
    # chest to the image centre, give or take ~8 cm of drift
    tx = -centre[:, 0] + 0.08 * drift[:, 1]
    ty = -centre[:, 1] + 0.08 * drift[:, 2]
    camera = np.stack([s, tx, ty], -1)
    clean = project(camera, joints)  # [T, 24, 2]

    # occlusion: behind the torso (more than 10 cm farther from the camera, which
    # sits at +Z) and inside the torso's 2D box
    kd2, kn = jax.random.split(k_vis)
    torso = clean[:, _TORSO]  # [T, 11, 2]
    lo, hi = torso.min(1, keepdims=True), torso.max(1, keepdims=True)
    inside = np.all((clean >= lo) & (clean <= hi), axis=-1)  # [T, 24]
    behind = joints[..., 2] < joints[:, _TORSO, 2].mean(1, keepdims=True) - 0.10
    hidden = inside & behind
    hidden[:, _TORSO] = False  # the torso is the occluder, not occluded
    dropped = _per_frame(jax.random.bernoulli, kd2, DROPOUT, shape=(num_frames, NUM_JOINTS))
    visible = ~hidden & ~dropped
    noise = KEYPOINT_NOISE * _per_frame(jax.random.normal, kn, shape=clean.shape)
    keypoints = clean + noise * visible[..., None]
    return camera, keypoints, visible
