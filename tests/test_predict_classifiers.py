"""The predictor's action classifiers: shapes and input checks, the skeleton classifier's
invariances and gradients, training on separable synthetic actions, one step, determinism,
arrays round trips and the cache."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from actionkit.cache import Cache
from actionkit.predict import classifiers as cls
from actionkit.predict.classifiers import (
    CLASSIFIER_PRESETS,
    ClassifierConfig,
    Recogniser,
    SkeletonClassifier,
)

TINY = CLASSIFIER_PRESETS["tiny"]
FEW = dataclasses.replace(TINY, steps=5)  # for tests that need a trained model, not a good one
NUM_CLASSES = 3
HZ = (1.0, 3.0, 8.0)  # each synthetic class's frequency of motion


# --- synthetic, separable actions ---------------------------------------------------------


@functools.partial(jax.jit, static_argnums=(1, 2))
def sinusoid_poses(key, n: int, frames: int = 15):
    """``n`` windows ``[n, frames, 72]`` of 3 classes: a random pose per window with a
    little jitter per frame, the left elbow (joint 18) bending about its z axis at the
    class's frequency :data:`HZ`, random amplitude and phase. Returns ``(pose, labels [n])``."""
    k_label, k_pose, k_noise, k_amp, k_phase = jax.random.split(key, 5)
    labels = jax.random.randint(k_label, (n,), 0, NUM_CLASSES)
    hz = jnp.asarray(HZ)[labels][:, None]  # [n, 1]
    amp = jax.random.uniform(k_amp, (n, 1), minval=0.5, maxval=1.0)
    phase = jax.random.uniform(k_phase, (n, 1), maxval=2 * jnp.pi)
    t = (jnp.arange(frames) / 30.0)[None, :]  # [1, frames] seconds
    angle = amp * jnp.sin(2 * jnp.pi * hz * t + phase)  # [n, frames]
    pose = 0.3 * jax.random.normal(k_pose, (n, 1, 24, 3))
    pose = pose + 0.01 * jax.random.normal(k_noise, (n, frames, 24, 3))
    pose = pose.at[:, :, 18, 2].add(angle)
    return pose.reshape(n, frames, 72), labels


@functools.partial(jax.jit, static_argnums=(1, 2))
def sinusoid_joints(key, n: int, frames: int = 30):
    """``n`` windows ``[n, frames, 24, 3]`` of 3 classes: one fixed random skeleton at a
    random place, its left wrist (joint 20) moving up and down at the class's frequency
    :data:`HZ`, plus noise. Returns ``(joints, labels [n])``."""
    k_label, k_skel, k_noise, k_amp, k_phase, k_place = jax.random.split(key, 6)
    labels = jax.random.randint(k_label, (n,), 0, NUM_CLASSES)
    hz = jnp.asarray(HZ)[labels][:, None]
    amp = jax.random.uniform(k_amp, (n, 1), minval=0.1, maxval=0.2)  # metres
    phase = jax.random.uniform(k_phase, (n, 1), maxval=2 * jnp.pi)
    t = (jnp.arange(frames) / 30.0)[None, :]
    lift = amp * jnp.sin(2 * jnp.pi * hz * t + phase)  # [n, frames]
    skeleton = 0.4 * jax.random.normal(jax.random.fold_in(k_skel, 0), (24, 3))
    joints = jnp.broadcast_to(skeleton, (n, frames, 24, 3))
    joints = joints + 0.01 * jax.random.normal(k_noise, joints.shape)
    joints = joints.at[:, :, 20, 1].add(lift)
    place = jax.random.uniform(k_place, (n, 1, 1, 3), minval=-2.0, maxval=2.0)
    return joints + place, labels


# one data set of each kind for the whole file: every new shape costs compilations
@pytest.fixture(scope="module")
def poses():
    return jax.tree.map(np.asarray, sinusoid_poses(jax.random.key(10), 800))


@pytest.fixture(scope="module")
def joints_data():
    return jax.tree.map(np.asarray, sinusoid_joints(jax.random.key(12), 800))


def recogniser(key=0, num_classes=NUM_CLASSES, config=TINY):
    return Recogniser(config, num_classes, rngs=nnx.Rngs(params=jax.random.key(key)))


def skeleton(key=0, num_classes=NUM_CLASSES, config=TINY):
    return SkeletonClassifier(config, num_classes, rngs=nnx.Rngs(params=jax.random.key(key)))


