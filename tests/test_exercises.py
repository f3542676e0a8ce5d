"""The exercise checks accept right answers and name the usual mistakes."""

import jax.numpy as jnp
import numpy as np

from actionkit.body import exercises
from actionkit.body.smpl import pose_features


def test_pose_feature_check():
    assert exercises.check_pose_features(pose_features).ok
    eye = jnp.eye(3)

    def with_root(r):
        return (r - jnp.broadcast_to(eye, r.shape)).reshape(r.shape[:-3] + (-1,))

    def no_identity(r):
        return r[..., 1:, :, :].reshape(r.shape[:-3] + (-1,))

    def column_major(r):
        rel = r[..., 1:, :, :] - jnp.broadcast_to(eye, r[..., 1:, :, :].shape)
        return jnp.swapaxes(rel, -1, -2).reshape(r.shape[:-3] + (-1,))

    def broken(r):
        raise RuntimeError("todo")

    cases = {
        with_root: "216",
        no_identity: "identity",
        column_major: "column by column",
        broken: "raised",
    }
    for fn, words in cases.items():
        verdict = exercises.check_pose_features(fn)
        assert not verdict.ok and words in verdict.message, verdict


def test_rest_offsets_check():
    def right(j, parents):
        p = np.array(parents)
        return np.asarray(j) - np.where(p[:, None] >= 0, np.asarray(j)[np.maximum(p, 0)], 0)

    assert exercises.check_rest_offsets(right).ok
    assert (
        "root"
        in exercises.check_rest_offsets(
            lambda j, p: right(j, p) * np.r_[0, np.ones(23)][:, None]
        ).message
    )
    assert "sign" in exercises.check_rest_offsets(lambda j, p: -right(j, p)).message


def test_number_check():
    assert exercises.check_number(459, 9 * 51, "459: 9 x 51").ok
    v = exercises.check_number(468, 9 * 51, "459: 9 x 51")
    assert not v.ok and str(v).startswith("not yet")
    assert not exercises.check_number("many", 3, "x").ok


def test_bone_and_scaling_checks():
    assert exercises.check_merged_bone("LHipJoint", "pelvis").ok
    assert exercises.check_merged_bone("LeftForeArm", "left_elbow").ok
    assert not exercises.check_merged_bone("LeftForeArm", "left_wrist").ok

    def right(c, s, n):
        return c * (s / np.sqrt(n - 1))[:, None]

    assert exercises.check_shape_scaling(right).ok
    v = exercises.check_shape_scaling(lambda c, s, n: c * (s / np.sqrt(n))[:, None])
    assert not v.ok and "N - 1" in v.message
    v = exercises.check_shape_scaling(lambda c, s, n: c * s[:, None])
    assert not v.ok and "sqrt(N - 1)" in v.message


def test_euler_order_check():
    assert exercises.check_euler_order("Rz @ Ry @ Rx").ok
    v = exercises.check_euler_order("Rx @ Ry @ Rz")
    assert not v.ok and "reversed" in v.message
    assert exercises.check_euler_order("Ry @ Rx", "Yrotation Xrotation").ok
