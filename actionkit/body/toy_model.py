"""A random but valid SMPL-format model, for tests, benchmarks and notebook 00.

It has SMPL's 24-joint tree, non-negative skinning weights whose rows sum to 1,
a sparse non-negative joint regressor whose rows sum to 1, and small random
blend shapes. It looks like nothing in particular: the kit's real body is built
from MakeHuman assets (``actionkit build-body``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .skeleton import NUM_JOINTS, NUM_POSE_FEATURES, SMPL_JOINT_NAMES, SMPL_PARENTS
from .smpl import SMPLModel


def _bone_direction(name: str) -> np.ndarray:
    """Rough rest direction of the bone ending at joint ``name`` (SMPL: +x is the
    body's left, +y up, +z forward), so the toy skeleton reads as a person."""
    side = 1.0 if name.startswith("left") else -1.0 if name.startswith("right") else 0.0
    if name.endswith("hip"):
        return np.array([side, -0.6, 0.0])
    if name.endswith(("knee", "ankle")):
        return np.array([0.0, -1.0, 0.0])
    if name.endswith("foot"):
        return np.array([0.0, -0.3, 1.0])
    if name.endswith("collar"):
        return np.array([side, 0.6, 0.0])
    if side:  # shoulder, elbow, wrist, hand: arms out in a T
        return np.array([side, 0.0, 0.0])
    return np.array([0.0, 1.0, 0.0])  # spine, neck, head


def random_model(
    key: jax.Array,
    num_vertices: int = 6890,
    num_betas: int = 10,
    *,
    weights_per_vertex: int = 4,
    regressor_support: int = 8,
    dtype=jnp.float32,
) -> SMPLModel:
    """Sample a toy model.

    Vertices scatter around the bones of a random skeleton; each vertex is
    skinned to its ``weights_per_vertex`` nearest joints and each joint is
    regressed from its ``regressor_support`` nearest vertices.

    Args:
      key: ``jax.random`` key; the same key gives the same model.
      num_vertices: ``V``, at least ``regressor_support``.
      num_betas: ``S`` shape components.
    """
    if num_vertices < max(regressor_support, 3):
        raise ValueError(
            f"num_vertices: expected at least {max(regressor_support, 3)}, got {num_vertices}"
        )
    if num_betas < 1:
        raise ValueError(f"num_betas: expected at least 1, got {num_betas}")
    keys = jax.random.split(key, 9)
    rng = lambda i, shape: np.array(jax.random.normal(keys[i], shape), np.float64)  # noqa: E731
    uni = lambda i, shape: np.array(jax.random.uniform(keys[i], shape), np.float64)  # noqa: E731

    # skeleton: a T-pose stick figure with jittered bone directions and lengths
    steps = np.array([_bone_direction(name) for name in SMPL_JOINT_NAMES])
    steps = steps + 0.25 * rng(0, (NUM_JOINTS, 3))
    lengths = 0.08 + 0.12 * uni(1, (NUM_JOINTS, 1))
    steps *= lengths / np.maximum(np.linalg.norm(steps, axis=1, keepdims=True), 1e-9)
    joints = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        joints[j] = joints[SMPL_PARENTS[j]] + steps[j]

    # vertices: a point along a random bone, plus ~3 cm of scatter
    bone = (uni(2, (num_vertices,)) * (NUM_JOINTS - 1)).astype(int) + 1
    t = uni(3, (num_vertices, 1))
    parent_idx = np.array(SMPL_PARENTS)[bone]
    verts = (1 - t) * joints[parent_idx] + t * joints[bone] + 0.03 * rng(4, (num_vertices, 3))

    dist = np.linalg.norm(verts[:, None, :] - joints[None], axis=-1)  # [V, J]
    weights = np.zeros((num_vertices, NUM_JOINTS))
    nearest = np.argsort(dist, axis=1)[:, :weights_per_vertex]
    w = np.exp(-np.take_along_axis(dist, nearest, 1) / 0.05)
    np.put_along_axis(weights, nearest, w / w.sum(1, keepdims=True), axis=1)

    regressor = np.zeros((NUM_JOINTS, num_vertices))
    support = np.argsort(dist, axis=0)[:regressor_support].T  # [J, K]
    r = uni(5, (NUM_JOINTS, regressor_support)) + 0.1
    np.put_along_axis(regressor, support, r / r.sum(1, keepdims=True), axis=1)

    # a triangle strip over a random vertex order: valid indices, no degenerate faces
    order = np.asarray(jax.random.permutation(keys[6], num_vertices))
    faces = np.stack([order[:-2], order[1:-1], order[2:]], axis=1)

    parents = np.array([2**32 - 1] + list(SMPL_PARENTS[1:]))
    return SMPLModel.from_arrays(
        {
            "v_template": verts,
            "shapedirs": 0.01 * rng(7, (num_vertices, 3, num_betas)),
            "posedirs": 0.002 * rng(8, (num_vertices, 3, NUM_POSE_FEATURES)),
            "J_regressor": regressor,
            "weights": weights,
            "kintree_table": np.stack([parents, np.arange(NUM_JOINTS)]),
            "f": faces,
        },
        dtype=dtype,
    )
