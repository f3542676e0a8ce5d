"""Synthetic action generator: determinism, shapes, plausibility, camera, handedness."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near, is_close
from scipy.spatial.transform import Rotation

from actionkit.body.skeleton import SMPL_JOINT_NAMES
from actionkit.body.smpl import shape_blend, smpl_forward
from actionkit.motion import synthetic as S
from actionkit.motion.clip import MotionClip

J = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
FEET = [J[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]


@pytest.fixture(scope="module")
def body():
    return S.forward._default_model()


@pytest.fixture(scope="module")
def style():
    return S.sample_subject(jax.random.key(1), "S1")


@pytest.fixture(scope="module")
def clips(style):
    return {a: S.generate_clip(jax.random.key(7), a, style) for a in S.ACTIONS}


def _joints(body, clip):
    """World joints ``[T, 24, 3]`` from the full SMPL forward pass (not the generator's)."""
    out = smpl_forward(body, jnp.asarray(clip.pose), jnp.asarray(clip.betas)[None],
                       jnp.asarray(clip.transl))  # fmt: skip
    return np.asarray(out.joints, float)


def _body_frame(clip, joints):
    """Joints relative to the pelvis, rotated into the body's own frame (faces +Z)."""
    rot = Rotation.from_rotvec(clip.pose[:, :3].astype(float)).as_matrix()  # [T, 3, 3]
    return np.einsum("tba,tjb->tja", rot, joints - joints[:, :1])


def test_actions_splits_and_subjects():
    assert len(S.ACTIONS) >= 10 and len(set(S.ACTIONS)) == len(S.ACTIONS)
    members = [s for split in S.SPLITS.values() for s in split]
    assert len(members) == len(set(members)) == 7 and set(members) == set(S.SUBJECTS)
    assert S.split_of("S9") == "test" and S.split_of("S5") == "validation"
    assert S.split_of("S1") == "train"
    with pytest.raises(KeyError):
        S.split_of("S2")


def test_clip_shapes_and_dtypes(clips):
    for action, c in clips.items():
        assert isinstance(c, MotionClip) and c.action == action and c.subject == "S1"
        t = c.num_frames
        assert t == S.NUM_FRAMES == 120 and c.fps == 30
        assert c.pose.shape == (t, 72) and c.pose.dtype == np.float32
        assert c.betas.shape == (10,) and c.transl.shape == (t, 3)
        assert c.camera.shape == (t, 3) and c.keypoints2d.shape == (t, 24, 2)
        assert c.visibility.shape == (t, 24) and c.visibility.dtype == bool
        for arr in (c.pose, c.transl, c.camera, c.keypoints2d):
            assert arr.dtype == np.float32 and np.all(np.isfinite(arr))


def test_deterministic_by_key(style):
    a = S.generate_clip(jax.random.key(3), "punch", style)
    b = S.generate_clip(jax.random.key(3), "punch", style)
    c = S.generate_clip(jax.random.key(4), "punch", style)
    for k in ("pose", "transl", "camera", "keypoints2d", "visibility"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert not is_close(a.pose, c.pose) and not is_close(a.camera, c.camera)
    s1, s2 = S.sample_subject(jax.random.key(0), "S1"), S.sample_subject(jax.random.key(0), "S1")
    assert s1 == s2 and s1 != S.sample_subject(jax.random.key(2), "S1")


def test_dataset_stable_when_actions_are_added():
    key = jax.random.key(11)
    small = S.generate_dataset(key, actions=("wave",), subjects=("S1", "S9"),
                               trials_per_action=2, num_frames=30)  # fmt: skip
    big = S.generate_dataset(key, actions=("walk", "wave"), subjects=("S1", "S9"),
                             trials_per_action=2, num_frames=30)  # fmt: skip
    assert len(small) == 4 and len(big) == 8
    by_name = {c.name: c for c in big}
    for c in small:
        np.testing.assert_array_equal(c.pose, by_name[c.name].pose)
    assert len({c.name for c in big}) == 8
    assert not is_close(small[0].pose, small[1].pose)  # trials differ


def test_generator_joints_match_smpl_forward(body, clips):
    c = clips["kick"]
    rest, _ = S.forward._rest_body(body, jnp.asarray(c.betas))
    fk = np.asarray(S.forward._posed_joints(jnp.asarray(c.pose), rest)) + c.transl[:, None]
    # the same float32 kinematics as smpl_forward's joints (_joints casts to float64)
    assert_close(fk, _joints(body, c), dtype=np.float32)


def test_forward_leg_swing_moves_ankle_forward(body):
    rest = np.asarray(smpl_forward(body, np.zeros(72, np.float32)).joints)
    for side in ("left", "right"):
        pose = S.pose_from_euler({f"{side}_hip": S.hip(flex=40)})
        posed = np.asarray(smpl_forward(body, pose).joints)
        a = J[f"{side}_ankle"]
        assert posed[a, 2] - rest[a, 2] > 0.3  # forwards, +Z
        knee = np.asarray(
            smpl_forward(body, S.pose_from_euler({f"{side}_knee": S.knee(60)})).joints
        )
        assert knee[a, 2] - rest[a, 2] < -0.2  # knee flexion sends the heel back
    lowered = np.asarray(smpl_forward(body, S.pose_from_euler({})).joints)  # rest: arms down
    assert lowered[J["left_wrist"], 1] < rest[J["left_wrist"], 1] - 0.3
    assert lowered[J["right_wrist"], 1] < rest[J["right_wrist"], 1] - 0.3


def test_walk_legs_in_antiphase_and_forward(body, clips):
    c = clips["walk"]
    local = _body_frame(c, _joints(body, c))
    lead = local[:, J["left_ankle"], 2] - local[:, J["right_ankle"], 2]
    assert lead.max() > 0.25 and lead.min() < -0.25  # each foot in front in turn
    # walking moves the root forward along its facing direction
    fwd = Rotation.from_rotvec(c.pose[:, :3].astype(float)).apply([0.0, 0.0, 1.0])
    vel = np.diff(c.transl, axis=0) * c.fps
    assert np.mean(np.sum(vel * fwd[:-1], -1)) > 0.5
    assert np.linalg.norm(c.transl[-1, [0, 2]] - c.transl[0, [0, 2]]) > 0.5
    w = clips["wave"]
    assert np.linalg.norm(w.transl[:, [0, 2]] - w.transl[:1, [0, 2]], axis=-1).max() < 0.3


def _foot_gap(body, clip):
    """Per frame: lowest foot joint above the floor, minus the rest pose's value."""
    joints = _joints(body, clip)
    v = np.asarray(shape_blend(body.v_template, body.shapedirs, jnp.asarray(clip.betas)))
    floor = v[:, 1].min()
    assert_close(floor, clip.meta["floor_height"], scale=np.abs(v).max(), dtype=np.float32)
    rest = np.asarray(smpl_forward(body, np.zeros(72, np.float32), jnp.asarray(clip.betas)).joints)
    rest_gap = rest[FEET, 1].min() - floor
    return joints[:, FEET, 1].min(1) - floor - rest_gap


def test_feet_on_the_floor(body, clips):
    for action in ("walk", "squat", "wave", "sit_down", "bow"):
        gap = _foot_gap(body, clips[action])
        assert np.mean(np.abs(gap) < 0.03) > 0.9, action
    jump = _foot_gap(body, clips["jump"])
    assert jump.max() > 0.1  # flight
    assert np.mean(np.abs(jump) < 0.03) > 0.5  # but mostly on the ground


def test_hinge_joints_within_limits(clips):
    for c in clips.values():
        aa = c.pose.reshape(-1, 24, 3)
        for name, axis, sign in (("left_knee", 0, 1), ("right_knee", 0, 1),
                                 ("left_elbow", 1, -1), ("right_elbow", 1, 1)):  # fmt: skip
            w = aa[:, J[name]]
            flex = np.rad2deg(sign * w[:, axis])
            assert flex.min() > -1.0 and flex.max() < 150.0, (c.action, name)
            # a hinge: all of the rotation is about its one axis
            assert_close(np.linalg.norm(w, axis=-1), np.abs(w[:, axis]))
    assert np.rad2deg(clips["squat"].pose[:, 3 * J["left_knee"]]).max() > 80  # deep squat


def test_keypoints_are_the_camera_projection(body, clips):
    for c in (clips["walk"], clips["throw"]):
        proj = S.project(c.camera, _joints(body, c))
        err = np.abs(c.keypoints2d - proj)
        vis = c.visibility
        assert_near(c.keypoints2d[vis], proj[vis], atol=6 * S.KEYPOINT_NOISE,
                    why="Gaussian keypoint noise: within 6 sigma")  # fmt: skip
        assert 0.5 * S.KEYPOINT_NOISE < err[vis].std() * np.sqrt(2) < 2 * S.KEYPOINT_NOISE
        # hidden points keep the clean projection: float32 rounding of s (X + t), at
        # the camera scale s times the size of the world coordinates X
        size = np.abs(c.camera[:, 0]).max() * np.abs(_joints(body, c)).max()
        assert_close(c.keypoints2d[~vis], proj[~vis], scale=size, dtype=np.float32)
        assert 0.8 < vis.mean() < 1.0
        assert np.abs(c.keypoints2d).max() < 1.2  # the camera keeps the body in frame
        assert np.ptp(c.camera[:, 0]) > 1e-3 and np.ptp(c.camera[:, 1]) > 1e-3
        assert np.abs(np.diff(c.camera, axis=0)).max() < 0.05  # smooth


def test_occlusion_hides_the_far_arm(body, style):
    # walking seen from the side: the far arm swings behind the torso
    c = S.generate_clip(jax.random.key(0), "walk", style)
    hands = [J[n] for n in ("left_wrist", "right_wrist", "left_hand", "right_hand")]
    assert (~c.visibility[:, hands]).mean(0).max() > 0.1  # well above the 2% dropout
    assert c.visibility[:, J["pelvis"]].mean() > 0.9


def test_handedness_mirrors_one_handed_actions(body, style):
    right = dataclasses.replace(style, handedness="right")
    left = dataclasses.replace(style, handedness="left")
    key = jax.random.key(5)
    highest = {}
    for hand, sub in (("right", right), ("left", left)):
        c = S.generate_clip(key, "wave", sub)
        local = _body_frame(c, _joints(body, c))
        mid = c.num_frames // 2
        lw, rw = local[mid, J["left_wrist"]], local[mid, J["right_wrist"]]
        highest[hand] = "left" if lw[1] > rw[1] else "right"
        raised = lw if highest[hand] == "left" else rw
        assert raised[1] > 0.3  # above the pelvis by far: the waving hand
        assert np.sign(raised[0]) == (1 if highest[hand] == "left" else -1)  # left = +x
    assert highest == {"right": "right", "left": "left"}
    # a symmetric action is not mirrored
    assert not S.generate_clip(key, "walk", left).meta["mirrored"]
