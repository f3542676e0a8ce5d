"""The kit's own body: the packaged file is a valid SMPL model that looks like a
person, agrees with the SMPL formulation, and the build reproduces it."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near
from reference import numpy_smpl

from actionkit.body.makehuman import build
from actionkit.body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS
from actionkit.body.smpl import smpl_forward
from actionkit.body.smpl_io import load_model

J = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}


@pytest.fixture(scope="module")
def body():
    return build.load_body()


def test_packaged_file_loads_as_an_smpl_model(body):
    again = load_model(build.BODY_FILE)
    assert_near(body.num_vertices, 6890, atol=0.01 * 6890,
                why="decimated to about SMPL's 6890 vertices, within 1 %")  # fmt: skip
    assert body.num_betas == 10 and body.parents == SMPL_PARENTS
    for a, b in zip(jax.tree.leaves(body), jax.tree.leaves(again)):
        np.testing.assert_array_equal(a, b)


def test_weights_and_regressor_are_valid(body):
    w = np.asarray(body.weights, np.float64)  # stored in float32, summed in float64
    assert w.min() >= 0
    assert_close(w.sum(1), 1.0, scale=1.0, dtype=np.float32)
    assert np.all((w > 0).sum(1) <= 8)  # MakeHuman's <= 8 bones, some merged
    r = np.asarray(body.J_regressor, np.float64)
    assert r.min() >= 0
    assert_close(r.sum(1), 1.0, scale=1.0, dtype=np.float32)
    assert np.all((r > 0).sum(1) < 0.1 * body.num_vertices)  # sparse
    faces = np.asarray(body.faces)
    assert faces.min() == 0 and faces.max() == body.num_vertices - 1  # every vertex used
    assert np.all(faces[:, 0] != faces[:, 1]) and np.all(faces[:, 1] != faces[:, 2])


def test_looks_like_a_person_in_a_t_pose(body):
    out = smpl_forward(body, jnp.zeros(72))
    v, j = np.asarray(out.vertices), np.asarray(out.joints)
    height = v[:, 1].max() - v[:, 1].min()
    assert 1.5 < height < 1.85  # metres, Y up
    assert j[J["head"], 1] > j[J["neck"], 1] > j[J["spine3"], 1] > j[J["pelvis"], 1]
    assert j[J["pelvis"], 1] > j[J["left_knee"], 1] > j[J["left_ankle"], 1]
    for side, sign in (("left", 1), ("right", -1)):  # SMPL: the body's left is +x
        assert sign * j[J[f"{side}_wrist"], 0] > sign * j[J[f"{side}_elbow"], 0] > 0.3
        assert_near(j[J[f"{side}_wrist"], 1], j[J[f"{side}_shoulder"], 1], atol=0.04,
                    why="T-pose: the arm is level, within 4 cm over its 45 cm")  # fmt: skip
        assert j[J[f"{side}_foot"], 2] > j[J[f"{side}_ankle"], 2]  # toes point +Z
    # mirror symmetric: left and right joints mirror in x
    for name in SMPL_JOINT_NAMES:
        if name.startswith("left"):
            mirrored = j[J[name.replace("left", "right")]] * np.array([-1, 1, 1])
            assert_near(j[J[name]], mirrored, atol=5e-3,
                        why="decimation and the regressor fit are not mirror-exact: "
                            "left and right joints mirror within 5 mm")  # fmt: skip


def test_agrees_with_the_smpl_formulation(body):
    arrays = body.to_arrays()
    key = jax.random.key(3)
    pose = 0.4 * jax.random.normal(key, (72,))
    betas = jax.random.normal(jax.random.fold_in(key, 1), (10,))
    transl = jnp.array([0.1, -0.2, 0.3])
    out = jax.jit(smpl_forward)(body, pose, betas, transl)
    verts, joints, _ = numpy_smpl(
        arrays, np.asarray(pose, np.float64), np.asarray(betas, np.float64), np.asarray(transl)
    )
    # float32 rounding at the size of the posed coordinates (~2 m with transl)
    size = float(np.abs(verts).max())
    assert_close(out.vertices, verts, scale=size)
    assert_close(out.joints, joints, scale=size)


def test_shape_space_is_scaled_pca(body):
    dirs = np.asarray(body.shapedirs, np.float64).reshape(-1, body.num_betas)
    gram = dirs.T @ dirs
    off = gram - np.diag(np.diag(gram))
    # orthogonal components, up to the float32 rounding of the stored directions
    assert_close(off, 0.0, scale=np.diag(gram).max(), dtype=np.float32)
    assert np.all(np.diff(np.diag(gram)) < 0)  # sorted by variance
    report = build.load_report()
    assert report["shape_space"]["explained_total"] > 0.95


def test_joints_follow_body_shape(body):
    # the first component is overall size (height and span); the skeleton must scale with it
    def span(beta1):
        out = smpl_forward(body, jnp.zeros(72), jnp.array([beta1] + [0.0] * 9))
        v, j = np.asarray(out.vertices), np.asarray(out.joints)
        return v[:, 1].max() - v[:, 1].min(), j[J["head"], 1] - j[J["left_ankle"], 1]

    (h_lo, s_lo), (h_hi, s_hi) = span(-2.0), span(2.0)
    assert abs(h_hi - h_lo) > 0.1  # the component changes height
    assert_near(s_hi / s_lo, h_hi / h_lo, atol=0.03 * h_hi / h_lo,
                why="the regressed skeleton scales with stature within 3 %")  # fmt: skip


def test_pose_blend_shapes_are_learned_and_vanish_at_rest(body):
    assert float(jnp.abs(body.posedirs).max()) > 1e-4  # not zeros
    plain = dataclasses.replace(body, posedirs=jnp.zeros_like(body.posedirs))
    np.testing.assert_array_equal(
        smpl_forward(body, jnp.zeros(72)).vertices, smpl_forward(plain, jnp.zeros(72)).vertices
    )
    report = build.load_report()["pose_blend_shapes"]
    for region in ("shoulders", "elbows", "wrists"):
        assert report[f"{region}_fit_mean_mm"] < report[f"{region}_lbs_mean_mm"]


def test_small_build_is_deterministic_and_sound():
    a = build.build_body(build.PRESETS["test"], progress=False)
    b = build.build_body(build.PRESETS["test"], progress=False)
    for key, value in a.model.to_arrays().items():
        np.testing.assert_array_equal(value, b.model.to_arrays()[key], err_msg=key)
    assert_near(a.model.num_vertices, 1500, atol=30,
                why="the test preset decimates to about 1500 vertices, within 2 %")  # fmt: skip
    assert_near(a.report["joint_regressor"]["test_mean_mm"], 0.0, atol=15,
                why="held-out joint error (mm) of the small build's regressor fit")  # fmt: skip
    pb = a.report["pose_blend_shapes"]
    assert pb["fit_mean_mm"] < pb["lbs_mean_mm"]


def test_default_build_reproduces_the_packaged_file():
    result = build.build_body(build.PRESETS["default"], progress=False)
    diff = build.compare_with_packaged(result.model)
    assert diff["f"] == 0 and diff["kintree_table"] == 0
    # bit-identical on the machine that built it (`actionkit build-body --check`
    # says so). Decimation amplifies last-bit differences of another CPU's maths
    # to sub-millimetre shifts, so elsewhere the bound is a millimetre, not zero.
    bounds = {"v_template": 1e-3, "shapedirs": 1e-4, "posedirs": 1e-3, "J_regressor": 1e-3,
              "weights": 1e-2}  # fmt: skip
    for key, bound in bounds.items():
        assert_near(diff[key], 0.0, atol=bound, err_msg=key,
                    why="decimation amplifies another CPU's last bits")  # fmt: skip


def test_bone_mapping_covers_every_bone():
    from actionkit.body.makehuman import assets

    rig = assets.load_rig()
    merge = build.bone_to_joint_matrix(list(rig))
    assert merge.shape == (31, 24)
    np.testing.assert_array_equal(merge.sum(1), np.ones(31))  # each bone in one joint
    assert np.all(merge.sum(0) >= 1)  # each joint has a bone
    with pytest.raises(ValueError, match="bones not mapped"):
        build.bone_to_joint_matrix(list(rig) + ["Tail"])
