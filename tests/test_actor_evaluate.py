"""ACTOR's action-recognition evaluator: FID against closed forms, accuracy and the
confusion convention, diversity and multimodality on constructed sets, the recogniser's
causality and shapes, training on a tiny separable problem (and its determinism), input
checks, and :func:`score_set`'s keys."""

from __future__ import annotations

import jax
import numpy as np
import pytest
import scipy.linalg
from flax import nnx

from actionkit.actor import evaluate as ev
from actionkit.actor.evaluate import (
    FEATURES,
    SCORES,
    Recogniser,
    RecogniserConfig,
    RecogniserTraining,
)

SMALL = RecogniserConfig(num_classes=3, hidden=16, layers=2, features=8)


# --- references ---------------------------------------------------------------------------


def _psd_sqrt(m: np.ndarray) -> np.ndarray:
    """The symmetric PSD square root of a symmetric PSD matrix, by ``eigh``."""
    w, v = np.linalg.eigh((m + m.T) / 2.0)
    return (v * np.sqrt(np.clip(w, 0.0, None))[None, :]) @ v.T


def _fid_reference(a: np.ndarray, b: np.ndarray) -> float:
    """``||mu_a - mu_b||^2 + tr(S_a + S_b - 2 (S_a^1/2 S_b S_a^1/2)^1/2)``, eigh only.

    ``tr((S_a S_b)^1/2) = tr((S_a^1/2 S_b S_a^1/2)^1/2)``: the two matrices are similar."""
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    ca = (a - mu_a[None, :]).T @ (a - mu_a[None, :]) / (a.shape[0] - 1)
    cb = (b - mu_b[None, :]).T @ (b - mu_b[None, :]) / (b.shape[0] - 1)
    root_a = _psd_sqrt(ca)
    cross = _psd_sqrt(root_a @ cb @ root_a)
    d = mu_a - mu_b
    return float(d @ d + np.trace(ca) + np.trace(cb) - 2.0 * np.trace(cross))


def _orthogonal_design(n: int, f: int) -> np.ndarray:
    """``[n, f]`` of +-1 with each column summing to 0 and the columns orthogonal (Hadamard
    columns 1..f): its sample mean is exactly 0, its sample covariance exactly
    ``n / (n - 1) * I``."""
    return scipy.linalg.hadamard(n)[:, 1 : f + 1].astype(np.float64)


# --- FID ----------------------------------------------------------------------------------


def test_fid_of_a_set_with_itself_is_zero():
    x = np.random.default_rng(0).normal(size=(300, FEATURES)) * np.linspace(0.1, 2.0, FEATURES)
    scale = np.trace(np.cov(x, rowvar=False))
    assert ev.fid(x, x) == pytest.approx(0.0, abs=1e-9 * scale)
    # a float32 copy is the same set too (fid works in float64)
    assert ev.fid(x.astype(np.float32), x.astype(np.float32)) == pytest.approx(
        0.0, abs=1e-6 * scale
    )


def test_fid_of_a_shifted_copy_is_the_squared_shift():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(200, 6))
    shift = np.array([0.5, -1.0, 2.0, 0.0, 0.25, -0.75])
    # same covariance: the trace term vanishes, only ||shift||^2 remains
    assert ev.fid(x, x + shift[None, :]) == pytest.approx(float(shift @ shift), rel=1e-8)
    assert ev.fid(x + shift[None, :], x) == pytest.approx(float(shift @ shift), rel=1e-8)


