"""Forward kinematics over a parent list, batched over any leading dims ``...``.

A joint's *local* transform ``[R_j | t_j]`` rotates about the joint and places it
at its rest offset from the parent, ``t_j = J_j - J_parent(j)`` (the root keeps
its absolute position). The *global* transform is the product down the chain,
``G_j = G_parent(j) @ L_j``; its translation column is the posed joint position.

Taught in ``notebooks/00_smpl_forward.ipynb``.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .skeleton import validate_parents


def make_transform(rotation, translation):
    """Stack ``[..., 3, 3]`` and ``[..., 3]`` into homogeneous ``[..., 4, 4]``."""
    rotation = jnp.asarray(rotation)
    translation = jnp.asarray(translation)
    top = jnp.concatenate([rotation, translation[..., :, None]], axis=-1)  # [..., 3, 4]
    bottom = jnp.broadcast_to(jnp.array([0, 0, 0, 1], dtype=top.dtype), top.shape[:-2] + (1, 4))
    return jnp.concatenate([top, bottom], axis=-2)


def forward_kinematics(rotations, rest_joints, parents: Sequence[int]):
    """Global joint transforms from local rotations and rest joint positions.

    Args:
      rotations: ``[..., J, 3, 3]`` local rotation of each joint relative to its
        parent (the root's is global).
      rest_joints: ``[..., J, 3]`` joint positions in the rest pose.
      parents: ``J`` parent indices, root first with -1, parents before children
        (a static Python sequence: the loop unrolls under ``jit``).
    Returns:
      ``[..., J, 4, 4]`` global transforms ``G_j``; ``G[..., :3, 3]`` are the posed
      joint positions.
    """
    rotations = jnp.asarray(rotations)
    rest_joints = jnp.asarray(rest_joints)
    num_joints = rotations.shape[-3] if rotations.ndim >= 3 else None
    parents = validate_parents(parents, num_joints)
    if rotations.shape[-2:] != (3, 3):
        raise ValueError(f"rotations: expected shape [..., J, 3, 3], got {rotations.shape}")
    if rest_joints.shape[-2:] != (len(parents), 3):
        raise ValueError(
            f"rest_joints: expected shape [..., {len(parents)}, 3], got {rest_joints.shape}"
        )
    lead = jnp.broadcast_shapes(rotations.shape[:-3], rest_joints.shape[:-2])
    rotations = jnp.broadcast_to(rotations, lead + rotations.shape[-3:])
    rest_joints = jnp.broadcast_to(rest_joints, lead + rest_joints.shape[-2:])
    parent_pos = rest_joints[..., [max(p, 0) for p in parents], :]
    is_child = jnp.array([[p >= 0] for p in parents], rest_joints.dtype)  # [J, 1]
    offsets = rest_joints - jnp.broadcast_to(is_child, parent_pos.shape) * parent_pos  # [..., J, 3]
    local = make_transform(rotations, offsets)  # [..., J, 4, 4]
    world = [local[..., 0, :, :]]
    for j in range(1, len(parents)):
        world.append(world[parents[j]] @ local[..., j, :, :])
    return jnp.stack(world, axis=-3)


# --- the same chain, fast, for training loops --------------------------------------------
#
# The loops above multiply [..., 4, 4] matrices one joint at a time. Inside a training
# step on a CPU that is thousands of tiny products and small-axis reductions, which XLA
# runs far below the arithmetic's speed (it was most of ACTOR's step). Below, every
# quantity is "frame-minor": one array [joints, frames] per matrix entry, so each product
# is element-wise over frames, and joints go a tree level at a time.


def frames_last(x, trailing: int):
    """``[..., *S] -> [*S, F]`` for the ``trailing`` axes ``S``, ``F`` the flattened leading
    axes: the layout of :func:`chain_minor`'s arrays."""
    return jnp.moveaxis(x.reshape((-1,) + x.shape[x.ndim - trailing :]), 0, -1)


def frames_first(parts: list, lead: tuple):
    """3 arrays ``[M, F]`` (a point's entries, frames last) -> ``[*lead, M, 3]``."""
    out = jnp.moveaxis(jnp.stack(parts, axis=-1), 1, 0)  # [F, M, 3]
    return out.reshape(lead + out.shape[1:])


def tree_levels(parents: Sequence[int]) -> list[tuple[list[int], list[int]]]:
    """``(joints, parent positions)`` per depth >= 1: the joints at that depth, and where
    each one's parent sits among the joints of the depth before."""
    depth = [0] * len(parents)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1
    by_depth = [[j for j in range(len(parents)) if depth[j] == d] for d in range(max(depth) + 1)]
    return [(joints, [by_depth[d - 1].index(parents[j]) for j in joints])
            for d, joints in enumerate(by_depth) if d]  # fmt: skip


def take_rows(a, rows: Sequence[int]):
    """``a[rows]`` along axis 0, as slices of the contiguous runs in ``rows`` (static)."""
    parts, s = [], 0
    while s < len(rows):
        e = s + 1
        while e < len(rows) and rows[e] == rows[e - 1] + 1:
            e += 1
        parts.append(a[rows[s] : rows[e - 1] + 1])
        s = e
    return parts[0] if len(parts) == 1 else jnp.concatenate(parts)


def chain_minor(rotations: list, rest_joints: list, parents: Sequence[int]) -> tuple[list, list]:
    """Global rotations and joint positions, frame-minor.

    Args:
      rotations: 9 arrays ``[J, F]``, the local rotations (entry ``3 a + b`` is row ``a``,
        column ``b``).
      rest_joints: 3 arrays ``[J, F]`` or ``[J, 1]``, the rest joints' coordinates.
      parents: as :func:`forward_kinematics` (static).
    Returns:
      ``(rotations, positions)``: 9 and 3 arrays ``[J, F]``, as ``G[..., :3, :3]`` and
      ``G[..., :3, 3]`` of :func:`forward_kinematics`.
    """
    parent = [max(p, 0) for p in parents]
    is_child = np.array([[p >= 0] for p in parents], np.float32)
    # t_j = J_j - J_parent(j), the root's absolute (as forward_kinematics)
    offsets = [r - r[np.array(parent)] * is_child for r in rest_joints]
    levels = tree_levels(parents)
    order = [0] + [j for joints, _ in levels for j in joints]
    if order == list(range(len(parents))):
        # levels are consecutive runs (SMPL's numbering): one split per entry, whose
        # gradient is one concatenate (per-level slices' would be a pad and add each)
        sizes = [1] + [len(joints) for joints, _ in levels]
        split = lambda a: jax.lax.split(a, sizes)  # noqa: E731
    else:
        split = lambda a: [take_rows(a, [0])] + [take_rows(a, j) for j, _ in levels]  # noqa: E731
    rot_at = list(zip(*[split(r) for r in rotations]))  # [level][entry]
    off_at = list(zip(*[split(o) for o in offsets]))
    g_rot = [list(rot_at[0])]
    g_pos = [[jnp.broadcast_to(o, (1,) + rotations[0].shape[1:]) for o in off_at[0]]]
    for (_, up), r, o in zip(levels, rot_at[1:], off_at[1:]):
        g = [take_rows(c, up) for c in g_rot[-1]]
        p = [take_rows(c, up) for c in g_pos[-1]]
        g_rot.append([g[3 * a] * r[c] + g[3 * a + 1] * r[3 + c] + g[3 * a + 2] * r[6 + c]
                      for a in range(3) for c in range(3)])  # fmt: skip
        g_pos.append([p[a] + g[3 * a] * o[0] + g[3 * a + 1] * o[1] + g[3 * a + 2] * o[2]
                      for a in range(3)])  # fmt: skip
    back = [order.index(j) for j in range(len(parents))]  # level order -> joint order
    joined = [jnp.concatenate([lv[i] for lv in g_rot]) for i in range(9)]
    positions = [jnp.concatenate([lv[a] for lv in g_pos]) for a in range(3)]
    return [take_rows(c, back) for c in joined], [take_rows(c, back) for c in positions]
