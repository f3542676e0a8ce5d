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

from ..body.kinematics import chain_minor, frames_first, frames_last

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


# Forward kinematics and skinning run "frame-minor" (see actionkit.body.kinematics):
# every quantity is a [joints or vertices, frames] array per component, a list of 9 for a
# rotation and 3 for a point. The [..., 24, 3, 3] form spent most of the step in tiny
# 3 x 3 products, small-axis reductions and gathers (profiled in bench_actor.py).


def _lift(a, like):
    """``a`` with leading unit axes to ``like``'s rank (explicit broadcasting)."""
    return jnp.reshape(a, (1,) * (like.ndim - a.ndim) + a.shape)


def _local_rotations(xm) -> list:
    """6D rows ``xm [25, 6, F]`` -> the 24 local rotations as 9 arrays ``[24, F]`` (entry
    ``3 a + b`` is row ``a``, column ``b``), by the Gram-Schmidt of
    :func:`~actionkit.body.rotations.rotation_6d_to_matrix`."""
    a1 = [xm[:24, i] for i in range(3)]
    a2 = [xm[:24, 3 + i] for i in range(3)]

    def cross(u, v):
        return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]

    def unit(u):
        inv = jax.lax.rsqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        return [c * inv for c in u]

    b1 = unit(a1)
    b3 = unit(cross(b1, a2))
    return b1 + cross(b3, b1) + b3


def _chain(rot: list, rest_joints) -> tuple[list, list]:
    """Forward kinematics over :data:`PARENTS` (:func:`~actionkit.body.kinematics.
    chain_minor`): local rotations (9 arrays ``[24, F]``) and the rest joints ``[24, 3]``
    -> global rotations (9 arrays ``[24, F]``) and joint positions (3 arrays ``[24, F]``)."""
    return chain_minor(rot, [rest_joints[:, a, None] for a in range(3)], PARENTS)


def _skin(body: MotionBody, rot: list, g_rot: list, g_pos: list) -> list:
    """The subset's vertices about the root, 3 arrays ``[N, F]``: pose blend shapes from
    the local rotations, then linear blend skinning with the global transforms."""
    rest = body.rest_joints
    n_vert, frames = body.vertices.shape[0], rot[0].shape[-1]
    # A_j = [R_j | t_j - R_j J_j] maps a rest vertex to its place under joint j; its 12
    # entries per joint, blended by the skinning weights in one matmul
    trans = [g_pos[a] - g_rot[3 * a] * rest[:, 0:1] - g_rot[3 * a + 1] * rest[:, 1:2]
             - g_rot[3 * a + 2] * rest[:, 2:3] for a in range(3)]  # fmt: skip
    a_rows = [g_rot[3 * a + b] if b < 3 else trans[a] for a in range(3) for b in range(4)]
    blended = body.weights @ jnp.stack(a_rows, axis=1).reshape(len(PARENTS), 12 * frames)
    t = blended.reshape(n_vert, 12, frames)
    # pose features R_j - I of joints 1..23, in posedirs' order (joint-major, row-major)
    eye = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    feats = jnp.stack([rot[k][1:] - eye[k] for k in range(9)], axis=1)  # [23, 9, F]
    posedirs = body.posedirs.reshape(n_vert * 3, -1)
    blend = (posedirs @ feats.reshape(-1, frames)).reshape(n_vert, 3, frames)
    p = [body.vertices[:, a, None] + blend[:, a] for a in range(3)]
    return [t[:, 4 * a] * p[0] + t[:, 4 * a + 1] * p[1] + t[:, 4 * a + 2] * p[2] + t[:, 4 * a + 3]
            for a in range(3)]  # fmt: skip


def to_joints(body: MotionBody, x) -> jax.Array:
    """``x [..., 25, 6]`` -> joints ``[..., 24, 3]`` (β = 0, root translation added)."""
    _, pos = _chain(_local_rotations(frames_last(x, 2)), body.rest_joints)
    return frames_first(pos, x.shape[:-2]) + x[..., 24, None, :3]


def to_vertices(body: MotionBody, x, translate: bool = True) -> jax.Array:
    """``x [..., 25, 6]`` -> the subset's vertices ``[..., N, 3]`` (β = 0, with the pose
    blend shapes; the root translation added unless ``translate=False``)."""
    rot = _local_rotations(frames_last(x, 2))
    g_rot, g_pos = _chain(rot, body.rest_joints)
    skinned = frames_first(_skin(body, rot, g_rot, g_pos), x.shape[:-2])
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
    v = vertices - pivot
    t = turn[:, None, None]  # [B, 1, 1, 3, 3]
    # written out: as an einsum, XLA on a CPU ran it as a slow 3-wide dot
    return jnp.stack([t[..., a, 0] * v[..., 0] + t[..., a, 1] * v[..., 1]
                      + t[..., a, 2] * v[..., 2] for a in range(3)], axis=-1) + pivot  # fmt: skip