def test_fid_on_diagonal_gaussians_equals_the_closed_form():
    n, f = 64, 5
    h = _orthogonal_design(n, f)  # mean 0, cov n/(n-1) I exactly
    mu_a, mu_b = np.array([0.0, 1.0, -2.0, 0.5, 3.0]), np.array([1.0, 1.0, 0.0, -0.5, 2.0])
    sd_a, sd_b = np.array([1.0, 2.0, 0.5, 3.0, 1.5]), np.array([2.0, 0.5, 0.5, 1.0, 4.0])
    a = mu_a[None, :] + h * sd_a[None, :]
    b = mu_b[None, :] + h[::-1] * sd_b[None, :]  # other row order: a different sample
    c = n / (n - 1)
    # diagonal covariances commute: (S_a S_b)^1/2 is elementwise, so
    # FID = ||mu_a - mu_b||^2 + c * sum (sd_a - sd_b)^2
    expected = float(np.sum((mu_a - mu_b) ** 2) + c * np.sum((sd_a - sd_b) ** 2))
    assert ev.fid(a, b) == pytest.approx(expected, rel=1e-10)
    assert ev.fid(b, a) == pytest.approx(expected, rel=1e-10)

    # the same two sets rotated by one orthogonal Q: non-diagonal but commuting covariances
    # (Q D_a Q^T, Q D_b Q^T), and FID is invariant under a common rotation
    q, _ = np.linalg.qr(np.random.default_rng(2).normal(size=(f, f)))
    assert abs(np.cov(a @ q.T, rowvar=False)[0, 1]) > 1e-3  # really non-diagonal
    assert ev.fid(a @ q.T, b @ q.T) == pytest.approx(expected, rel=1e-9)


def test_fid_on_large_gaussian_samples_matches_numpy_references():
    rng = np.random.default_rng(3)
    f = 4
    # diagonal: independent columns with different scales; the reference uses the sample
    # moments, and its square root is elementwise on the diagonal of a diagonal matrix only
    # where the sample covariance is diagonal, so compare against the eigh reference and
    # check the population formula roughly as well
    mu_a, mu_b = np.zeros(f), np.array([1.0, -1.0, 0.5, 0.0])
    sd_a, sd_b = np.array([1.0, 2.0, 0.5, 1.0]), np.array([1.5, 1.0, 0.5, 2.0])
    a = mu_a[None, :] + rng.normal(size=(20000, f)) * sd_a[None, :]
    b = mu_b[None, :] + rng.normal(size=(20000, f)) * sd_b[None, :]
    population = float(np.sum((mu_a - mu_b) ** 2) + np.sum((sd_a - sd_b) ** 2))
    got = ev.fid(a, b)
    assert got == pytest.approx(_fid_reference(a, b), rel=1e-9)
    assert got == pytest.approx(population, rel=0.05)

    # non-diagonal, non-commuting covariances: the symmetric-root trace identity
    la = rng.normal(size=(f, f))
    lb = rng.normal(size=(f, f))
    a = rng.normal(size=(5000, f)) @ la.T
    b = 0.3 + rng.normal(size=(5000, f)) @ lb.T
    sa, sb = la @ la.T, lb @ lb.T
    assert np.linalg.norm(sa @ sb - sb @ sa) > 0.1  # really non-commuting
    assert ev.fid(a, b) == pytest.approx(_fid_reference(a, b), rel=1e-8)
    # and FID is not symmetric-agnostic by accident: swapping gives the same number
    assert ev.fid(b, a) == pytest.approx(ev.fid(a, b), rel=1e-8)


# --- accuracy and the confusion matrix ----------------------------------------------------


def test_accuracy_of_perfect_always_wrong_and_partial_classifiers():
    labels = np.array([0, 1, 2, 2, 1, 0, 0, 3])
    eye = np.eye(4)
    perfect = 5.0 * eye[labels] - 1.0
    wrong = 5.0 * eye[(labels + 1) % 4]
    assert ev.accuracy(perfect, labels, 4) == 1.0
    assert ev.accuracy(wrong, labels, 4) == 0.0
    half = perfect.copy()
    half[:4] = wrong[:4]
    assert ev.accuracy(half, labels, 4) == pytest.approx(0.5)
    # probabilities work as well as logits (argmax only)
    probs = np.exp(perfect) / np.exp(perfect).sum(axis=1, keepdims=True)
    assert ev.accuracy(probs, labels, 4) == 1.0


def test_confusion_matrix_rows_are_true_labels_columns_predictions():
    predicted = np.array([0, 0, 1, 2, 2, 2])
    labels = np.array([0, 1, 1, 2, 0, 2])
    m = ev.confusion_matrix(predicted, labels, 3)
    expected = np.array([[1, 0, 1],   # true 0: predicted 0 once, 2 once
                         [1, 1, 0],   # true 1: predicted 0 once, 1 once
                         [0, 0, 2]])  # fmt: skip
    np.testing.assert_array_equal(m, expected)
    assert m.dtype == np.int64 and m.shape == (3, 3)
    # an unused class still gets its row and column
    np.testing.assert_array_equal(ev.confusion_matrix(predicted, labels, 4)[:3, :3], expected)
    assert ev.confusion_matrix(predicted, labels, 4)[3].sum() == 0


