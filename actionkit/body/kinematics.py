"""Forward kinematics over a parent list, batched over any leading dims ``...``.

A joint's *local* transform ``[R_j | t_j]`` rotates about the joint and places it
at its rest offset from the parent, ``t_j = J_j - J_parent(j)`` (the root keeps
its absolute position). The *global* transform is the product down the chain,
``G_j = G_parent(j) @ L_j``; its translation column is the posed joint position.

Taught in ``notebooks/00_smpl_forward.ipynb``.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp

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
