"""Fitting pose blend shapes to DQS and joint regressors to example shapes, on
the toy model and on synthetic shapes with a known answer."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near, is_close, rounding_tolerance

from actionkit.body.fitting import (
    _local_features,
    fit_joint_regressor,
    fit_pose_blend_shapes,
    sample_poses,
)
from actionkit.body.kinematics import forward_kinematics
from actionkit.body.rotations import axis_angle_to_matrix
from actionkit.body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS
from actionkit.body.skinning import dual_quaternion_skinning
from actionkit.body.smpl import (
    linear_blend_skinning,
    regress_joints,
    skinning_transforms,
    smpl_forward,
)
from actionkit.body.toy_model import random_model


@pytest.fixture(scope="module")
def model():
    return random_model(jax.random.key(0), num_vertices=400)


@pytest.fixture(scope="module")
def fitted(model):
    # "auto" fits both variants, so the report carries both for the checks below
    return fit_pose_blend_shapes(
        model, jax.random.key(1), num_poses=1500, locality="auto", progress=False
    )


def dqs_error_mm(model, key, num=200):
    """Mean distance (mm) from SMPL's output to DQS of the template, on fresh poses.

    Written from body_model's public steps, apart from the fitting code."""
    return float(_dqs_error(model, sample_poses(key, num))) * 1e3


@jax.jit
def _dqs_error(model, pose):
    num = pose.shape[0]
    verts = smpl_forward(model, pose).vertices
    rest = regress_joints(model.J_regressor, model.v_template)
    rest = jnp.broadcast_to(rest, (num,) + rest.shape)
    G = forward_kinematics(axis_angle_to_matrix(pose.reshape(num, 24, 3)), rest, model.parents)
    template = jnp.broadcast_to(model.v_template, (num,) + model.v_template.shape)
    goal = dual_quaternion_skinning(model.weights, skinning_transforms(G, rest), template)
    return jnp.linalg.norm(verts - goal, axis=-1).mean()


# --- sample_poses --------------------------------------------------------------------


def test_sample_poses():
    poses = np.asarray(sample_poses(jax.random.key(0), 500, scale=0.4))
    assert poses.shape == (500, 72) and poses.dtype == np.float32
    np.testing.assert_array_equal(poses[:, :3], 0.0)  # the root is never posed
    # truncated at two standard deviations (2 x 0.4, rounded to float32)
    assert np.abs(poses).max() <= 0.8 + rounding_tolerance(poses, scale=0.8, ulps=2)
    assert_near(poses[:, 3:].std(), 0.35, atol=0.05,
                why="a truncated N(0, 0.4^2) has std 0.35; 34,500 samples")  # fmt: skip
    np.testing.assert_array_equal(poses, sample_poses(jax.random.key(0), 500, scale=0.4))
    assert not is_close(poses, sample_poses(jax.random.key(1), 500, scale=0.4))
    elbows = np.asarray(sample_poses(jax.random.key(0), 10, joints=["left_elbow", 19]))
    moved = np.flatnonzero(np.abs(elbows.reshape(10, 24, 3)).sum((0, 2)))
    np.testing.assert_array_equal(moved, [18, 19])
    per_joint = np.zeros(24)
    per_joint[4] = 1.0
    knees = np.asarray(sample_poses(jax.random.key(0), 10, scale=per_joint))
    assert np.flatnonzero(np.abs(knees.reshape(10, 24, 3)).sum((0, 2))).tolist() == [4]


def test_sample_poses_errors():
    with pytest.raises(ValueError, match=r"scale: expected a float or shape \[24\], got \(3,\)"):
        sample_poses(jax.random.key(0), 4, scale=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="joints: .*the root is never posed.*'pelvis'"):
        sample_poses(jax.random.key(0), 4, joints=["pelvis"])
    with pytest.raises(ValueError, match="num: expected a non-negative int"):
        sample_poses(jax.random.key(0), -1)


# --- pose blend shapes ---------------------------------------------------------------