# --- diversity and multimodality ----------------------------------------------------------


def test_diversity_of_identical_points_is_zero():
    x = np.tile(np.array([[0.3, -0.2, 0.9]]), (10, 1))
    assert ev.diversity(x, jax.random.key(0)) == 0.0


def test_diversity_of_two_locations_is_the_distance_times_the_mixed_fraction():
    d = 5.0  # [0, 0] and [3, 4]
    x = np.array([[0.0, 0.0], [3.0, 4.0]] * 5)
    pairs = 20000
    value = ev.diversity(x, jax.random.key(1), pairs=pairs)
    # each pair is at 0 or d: the value is d * (mixed pairs) / pairs, and half are mixed
    mixed = value / d * pairs
    assert mixed == pytest.approx(round(mixed), abs=1e-6)
    assert value == pytest.approx(d / 2, rel=0.03)
    # default pairs, same key: deterministic; a linear rescale scales it exactly
    k = jax.random.key(7)
    assert ev.diversity(x, k) == ev.diversity(x, k)
    assert ev.diversity(3.0 * x + 1.0, k) == pytest.approx(3.0 * ev.diversity(x, k), rel=1e-12)


def test_multimodality_is_zero_when_each_class_is_one_point():
    centres = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 2.0], [-4.0, 0.0, 3.0]])
    labels = np.array([0, 1, 2] * 6)
    x = centres[labels]
    assert ev.multimodality(x, labels, jax.random.key(0)) == 0.0
    assert ev.diversity(x, jax.random.key(0)) > 0.5


def test_multimodality_on_two_location_classes_is_half_the_mean_distance():
    # class 0: two points at distance 2; class 1: two points at distance 10
    x0 = np.array([[0.0, 0.0], [2.0, 0.0]] * 4)
    x1 = np.array([[0.0, 0.0], [6.0, 8.0]] * 4) + 100.0
    x = np.concatenate([x0, x1])
    labels = np.array([0] * 8 + [1] * 8)
    pairs = 20000
    key = jax.random.key(3)
    value = ev.multimodality(x, labels, key, pairs=pairs)
    assert value == pytest.approx((2.0 / 2 + 10.0 / 2) / 2, rel=0.03)
    # each class draws from fold_in(key, label): the whole is the mean of the classes alone
    only0 = ev.multimodality(x0, labels[:8], key, pairs=pairs)
    only1 = ev.multimodality(x1, labels[8:], key, pairs=pairs)
    assert value == pytest.approx((only0 + only1) / 2, rel=1e-12)
    # a class of one motion is skipped, however far away it is
    far = np.concatenate([x, np.array([[1e6, 1e6]])])
    assert ev.multimodality(far, np.append(labels, 5), key, pairs=pairs) == pytest.approx(value)
    with pytest.raises(ValueError, match="labels"):
        ev.multimodality(x[:3], np.array([0, 1, 2]), key)


# --- the recogniser -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_recogniser():
    return Recogniser(SMALL, rngs=nnx.Rngs(0))


@nnx.jit
def _run(model, joints, lengths):
    """``model(joints, lengths)`` as NumPy, compiled once per shape (eager GRU scans are
    slow to dispatch)."""
    return model(joints, lengths)


def run(model, joints, lengths=None):
    f, lg = _run(model, joints, lengths)
    return np.asarray(f), np.asarray(lg)


def _random_joints(seed: int, n: int, t: int, j: int = 24) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, t, j, 3)).astype(np.float32)


