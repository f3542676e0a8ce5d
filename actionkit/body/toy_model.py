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


def numpy_rng(key: jax.Array) -> np.random.Generator:
    """A NumPy generator seeded by a ``jax.random`` key (typed or raw ``uint32``).

    The same key gives the same numbers. Drawing with NumPy instead of
    ``jax.random`` avoids compiling one XLA program per array shape, which made
    a toy model take seconds to sample instead of milliseconds.
    """
    key = jnp.asarray(key)
    data = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key
    return np.random.default_rng(np.asarray(data, np.uint32).ravel().tolist())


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
    regressed from its ``regressor_support`` nearest vertices. The numbers are
    drawn with NumPy (:func:`numpy_rng`), and the nearest joints and vertices are
    found for all of them at once (``argpartition`` over the ``[V, J]`` distances).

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
    if not 1 <= weights_per_vertex <= NUM_JOINTS:
        raise ValueError(f"weights_per_vertex: expected 1..{NUM_JOINTS}, got {weights_per_vertex}")
    rng = numpy_rng(key)
    parents = np.array(SMPL_PARENTS)

    # skeleton: a T-pose stick figure with jittered bone directions and lengths
    steps = np.array([_bone_direction(name) for name in SMPL_JOINT_NAMES])
    steps = steps + 0.25 * rng.standard_normal((NUM_JOINTS, 3))
    lengths = 0.08 + 0.12 * rng.random((NUM_JOINTS, 1))
    steps *= lengths / np.maximum(np.linalg.norm(steps, axis=1, keepdims=True), 1e-9)
    steps[0] = 0.0  # the root sits at the origin
    # joint j = sum of the steps along its chain: ancestors[j, i] = 1 if i is on j's chain
    ancestors = np.eye(NUM_JOINTS)
    for j in range(1, NUM_JOINTS):  # parents come first, so one pass fills the table
        ancestors[j] += ancestors[parents[j]]
    joints = ancestors @ steps  # [J, 3]

    # vertices: a point along a random bone, plus ~3 cm of scatter
    bone = rng.integers(1, NUM_JOINTS, num_vertices)  # [V], never the root
    t = rng.random((num_vertices, 1))
    verts = (1 - t) * joints[parents[bone]] + t * joints[bone]
    verts += 0.03 * rng.standard_normal((num_vertices, 3))  # [V, 3]

    # skinning: the nearest joints of each vertex, weighted by exp(-distance / 5 cm)
    dist = np.linalg.norm(verts[:, None, :] - joints[None], axis=-1)  # [V, J]
    nearest = np.argpartition(dist, weights_per_vertex - 1, axis=1)[:, :weights_per_vertex]
    w = np.exp(-np.take_along_axis(dist, nearest, 1) / 0.05)  # [V, k]
    weights = np.zeros((num_vertices, NUM_JOINTS))
    np.put_along_axis(weights, nearest, w / w.sum(1, keepdims=True), axis=1)

    # regressor: each joint a random convex combination of its nearest vertices
    support = np.argpartition(dist, regressor_support - 1, axis=0)[:regressor_support].T  # [J, K]
    r = rng.random((NUM_JOINTS, regressor_support)) + 0.1
    regressor = np.zeros((NUM_JOINTS, num_vertices))
    np.put_along_axis(regressor, support, r / r.sum(1, keepdims=True), axis=1)

    # a triangle strip over a random vertex order: valid indices, no degenerate faces
    order = rng.permutation(num_vertices)
    faces = np.stack([order[:-2], order[1:-1], order[2:]], axis=1)

    kintree = np.stack([np.r_[2**32 - 1, parents[1:]], np.arange(NUM_JOINTS)])
    return SMPLModel.from_arrays(
        {
            "v_template": verts,
            "shapedirs": 0.01 * rng.standard_normal((num_vertices, 3, num_betas)),
            "posedirs": 0.002 * rng.standard_normal((num_vertices, 3, NUM_POSE_FEATURES)),
            "J_regressor": regressor,
            "weights": weights,
            "kintree_table": kintree,
            "f": faces,
        },
        dtype=dtype,
    )