def test_fit_reduces_heldout_error(fitted):
    posedirs, report = fitted
    assert posedirs.shape == (400, 3, 207) and posedirs.dtype == jnp.float32
    assert report["num_train"] == 1200 and report["num_holdout"] == 300
    # measured: 10.0 -> 7.0 mm overall. The toy's random skeleton puts both feet
    # close together, so ~10% of its vertices are skinned across both legs (8 joints
    # between them): no pose-linear corrective can follow DQS there, and they carry
    # most of the remaining error. On arm vertices the error drops 3-4 fold.
    assert report["fit_mean_mm"] < 0.8 * report["lbs_mean_mm"]
    assert report["fit_p95_mm"] < report["lbs_p95_mm"]
    for region in ("shoulders", "elbows", "wrists"):
        assert report[f"{region}_num_vertices"] > 10
        assert report[f"{region}_fit_mean_mm"] < 0.5 * report[f"{region}_lbs_mean_mm"], region
    assert report["fit_mean_mm"] == min(report["global_fit_mean_mm"], report["local_fit_mean_mm"])
    assert report["local"] in (0.0, 1.0)
    assert all(isinstance(v, float) for v in report.values())


def test_fitted_posedirs_through_smpl_forward(model, fitted):
    # an independent check of the report: the fitted model, run by smpl_forward on
    # fresh poses, is closer to DQS than the same model without correctives
    posedirs, _ = fitted
    zero = dataclasses.replace(model, posedirs=jnp.zeros_like(model.posedirs))
    with_fit = dataclasses.replace(model, posedirs=posedirs)
    key = jax.random.key(7)
    assert dqs_error_mm(with_fit, key) < 0.8 * dqs_error_mm(zero, key)
    # zero at the rest pose by construction: the pose feature is zero there
    rest = smpl_forward(with_fit, jnp.zeros(72)).vertices
    np.testing.assert_array_equal(rest, smpl_forward(zero, jnp.zeros(72)).vertices)


def test_fit_is_deterministic(model):
    kw = dict(num_poses=300, locality=False, progress=False)
    a, ra = fit_pose_blend_shapes(model, jax.random.key(3), **kw)
    b, rb = fit_pose_blend_shapes(model, jax.random.key(3), batch=64, **kw)
    assert_close(a, b)  # batching does not change the answer
    assert ra.keys() == rb.keys()
    for k in ra.keys() - {"seconds"}:
        assert_close(ra[k], rb[k], dtype=np.float32, err_msg=k)  # float32 fits, reported as floats
    c, _ = fit_pose_blend_shapes(model, jax.random.key(4), **kw)
    assert not is_close(a, c)


def test_lbs_target_needs_no_correctives(model):
    posedirs, report = fit_pose_blend_shapes(
        model, jax.random.key(5), num_poses=200, target=linear_blend_skinning, progress=False
    )
    # target and model skin alike: only float32 rounding of the coordinates remains
    size = float(jnp.abs(model.v_template).max())  # metres
    assert_close(report["lbs_mean_mm"], 0.0, scale=1e3 * size, dtype=np.float32)
    assert_close(posedirs, 0.0, scale=size)


def test_local_features():
    parents = SMPL_PARENTS
    idx = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
    rows = [
        {"left_elbow": 1.0},  # one joint: rigid, no corrective
        {"left_elbow": 0.5, "left_shoulder": 0.5},  # the child's rotation only
        {"left_wrist": 0.5, "left_shoulder": 0.5},  # both rotations below the shoulder
        {"left_hip": 0.3, "right_hip": 0.7},  # siblings: the pelvis moves both
        {"left_collar": 0.5, "neck": 0.5},  # siblings under spine3
    ]
    weights = np.zeros((len(rows), 24))
    for v, row in enumerate(rows):
        for name, w in row.items():
            weights[v, idx[name]] = w
    groups = _local_features(weights, parents)
    got = {v: [SMPL_JOINT_NAMES[j] for j in joints] for joints, vs in groups.items() for v in vs}
    assert got == {
        0: [],
        1: ["left_elbow"],
        2: ["left_elbow", "left_wrist"],
        3: ["left_hip", "right_hip"],
        4: ["neck", "left_collar"],
    }


def test_local_fit_uses_only_local_features(model):
    posedirs, report = fit_pose_blend_shapes(
        model, jax.random.key(6), num_poses=300, locality=True, progress=False
    )
    assert report["local"] == 1.0 and "global_fit_mean_mm" not in report
    used = np.asarray(jnp.abs(posedirs).max(axis=1)).reshape(400, 23, 9).max(-1) > 0  # [V, 23]
    allowed = np.zeros_like(used)
    for joints, verts in _local_features(np.asarray(model.weights), model.parents).items():
        allowed[np.ix_(verts, [j - 1 for j in joints])] = True
    assert used.any() and not (used & ~allowed).any()


