"""The frozen pose regressor: shapes, causality, IEF, masking, determinism, files, training,
the out-of-fold routing, and a trained regressor beating the mean pose."""

from __future__ import annotations

import dataclasses
import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from actionkit.estimate import regressor as reg
from actionkit.estimate import train
from actionkit.estimate.regressor import (
    PRESETS,
    Regressor,
    RegressorConfig,
    RegressorFormatError,
    load_regressor,
    save_regressor,
)
from tests.numerics import assert_close, assert_near

CONFIG = PRESETS["test"]


@pytest.fixture(scope="module")
def synthetic():
    from actionkit.memory.sources import dataset_clips

    clips, plan = dataset_clips("synthetic")
    split = {s: [c for c in clips if plan.assignment[c.name] == s]
             for s in ("train", "validation", "test")}  # fmt: skip
    return split


@pytest.fixture(scope="module")
def body():
    import actionkit

    return actionkit.load_body()


@pytest.fixture(scope="module")
def few(synthetic):
    """8 training clips of two subjects and every action they have, for quick trainings."""
    return [c for c in synthetic["train"] if c.subject in ("S1", "S7")][::9]


@pytest.fixture(scope="module")
def trained(few, body):
    return train.train_regressor(few, jax.random.key(0), CONFIG, model=body)


def _untrained(seed=0, config=CONFIG):
    # a random-looking, non-trivial network: the IEF's update layer at the default
    # (near-zero) init would make every output the mean
    model = Regressor(config, rngs=nnx.Rngs(seed))
    update = model.ief.update
    update.kernel[...] = jax.random.normal(jax.random.key(seed + 1), update.kernel.shape) * 0.1
    return model


@functools.partial(jax.jit, static_argnums=0)
def _jitted(graphdef, state, keypoints2d, visibility):
    return nnx.merge(graphdef, state)(keypoints2d, visibility)


def _run(model, keypoints2d, visibility):
    """``model(keypoints2d, visibility)``, jitted: one compile for every test's model."""
    return np.asarray(_jitted(*nnx.split(model), keypoints2d, visibility))


def _inputs(key, b=2, t=24):
    k1, k2 = jax.random.split(key)
    kp = 0.3 * jax.random.normal(k1, (b, t, 24, 2))
    vis = jax.random.bernoulli(k2, 0.8, (b, t, 24))
    return kp, vis


def _params_bytes(model):
    return {"/".join(map(str, p)): np.asarray(v.get_value()).tobytes()
            for p, v in nnx.to_flat_state(nnx.state(model))}  # fmt: skip


# --- the network ----------------------------------------------------------------------------


def test_shapes():
    model = _untrained()
    kp, vis = _inputs(jax.random.key(0))
    out = _run(model, kp, vis)
    assert out.shape == (CONFIG.ief_steps, 2, 24, reg.THETA_SIZE) == (3, 2, 24, 157)
    for t in (1, 24):
        est = reg.predict(model, np.zeros((t, 24, 2)), np.ones((t, 24), bool))
        assert isinstance(est, reg.Estimate)
        assert est.pose.shape == (t, 72) and est.betas.shape == (t, 10)
        assert est.camera.shape == (t, 3)
        assert all(a.dtype == np.float32 and np.isfinite(a).all() for a in est)
    assert [reg.bucket(t) for t in (1, 32, 33, 64, 65, 1000)] == [32, 32, 64, 64, 128, 1024]
    with pytest.raises(ValueError, match="keypoints2d: expected shape"):
        model(kp[0], vis[0])
    with pytest.raises(ValueError, match="visibility: expected shape"):
        reg.predict(model, np.zeros((5, 24, 2)), np.ones((5, 23), bool))


def test_causal_frame_t_never_changes_earlier_frames():
    model = _untrained()
    kp, vis = _inputs(jax.random.key(1))
    base = _run(model, kp, vis)
    for t in (0, 7, 23):
        out = _run(model, kp.at[:, t].add(0.5), vis.at[:, t].set(~vis[:, t]))
        np.testing.assert_array_equal(out[:, :, :t], base[:, :, :t])  # bit for bit
        assert not np.allclose(out[:, :, t], base[:, :, t])  # frame t itself does see it
    # the receptive field reaches back 12 frames: a change at frame 3 still shows at 15
    out = _run(model, kp.at[:, 3].add(0.5), vis)
    assert not np.allclose(out[:, :, 3 + CONFIG.receptive_field - 1], base[:, :, 15])


