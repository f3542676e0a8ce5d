"""The classifiers' training data and the CMU report's arithmetic: mirroring (left to right,
an involution, consistent with forward kinematics), tempo resampling, class-balanced
sampling, the learning curve's nested subsets, majority rate and balanced accuracy on
constructed labels, training with a validation split, and the results file."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from actionkit.body.rotations import axis_angle_to_matrix
from actionkit.body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS
from actionkit.estimate.train import JointBasis, body_joints
from actionkit.predict import augment as A
from actionkit.predict import classifiers as C
from actionkit.predict import recognition as R

# --- mirroring ----------------------------------------------------------------------------


def test_mirror_maps_left_to_right_and_is_an_involution():
    names = SMPL_JOINT_NAMES
    for j, name in enumerate(names):
        twin = names[A.MIRROR[j]]
        if name.startswith("left_"):
            assert twin == "right_" + name[5:]
        elif name.startswith("right_"):
            assert twin == "left_" + name[6:]
        else:
            assert twin == name
    assert [A.MIRROR[k] for k in A.MIRROR] == list(range(24))
    rng = np.random.default_rng(0)
    joints = rng.normal(size=(2, 5, 24, 3)).astype(np.float32)
    pose = rng.normal(size=(2, 5, 72)).astype(np.float32)
    np.testing.assert_array_equal(A.mirror_joints(A.mirror_joints(joints)), joints)
    np.testing.assert_array_equal(A.mirror_pose(A.mirror_pose(pose)), pose)
    left, right = names.index("left_wrist"), names.index("right_wrist")
    mirrored = A.mirror_joints(joints)
    np.testing.assert_array_equal(mirrored[..., right, 0], -joints[..., left, 0])
    np.testing.assert_array_equal(mirrored[..., right, 1:], joints[..., left, 1:])


def test_mirrored_pose_poses_the_mirrored_skeleton():
    # a left/right symmetric rest skeleton: the mirror of its posed joints must be the
    # joints of the mirrored pose (M R M for every rotation, M = diag(-1, 1, 1))
    rng = np.random.default_rng(1)
    rest = rng.normal(size=(24, 3)).astype(np.float32)
    sign = np.array([-1.0, 1.0, 1.0], np.float32)[None, :]
    rest = 0.5 * (rest + rest[list(A.MIRROR)] * sign)
    basis = JointBasis(jnp.asarray(rest), jnp.zeros((24, 3, 1)), SMPL_PARENTS)
    pose = 0.6 * rng.normal(size=(3, 72)).astype(np.float32)

    def joints(p):
        rot = axis_angle_to_matrix(jnp.asarray(p).reshape(-1, 24, 3))
        return np.asarray(body_joints(basis, rot, jnp.zeros((len(p), 1))))

    np.testing.assert_allclose(joints(A.mirror_pose(pose)), A.mirror_joints(joints(pose)),
                               atol=1e-5)  # fmt: skip


# --- tempo --------------------------------------------------------------------------------


def test_resampling_at_whole_frames_returns_the_frames_and_halfway_rotations_halve():
    rng = np.random.default_rng(2)
    x = jnp.asarray(rng.normal(size=(2, 6, 24, 3)), jnp.float32)
    times = jnp.asarray([[0.0, 2.0, 5.0], [1.0, 1.0, 4.0]])
    got = np.asarray(A.resample_joints(x, times))
    want = np.stack([np.asarray(x)[0, [0, 2, 5]], np.asarray(x)[1, [1, 1, 4]]])
    np.testing.assert_allclose(got, want, atol=1e-6)
    # a joint turning about z from 0 to 1 rad: halfway is 0.5 rad about z
    pose = np.zeros((1, 2, 72), np.float32)
    pose[0, 1, 5] = 1.0  # joint 1, z
    mid = np.asarray(A.resample_pose(jnp.asarray(pose), jnp.asarray([[0.0, 0.5, 1.0]])))
    np.testing.assert_allclose(mid[0, :, 5], [0.0, 0.5, 1.0], atol=1e-5)
    np.testing.assert_allclose(np.delete(mid[0], 5, axis=-1), 0.0, atol=1e-6)


def test_crop_times_fit_the_sequence_and_tempo_one_keeps_the_rate():
    t = np.asarray(A.crop_times(jax.random.key(0), 500, 45, 15, 1.25))
    assert t.shape == (500, 15) and t.min() >= 0 and t.max() <= 44 + 1e-4
    rate = np.diff(t, axis=1)
    assert rate.min() >= 1 / 1.25 - 1e-5 and rate.max() <= 1.25 + 1e-5
    same = np.diff(np.asarray(A.crop_times(jax.random.key(1), 50, 20, 20, 1.0)), axis=1)
    np.testing.assert_allclose(same, 1.0, atol=1e-5)


# --- balanced sampling --------------------------------------------------------------------


def test_balanced_sampling_draws_every_class_about_equally():
    labels = np.array([0] * 900 + [1] * 90 + [3] * 10)  # class 2 has no rows
    tables = tuple(jnp.asarray(a) for a in A.balance_tables(labels))
    rows = np.asarray(A.balanced_index(jax.random.key(3), tables, 30_000))
    counts = np.bincount(labels[rows], minlength=4)
    assert counts[2] == 0
    np.testing.assert_allclose(counts[[0, 1, 3]] / 30_000, 1 / 3, atol=0.02)
    # every row of a class is drawn, not just the first
    assert len(np.unique(rows[labels[rows] == 1])) == 90
    x = jnp.asarray(np.arange(1000, dtype=np.float32)[:, None, None, None]
                    * np.ones((1, 4, 24, 3), np.float32))  # fmt: skip
    xb, yb = A.draw_batch(x, jnp.asarray(labels), tables, jax.random.key(4), batch=64, frames=4,
                          kind="joints", mirror=False, tempo=1.0)  # fmt: skip
    rows = np.asarray(xb)[:, 0, 0, 0].astype(int)  # each row holds its own index
    assert xb.shape == (64, 4, 24, 3)
    np.testing.assert_array_equal(labels[rows], np.asarray(yb))


# --- learning-curve subsets ---------------------------------------------------------------


def _windows():
    """Clips of 3 classes (clip lengths and labels) with windows of 10 frames every 5th."""
    clip_frames = np.array([40, 22, 70, 9, 100, 31])
    clip_labels = np.array([0, 0, 1, 1, 2, 1])
    clip, start = [], []
    for k, n in enumerate(clip_frames):
        s = np.arange(0, n - 10 + 1, 5)
        clip += [k] * len(s)
        start += list(s)
    clip, start = np.array(clip), np.array(start)
    return clip_labels[clip], clip, start, clip_frames, clip_labels


def test_learning_curve_subsets_keep_every_class_and_are_nested():
    labels, clip, start, frames, clip_labels = _windows()
    masks = [A.prefix_mask(labels, clip, start, 10, frames, clip_labels, f)
             for f in (0.01, 0.25, 0.5, 0.75, 1.0)]  # fmt: skip
    for small, big in zip(masks, masks[1:]):
        assert (big | ~small).all()  # small is inside big
        assert big.sum() >= small.sum()
    assert masks[-1].all()
    for m in masks:
        assert set(labels[m]) == {0, 1, 2}
    # contiguous: within a class, the kept windows come before the dropped ones
    half = masks[2]
    for c in range(3):
        order = np.lexsort((start[labels == c], clip[labels == c]))
        kept = half[labels == c][order]
        assert not (np.diff(kept.astype(int)) > 0).any()
    kept = A.prefix_lengths(frames, clip_labels, 0.5)
    for c in range(3):
        assert abs(kept[clip_labels == c].sum() - 0.5 * frames[clip_labels == c].sum()) <= 1
    with pytest.raises(ValueError, match="fraction"):
        A.prefix_mask(labels, clip, start, 10, frames, clip_labels, 0.0)


# --- metrics ------------------------------------------------------------------------------


def test_majority_rate_and_balanced_accuracy_on_constructed_labels():
    labels = np.array([2] * 6 + [0] * 3 + [1])
    assert R.majority_rate(labels) == (pytest.approx(0.6), 2)
    always_two = np.tile([0.1, 0.1, 0.8], (10, 1))
    assert C.accuracy(always_two, labels) == pytest.approx(0.6)
    assert C.balanced_accuracy(always_two, labels) == pytest.approx(1 / 3)
    perfect = np.eye(3)[labels]
    assert C.balanced_accuracy(perfect, labels) == 1.0
    # class 0: 2 of 3 right, class 1: none, class 2: all
    guess = labels.copy()
    guess[6] = 2
    guess[9] = 0
    s = R.scores(np.eye(3)[guess], labels)
    assert s["accuracy"] == pytest.approx(8 / 10)
    assert s["balanced_accuracy"] == pytest.approx((2 / 3 + 0 + 1) / 3)
    np.testing.assert_array_equal(R.confusion(np.eye(3)[guess], labels, 3),
                                  [[2, 0, 1], [1, 0, 0], [0, 0, 6]])  # fmt: skip


def test_results_file_takes_balanced_accuracy_and_checks_the_rest(tmp_path):
    record = R._record("classifiers", "skeleton", 0, "balanced_accuracy", 30, 0.5, "abc",
                       classifier="skeleton")  # fmt: skip
    path = R.write_results(tmp_path / "r.json", [record], {"note": np.float32(1.5)})
    doc = json.loads(path.read_text())
    assert doc["schema"] == "actionkit-predictor-results-v1"
    assert doc["records"][0]["metric"] == "balanced_accuracy" and doc["meta"]["note"] == 1.5
    with pytest.raises(ValueError, match="metric"):
        R.check_record({**record, "metric": "f1"})
    with pytest.raises(ValueError, match="horizon"):
        R.check_record({**record, "horizon": 0})


# --- training with the new batches --------------------------------------------------------


def test_training_crops_and_validation_selection_run():
    rng = np.random.default_rng(5)
    labels = np.array([0] * 30 + [1] * 6)
    pose = (0.2 * rng.normal(size=(36, 45, 72))).astype(np.float32)
    pose[labels == 1, :, 5] += 1.0  # class 1: the left hip turned about z
    few = dataclasses.replace(C.CLASSIFIER_PRESETS["tiny"], steps=20, validate_every=10)
    model = C.train_recogniser(pose, labels, 2, jax.random.key(0), few, frames=15,
                               validation=(pose[:, :15], labels))  # fmt: skip
    probs = C.recognise(model, pose[:, :15])
    assert probs.shape == (36, 2) and np.isfinite(probs).all()
    with pytest.raises(ValueError, match="frames"):
        C.train_recogniser(pose, labels, 2, jax.random.key(0), few, frames=46)
    with pytest.raises(ValueError, match="tempo"):
        C.ClassifierConfig(tempo=0.5)


def test_mean_shape_joints_keep_the_template_bones():
    from actionkit.body.makehuman.build import load_body
    from actionkit.estimate.train import joint_basis

    basis = joint_basis(load_body())
    pose = (0.3 * np.random.default_rng(6).normal(size=(3, 4, 72))).astype(np.float32)
    joints = C.mean_shape_joints(basis, pose, chunk=2)
    assert joints.shape == (3, 4, 24, 3)
    parents = np.array([max(p, 0) for p in SMPL_PARENTS])
    bones = np.linalg.norm(joints - joints[..., parents, :], axis=-1)
    rest = np.asarray(basis.template)
    np.testing.assert_allclose(bones, np.broadcast_to(
        np.linalg.norm(rest - rest[parents], axis=-1), bones.shape), atol=1e-5)


# --- the report's tables and figures, from constructed records ----------------------------


def _fake_report():
    rng = np.random.default_rng(7)
    records, curve = [], []
    baselines, confusion, classes = {}, {}, {}
    for name in R.CLASSIFIERS:
        classes[name] = ["a", "b", "c"]
        confusion[name] = rng.integers(0, 20, (3, 3))
        baselines[name] = {s: {"majority": 0.6, "majority_class": "a", "chance": 1 / 3,
                               "present": 3, "n": 50, "balanced_majority": 1 / 3}
                           for s in R.SPLIT_TABLES}  # fmt: skip
        for table in R.SPLIT_TABLES.values():
            for seed in (0, 1, 2):
                for metric in R.METRICS:
                    records.append(R._record(table, name, seed, metric, R.FRAMES[name],
                                             rng.uniform(0.5, 0.9), "h", classifier=name,
                                             samples=50))  # fmt: skip
            for method in ("majority", "chance"):
                for metric in R.METRICS:
                    records.append(R._record(table, method, 0, metric, R.FRAMES[name], 0.4, "h",
                                             classifier=name, samples=50))  # fmt: skip
        for f in (0.5, 1.0):
            for seed in (0, 1):
                for metric in R.METRICS:
                    curve.append(R._record(R.CURVE_TABLE, f"{name}_f{round(100 * f)}", seed,
                                           metric, R.FRAMES[name], 0.5 + 0.2 * f, "h",
                                           classifier=name, fraction=f, samples=50))  # fmt: skip
    meta = {"preset": "test", "seeds": [0, 1, 2], "curve_seeds": [0, 1], "fractions": [0.5, 1.0]}
    return {"records": records, "curve": curve, "confusion": confusion, "classes": classes,
            "baselines": baselines, "meta": meta}  # fmt: skip


def test_report_tables_and_figures_from_constructed_records(tmp_path):
    from actionkit.figures import classifier_figs as F

    report = _fake_report()
    rows = R.summary(report["records"])
    assert rows[("skeleton", "accuracy")]["n"] == 3
    assert rows[("majority/skeleton", "accuracy")]["mean"] == pytest.approx(0.4)
    text = R.markdown(report)
    for label in R.LABELS.values():
        assert label in text
    assert "| 50 % | 100 % |" in text and "70.0" in text  # the curve at 50 %: 0.5 + 0.1
    json_path, md_path = R.write_report(report, tmp_path)
    assert json.loads(json_path.read_text())["records"] and md_path.read_text() == text
    for fig in (F.draw_confusion(report), F.draw_learning_curve(report)):
        assert len(fig.axes) >= 2
