"""Forward kinematics of a :class:`BVHMotion` (NumPy, float64): per-joint local rotations
and translations from the channels in file order (:func:`local_transforms`), and world joint
and End Site positions (:func:`bvh_positions`)."""

from __future__ import annotations

import numpy as np

from .motion import BVHMotion


def _axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    """``[T]`` angles in degrees -> ``[T, 3, 3]`` rotations about x, y or z."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    if axis == "X":
        rows = [[i, o, o], [o, c, -s], [o, s, c]]
    elif axis == "Y":
        rows = [[c, o, s], [o, i, o], [-s, o, c]]
    else:
        rows = [[c, -s, o], [s, c, o], [o, o, i]]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def local_transforms(motion: BVHMotion, frames=None):
    """Per-joint local rotations ``[T, J, 3, 3]`` and translations ``[T, J, 3]`` (file units)."""
    values = motion.motion if frames is None else motion.motion[frames]
    num_t, num_j = values.shape[0], len(motion.joint_names)
    rot = np.broadcast_to(np.eye(3), (num_t, num_j, 3, 3)).copy()
    trans = np.broadcast_to(motion.offsets, (num_t, num_j, 3)).copy()
    for j, (chans, sl) in enumerate(zip(motion.channels, motion.channel_slices())):
        block = values[:, sl]
        for k, ch in enumerate(chans):
            if ch.endswith("rotation"):
                rot[:, j] = rot[:, j] @ _axis_rotation(ch[0], block[:, k])
            else:
                trans[:, j, "XYZ".index(ch[0])] += block[:, k]
    return rot, trans


def bvh_positions(motion: BVHMotion, *, scale: float = 1.0, frames=None, end_sites=False):
    """World joint positions by forward kinematics: ``[T, J, 3]`` (file axes, times ``scale``).

    With ``end_sites=True`` the End Site points follow, in joint order: ``[T, J + E, 3]``.
    """
    rot, trans = local_transforms(motion, frames)
    world_r, world_t = [], []
    for j, p in enumerate(motion.parents):
        if p < 0:
            world_r.append(rot[:, j])
            world_t.append(trans[:, j])
        else:
            world_r.append(world_r[p] @ rot[:, j])
            world_t.append(world_t[p] + np.einsum("tab,tb->ta", world_r[p], trans[:, j]))
    pos = np.stack(world_t, axis=1)
    if end_sites and motion.end_sites:
        ends = [
            world_t[j] + np.einsum("tab,b->ta", world_r[j], off)
            for j, off in sorted(motion.end_sites.items())
        ]
        pos = np.concatenate([pos, np.stack(ends, axis=1)], axis=1)
    return pos * scale
