"""The dataset API (windows, batches, splits, iteration) and the HumanAct12 loader."""

import os
import pickle

import jax
import numpy as np
import pytest
from numerics import assert_close

from actionkit.body.smpl import smpl_forward
from actionkit.motion.clip import MotionClip
from actionkit.motion.dataset import MotionDataset, WindowConfig, split_window
from actionkit.motion.humanact12 import (
    HUMANACT12_ACTIONS,
    HumanAct12UnpicklingError,
    load_humanact12,
)

T = 50


def make_clip(key, name, action, subject, frames=T, with_2d=False):
    kp, kb, kt, kc = jax.random.split(key, 4)
    extra = {}
    if with_2d:
        extra = dict(
            camera=np.asarray(jax.random.uniform(kc, (frames, 3)), np.float32),
            keypoints2d=np.asarray(jax.random.uniform(kc, (frames, 24, 2)), np.float32),
            visibility=np.asarray(jax.random.uniform(kc, (frames, 24)) > 0.5),
        )
    return MotionClip(
        name=name, action=action, subject=subject, fps=30.0,
        pose=np.asarray(0.3 * jax.random.normal(kp, (frames, 72)), np.float32),
        betas=np.asarray(jax.random.normal(kb, (10,)), np.float32),
        transl=np.asarray(jax.random.normal(kt, (frames, 3)), np.float32),
        **extra,
    )  # fmt: skip


@pytest.fixture(scope="module")
def clips():
    keys = jax.random.split(jax.random.key(1), 5)
    spec = [("walk", "S1", T), ("wave", "S1", T), ("walk", "S2", T), ("jump", "S3", T),
            ("wave", "S3", 30)]  # fmt: skip
    return [
        make_clip(k, f"test/{i}", a, s, n, with_2d=(i == 1))
        for i, (k, (a, s, n)) in enumerate(zip(keys, spec))
    ]


@pytest.fixture(scope="module")
def dataset(clips, toy_model):
    return MotionDataset(clips, model=toy_model)


def test_labels_default_sorted_and_explicit(clips, toy_model):
    ds = MotionDataset(clips, model=toy_model)
    assert ds.actions == ("jump", "walk", "wave")
    assert ds.labels == {"jump": 0, "walk": 1, "wave": 2}
    assert ds.num_classes == 3
    ds = MotionDataset(clips, actions=["wave", "walk", "jump", "run"], model=toy_model)
    assert ds.labels["wave"] == 0 and ds.num_classes == 4
    with pytest.raises(ValueError, match=r"actions: clip 'test/3' has action 'jump'"):
        MotionDataset(clips, actions=["walk", "wave"], model=toy_model)


def test_window_counts(dataset):
    win = dataset.windows(WindowConfig(15, 30, stride=1))
    # 4 clips of 50 frames give 50 - 45 + 1 = 6 windows each; the 30-frame clip none
    assert len(win) == 4 * 6
    assert win.skipped == (4,)
    assert np.array_equal(np.bincount(win.clip), [6, 6, 6, 6])
    assert win.start[:6].tolist() == list(range(6))
    assert len(dataset.windows(WindowConfig(15, 30, stride=4))) == 4 * 2  # starts 0, 4


def test_batch_shapes_dtypes_and_values(dataset, clips, toy_model):
    cfg = WindowConfig()
    win = dataset.windows(cfg)
    b = win.batch([0, 7, 13, 20])
    B, W = 4, 45
    want = dict(labels=((B,), np.int32), pose=((B, W, 72), np.float32),
                betas=((B, 10), np.float32), transl=((B, W, 3), np.float32),
                camera=((B, W, 3), np.float32), joints3d=((B, W, 24, 3), np.float32),
                keypoints2d=((B, W, 24, 2), np.float32), visibility=((B, W, 24), np.bool_),
                has_2d=((B,), np.bool_), clip=((B,), np.int32), start=((B,), np.int32))  # fmt: skip
    for field, (shape, dtype) in want.items():
        value = getattr(b, field)
        assert isinstance(value, np.ndarray), field
        assert value.shape == shape and value.dtype == dtype, (field, value.shape, value.dtype)
    # window 7 is clip 1 (with real 2D), start 1; window 13 is clip 2, start 1
    assert b.clip.tolist() == [0, 1, 2, 3] and b.start.tolist() == [0, 1, 1, 2]
    assert b.labels.tolist() == [dataset.labels[clips[c].action] for c in range(4)]
    assert b.has_2d.tolist() == [False, True, False, False]
    np.testing.assert_array_equal(b.pose[2], clips[2].pose[1:46])
    np.testing.assert_array_equal(b.keypoints2d[1], clips[1].keypoints2d[1:46])
    np.testing.assert_array_equal(b.camera[0], np.tile([1.0, 0.0, 0.0], (W, 1)))
    assert b.visibility[0].all()
    for i, (c, s) in enumerate(zip(b.clip, b.start)):
        clip = clips[c]
        ref = smpl_forward(toy_model, clip.pose[s : s + W], clip.betas[None, :],
                           clip.transl[s : s + W]).joints  # fmt: skip
        assert_close(b.joints3d[i], ref)
    # without real 2D, keypoints are the joints projected by the default camera
    assert_close(b.keypoints2d[0], b.joints3d[0, :, :, :2])
    assert np.array_equal(win.batch(slice(0, 4)).start, [0, 1, 2, 3])


