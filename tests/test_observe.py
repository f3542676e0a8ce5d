"""One observation model for both datasets: CMU clips observed like synthetic ones."""

from __future__ import annotations

import dataclasses
import zlib

import jax
import numpy as np
import pytest
from numerics import assert_close, assert_near

from actionkit.motion import observe as O
from actionkit.motion.camera import project_weak_perspective
from actionkit.motion.clip import load_clips, save_clips
from actionkit.motion.cmu import load_cmu_clips
from actionkit.motion.dataset import MotionDataset, clip_joints
from actionkit.motion.synthetic import generate
from actionkit.motion.synthetic.forward import _default_model
from actionkit.motion.synthetic.observe import _TORSO, _per_frame
from actionkit.motion.synthetic.subjects import sample_subject

TORSO = np.zeros(24, bool)
TORSO[_TORSO] = True


@pytest.fixture(scope="module")
def cmu():
    return load_cmu_clips()


@pytest.fixture(scope="module")
def observed():
    return O.observed_cmu_clips()


@pytest.fixture(scope="module")
def joints(cmu):
    model = _default_model()
    return [clip_joints(model, c) for c in cmu]


def _bytes(clip):
    return [np.ascontiguousarray(getattr(clip, k)).tobytes()
            for k in ("camera", "keypoints2d", "visibility")]  # fmt: skip


def test_shapes_dtypes_and_meta(cmu, observed, tmp_path):
    assert [c.name for c in observed] == [c.name for c in cmu] and len(observed) == len(cmu)
    for raw, seen in zip(cmu, observed):
        t = raw.num_frames
        assert raw.camera is None and raw.keypoints2d is None  # the source is left alone
        assert seen.camera.shape == (t, 3) and seen.camera.dtype == np.float32
        assert seen.keypoints2d.shape == (t, 24, 2) and seen.keypoints2d.dtype == np.float32
        assert seen.visibility.shape == (t, 24) and seen.visibility.dtype == np.bool_
        for key in ("pose", "betas", "transl"):
            assert getattr(seen, key).tobytes() == getattr(raw, key).tobytes()
        info = seen.meta["observed"]
        assert info["stable_id"] == zlib.crc32(raw.name.encode()) & 0x7FFFFFFF
        assert info["seed"] == O.OBSERVE_SEED and not info["replaced_2d"]
        assert {k: v for k, v in seen.meta.items() if k != "observed"} == raw.meta
    # the clip file format takes them as they are (meta is JSON)
    back = load_clips(save_clips(observed[:3], tmp_path / "observed.npz"))
    for a, b in zip(observed[:3], back):
        assert _bytes(a) == _bytes(b) and a.meta == b.meta


def test_cmu_clips_become_has_2d(cmu, observed):
    before = MotionDataset(cmu[:2]).clip_arrays(0)
    after = MotionDataset(observed[:2]).clip_arrays(0)
    assert not before.has_2d and after.has_2d
    assert after.keypoints2d.tobytes() == observed[0].keypoints2d.tobytes()
    assert after.visibility.tobytes() == observed[0].visibility.tobytes()


def test_deterministic_and_independent_of_order(cmu, observed):
    picks = [cmu[i] for i in (30, 3, 17)]  # another order, another subset, fresh calls
    for clip in picks:
        again = O.observe_clip(clip)
        assert _bytes(again) == _bytes(observed[cmu.index(clip)])
        given = O.observe_clip(clip, O.observation_key(clip.name))
        assert _bytes(given) == _bytes(again) and given.meta["observed"]["key"] == "given"
    other = O.observe_clip(picks[0], jax.random.key(123))
    assert other.camera.tobytes() != observed[30].camera.tobytes()
    # clips differ from each other: each has its own key
    assert len({c.camera[0].tobytes() for c in observed}) == len(observed)
    # the cached list is the same clips, a fresh list each call
    assert O.observed_cmu_clips() is not O.observed_cmu_clips()
    assert all(a is b for a, b in zip(O.observed_cmu_clips(), observed))


def _hidden(clip, joints):
    """The occlusion rule recomputed from the clip's joints and camera: a joint inside the
    torso's 2D box and over 10 cm behind its mean depth (the camera sits at +Z)."""
    clean = project_weak_perspective(joints.astype(np.float64), clip.camera.astype(np.float64))
    box = clean[:, _TORSO]
    inside = np.all((clean >= box.min(1, keepdims=True)) & (clean <= box.max(1, keepdims=True)),
                    -1)  # fmt: skip
    behind = joints[..., 2] < joints[:, _TORSO, 2].mean(1, keepdims=True) - 0.10
    return inside & behind & ~TORSO[None]


def test_visibility_has_occlusions_and_dropouts_at_plausible_rates(observed, joints):
    vis = np.concatenate([c.visibility for c in observed])  # [7977, 24]
    hidden = np.concatenate([_hidden(c, j) for c, j in zip(observed, joints)])
    # float32 joints may put a joint exactly on the 10 cm line or the box's edge; a
    # handful of such ties is all that may differ from the float64 rule
    assert np.sum(hidden & vis) <= 5
    # outside occlusion, joints drop at the dropout rate, independently per joint
    free = ~hidden
    rate = 1.0 - vis[free].mean()
    se = np.sqrt(O.DROPOUT * (1 - O.DROPOUT) / free.sum())
    assert_near(rate, O.DROPOUT, atol=5 * se,
                why=f"binomial: {free.sum()} unoccluded joints, 5 standard errors")  # fmt: skip
    torso_rate = 1.0 - vis[:, TORSO].mean()  # the torso occludes, it is never occluded
    se_torso = np.sqrt(O.DROPOUT * (1 - O.DROPOUT) / vis[:, TORSO].size)
    assert_near(torso_rate, O.DROPOUT, atol=5 * se_torso,
                why=f"binomial: {vis[:, TORSO].size} torso joints, 5 standard errors")  # fmt: skip
    # occlusion: CMU subjects mostly face the camera, so few limbs pass behind the torso
    # (measured: 2.8 % of limb joints; elbows and hands in punch, basketball, swordplay)
    occluded = hidden[:, ~TORSO].mean()
    assert 0.005 < occluded < 0.15, occluded
    assert hidden[:, ~TORSO].any(0).sum() >= 4  # several joints, not one stuck keypoint


