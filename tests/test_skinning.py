"""Dual quaternion skinning: where it must equal LBS, where it must differ (the
candy wrapper), its hemisphere handling, batching, jit and errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near
from scipy.spatial.transform import Rotation

from actionkit.body.skinning import (
    apply_dual_quaternion,
    blend_dual_quaternions,
    dual_quaternion_skinning,
    dual_quaternion_to_rigid,
    rigid_to_dual_quaternion,
)
from actionkit.body.smpl import linear_blend_skinning


def rigid(rotation, centre):
    """``[R | c - R c]``: rotate by ``R`` about the point ``c``. ``[..., 3, 4]``."""
    rotation, centre = np.asarray(rotation), np.asarray(centre)
    trans = centre - np.einsum("...ab,...b->...a", rotation, centre)
    return np.concatenate([rotation, trans[..., None]], axis=-1).astype(np.float32)


def random_rig(seed, num_v=50, num_j=5, lead=()):
    """Random weights ``[V, J]`` (rows sum to 1), transforms and rest vertices."""
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet(np.ones(num_j), size=num_v).astype(np.float32)
    rots = Rotation.random(int(np.prod(lead)) * num_j, random_state=seed).as_matrix()
    transforms = rigid(rots.reshape(lead + (num_j, 3, 3)), rng.normal(size=lead + (num_j, 3)))
    vertices = rng.normal(size=(num_v, 3)).astype(np.float32)
    return weights, transforms, vertices


def test_single_joint_vertices_match_lbs():
    weights, transforms, vertices = random_rig(0)
    weights = np.eye(5, dtype=np.float32)[np.arange(50) % 5]  # each vertex bound to one joint
    dqs = dual_quaternion_skinning(weights, transforms, vertices)
    lbs = linear_blend_skinning(weights, transforms, vertices)
    assert_close(dqs, lbs)
    # and both are exactly the joint's rigid map
    own = np.einsum("vab,vb->va", transforms[np.arange(50) % 5, :, :3], vertices)
    assert_close(dqs, own + transforms[np.arange(50) % 5, :, 3])


def test_identity_transforms_leave_vertices():
    weights, _, vertices = random_rig(1)
    eye = np.broadcast_to(np.eye(3, 4, dtype=np.float32), (5, 3, 4))
    assert_close(dual_quaternion_skinning(weights, eye, vertices), vertices)


def test_shared_rotation_is_rigid():
    weights, transforms, vertices = random_rig(2, num_j=2)
    same = np.stack([transforms[0], transforms[0]])  # two joints, one rigid map
    out = np.asarray(dual_quaternion_skinning(weights, same, vertices))
    dist = lambda x: np.linalg.norm(x[:, None] - x[None], axis=-1)  # noqa: E731
    assert_close(dist(out), dist(vertices), dtype=np.float32)
    # same rotation, different translations: the blend is R v + sum_j w_j t_j, as in LBS
    shifted = same.copy()
    shifted[1, :, 3] += np.array([0.3, -0.2, 0.5], np.float32)
    assert_close(
        dual_quaternion_skinning(weights, shifted, vertices),
        linear_blend_skinning(weights, shifted, vertices),
    )


def test_candy_wrapper():
    # a bone along x through (0, 0.1, 0.2); joint 1 twists 180 degrees about it
    centre = np.array([0.0, 0.1, 0.2])
    twist = Rotation.from_rotvec([np.pi, 0.0, 0.0]).as_matrix()
    transforms = np.stack([rigid(np.eye(3), centre), rigid(twist, centre)])
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    radius = 0.05
    ring = np.stack(
        [np.full_like(angles, 0.4), radius * np.cos(angles), radius * np.sin(angles)], 1
    )
    vertices = (ring + centre).astype(np.float32)
    weights = np.full((12, 2), 0.5, np.float32)
    radial = lambda x: np.linalg.norm(np.asarray(x)[:, 1:] - centre[1:], axis=-1)  # noqa: E731

    lbs = linear_blend_skinning(weights, transforms, vertices)
    dqs = dual_quaternion_skinning(weights, transforms, vertices)
    # float32 skinning of coordinates of this size (radial() itself is float64)
    rounding = dict(scale=np.abs(vertices).max(), dtype=np.float32)
    assert_close(radial(lbs), 0.0, **rounding)  # collapsed onto the axis
    assert_close(radial(dqs), radius, **rounding)  # a 90 degree twist instead
    assert_close(np.asarray(dqs)[:, 0], 0.4, **rounding)


def test_shared_centre_blends_as_nlerp():
    # rotations about one point blend as the normalised weighted sum of their quaternions
    rots = Rotation.from_rotvec([[0.3, -0.8, 0.2], [1.1, 0.4, -0.5]])
    centre = np.array([0.2, -0.4, 0.1])
    transforms = rigid(rots.as_matrix(), centre)
    weights = np.array([[0.7, 0.3], [0.2, 0.8], [0.5, 0.5]], np.float32)
    vertices = np.random.default_rng(3).normal(size=(3, 3)).astype(np.float32)
    quats = rots.as_quat()  # scipy: (x, y, z, w)
    quats *= np.sign(quats @ quats[0])[:, None]  # one hemisphere
    out = dual_quaternion_skinning(weights, transforms, vertices)
    for v in range(3):
        nlerp = Rotation.from_quat(weights[v] @ quats)  # scipy normalises
        assert_close(out[v], nlerp.apply(vertices[v] - centre) + centre)


def test_antipodal_quaternions():
    weights, transforms, vertices = random_rig(4)
    dq = rigid_to_dual_quaternion(transforms)
    flipped = dq.at[2].multiply(-1.0).at[4].multiply(-1.0)  # same rigid maps
    a = apply_dual_quaternion(blend_dual_quaternions(weights, dq), vertices)
    b = apply_dual_quaternion(blend_dual_quaternions(weights, flipped), vertices)
    assert_close(a, b)
    assert_close(a, dual_quaternion_skinning(weights, transforms, vertices))


def test_hemisphere_takes_the_short_way():
    # about z: the root at 0, joint 1 at +170 and joint 2 at -170 degrees. All three
    # quaternions have w >= 0 and the root's is within 90 degrees of both others', but
    # joints 1 and 2 lie in opposite hemispheres: flipping relative to the root would
    # blend them through 0 (about 130 degrees), relative to the dominant joint through 180
    angles = np.radians([0, 170, -170])
    rots = Rotation.from_rotvec(angles[:, None] * np.array([0, 0, 1])).as_matrix()
    transforms = rigid(rots, np.zeros(3))
    weights = np.array([[0.0, 0.6, 0.4], [0.0, 0.4, 0.6]], np.float32)  # either one dominant
    vertices = np.array([[1.0, 0.0, 0.3], [0.0, 2.0, -0.1]], np.float32)
    out = dual_quaternion_skinning(weights, transforms, vertices)
    half = np.radians(85)
    for v in range(2):
        # the blend of (cos, 0, 0, sin) and the flipped -(cos, 0, 0, -sin) of half angle 85
        angle = 2 * np.arctan2(np.sin(half), (weights[v, 1] - weights[v, 2]) * np.cos(half))
        expected = Rotation.from_rotvec([0, 0, angle]).apply(vertices[v])
        assert_close(out[v], expected)
        # the short way, not through 0
        assert_near(
            np.degrees(angle),
            180.0,
            atol=3.0,
            why="+-170 degrees blended 60/40 the short way turn 178; through 0 far less",
        )


def test_round_trip():
    _, transforms, _ = random_rig(5)
    back = dual_quaternion_to_rigid(rigid_to_dual_quaternion(transforms))
    assert_close(back, transforms)


def test_batched_and_broadcast():
    weights, transforms, _ = random_rig(6, lead=(2, 3))  # transforms [2, 3, J, 3, 4]
    vertices = np.random.default_rng(6).normal(size=(3, 50, 3)).astype(np.float32)
    out = dual_quaternion_skinning(weights, transforms, vertices)  # vertices broadcast
    assert out.shape == (2, 3, 50, 3)
    for i in range(2):
        for k in range(3):
            one = dual_quaternion_skinning(weights, transforms[i, k], vertices[k])
            assert_close(out[i, k], one)
    shared = dual_quaternion_skinning(weights, transforms, vertices[0])  # one [V, 3] rest shape
    assert shared.shape == (2, 3, 50, 3)
    one = dual_quaternion_skinning(weights, transforms[1, 2], vertices[0])
    assert_close(shared[1, 2], one)


def test_jit_and_grad():
    weights, transforms, vertices = random_rig(7, lead=(4,))
    plain = dual_quaternion_skinning(weights, transforms, vertices)
    jitted = jax.jit(dual_quaternion_skinning)(weights, transforms, vertices)
    assert_close(jitted, plain)  # XLA fuses differently per CPU: rounding only
    grad = jax.jit(jax.grad(lambda t: jnp.sum(dual_quaternion_skinning(weights, t, vertices) ** 2)))
    g = grad(jnp.asarray(transforms))
    assert g.shape == transforms.shape and bool(jnp.all(jnp.isfinite(g)))
    assert float(jnp.abs(g).max()) > 0


def test_errors_name_the_argument():
    weights, transforms, vertices = random_rig(8)
    with pytest.raises(ValueError, match=r"transforms: expected shape \[\.\.\., 5, 3, 4\]"):
        dual_quaternion_skinning(weights, transforms[:4], vertices)
    with pytest.raises(ValueError, match=r"transforms: expected shape \[\.\.\., 3, 4\]"):
        dual_quaternion_skinning(weights, transforms[..., :3], vertices)
    with pytest.raises(ValueError, match=r"vertices: expected shape \[\.\.\., 50, 3\]"):
        dual_quaternion_skinning(weights, transforms, vertices[:10])
    with pytest.raises(ValueError, match=r"weights: expected shape \[V, J\]"):
        dual_quaternion_skinning(weights[0], transforms, vertices)
