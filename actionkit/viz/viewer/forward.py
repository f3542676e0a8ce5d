"""The bodies the views show: one jitted SMPL forward pass, and a clip's vertices and
joints computed in fixed-size chunks so clips of any length share one compile.
"""

from __future__ import annotations

import jax
import numpy as np

from ...body.smpl import smpl_forward

CHUNK = 64  # frames per forward call for a clip: one compile for every clip length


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