def test_padding_to_a_bucket_changes_nothing():
    model = _untrained()
    kp, vis = _inputs(jax.random.key(2))
    direct = reg.decode_theta(_run(model, kp, vis)[-1])
    est = reg.predict(model, kp[0], vis[0])  # 24 frames, padded to 32 inside
    for got, want in zip(est, direct):
        assert_close(got, np.asarray(want[0]), scale=np.pi)


def test_hidden_keypoints_are_never_read():
    model = _untrained()
    kp, vis = _inputs(jax.random.key(3))
    base = _run(model, kp, vis)
    junk = jax.random.normal(jax.random.key(4), kp.shape) * 5.0
    for replaced in (jnp.where(vis[..., None], kp, junk), jnp.where(vis[..., None], kp, jnp.nan)):
        np.testing.assert_array_equal(_run(model, replaced, vis), base)
    # the visibility itself is an input: hiding a joint changes the answer
    assert not np.allclose(_run(model, kp, vis.at[:, :, 5].set(False)), base)


def test_ief_adds_three_updates_to_the_mean_each_seeing_the_current_theta():
    model = _untrained()
    ief = model.ief
    assert ief.steps == 3
    features = jax.random.normal(jax.random.key(5), (2, 6, CONFIG.width))
    mean = jnp.asarray(reg.default_theta())
    # a constant update d: the iterates are mean + d, mean + 2d, mean + 3d
    frozen = nnx.clone(ief)
    frozen.update.kernel[...] = jnp.zeros_like(frozen.update.kernel[...])
    d = jax.random.normal(jax.random.key(6), (reg.THETA_SIZE,)) * 0.01
    frozen.update.bias[...] = d
    steps = np.asarray(frozen(features, mean))
    for i in range(3):
        assert_close(steps[i], np.broadcast_to(mean + (i + 1) * d, steps[i].shape), scale=2.0)
    # each update depends on the current Θ: the same features from another start
    # give another first update
    a = np.asarray(ief(features, mean))
    b = np.asarray(ief(features, mean + 0.1))
    assert not np.allclose(a[0] - np.asarray(mean), b[0] - np.asarray(mean + 0.1))
    # and the second update differs from the first (it sees Θ_1, not Θ_0)
    assert not np.allclose(a[1] - a[0], a[0] - np.asarray(mean))
    # an untrained regressor (HMR's small last layer) answers about the mean
    fresh = Regressor(CONFIG, rngs=nnx.Rngs(0)).ief(features, mean)
    assert_near(fresh[-1], np.broadcast_to(mean, fresh[-1].shape), atol=0.05,
                why="the update layer starts at Xavier x 0.01")  # fmt: skip


def test_crop_camera_round_trip_and_the_body_camera(synthetic, body):
    clip = synthetic["train"][0]
    kp, vis = jnp.asarray(clip.keypoints2d), jnp.asarray(clip.visibility)
    _, centre, spread = reg.keypoint_frame(kp, vis)
    cam = jnp.asarray(reg.body_camera(clip))
    back = reg.crop_to_image(reg.image_to_crop(cam, centre, spread), centre, spread)
    assert_close(back, cam, scale=4.0)
    # the data's camera projects world joints; Π* projects the body at the origin to
    # the same place. Hidden keypoints hold the clean projection: compare those
    from actionkit.body.rotations import axis_angle_to_matrix

    rot = axis_angle_to_matrix(jnp.asarray(clip.pose).reshape(-1, 24, 3))
    betas = jnp.broadcast_to(jnp.asarray(clip.betas), (clip.num_frames, 10))
    joints = train.body_joints(train.joint_basis(body), rot, betas)  # [T, 24, 3]
    projected = cam[:, None, :1] * (joints[..., :2] + cam[:, None, 1:])
    hidden = ~np.asarray(clip.visibility)
    assert hidden.any()
    assert_close(np.asarray(projected)[hidden], clip.keypoints2d[hidden], scale=4.0, ulps=64)


