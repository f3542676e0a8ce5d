"""Atomic writes: all or nothing, no temp files left, normal permissions."""

import os
import stat

import pytest

from actionkit._io import atomic_open, atomic_path


def test_success_replaces_and_sets_normal_mode(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with atomic_open(target) as fh:
        fh.write("new")
    assert target.read_text() == "new"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_failure_keeps_old_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            assert tmp.suffix.endswith(".bin")  # writers that pick formats by suffix still do
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_mode_is_checked(tmp_path):
    with pytest.raises(ValueError, match="mode: expected 'w' or 'wb', got 'a'"):
        with atomic_open(tmp_path / "x", "a"):
            pass


def test_arrays_round_trip_through_json_exactly():
    import json

    import numpy as np

    from actionkit._io import array_from_json, array_to_json

    rng = np.random.default_rng(0)
    for a in (rng.standard_normal((3, 4)).astype(np.float32), np.arange(6).reshape(2, 3),
              np.float32([np.finfo(np.float32).max, np.finfo(np.float32).tiny, -0.0]),
              np.zeros((0, 5), np.float32)):  # fmt: skip
        doc = json.loads(json.dumps(array_to_json(a)))
        back = array_from_json(doc, "x")
        assert back.dtype == a.dtype and back.shape == a.shape
        assert back.tobytes() == a.tobytes()


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"dtype": "float32", "shape": [2]}, "keys dtype, shape, values"),
        ({"dtype": "object", "shape": [1], "values": [1.0]}, "dtype: expected one of"),
        ({"dtype": "float32", "shape": [-1], "values": []}, "shape: expected a list of sizes"),
        ({"dtype": "float32", "shape": [True], "values": [1.0]}, "shape: expected"),
        ({"dtype": "float32", "shape": [10**30], "values": []}, "shape: expected"),
        ({"dtype": "float32", "shape": [2, 2], "values": [1.0]}, "a list of 4 numbers, got 1"),
        ({"dtype": "float32", "shape": [1], "values": ["1"]}, "finite numbers"),
        ({"dtype": "float32", "shape": [1], "values": [float("nan")]}, "finite numbers"),
        ({"dtype": "float32", "shape": [1], "values": [1e300]}, "outside float32's range"),
        ({"dtype": "int64", "shape": [1], "values": [1.5]}, "integers"),
        ({"dtype": "int64", "shape": [1], "values": [2**70]}, "outside int64's range"),
    ],
)
def test_a_malformed_json_array_is_refused_by_name(doc, message):
    from actionkit._io import array_from_json

    with pytest.raises(ValueError, match=message) as err:
        array_from_json(doc, "results.json: shown.rows")
    assert str(err.value).startswith("results.json: shown.rows")