def test_split_window(dataset):
    cfg = WindowConfig(15, 30)
    b = dataset.windows(cfg).batch(slice(2, 5))
    past, future = split_window(b, cfg)
    assert past.pose.shape == (3, 15, 72) and future.joints3d.shape == (3, 30, 24, 3)
    np.testing.assert_array_equal(np.concatenate([past.pose, future.pose], 1), b.pose)
    assert future.start.tolist() == (b.start + 15).tolist()
    assert np.array_equal(past.labels, b.labels)
    with pytest.raises(ValueError, match="batch: expected windows of 20 frames"):
        split_window(b, WindowConfig(10, 10))


def test_split_by_subject(dataset):
    part = dataset.split(["S1", "S3"])
    assert [c.subject for c in part.clips] == ["S1", "S1", "S3", "S3"]
    assert part.labels == dataset.labels  # label order kept, even for missing actions
    assert dataset.split(["S2"]).actions == dataset.actions
    with pytest.raises(ValueError, match=r"subjects: \['S9'\] not in this dataset"):
        dataset.split(["S1", "S9"])
    with pytest.raises(TypeError, match="subjects: expected a list"):
        dataset.split("S1")


def test_split_by_a_plan(dataset, clips):
    from actionkit.motion.splits import cmu_plan

    plan = cmu_plan(clips)  # walk, wave: by clip (train, test); jump, one clip: by time
    part = dataset.split_by(plan, "validation")
    assert [c.name for c in part.clips] == ["test/3[30:40]"]
    assert part.labels == dataset.labels and part.clips[0].num_frames == 10
    test = ["test/2", "test/3[40:50]", "test/4"]  # in the dataset's order
    assert [c.name for c in dataset.split_by(plan, "test").clips] == test
    walks = MotionDataset([c for c in clips if c.action == "walk"])
    with pytest.raises(ValueError, match="plan puts none of these clips in 'validation'"):
        walks.split_by(cmu_plan(walks.clips), "validation")


def test_iterate_deterministic_by_key(dataset):
    win = dataset.windows(WindowConfig())
    order = lambda key, **kw: np.concatenate(  # noqa: E731
        [b.clip * 100 + b.start for b in win.iterate(key, 5, **kw)]
    )
    a, b = order(jax.random.key(0)), order(jax.random.key(0))
    c = order(jax.random.key(1))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert sorted(a.tolist()) == sorted(c.tolist()) and len(a) == 24  # every window once
    plain = order(None, shuffle=False)
    assert np.array_equal(plain, win.clip * 100 + win.start)


def test_drop_last(dataset):
    win = dataset.windows(WindowConfig())  # 24 windows
    sizes = [len(b.labels) for b in win.iterate(jax.random.key(0), 10)]
    assert sizes == [10, 10, 4]
    sizes = [len(b.labels) for b in win.iterate(jax.random.key(0), 10, drop_last=True)]
    assert sizes == [10, 10]