def test_fit_pose_blend_shapes_errors(model):
    with pytest.raises(ValueError, match=r"holdout: expected a fraction in \(0, 1\), got 1.5"):
        fit_pose_blend_shapes(model, jax.random.key(0), holdout=1.5)
    with pytest.raises(ValueError, match="target: expected 'dqs' or a skinning function"):
        fit_pose_blend_shapes(model, jax.random.key(0), target="lbs")
    with pytest.raises(ValueError, match=r"num_poses: .*got 2 \(2 train, 0 held out\)"):
        fit_pose_blend_shapes(model, jax.random.key(0), num_poses=2)
    with pytest.raises(ValueError, match="locality: expected True, False or 'auto'"):
        fit_pose_blend_shapes(model, jax.random.key(0), locality="yes")


# --- joint regressor -----------------------------------------------------------------


def synthetic_shapes(num_shapes=30, num_v=200, num_j=6, seed=0):
    """Shapes whose joints are exact convex combinations of 3 nearby vertices."""
    rng = np.random.default_rng(seed)
    template = rng.uniform(-0.5, 0.5, (num_v, 3))
    truth = np.zeros((num_j, num_v))
    for j in range(num_j):
        near = np.argsort(np.linalg.norm(template - template[30 * j], axis=1))[:3]
        truth[j, near] = rng.dirichlet(np.ones(3))
    # per-vertex shape variation of ~2 cm, and each shape somewhere else in space
    shapes = template + 0.02 * rng.normal(size=(num_shapes, num_v, 3))
    shapes = shapes + 0.3 * rng.normal(size=(num_shapes, 1, 3))
    return shapes, np.einsum("jv,nvc->njc", truth, shapes), truth


def test_regressor_recovers_convex_combinations():
    shapes, joints, truth = synthetic_shapes()
    regressor, report = fit_joint_regressor(shapes, joints, support=16, key=jax.random.key(0))
    assert regressor.shape == (6, 200) and regressor.dtype == np.float64
    assert (regressor >= 0).all()
    assert_close(regressor.sum(1), 1.0, scale=1.0)  # renormalised in float64
    assert_near(regressor, truth, atol=1e-6,
                why="NNLS recovers the noiseless weights; its sum row (1e3 x the data) "
                    "and the 2 cm offsets amplify float64 rounding")  # fmt: skip
    np.testing.assert_array_equal(report["nonzeros"], 3)
    assert report["num_train"] == 24 and report["num_holdout"] == 6
    assert report["joint_mean_mm"].shape == (6,)
    assert_near(report["holdout_max_mm"], 0.0, atol=1e-3,
                why="held-out shapes follow the same exact combinations")  # fmt: skip


def test_regressor_with_noise_stays_sparse_and_close():
    shapes, joints, truth = synthetic_shapes(seed=1)
    noisy = joints + 0.002 * np.random.default_rng(2).normal(size=joints.shape)  # 2 mm
    regressor, report = fit_joint_regressor(shapes, noisy, support=32)  # last shapes held out
    assert (regressor >= 0).all()
    assert_close(regressor.sum(1), 1.0, scale=1.0)
    assert (report["nonzeros"] <= 32).all()
    assert 1.0 < report["holdout_mean_mm"] < 6.0  # about the noise's own size
    clean = np.linalg.norm(np.einsum("jv,nvc->njc", regressor, shapes) - joints, axis=-1)
    assert_near(
        clean.mean(),
        0.0,
        atol=0.002,
        why="fitted through 2 mm noise, it predicts the clean joints to within 2 mm",
    )


def test_regressor_errors():
    shapes, joints, _ = synthetic_shapes(num_shapes=5)
    with pytest.raises(ValueError, match=r"vertices: expected shape \[N, V, 3\], got \(200, 3\)"):
        fit_joint_regressor(shapes[0], joints)
    with pytest.raises(ValueError, match=r"joints: expected shape \[N, J, 3\] with N = 5"):
        fit_joint_regressor(shapes, joints[:4])
    with pytest.raises(ValueError, match="support: expected a positive int"):
        fit_joint_regressor(shapes, joints, support=0)
    with pytest.raises(ValueError, match=r"holdout: expected a fraction in \[0, 1\)"):
        fit_joint_regressor(shapes, joints, holdout=1.0)