def test_keypoints_are_the_projection_plus_noise_where_visible(observed, joints):
    res, clean_res, scale = [], [], 0.0
    for clip, j in zip(observed, joints):
        proj = project_weak_perspective(j.astype(np.float64), clip.camera.astype(np.float64))
        d = clip.keypoints2d - proj  # [T, 24, 2]
        res.append(d[clip.visibility])
        clean_res.append(d[~clip.visibility])
        scale = max(scale, float(np.abs(proj).max()))
    res, clean_res = np.concatenate(res), np.concatenate(clean_res)
    sigma = O.KEYPOINT_NOISE
    # 6 σ over ~370k Gaussian coordinates: P(exceed) ~ 2e-9 each, ~1e-3 in all
    assert np.abs(res).max() < 6 * sigma
    std = res.std()
    assert_near(std, sigma, atol=5 * sigma / np.sqrt(2 * res.size),
                why="std of n Gaussians has standard error σ/√(2n); 5 of them")  # fmt: skip
    assert_near(res.mean(), 0.0, atol=5 * sigma / np.sqrt(res.size),
                why="mean of n Gaussians has standard error σ/√n; 5 of them")  # fmt: skip
    # invisible keypoints hold the clean projection (consumers must mask by visibility)
    assert_close(clean_res, np.zeros_like(clean_res), scale=scale, ulps=4, dtype=np.float32,
                 err_msg="float32 storage of a float64 projection")  # fmt: skip


def test_synthetic_clips_are_unchanged(monkeypatch):
    """The synthetic generator's observation is this module's path, byte for byte."""
    calls = []

    def spy(k_cam, k_vis, joints, t, fps):
        calls.append((k_cam, k_vis, joints, t, fps))
        return real(k_cam, k_vis, joints, t, fps)

    real = generate._observe
    monkeypatch.setattr(generate, "_observe", spy)
    style = sample_subject(jax.random.key(3), "S5")
    key = jax.random.key(11)
    clip = generate.generate_clip(key, "wave", style, num_frames=97)  # 97: not a power of 2
    k_cam, k_vis, j, t, fps = calls[0]
    np.testing.assert_array_equal(t, np.arange(97) / fps)
    assert _bytes(clip) == [a.tobytes() for a in O._observe_keys(k_cam, k_vis, j, fps)]
    # observing other clips in between changes nothing (no hidden state)
    O.observe_clip(clip)
    again = generate.generate_clip(key, "wave", style, num_frames=97)
    assert _bytes(again) == _bytes(clip)
    # a synthetic clip can be re-observed with the same model (new key, same kind of data)
    seen = O.observe_clip(clip)
    assert seen.meta["observed"]["replaced_2d"] and seen.camera.tobytes() != clip.camera.tobytes()


@pytest.mark.parametrize("frames", [1, 63, 64, 65, 120, 300])
def test_padded_draws_equal_unpadded_draws(frames):
    """Why the generator's padded per-frame draws kept every synthetic clip's bytes."""
    k = jax.random.key(frames)
    normal = _per_frame(jax.random.normal, k, shape=(frames, 24, 2))
    assert normal.tobytes() == np.asarray(jax.random.normal(k, (frames, 24, 2))).tobytes()
    drop = _per_frame(jax.random.bernoulli, k, 0.02, shape=(frames, 24))
    assert drop.tobytes() == np.asarray(jax.random.bernoulli(k, 0.02, (frames, 24))).tobytes()


def test_bad_inputs_are_refused(cmu):
    with pytest.raises(TypeError, match="clip: expected a MotionClip"):
        O.observe_clip("cmu/walk/02_01")
    with pytest.raises(TypeError, match="key: expected a jax.random key"):
        O.observe_clip(cmu[0], 7)
    with pytest.raises(ValueError, match="no frames"):
        O.observe_clip(cmu[0].slice(0, 0))
    with pytest.raises(ValueError, match=r"joints: expected shape \[T, 24, 3\].*\[5, 24, 2\]"):
        O.observe_joints(np.zeros((5, 24, 2)), 30.0, jax.random.key(0))
    with pytest.raises(ValueError, match="joints: expected finite"):
        O.observe_joints(np.full((5, 24, 3), np.nan), 30.0, jax.random.key(0))
    with pytest.raises(ValueError, match="fps: expected a finite number > 0"):
        O.observe_joints(np.zeros((5, 24, 3)), 0.0, jax.random.key(0))
    with pytest.raises(TypeError, match="name: expected a str"):
        O.stable_id(3)


def test_a_short_clip_is_observed(cmu):
    clip = dataclasses.replace(cmu[0].slice(0, 2), name="short")
    seen = O.observe_clip(clip)
    assert seen.keypoints2d.shape == (2, 24, 2) and np.isfinite(seen.keypoints2d).all()