def test_recogniser_shapes_and_features_in_open_interval(small_recogniser):
    x = _random_joints(0, 4, 9)
    f, logits = run(small_recogniser, x)
    assert f.shape == (4, SMALL.features) and logits.shape == (4, SMALL.num_classes)
    assert np.all(np.abs(f) < 1.0) and np.std(f) > 1e-3  # tanh, and not all zeros
    # the default sizes (shapes only: traced, not run)
    default = Recogniser(RecogniserConfig(num_classes=4), rngs=nnx.Rngs(1))
    assert len(default.grus) == 2
    fd, ld = nnx.eval_shape(
        lambda m, j: m(j), default, jax.ShapeDtypeStruct((2, 5, 24, 3), np.float32)
    )
    assert fd.shape == (2, FEATURES) and ld.shape == (2, 4)


def test_recogniser_ignores_frames_after_lengths(small_recogniser):
    n, t = 4, 9
    x = _random_joints(1, n, t)
    lengths = np.array([1, 4, 9, 6], np.int32)
    f, lg = run(small_recogniser, x, lengths)
    padded = x.copy()
    for i, length in enumerate(lengths):
        padded[i, length:] = 50.0 * _random_joints(10 + i, 1, t - length)[0]
    f2, lg2 = run(small_recogniser, padded, lengths)
    np.testing.assert_allclose(f2, f, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lg2, lg, rtol=1e-6, atol=1e-6)
    # ... but the last valid frame itself does matter (the output is read *at* lengths - 1)
    changed = x.copy()
    changed[np.arange(n), lengths - 1] += 1.0
    f3, _ = run(small_recogniser, changed, lengths)
    assert np.all(np.max(np.abs(f3 - f), axis=1) > 1e-4)
    # a motion cut to its first L frames reads the same as the full one with lengths = L
    f4, _ = run(small_recogniser, x[1:2, :4])
    np.testing.assert_allclose(f4[0], f[1], rtol=1e-5, atol=1e-6)
    # lengths = None is lengths = T (the eager, unjitted call)
    fa, _ = small_recogniser(x)
    fb, _ = run(small_recogniser, x, np.full((n,), t, np.int32))
    np.testing.assert_allclose(np.asarray(fa), fb, rtol=1e-5, atol=1e-6)


def test_recogniser_motions_are_independent_of_each_other(small_recogniser):
    x = _random_joints(2, 4, 9)
    f, _ = run(small_recogniser, x)
    y = x.copy()
    y[1] = _random_joints(3, 1, 9)[0]
    g, _ = run(small_recogniser, y)
    np.testing.assert_allclose(g[[0, 2, 3]], f[[0, 2, 3]], rtol=1e-5, atol=1e-6)
    assert np.max(np.abs(g[1] - f[1])) > 1e-4


def test_features_and_logits_match_the_module_across_padded_chunks(small_recogniser):
    x = _random_joints(4, 7, 5)
    lengths = np.array([5, 1, 3, 5, 2, 4, 5], np.int32)
    f, lg = ev.features_and_logits(small_recogniser, x, lengths=lengths, batch=3)  # 3 + 3 + 1
    assert isinstance(f, np.ndarray) and f.dtype == np.float32 and f.shape == (7, SMALL.features)
    assert lg.shape == (7, SMALL.num_classes)
    f_ref, lg_ref = run(small_recogniser, x, lengths)
    np.testing.assert_allclose(f, f_ref, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lg, lg_ref, rtol=1e-5, atol=1e-5)


# --- training -----------------------------------------------------------------------------

TINY = RecogniserConfig(num_classes=3, hidden=16, layers=1, features=8)
FAST = RecogniserTraining(steps=150, batch_size=32, learning_rate=1e-2)


def _separable(seed: int, n: int = 36, t: int = 8):
    """3 classes: every joint of class ``c`` sits near ``offset[c]``, plus small noise."""
    rng = np.random.default_rng(seed)
    labels = np.arange(n) % 3
    offsets = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, -1.0, 0.5]])
    joints = offsets[labels][:, None, None, :] + 0.1 * rng.normal(size=(n, t, 24, 3))
    return joints.astype(np.float32), labels


@pytest.fixture(scope="module")
def trained():
    joints, labels = _separable(0)
    key = jax.random.key(42)
    first = ev.train_recogniser(joints, labels, 3, key, TINY, FAST)
    second = ev.train_recogniser(joints, labels, 3, key, TINY, FAST)
    return joints, labels, first, second


