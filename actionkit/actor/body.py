"""From ACTOR's 6D motion rows to joints and vertices, through the kit's body model.

ACTOR computes both of its geometric quantities with the mean shape (β = 0): the vertex
loss L_V during training, and the joints its evaluator reads. :class:`MotionBody` holds
what that needs: the mean-shape rest joints, and for a fixed subset of vertices their
template positions, pose blend shapes and skinning weights.

The subset: a full-mesh L_V at batch 20 × 100 frames costs tens of GFLOP per step on two
CPU cores, so L_V runs on :data:`NUM_VERTICES` vertices chosen by farthest-point sampling
on the template (deterministic: it starts at vertex 0), spread evenly over the body.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..body.rotations import rotation_6d_to_matrix
from ..body.smpl import linear_blend_skinning, pose_blend, pose_features

NUM_VERTICES = 128  # the L_V subset


class MotionBody(NamedTuple):
    """The mean-shape body, reduced to what ACTOR's geometry needs (a pytree).

    Attributes:
      rest_joints: ``[24, 3]`` joints of the template (β = 0).
      vertices: ``[N, 3]`` template positions of the subset.
      posedirs: ``[N, 3, 207]`` their pose blend shapes.
      weights: ``[N, 24]`` their skinning weights.
      index: ``[N]`` int32, which template vertices they are.
    """

    rest_joints: jax.Array
    vertices: jax.Array
    posedirs: jax.Array
    weights: jax.Array
    index: jax.Array


def farthest_points(points, count: int) -> np.ndarray:
    """Greedy farthest-point sampling from point 0: ``[V, 3] -> [count]`` indices."""
    points = np.asarray(points, np.float64)
    if not 1 <= count <= len(points):
        raise ValueError(f"count: expected 1..{len(points)}, got {count}")
    chosen = [0]
    dist = np.linalg.norm(points - points[0], axis=1)
    for _ in range(count - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return np.array(chosen, np.int32)


def motion_body(model, num_vertices: int = NUM_VERTICES) -> MotionBody:
    """:class:`MotionBody` of an :class:`~actionkit.body.smpl.SMPLModel`."""
    if tuple(model.parents) != PARENTS:
        raise ValueError(f"model: expected SMPL's kinematic tree {PARENTS}, got {model.parents}")
    template = np.asarray(model.v_template, np.float32)
    index = farthest_points(template, num_vertices)
    rest = np.asarray(model.J_regressor, np.float32) @ template
    return MotionBody(
        rest_joints=jnp.asarray(rest),
        vertices=jnp.asarray(template[index]),
        posedirs=jnp.asarray(np.asarray(model.posedirs, np.float32)[index]),
        weights=jnp.asarray(np.asarray(model.weights, np.float32)[index]),
        index=jnp.asarray(index),
    )


PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17,
                            18, 19, 20, 21)  # fmt: skip


def _rotations(x):
    return rotation_6d_to_matrix(x[..., :24, :])  # [..., 24, 3, 3]


def _matmul3(a, b):
    # a 3x3 product as a broadcast sum: XLA fuses it, where batched [.., 3, 3] dots on a
    # CPU run one tiny GEMM each (4x slower here, and the loss calls this 23 times a frame)
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def _lift(a, like):
    """``a`` with leading unit axes to ``like``'s rank (explicit broadcasting)."""
    return jnp.reshape(a, (1,) * (like.ndim - a.ndim) + a.shape)


def chain(rotations, rest_joints):
    """Forward kinematics as :func:`~actionkit.body.kinematics.forward_kinematics`, kept in
    rotation + translation form: ``[..., 24, 3, 3]``, ``[24, 3]`` -> global rotations
    ``[..., 24, 3, 3]`` and joint positions ``[..., 24, 3]``."""
    parent = np.array([max(p, 0) for p in PARENTS])
    is_child = np.array([[p >= 0] for p in PARENTS], np.float32)
    offsets = rest_joints - rest_joints[parent] * is_child  # [24, 3]; the root's is absolute
    rot = [rotations[..., 0, :, :]]
    pos = [jnp.broadcast_to(offsets[0], rotations.shape[:-3] + (3,))]
    for j in range(1, len(PARENTS)):
        p = PARENTS[j]
        rot.append(_matmul3(rot[p], rotations[..., j, :, :]))
        pos.append(pos[p] + jnp.sum(rot[p] * _lift(offsets[j], rot[p]), axis=-1))
    return jnp.stack(rot, axis=-3), jnp.stack(pos, axis=-2)


def to_joints(body: MotionBody, x) -> jax.Array:
    """``x [..., 25, 6]`` -> joints ``[..., 24, 3]`` (β = 0, root translation added)."""
    _, pos = chain(_rotations(x), body.rest_joints)
    return pos + x[..., 24, None, :3]


def to_vertices(body: MotionBody, x, translate: bool = True) -> jax.Array:
    """``x [..., 25, 6]`` -> the subset's vertices ``[..., N, 3]`` (β = 0, with the pose
    blend shapes; the root translation added unless ``translate=False``)."""
    rot = _rotations(x)
    g_rot, g_pos = chain(rot, body.rest_joints)
    # A_j = [R_j | t_j - R_j J_j]: maps a rest vertex to its place under joint j
    trans = g_pos - jnp.sum(g_rot * _lift(body.rest_joints[:, None, :], g_rot), axis=-1)
    transforms = jnp.concatenate([g_rot, trans[..., None]], axis=-1)  # [..., 24, 3, 4]
    blend = pose_blend(body.posedirs, pose_features(rot))
    posed = _lift(body.vertices, blend) + blend
    skinned = linear_blend_skinning(body.weights, transforms, posed)
    return skinned + x[..., 24, None, :3] if translate else skinned


def frame_vertices(body: MotionBody, rows, chunk: int = 2048) -> jax.Array:
    """Every frame's subset vertices about the root, ``rows [F, 25, 6] -> [F, N, 3]``, as
    :func:`to_vertices` with ``translate=False`` gives them, in chunks of ``chunk`` frames.

    L_V's targets depend on the data alone: computed once per clip frame here, a crop's
    are a gather and a turn (:func:`turned`), not forward kinematics and skinning every step.
    """
    rows = jnp.asarray(rows, jnp.float32)
    fn = jax.jit(lambda r: to_vertices(body, r, translate=False))
    n, pad = rows.shape[0], (-rows.shape[0]) % chunk
    if pad:  # whole chunks: one compiled shape (the identity pose fills the tail)
        from .rows import safe_rows

        rows = safe_rows(jnp.concatenate([rows, jnp.zeros((pad,) + rows.shape[1:], rows.dtype)]),
                         jnp.arange(n + pad) < n)  # fmt: skip
    out = [fn(rows[a : a + chunk]) for a in range(0, n + pad, chunk)]
    return jnp.concatenate(out)[:n]


def turned(body: MotionBody, vertices, turn) -> jax.Array:
    """Vertices about the root ``[B, T, N, 3]`` of frames whose root was turned by
    ``turn [B, 3, 3]`` (:func:`actionkit.actor.data.heading_turn`): turning the root turns
    every vertex about the root's rest position, which :func:`to_vertices` keeps fixed."""
    pivot = _lift(body.rest_joints[0], vertices)
    return jnp.einsum("bij,btnj->btni", turn, vertices - pivot) + pivot