def test_body_joints_match_the_smpl_forward_pass(body):
    from actionkit.body.rotations import axis_angle_to_matrix
    from actionkit.body.smpl import smpl_forward

    pose = 0.4 * jax.random.normal(jax.random.key(7), (5, 72))
    betas = jax.random.normal(jax.random.key(8), (5, 10))
    want = jax.jit(lambda m, p, b: smpl_forward(m, p, b).joints)(body, pose, betas)
    rotations = axis_angle_to_matrix(pose.reshape(5, 24, 3))
    got = jax.jit(train.body_joints)(train.joint_basis(body), rotations, betas)
    assert_close(got, want, scale=2.0, ulps=64)
    # from axis-angle directly (Rodrigues per entry), value and gradient
    from_pose = jax.jit(train.pose_joints)(train.joint_basis(body), pose, betas)
    assert_close(from_pose, want, scale=2.0, ulps=64)
    pose = pose.at[0, 3:6].set(0.0)  # a joint at the identity: Rodrigues' small-angle branch
    grads = [jax.grad(lambda p, f=f: jnp.sum(jnp.sin(3.0 * f(p))))(pose) for f in (
        lambda p: train.pose_joints(train.joint_basis(body), p, betas),
        lambda p: smpl_forward(body, p, betas).joints)]  # fmt: skip
    assert_close(grads[0], grads[1], scale=float(jnp.abs(grads[1]).max()), ulps=512)


def test_config_checks_and_presets():
    assert set(PRESETS) == {"test", "nbval", "default", "gpu"}
    for config in PRESETS.values():
        assert config.blocks == 3 and config.kernel == 3 and config.ief_steps == 3
        assert RegressorConfig.from_json(config.to_json()) == config
    with pytest.raises(ValueError, match="groups"):
        RegressorConfig(width=30, groups=8)
    with pytest.raises(ValueError, match="steps"):
        RegressorConfig(steps=0)
    with pytest.raises(ValueError, match="one of"):
        reg.resolve_config("huge")


# --- training -------------------------------------------------------------------------------


def test_same_key_same_bytes(trained, few, body):
    model, history = trained
    again, history2 = train.train_regressor(few, jax.random.key(0), CONFIG, model=body)
    assert _params_bytes(model) == _params_bytes(again)
    np.testing.assert_array_equal(history["loss"], history2["loss"])
    other, _ = train.train_regressor(few, jax.random.key(1), CONFIG, model=body)
    assert _params_bytes(model) != _params_bytes(other)


def test_training_lowers_the_loss(trained, few, body, synthetic):
    model, history = trained
    assert history["loss"].shape == (CONFIG.steps,) and np.isfinite(history["loss"]).all()
    # the loss of one fixed batch of held-out windows, before and after training
    basis = train.joint_basis(body)
    frames, starts = train.training_frames(synthetic["validation"][:6], basis, CONFIG.window)
    batch = train.sample_batch(frames, starts, jax.random.key(9), batch_size=CONFIG.batch_size,
                               window=CONFIG.window)  # fmt: skip
    before = train.init_state(jax.random.key(0), CONFIG, reg.mean_theta(few), basis)
    after = dataclasses.replace(before, params=nnx.split(model, nnx.Param, ...)[1])
    loss = lambda state: float(train.eval_loss(state, batch)["loss"])  # noqa: E731
    assert loss(after) < 0.9 * loss(before)
    # the mean Θ rides along untrained
    np.testing.assert_array_equal(np.asarray(model.mean_theta[...]), reg.mean_theta(few))


def test_training_needs_2d_and_long_enough_clips(few, body):
    blind = dataclasses.replace(few[0], camera=None, keypoints2d=None, visibility=None)
    with pytest.raises(ValueError, match="2D keypoints"):
        train.train_regressor([blind], jax.random.key(0), CONFIG, model=body)
    short = few[0].slice(0, CONFIG.window - 1)
    with pytest.raises(ValueError, match="window"):
        train.train_regressor([short], jax.random.key(0), CONFIG, model=body)


# --- files ----------------------------------------------------------------------------------


def test_save_load_gives_the_same_outputs(trained, few, tmp_path):
    model, _ = trained
    path = save_regressor(model, tmp_path / "r.npz", info={"note": "test"})
    loaded = load_regressor(path)
    assert loaded.config == model.config
    assert _params_bytes(loaded) == _params_bytes(model)
    for a, b in zip(reg.estimate(model, few[0]), reg.estimate(loaded, few[0])):
        np.testing.assert_array_equal(a, b)
    assert reg.regressor_info(path) == {"note": "test"}
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically, no temporary left