def test_train_recogniser_separates_a_tiny_problem(trained):
    joints, labels, model, _ = trained
    assert isinstance(model, Recogniser) and model.config == TINY
    _, logits = ev.features_and_logits(model, joints)
    assert ev.accuracy(logits, labels, 3) >= 0.95
    # and it generalises to fresh motions of the same classes
    fresh, fresh_labels = _separable(1, n=30)
    _, logits = ev.features_and_logits(model, fresh)
    assert ev.accuracy(logits, fresh_labels, 3) >= 0.9


def test_train_recogniser_is_deterministic_in_its_key(trained):
    joints, labels, first, second = trained
    p1 = jax.tree.leaves(nnx.state(first, nnx.Param))
    p2 = jax.tree.leaves(nnx.state(second, nnx.Param))
    assert len(p1) == len(p2) > 0
    for a, b in zip(p1, p2, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(ev.features_and_logits(first, joints)[0],
                                  ev.features_and_logits(second, joints)[0])  # fmt: skip
    # another key: other weights
    other = ev.train_recogniser(joints, labels, 3, jax.random.key(43), TINY,
                                RecogniserTraining(steps=1, batch_size=32,
                                                   learning_rate=1e-2))  # fmt: skip
    q = jax.tree.leaves(nnx.state(other, nnx.Param))
    assert any(not np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(p1, q, strict=True))


# --- input checks -------------------------------------------------------------------------


def test_train_recogniser_rejects_bad_inputs():
    joints, labels = _separable(0, n=6, t=3)
    key = jax.random.key(0)
    one = RecogniserTraining(steps=1, batch_size=2)
    with pytest.raises(ValueError, match=r"joints: expected \[N, T, 24, 3\]"):
        ev.train_recogniser(joints[:, :, :23], labels, 3, key, TINY, one)
    with pytest.raises(ValueError, match="joints"):
        ev.train_recogniser(joints[0], labels, 3, key, TINY, one)
    with pytest.raises(ValueError, match="joints: expected finite"):
        bad = joints.copy()
        bad[0, 0, 0, 0] = np.nan
        ev.train_recogniser(bad, labels, 3, key, TINY, one)
    with pytest.raises(ValueError, match=r"labels: expected values in \[0, 3\)"):
        ev.train_recogniser(joints, np.array([0, 1, 2, 3, 0, 1]), 3, key, TINY, one)
    with pytest.raises(ValueError, match="labels"):
        ev.train_recogniser(joints, labels[:5], 3, key, TINY, one)
    with pytest.raises(ValueError, match="labels"):
        ev.train_recogniser(joints, labels.astype(np.float32), 3, key, TINY, one)
    with pytest.raises(TypeError, match="key"):
        ev.train_recogniser(joints, labels, 3, jax.random.PRNGKey(0), TINY, one)
    with pytest.raises(TypeError, match="key"):
        ev.train_recogniser(joints, labels, 3, 0, TINY, one)
    with pytest.raises(TypeError, match="key: expected one"):
        ev.train_recogniser(joints, labels, 3, jax.random.split(key), TINY, one)
    with pytest.raises(ValueError, match="config"):
        ev.train_recogniser(joints, labels, 4, key, TINY, one)
    with pytest.raises(TypeError, match="training"):
        ev.train_recogniser(joints, labels, 3, key, TINY, {"steps": 1})
    with pytest.raises(ValueError, match="lengths"):
        ev.train_recogniser(joints, labels, 3, key, TINY, one, lengths=np.array([1, 2, 3, 4, 0, 1]))


def test_configs_and_features_and_logits_reject_bad_inputs(small_recogniser):
    with pytest.raises(ValueError, match="RecogniserConfig.num_classes"):
        RecogniserConfig(num_classes=0)
    with pytest.raises(ValueError, match="RecogniserConfig.hidden"):
        RecogniserConfig(num_classes=2, hidden=2.5)
    with pytest.raises(ValueError, match="RecogniserTraining.learning_rate"):
        RecogniserTraining(learning_rate=-1e-3)
    with pytest.raises(ValueError, match="RecogniserTraining.steps"):
        RecogniserTraining(steps=0)
    with pytest.raises(TypeError, match="config"):
        Recogniser({"num_classes": 3}, rngs=nnx.Rngs(0))
    x = _random_joints(5, 2, 4)
    with pytest.raises(ValueError, match="joints"):
        small_recogniser(x[:, :, :20])
    with pytest.raises(TypeError, match="recogniser"):
        ev.features_and_logits("model", x)
    with pytest.raises(ValueError, match=r"lengths: expected values in \[1, 4\]"):
        ev.features_and_logits(small_recogniser, x, lengths=np.array([2, 5]))
    with pytest.raises(ValueError, match="batch"):
        ev.features_and_logits(small_recogniser, x, batch=0)


def test_metrics_reject_bad_inputs():
    x = np.random.default_rng(0).normal(size=(10, 4))
    labels = np.arange(10) % 2
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="features_b: expected width 4"):
        ev.fid(x, x[:, :3])
    with pytest.raises(ValueError, match="features_a"):
        ev.fid(x[:1], x)
    with pytest.raises(ValueError, match="features_b"):
        ev.fid(x, x[0])
    with pytest.raises(ValueError, match=r"logits: expected \[N, 3\]"):
        ev.accuracy(np.zeros((10, 2)), labels, 3)
    with pytest.raises(ValueError, match="labels"):
        ev.accuracy(np.zeros((10, 2)), labels + 1, 2)
    with pytest.raises(ValueError, match="predicted"):
        ev.confusion_matrix(np.array([0, 2]), np.array([0, 1]), 2)
    with pytest.raises(ValueError, match="labels"):
        ev.confusion_matrix(np.array([0, 1]), np.array([0, -1]), 2)
    bad = x.copy()
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="features: expected finite"):
        ev.diversity(bad, key)
    with pytest.raises(TypeError, match="key"):
        ev.diversity(x, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="pairs"):
        ev.diversity(x, key, pairs=0)
    with pytest.raises(ValueError, match="labels"):
        ev.multimodality(x, labels[:9], key)
    with pytest.raises(TypeError, match="key"):
        ev.multimodality(x, labels, np.uint32(3))


