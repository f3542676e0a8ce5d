"""Hostile clip archives (``load_clips``): each is refused with a ClipFormatError."""

from __future__ import annotations

import json

import numpy as np
import pytest

from actionkit.motion.clip import ClipFormatError, MotionClip, load_clips, save_clips


def _clip(**overrides):
    base = dict(name="c/0", action="walk", subject="s1", fps=30.0,
                pose=np.zeros((4, 72), np.float32), betas=np.zeros(10, np.float32),
                transl=np.zeros((4, 3), np.float32))  # fmt: skip
    return MotionClip(**{**base, **overrides})


def _write(path, arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _good(tmp_path):
    path = save_clips([_clip()], tmp_path / "good.npz")
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _index(entries) -> np.ndarray:
    return np.frombuffer(json.dumps(entries).encode(), np.uint8)


def test_round_trip(tmp_path):
    (back,) = load_clips(save_clips([_clip()], tmp_path / "c.npz"))
    assert back.name == "c/0" and back.pose.shape == (4, 72)


@pytest.mark.parametrize(
    "damage, fragment",
    [
        (lambda a: a.update({"0/pose": np.full((4, 72), np.nan, np.float32)}),
         "c/0: pose: expected finite real numbers"),
        (lambda a: a.update({"0/pose": np.zeros((4, 71), np.float32)}), "pose expected shape"),
        (lambda a: a.pop("0/transl"), "transl: listed but not stored"),
        (lambda a: a.update({"index": np.frombuffer(b"[{not json", np.uint8)}), "not valid JSON"),
        (lambda a: a.update({"index": np.frombuffer(b"[" * 100_000, np.uint8)}), "not valid JSON"),
        (lambda a: a.update({"index": np.zeros(3, np.float32)}), "index: expected at most"),
        (lambda a: a.update({"index": _index({"name": "x"})}), "expected a list of clips"),
        (lambda a: a.update({"index": _index([{"name": 1}])}), "index[0].name: expected str"),
        (lambda a: a.update({"index": _index([{**_entry(), "fps": "30"}])}), "index[0].fps"),
        (lambda a: a.update({"index": _index([{**_entry(), "arrays": ["pose", "os"]}])}),
         "index[0].arrays: expected distinct names"),
        (lambda a: a.update({"index": _index([{**_entry(), "fps": 1e999}])}),
         "fps expected a finite"),
        (lambda a: a.pop("index"), "no index"),
    ],
)  # fmt: skip
def test_broken_archives_are_refused(tmp_path, damage, fragment):
    arrays = _good(tmp_path)
    damage(arrays)
    path = _write(tmp_path / "bad.npz", arrays)
    with pytest.raises(ClipFormatError) as err:
        load_clips(path)
    assert str(path) in str(err.value) and fragment in str(err.value), str(err.value)


def _entry():
    return {"name": "c/0", "action": "walk", "subject": "s1", "fps": 30.0, "meta": {},
            "arrays": ["pose", "betas", "transl"]}  # fmt: skip


def test_object_arrays_are_never_unpickled(tmp_path):
    arrays = _good(tmp_path)
    arrays["0/betas"] = np.array([object()] * 10, dtype=object)
    path = _write(tmp_path / "obj.npz", arrays)
    with pytest.raises(ClipFormatError, match="0/betas: expected a plain array"):
        load_clips(path)


def test_not_an_archive(tmp_path):
    path = tmp_path / "x.npz"
    path.write_bytes(b"hello")
    with pytest.raises(ClipFormatError, match="expected an .npz archive"):
        load_clips(path)


def test_save_refuses_what_load_would_refuse(tmp_path):
    with pytest.raises(ValueError, match="pose: expected finite values"):
        save_clips([_clip(pose=np.full((4, 72), np.inf, np.float32))], tmp_path / "inf.npz")
    with pytest.raises(ValueError, match="meta must be JSON"):
        save_clips([_clip(meta={"err": float("nan")})], tmp_path / "nan.npz")
    assert not list(tmp_path.iterdir())