def _write(path, arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def test_bad_files_are_refused(trained, tmp_path):
    model, _ = trained
    good = reg.regressor_to_arrays(model)
    header = good.pop("header")

    def file(arrays, head=header):
        data = dict(arrays)
        if head is not None:
            data["header_json"] = np.frombuffer(json.dumps(head).encode(), np.uint8)
        return _write(tmp_path / "bad.npz", data)

    key = "state/ief/update/kernel"
    cases = {
        "missing": ({k: v for k, v in good.items() if k != key}, header),
        "expected shape": ({**good, key: good[key][:-1]}, header),
        "expected floats": ({**good, key: good[key].astype(np.int32)}, header),
        "finite": ({**good, key: np.full_like(good[key], np.nan)}, header),
        "unexpected keys": ({**good, "state/extra": np.zeros(3, np.float32)}, header),
        "not a pose regressor": (good, {**header, "format": "something-else"}),
        "header.config.width": (good, {**header, "config": {**header["config"], "width": -1}}),
        "header_json: missing": (good, None),
    }
    for message, (arrays, head) in cases.items():
        with pytest.raises(RegressorFormatError, match=message):
            load_regressor(file(arrays, head))
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    with pytest.raises(RegressorFormatError):
        load_regressor(tmp_path / "junk.npz")
    bad_json = _write(tmp_path / "json.npz", {**good, "header_json": np.frombuffer(b"{", np.uint8)})
    with pytest.raises(RegressorFormatError, match="not JSON"):
        load_regressor(bad_json)
    with pytest.raises(FileNotFoundError):
        load_regressor(tmp_path / "absent.npz")


def test_the_cache_stores_and_returns_the_regressor(tmp_path, monkeypatch, few):
    from actionkit.cache import Cache
    from actionkit.memory import sources

    monkeypatch.setattr(sources, "training_clips", lambda dataset: list(few))
    cache = Cache(tmp_path)
    first = train.cached_regressor("pose_regressor_test", ["S1"], CONFIG, cache=cache)
    again = train.cached_regressor("pose_regressor_test", ["S1"], CONFIG, cache=cache)
    assert [e["hit"] for e in cache.events] == [False, True]
    assert _params_bytes(first) == _params_bytes(again)


# --- out-of-fold routing --------------------------------------------------------------------


def test_synthetic_only_estimates_route_every_clip_out_of_fold(monkeypatch):
    from actionkit.memory.sources import dataset_clips

    trained_on = {}

    def fake_cached(name, subjects, config, **kwargs):
        tag = tuple(sorted(subjects))
        trained_on[tag] = config
        return tag

    monkeypatch.setattr(train, "cached_regressor", fake_cached)
    monkeypatch.setattr(reg, "estimate", lambda regressor, clip: regressor)
    routed = train.estimates("synthetic", preset="test", training="synthetic")
    clips, plan = dataset_clips("synthetic")
    assert set(routed) == {c.name for c in clips}
    everyone = tuple(sorted(train.TRAIN_SUBJECTS))
    assert set(trained_on) == {everyone, ("S1", "S6"), ("S7", "S8")}
    assert all(config == CONFIG for config in trained_on.values())
    for clip in clips:
        used = routed[clip.name]
        if plan.assignment[clip.name] == "train":
            assert clip.subject not in used and len(used) == 2  # the other fold's regressor
        else:
            assert used == everyone
    with pytest.raises(ValueError, match="dataset"):
        train.estimates("humanact12")


def test_synthetic_only_cmu_estimates_use_the_regressor_of_every_subject(stand_in_2d,
                                                                          monkeypatch):  # fmt: skip
    from actionkit.memory.sources import dataset_clips
    monkeypatch.setattr(train, "cached_regressor",
                        lambda name, subjects, config, **kw: tuple(sorted(subjects)))  # fmt: skip
    seen = []
    monkeypatch.setattr(reg, "estimate", lambda r, clip: seen.append(clip) or r)
    routed = train.estimates("cmu", preset="test", training="synthetic")
    _, plan = dataset_clips("cmu")
    assert set(routed) == set(plan.assignment)  # every clip, the cut ones as their pieces
    assert set(routed.values()) == {tuple(sorted(train.TRAIN_SUBJECTS))}
    assert all(c.keypoints2d is not None for c in seen)


# --- accuracy -------------------------------------------------------------------------------


def test_the_nbval_regressor_beats_the_mean_pose_on_held_out_subjects(synthetic, body):
    model, history = train.train_regressor(synthetic["train"], jax.random.key(0), "nbval",
                                           model=body)  # fmt: skip
    held_out = synthetic["validation"][::3]  # subject S5, never trained on
    result = reg.evaluate(model, held_out, model=body)
    assert result["clips"] == len(held_out) and result["frames"] > 0.9 * 120 * len(held_out)
    assert np.isfinite(result["pa_mpjpe_mm"])
    # measured: ~43 mm against ~67 mm for the mean pose
    assert result["pa_mpjpe_mm"] < 0.8 * result["mean_pose_pa_mpjpe_mm"], result
