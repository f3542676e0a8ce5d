"""The SMPL forward pass against an independent NumPy implementation, plus its
invariances, gradients and errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads
from numerics import assert_close
from reference import numpy_smpl
from scipy.spatial.transform import Rotation

from actionkit.body.kinematics import forward_kinematics
from actionkit.body.skeleton import SMPL_PARENTS
from actionkit.body.smpl import ModelFormatError, SMPLModel, smpl_forward
from actionkit.body.toy_model import random_model


def random_inputs(key, lead=(), num_betas=10, scale=0.6):
    k1, k2, k3 = jax.random.split(key, 3)
    return (
        scale * jax.random.normal(k1, lead + (72,)),
        jax.random.normal(k2, lead + (num_betas,)),
        jax.random.normal(k3, lead + (3,)),
    )


def test_matches_numpy_reference(toy_model):
    arrays = toy_model.to_arrays()
    pose, betas, transl = random_inputs(jax.random.key(1), (3,))
    out = smpl_forward(toy_model, pose, betas, transl)
    assert out.vertices.dtype == jnp.float32
    for i in range(3):
        verts, joints, world = numpy_smpl(
            arrays, np.asarray(pose[i], np.float64), np.asarray(betas[i], np.float64),
            np.asarray(transl[i], np.float64),
        )  # fmt: skip
        # float32 against float64, at the size of the posed coordinates (transl included)
        size = float(np.abs(verts).max())
        assert_close(out.vertices[i], verts, scale=size)
        assert_close(out.joints[i], joints, scale=size)
        world[:, :3, 3] += np.asarray(transl[i])
        assert_close(out.joint_transforms[i], world, scale=size)


def test_fewer_betas_use_leading_components(toy_model):
    pose, betas, _ = random_inputs(jax.random.key(2), (), num_betas=4)
    padded = jnp.concatenate([betas, jnp.zeros(6)])
    a = smpl_forward(toy_model, pose, betas).vertices
    b = smpl_forward(toy_model, pose, padded).vertices
    assert_close(a, b)
    verts, _, _ = numpy_smpl(toy_model.to_arrays(), np.asarray(pose, np.float64),
                             np.asarray(betas, np.float64), np.zeros(3))  # fmt: skip
    assert_close(a, verts)


def test_rest_pose_is_template(toy_model):
    out = smpl_forward(toy_model, jnp.zeros(72))
    assert_close(out.vertices, toy_model.v_template)
    assert_close(out.joints, toy_model.J_regressor @ toy_model.v_template)


def test_root_rotation_is_rigid(toy_model):
    # rotating only the root turns the whole body about the root joint, with no
    # pose correctives (the pose feature leaves the root out)
    w = jnp.array([0.4, -1.1, 0.7])
    out = smpl_forward(toy_model, jnp.concatenate([w, jnp.zeros(69)]))
    rmat = Rotation.from_rotvec(np.asarray(w, np.float64)).as_matrix()
    root = np.asarray(toy_model.J_regressor[0] @ toy_model.v_template, np.float64)
    want = (np.asarray(toy_model.v_template, np.float64) - root) @ rmat.T + root
    assert_close(out.vertices, want)


def test_translation_shifts_everything(toy_model):
    pose, betas, transl = random_inputs(jax.random.key(3))
    a = smpl_forward(toy_model, pose, betas)
    b = smpl_forward(toy_model, pose, betas, transl)
    # differences of coordinates: the rounding is that of the coordinates themselves
    size = max(float(jnp.abs(a.vertices).max()), float(jnp.abs(b.vertices).max()))
    assert_close(b.vertices - a.vertices, np.broadcast_to(transl, a.vertices.shape), scale=size)
    assert_close(b.joints - a.joints, np.broadcast_to(transl, a.joints.shape), scale=size)


def test_jit_vmap_and_plain_agree(toy_model):
    pose, betas, transl = random_inputs(jax.random.key(4), (5,))
    plain = smpl_forward(toy_model, pose, betas, transl)
    jitted = jax.jit(smpl_forward)(toy_model, pose, betas, transl)
    mapped = jax.vmap(smpl_forward, in_axes=(None, 0, 0, 0))(toy_model, pose, betas, transl)
    one_by_one = [smpl_forward(toy_model, pose[i], betas[i], transl[i]) for i in range(5)]
    for other in (jitted, mapped):
        for name, x, y in zip(plain._fields, plain, other):
            assert_close(x, y, err_msg=name)  # float32 rounding only, fused differently
    for i, single in enumerate(one_by_one):
        assert_close(single.vertices, plain.vertices[i])


def test_leading_dims_broadcast(toy_model):
    pose, _, _ = random_inputs(jax.random.key(5), (2, 3))
    betas = jax.random.normal(jax.random.key(6), (10,))  # one subject for all frames
    out = smpl_forward(toy_model, pose, betas, jnp.zeros((2, 1, 3)))
    assert out.vertices.shape == (2, 3, toy_model.num_vertices, 3)
    assert out.joints.shape == (2, 3, 24, 3)
    assert out.joint_transforms.shape == (2, 3, 24, 4, 4)
    assert_close(out.vertices[1, 2], smpl_forward(toy_model, pose[1, 2], betas).vertices)


def test_gradients_match_finite_differences():
    with jax.enable_x64(True):
        model = random_model(jax.random.key(7), num_vertices=60, num_betas=4, dtype=jnp.float64)
        pose, betas, transl = (
            jnp.asarray(x, jnp.float64) for x in random_inputs(jax.random.key(8), (), 4)
        )
        weights = jax.random.normal(jax.random.key(9), (60, 3), jnp.float64)
        loss = lambda p, b, t: jnp.sum(weights * smpl_forward(model, p, b, t).vertices)  # noqa: E731
        # check_grads's own comparison: a finite-difference bound (eps = 1e-6 in
        # float64), not rounding
        check_grads(
            loss,
            (pose, betas, transl),
            order=1,
            modes=("rev", "fwd"),
            eps=1e-6,
            atol=1e-6,
            rtol=1e-6,
        )
        # the rest pose, where Rodrigues' naive form would divide 0 by 0
        check_grads(
            loss,
            (jnp.zeros(72), betas, transl),
            order=1,
            modes=("rev",),
            eps=1e-6,
            atol=1e-6,
            rtol=1e-6,
        )


def test_float32_gradients_finite_at_rest(toy_model):
    def loss(pose, betas, transl):
        out = smpl_forward(toy_model, pose, betas, transl)
        return jnp.sum(out.vertices**2) + jnp.sum(out.joints**2)

    grads = jax.grad(loss, argnums=(0, 1, 2))(jnp.zeros(72), jnp.zeros(10), jnp.zeros(3))
    for g in grads:
        assert np.all(np.isfinite(g)) and np.any(g != 0)


def test_forward_kinematics_on_a_chain():
    # three joints in a line along x, each turning 90 degrees about z
    rest = jnp.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    quarter = Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix()
    rots = jnp.asarray(np.stack([quarter] * 3), jnp.float32)
    world = forward_kinematics(rots, rest, (-1, 0, 1))
    # translations are composed from the 2 m rest offsets
    assert_close(world[:, :3, 3], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], scale=2.0)
    assert_close(world[2, :3, :3], Rotation.from_rotvec([0, 0, 3 * np.pi / 2]).as_matrix(),
                 scale=1.0)  # fmt: skip
    with pytest.raises(ValueError, match=r"parents\[2\]: expected a parent index in \[0, 2\)"):
        forward_kinematics(rots, rest, (-1, 0, 2))


@pytest.mark.parametrize("parents", [SMPL_PARENTS, (-1, 0, 1, 0, 3, 1, 2, 5, 4, 0)])
def test_frame_minor_chain_is_forward_kinematics(parents):
    """The training loops' chain (frame-minor, a tree level at a time) gives the teaching
    loop's rotations and positions, on SMPL's tree and on one whose levels are not
    contiguous runs of joint numbers."""
    from actionkit.body.kinematics import chain_minor

    n = len(parents)
    rng = np.random.default_rng(7)
    rots = jnp.asarray(Rotation.from_rotvec(rng.normal(size=(5 * n, 3))).as_matrix(),
                       jnp.float32).reshape(5, n, 3, 3)  # fmt: skip
    rest = jnp.asarray(rng.normal(size=(n, 3)), jnp.float32)
    world = forward_kinematics(rots, rest, parents)  # [5, J, 4, 4]
    minor = jnp.moveaxis(rots.reshape(5, n, 9), 0, -1)  # [J, 9, F]
    g, pos = chain_minor([minor[:, i] for i in range(9)], [rest[:, c, None] for c in range(3)],
                         parents)  # fmt: skip
    assert_close(jnp.moveaxis(jnp.stack(g, -1), 1, 0).reshape(5, n, 3, 3), world[..., :3, :3],
                 scale=1.0)  # fmt: skip
    assert_close(jnp.moveaxis(jnp.stack(pos, -1), 1, 0), world[..., :3, 3],
                 scale=float(jnp.abs(world[..., :3, 3]).max()))  # fmt: skip


@pytest.mark.parametrize(
    "kwargs, exc, message",
    [
        (dict(pose=jnp.zeros(69)), ValueError, r"pose: expected shape \[\.\.\., 72\], got \(69,\)"),
        (
            dict(pose=jnp.zeros((2, 24, 3))),
            ValueError,
            r"pose: expected shape \[\.\.\., 72\], got \(2, 24, 3\)",
        ),
        (
            dict(pose=jnp.zeros(72, jnp.int32)),
            TypeError,
            "pose: expected a floating-point array, got dtype int32",
        ),
        (
            dict(betas=jnp.zeros(11)),
            ValueError,
            r"betas: expected shape \[\.\.\., S\] with S <= 10 .*got \(11,\)",
        ),
        (
            dict(transl=jnp.zeros(2)),
            ValueError,
            r"transl: expected shape \[\.\.\., 3\], got \(2,\)",
        ),
        (
            dict(pose=jnp.zeros((2, 72)), betas=jnp.zeros((3, 10))),
            ValueError,
            "Incompatible shapes",
        ),
    ],
)
def test_bad_inputs_raise_early(toy_model, kwargs, exc, message):
    kwargs = {"pose": jnp.zeros(72), **kwargs}
    with pytest.raises(exc, match=message):
        smpl_forward(toy_model, **kwargs)
    with pytest.raises(exc, match=message):  # at trace time, under jit too
        jax.jit(smpl_forward)(toy_model, **kwargs)


def test_model_arrays_are_validated(toy_model):
    good = toy_model.to_arrays()
    cases = {
        "weights": (
            np.ones((toy_model.num_vertices, 23)),
            r"weights: expected shape \[V, 24\] \(24 joints",
        ),
        "J_regressor": (
            np.ones((52, toy_model.num_vertices)),
            r"J_regressor: expected shape \[24, V\] \(24 joints.*got \(52, 300\)",
        ),
        "posedirs": (
            np.ones((toy_model.num_vertices, 3, 10)),
            r"posedirs: expected shape \[V, 3, 207\]",
        ),
        "shapedirs": (
            np.ones((299, 3, 10)),
            r"shapedirs: expected shape \[V, 3, S\] with V = 300 \(from v_template\), "
            r"got \(299, 3, 10\)",
        ),
        "f": (np.array([[0, 1, 300]]), r"f: expected vertex indices in \[0, 300\)"),
    }
    for key, (bad, message) in cases.items():
        with pytest.raises(ModelFormatError, match=message):
            SMPLModel.from_arrays({**good, key: bad})
    missing = dict(good)
    del missing["posedirs"]
    with pytest.raises(ModelFormatError, match="posedirs: missing"):
        SMPLModel.from_arrays(missing)
    tree = good["kintree_table"].copy()
    tree[0, 5] = 7
    with pytest.raises(ModelFormatError, match=r"kintree_table: parents\[5\]"):
        SMPLModel.from_arrays({**good, "kintree_table": tree})


def test_smpl_tree_and_random_model_are_valid(toy_model):
    assert toy_model.parents == SMPL_PARENTS
    w = np.asarray(toy_model.weights)
    assert np.all(w >= 0)
    assert_close(w.sum(1), 1.0, scale=1.0)
    r = np.asarray(toy_model.J_regressor)
    assert np.all(r >= 0)
    assert_close(r.sum(1), 1.0, scale=1.0)
    same = random_model(jax.random.key(0), num_vertices=300, num_betas=10)
    for a, b in zip(jax.tree.leaves(toy_model), jax.tree.leaves(same)):
        np.testing.assert_array_equal(a, b)