# --- score_set ----------------------------------------------------------------------------


def test_score_set_returns_exactly_the_scores_finite():
    rng = np.random.default_rng(0)
    n, c = 40, 4
    features = np.tanh(rng.normal(size=(n, FEATURES))).astype(np.float32)
    train = np.tanh(rng.normal(size=(60, FEATURES)) + 0.2)
    test = np.tanh(rng.normal(size=(50, FEATURES)) - 0.1)
    labels = np.arange(n) % c
    logits = rng.normal(size=(n, c)).astype(np.float32)
    scores = ev.score_set(features, logits, labels, c, jax.random.key(0),
                          train_features=train, test_features=test)  # fmt: skip
    assert tuple(scores) == SCORES
    assert all(isinstance(v, float) and np.isfinite(v) for v in scores.values())
    assert scores["fid_train"] == pytest.approx(ev.fid(features, train))
    assert scores["fid_test"] == pytest.approx(ev.fid(features, test))
    assert scores["fid_train"] != pytest.approx(scores["fid_test"])  # not the same split twice
    assert scores["accuracy"] == ev.accuracy(logits, labels, c)
    assert 0.0 <= scores["accuracy"] <= 1.0
    assert scores["diversity"] > 0.0 and scores["multimodality"] > 0.0
    # the real training set against itself: zero FID against the training split
    real = ev.score_set(train[:n], logits, labels, c, jax.random.key(0),
                        train_features=train[:n], test_features=test)  # fmt: skip
    assert real["fid_train"] == pytest.approx(0.0, abs=1e-8)
    with pytest.raises(ValueError, match="logits"):
        ev.score_set(features, logits[:-1], labels, c, jax.random.key(0),
                     train_features=train, test_features=test)  # fmt: skip
    with pytest.raises(ValueError, match="train_features: expected width"):
        ev.score_set(features, logits, labels, c, jax.random.key(0),
                     train_features=train[:, :5], test_features=test)  # fmt: skip
    with pytest.raises(TypeError, match="key"):
        ev.score_set(features, logits, labels, c, 0, train_features=train, test_features=test)