def test_errors(dataset):
    with pytest.raises(ValueError, match="config: window length 60 .* longest has 50 frames"):
        dataset.windows(WindowConfig(30, 30))
    with pytest.raises(ValueError, match="stride: expected an int >= 1, got 0"):
        WindowConfig(stride=0)
    win = dataset.windows(WindowConfig())
    with pytest.raises(ValueError, match="batch_size: expected an int >= 1, got 0"):
        next(win.iterate(jax.random.key(0), 0))
    with pytest.raises(IndexError, match=r"indices: \[99\] out of range for 24 windows"):
        win.batch([0, 99])
    with pytest.raises(ValueError, match="key: expected a jax.random key"):
        next(win.iterate(None, 4))
    with pytest.raises(ValueError, match="clips: expected at least one"):
        MotionDataset([])


def test_clip_arrays_whole_clip(dataset, clips):
    arrays = dataset.clip_arrays(4)  # the short clip: no windows, but whole-clip access
    assert arrays.pose.shape == (30, 72) and arrays.joints3d.shape == (30, 24, 3)
    assert arrays.label == dataset.labels["wave"] and not arrays.has_2d
    assert dataset.clip_arrays(4) is arrays  # cached


# --- HumanAct12 -----------------------------------------------------------------------


def write_humanact12(path, frames=(12, 20, 7), labels=(0, 8, 11)):
    rng = np.random.default_rng(0)
    data = {
        "poses": [rng.normal(size=(t, 72)).astype(np.float32) for t in frames],
        "joints3D": [rng.normal(size=(t, 24, 3)).astype(np.float32) for t in frames],
        "y": [np.int64(y) for y in labels],
        "oldposes": [np.zeros((t, 72)) for t in frames],  # extra keys are ignored
    }
    with open(path, "wb") as fh:
        pickle.dump(data, fh, protocol=2)
    return data


def test_load_humanact12(tmp_path):
    data = write_humanact12(tmp_path / "ha12.pkl")
    clips = load_humanact12(tmp_path / "ha12.pkl")
    assert [c.action for c in clips] == ["warm_up", "turn steering wheel", "throw"]
    assert [c.num_frames for c in clips] == [12, 20, 7]
    assert all(c.fps == 20.0 for c in clips)
    assert len(HUMANACT12_ACTIONS) == 12
    np.testing.assert_array_equal(clips[1].pose, data["poses"][1])
    j = data["joints3D"][1]
    assert_close(clips[1].transl, j[:, 0] - j[0, 0])
    assert clips[0].betas.shape == (10,) and not clips[0].betas.any()
    assert "joints3D" not in clips[0].meta and clips[0].meta["has_joints3d"]
    assert load_humanact12(tmp_path / "ha12.pkl", fps=12.5)[0].fps == 12.5
    # the clips go straight into the dataset API; the official order keeps label = y
    ds = MotionDataset(clips, actions=HUMANACT12_ACTIONS)
    assert [ds.labels[c.action] for c in clips] == [0, 8, 11]


def test_humanact12_bad_layout(tmp_path):
    data = write_humanact12(tmp_path / "a.pkl")
    data["joints3D"][2] = data["joints3D"][2][:3]
    with open(tmp_path / "b.pkl", "wb") as fh:
        pickle.dump(data, fh)
    with pytest.raises(ValueError, match=r"joints3D\[2\]: expected shape \[7, 24, 3\]"):
        load_humanact12(tmp_path / "b.pkl")
    data["y"][0] = 12
    data["joints3D"][2] = data["joints3D"][2][:0]
    with open(tmp_path / "c.pkl", "wb") as fh:
        pickle.dump({**data, "joints3D": None}, fh)
    with pytest.raises(ValueError, match="transl='root' needs the key 'joints3D'"):
        load_humanact12(tmp_path / "c.pkl")
    with pytest.raises(ValueError, match=r"y\[0\]: expected an int in \[0, 12\), got 12"):
        load_humanact12(tmp_path / "c.pkl", transl="zeros")


class _Evil:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_humanact12_refuses_foreign_classes(tmp_path):
    marker = tmp_path / "ran"
    data = {"poses": [np.zeros((5, 72))], "y": [_Evil(marker)]}
    for protocol in (2, pickle.HIGHEST_PROTOCOL):
        with open(tmp_path / "evil.pkl", "wb") as fh:
            pickle.dump(data, fh, protocol=protocol)
        refused = r"refused to load (posix|os|nt)\.system"
        with pytest.raises(HumanAct12UnpicklingError, match=refused):
            load_humanact12(tmp_path / "evil.pkl")
        assert not marker.exists()