@functools.partial(jax.jit, static_argnums=0)
def _apply(graphdef, state, x, key):
    return nnx.merge(graphdef, state)(x, key)


def logits(model, x, key=None):
    """``model(x, key)``, jitted (an eager nnx forward pass takes seconds)."""
    graphdef, state = nnx.split(model)
    return _apply(graphdef, state, jnp.asarray(x), key)


def yaw(angle):
    """``[3, 3]`` rotation about the vertical Y axis."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# --- shapes and input checks --------------------------------------------------------------


@pytest.mark.parametrize("frames", [15, 1])
def test_recogniser_output_shape(frames):
    pose = jax.random.normal(jax.random.key(1), (2, frames, 72))
    assert logits(recogniser(num_classes=5), pose).shape == (2, 5)


@pytest.mark.parametrize("frames", [30, 1, 7])
def test_skeleton_output_shape(frames):
    joints = jax.random.normal(jax.random.key(1), (2, frames, 24, 3))
    assert logits(skeleton(num_classes=5), joints).shape == (2, 5)


def test_probability_outputs_are_distributions_of_any_count(poses, joints_data):
    # more windows than one inference chunk, and fewer: the same answers as a direct call
    model = recogniser()
    pose = poses[0][: cls.CHUNK + 3]
    probs = cls.recognise(model, pose)
    assert probs.shape == (cls.CHUNK + 3, NUM_CLASSES) and isinstance(probs, np.ndarray)
    np.testing.assert_allclose(probs.sum(1), 1.0, atol=1e-5)
    direct = jax.nn.softmax(logits(model, pose[-5:]), axis=-1)
    np.testing.assert_allclose(probs[-5:], direct, atol=1e-5)
    probs = cls.classify(skeleton(), joints_data[0][:4])
    assert probs.shape == (4, NUM_CLASSES)
    np.testing.assert_allclose(probs.sum(1), 1.0, atol=1e-5)


@pytest.mark.parametrize("shape", [(2, 15, 71), (2, 15, 24, 3), (15, 72), (2, 0, 72)])
def test_recogniser_rejects_bad_shapes(shape):
    with pytest.raises(ValueError, match="obs_pose.*expected shape"):
        recogniser()(jnp.zeros(shape))
    with pytest.raises(ValueError, match="obs_pose"):
        cls.recognise(recogniser(), np.zeros(shape, np.float32))
    with pytest.raises(ValueError, match="obs_pose"):
        cls.train_recogniser(np.zeros(shape, np.float32), np.zeros(2, int), 3,
                             jax.random.key(0), FEW)  # fmt: skip


@pytest.mark.parametrize("shape", [(2, 30, 24), (2, 30, 17, 3), (30, 24, 3), (2, 0, 24, 3)])
def test_skeleton_rejects_bad_shapes(shape):
    with pytest.raises(ValueError, match="joints.*expected shape"):
        skeleton()(jnp.zeros(shape))
    with pytest.raises(ValueError, match="joints"):
        cls.classify(skeleton(), np.zeros(shape, np.float32))
    with pytest.raises(ValueError, match="joints"):
        cls.train_skeleton_classifier(np.zeros(shape, np.float32), np.zeros(2, int), 3,
                                      jax.random.key(0), FEW)  # fmt: skip


def test_training_rejects_bad_labels_keys_and_configs():
    pose = np.zeros((4, 15, 72), np.float32)
    key = jax.random.key(0)
    with pytest.raises(ValueError, match=r"labels: expected \[4\]"):
        cls.train_recogniser(pose, np.zeros(3, int), 3, key, FEW)
    with pytest.raises(ValueError, match=r"labels: expected \[4\] ints"):
        cls.train_recogniser(pose, np.zeros(4), 3, key, FEW)
    with pytest.raises(ValueError, match=r"labels: expected values in \[0, 3\)"):
        cls.train_recogniser(pose, np.array([0, 1, 2, 3]), 3, key, FEW)
    with pytest.raises(ValueError, match="num_classes"):
        cls.train_recogniser(pose, np.zeros(4, int), 0, key, FEW)
    with pytest.raises(ValueError, match="obs_pose: expected finite"):
        cls.train_recogniser(np.full_like(pose, np.nan), np.zeros(4, int), 3, key, FEW)
    for bad in (0, np.zeros(2, np.int64), jax.random.split(key, 2)):
        with pytest.raises(ValueError, match="key: expected one jax.random key"):
            cls.train_recogniser(pose, np.zeros(4, int), 3, bad, FEW)
    with pytest.raises(ValueError, match="config: expected"):
        cls.train_recogniser(pose, np.zeros(4, int), 3, key, "huge")
    with pytest.raises(ValueError, match="width"):
        ClassifierConfig(width=0)
    with pytest.raises(ValueError, match="dropout"):
        ClassifierConfig(dropout=1.0)
    with pytest.raises(ValueError, match="labels"):
        cls.accuracy(np.ones((3, 2)), np.zeros(4, int))


# --- the skeleton classifier inside a loss ------------------------------------------------


def test_skeleton_ignores_where_the_body_stands_and_faces(joints_data):
    model = skeleton()
    joints = jnp.asarray(joints_data[0][:4])
    base = logits(model, joints)
    shift = jnp.array([1.5, -0.3, 4.0]).reshape(1, 1, 1, 3)
    np.testing.assert_allclose(logits(model, joints + shift), base, atol=1e-4)
    # a different translation in every frame: the root is subtracted per frame
    drift = jax.random.normal(jax.random.key(5), (1, 30, 1, 3))
    np.testing.assert_allclose(logits(model, joints + drift), base, atol=1e-4)
    # a turn of the whole window about the vertical axis
    turned = jnp.einsum("ij,btkj->btki", yaw(1.1), joints)
    np.testing.assert_allclose(logits(model, turned), base, atol=1e-4)
    # ... but not a change of the motion itself
    moved = joints.at[:, 10:, 20, 1].add(0.3)
    assert not np.allclose(logits(model, moved), base, atol=1e-3)


def test_skeleton_log_probs_has_finite_nonzero_gradients(joints_data):
    model = skeleton()
    graphdef, state = nnx.split(model)
    target = jnp.asarray(joints_data[0][:2])
    predicted = target + 0.05 * jax.random.normal(jax.random.key(7), target.shape)

    def action_loss(x):
        # KL(φ(X) || φ(X̂)) as in L_action, the true joints' answer held fixed
        log_p = jax.lax.stop_gradient(cls.skeleton_log_probs(graphdef, state, target))
        log_q = cls.skeleton_log_probs(graphdef, state, x)
        return jnp.mean(jnp.sum(jnp.exp(log_p) * (log_p - log_q), axis=-1))

    log_probs = cls.skeleton_log_probs(graphdef, state, predicted)
    assert log_probs.shape == (2, NUM_CLASSES)
    np.testing.assert_allclose(jnp.exp(log_probs).sum(-1), 1.0, atol=1e-5)
    grad = jax.jit(jax.grad(action_loss))(predicted)
    assert grad.shape == predicted.shape
    assert np.isfinite(grad).all() and float(jnp.abs(grad).max()) > 0


# --- training -----------------------------------------------------------------------------


def test_recogniser_learns_separable_actions(poses):
    pose, labels = poses
    model = cls.train_recogniser(pose[:600], labels[:600], NUM_CLASSES, jax.random.key(11),
                                 "tiny")  # fmt: skip
    held_out = cls.accuracy(cls.recognise(model, pose[600:]), labels[600:])
    assert held_out >= 0.93, held_out  # chance is 1/3; measured 0.98-0.99 over 3 seeds


def test_skeleton_classifier_learns_separable_actions(joints_data):
    joints, labels = joints_data
    model = cls.train_skeleton_classifier(joints[:600], labels[:600], NUM_CLASSES,
                                          jax.random.key(13), "tiny")  # fmt: skip
    held_out = cls.accuracy(cls.classify(model, joints[600:]), labels[600:])
    assert held_out >= 0.93, held_out  # measured 0.995-1.0 over 3 seeds


def test_steps_lower_the_loss_of_their_batch(joints_data):
    # a few steps, not one: Adam's first step moves every weight by about the learning
    # rate whatever its gradient, which at the presets' rates can overshoot on one batch
    batch = (jnp.asarray(joints_data[0][:32]), jnp.asarray(joints_data[1][:32]))
    state = cls.init_state(skeleton(config=FEW))
    losses = []
    for i in range(FEW.steps):
        state, metrics = cls.train_step(state, batch, jax.random.key(i))
        losses.append(float(metrics["loss"]))  # the loss before step i
    assert int(state.step) == FEW.steps
    assert losses[-1] < 0.8 * losses[0], losses


def test_same_key_same_parameters(poses):
    pose, labels = poses[0][:40], poses[1][:40]
    a = cls.to_arrays(cls.train_recogniser(pose, labels, NUM_CLASSES, jax.random.key(1), FEW))
    b = cls.to_arrays(cls.train_recogniser(pose, labels, NUM_CLASSES, jax.random.key(1), FEW))
    c = cls.to_arrays(cls.train_recogniser(pose, labels, NUM_CLASSES, jax.random.key(2), FEW))
    assert a.keys() == b.keys() == c.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert any(not np.array_equal(a[k], c[k]) for k in a)


def test_dropout_is_keyed_and_off_at_inference(poses):
    config = dataclasses.replace(TINY, dropout=0.5)
    model = recogniser(config=config)
    pose = poses[0][:4]
    np.testing.assert_array_equal(logits(model, pose), logits(model, pose))
    k = jax.random.key(18)
    np.testing.assert_array_equal(logits(model, pose, k), logits(model, pose, k))
    assert not np.allclose(logits(model, pose, k), logits(model, pose))
    assert not np.allclose(logits(model, pose, k), logits(model, pose, jax.random.key(19)))


# --- arrays -------------------------------------------------------------------------------


def test_arrays_round_trip(poses, joints_data):
    rec, ske = recogniser(key=3), skeleton(key=4)
    pose, joints = poses[0][:3], joints_data[0][:3]
    arrays = cls.to_arrays(rec)
    assert all(isinstance(v, np.ndarray) for v in arrays.values())
    assert "state/encoder/embed/kernel" in arrays
    back = cls.recogniser_from_arrays(arrays, "tiny", NUM_CLASSES)
    np.testing.assert_array_equal(logits(back, pose), logits(rec, pose))
    back = cls.skeleton_from_arrays(cls.to_arrays(ske), TINY, NUM_CLASSES)
    np.testing.assert_array_equal(logits(back, joints), logits(ske, joints))


def test_from_arrays_checks_what_it_loads():
    arrays = cls.to_arrays(recogniser())
    with pytest.raises(ValueError, match=r"recogniser: state/encoder/head/\w+: expected "
                                         r"shape \[(32, )?4\], got \[(32, )?3\]"):  # fmt: skip
        cls.recogniser_from_arrays(arrays, TINY, 4)
    with pytest.raises(ValueError, match="missing"):
        cls.recogniser_from_arrays(arrays, dataclasses.replace(TINY, layers=3), NUM_CLASSES)
    with pytest.raises(ValueError, match="unexpected keys"):
        cls.recogniser_from_arrays({**arrays, "state/extra": np.zeros(1)}, TINY, NUM_CLASSES)
    bad = {**arrays, "state/encoder/head/bias": np.full(NUM_CLASSES, np.nan, np.float32)}
    with pytest.raises(ValueError, match="head/bias: expected finite floats"):
        cls.recogniser_from_arrays(bad, TINY, NUM_CLASSES)
    with pytest.raises(ValueError, match="skeleton classifier: .*expected shape"):
        cls.skeleton_from_arrays(arrays, TINY, NUM_CLASSES)  # a recogniser's arrays


def test_cached_classifier_trains_once(tmp_path, poses, joints_data):
    cache = Cache(tmp_path)
    joints, labels = joints_data[0][:40], joints_data[1][:40]
    first = cls.cached_skeleton_classifier("skel", joints, labels, NUM_CLASSES, 0, FEW,
                                           cache=cache)  # fmt: skip
    again = cls.cached_skeleton_classifier("skel", joints, labels, NUM_CLASSES, 0, FEW,
                                           cache=cache)  # fmt: skip
    assert [e["hit"] for e in cache.events] == [False, True]
    np.testing.assert_array_equal(logits(first, joints[:3]), logits(again, joints[:3]))
    pose, labels = poses[0][:40], poses[1][:40]
    cls.cached_recogniser("rec", pose, labels, NUM_CLASSES, 0, FEW, cache=cache)
    cls.cached_recogniser("rec", pose, labels, NUM_CLASSES, 1, FEW, cache=cache)  # a new seed
    assert [e["hit"] for e in cache.events[2:]] == [False, False]


def test_accuracy():
    probs = np.array([[0.9, 0.1], [0.2, 0.8], [0.6, 0.4]])
    assert cls.accuracy(probs, np.array([0, 1, 1])) == pytest.approx(2 / 3)
