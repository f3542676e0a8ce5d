"""The on-disk result cache: keys, hits, misses, corruption and atomic writes."""

import dataclasses
import importlib.util
import json
import os
import pickle
import zipfile

import numpy as np
import pytest

import actionkit
from actionkit.cache import Cache, CacheValueError, CacheWarning, canonical_config


class Counter:
    """A compute function that counts its calls and returns ``value``."""

    def __init__(self, value="result"):
        self.value, self.calls = value, 0

    def __call__(self):
        self.calls += 1
        return self.value


def entries(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


def test_miss_then_hit(tmp_path):
    cache, compute = Cache(tmp_path), Counter({"table": [1, 2, 3]})
    assert cache.get_or_compute("metrics", {"steps": 10}, compute) == {"table": [1, 2, 3]}
    assert cache.get_or_compute("metrics", {"steps": 10}, compute) == {"table": [1, 2, 3]}
    assert compute.calls == 1
    # a fresh Cache on the same folder (a second `actionkit figures` run) hits too
    assert Cache(tmp_path).get_or_compute("metrics", {"steps": 10}, compute) == {"table": [1, 2, 3]}
    assert compute.calls == 1
    (sidecar,) = tmp_path.glob("metrics/*.json")
    meta = json.loads(sidecar.read_text())
    assert meta["name"] == "metrics" and meta["config"] == {"steps": 10} and "created" in meta


def test_key_follows_the_config_not_its_spelling(tmp_path):
    cache, compute = Cache(tmp_path), Counter()
    cache.get_or_compute("m", {"a": 1, "b": (2, 3)}, compute)
    cache.get_or_compute("m", {"b": [2, 3], "a": 1}, compute)  # same config, other order
    assert compute.calls == 1
    cache.get_or_compute("m", {"a": 2, "b": (2, 3)}, compute)
    assert compute.calls == 2
    cache.get_or_compute("other_name", {"a": 1, "b": (2, 3)}, compute)
    assert compute.calls == 3


def test_key_follows_the_code_version(tmp_path, monkeypatch):
    src = tmp_path / "fake_training.py"
    src.write_text("LR = 0.1\n")
    spec = importlib.util.spec_from_file_location("fake_training", src)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)

    cache, compute = Cache(tmp_path / "cache"), Counter()
    cache.get_or_compute("model", {}, compute, code=[module])
    cache.get_or_compute("model", {}, compute, code=[module])
    assert compute.calls == 1
    src.write_text('"""Reworded."""\n# a comment\nLR = (0.1)\n')  # the same syntax tree
    cache.get_or_compute("model", {}, compute, code=[module])
    assert compute.calls == 1
    src.write_text("LR = 0.2\n")  # the code the result depends on changed
    cache.get_or_compute("model", {}, compute, code=[module])
    assert compute.calls == 2
    monkeypatch.setattr(actionkit, "__version__", "999.0")
    cache.get_or_compute("model", {}, compute, code=[module])
    assert compute.calls == 3
    # module names work as well as module objects
    cache.get_or_compute("model", {}, compute, code=["actionkit.body.skeleton"])
    cache.get_or_compute("model", {}, compute, code=["actionkit.body.skeleton"])
    assert compute.calls == 4


def test_force_recomputes_and_overwrites(tmp_path):
    compute = Counter()
    Cache(tmp_path).get_or_compute("m", {}, compute)
    Cache(tmp_path).get_or_compute("m", {}, compute, force=True)
    Cache(tmp_path, force=True).get_or_compute("m", {}, compute)
    assert compute.calls == 3
    compute.value = "new"
    Cache(tmp_path).get_or_compute("m", {}, compute, force=True)
    assert Cache(tmp_path).get_or_compute("m", {}, Counter("unused")) == "new"


@pytest.mark.parametrize("damage", ["truncate", "flip_byte", "empty", "garbage"])
def test_corrupt_entry_is_recomputed_with_a_warning(tmp_path, damage):
    cache, compute = Cache(tmp_path), Counter(list(range(1000)))
    cache.get_or_compute("m", {}, compute)
    (entry,) = tmp_path.glob("m/*.npz")
    data = bytearray(entry.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "flip_byte":
        data[len(data) // 2] ^= 0x01  # one bit of one number
    elif damage == "empty":
        data = b""
    else:
        data = b"not a cache entry at all" * 10
    entry.write_bytes(bytes(data))

    with pytest.warns(CacheWarning, match="corrupt"):
        assert cache.get_or_compute("m", {}, compute) == list(range(1000))
    assert compute.calls == 2
    assert cache.get_or_compute("m", {}, compute) == list(range(1000))  # repaired: a hit again
    assert compute.calls == 2


@dataclasses.dataclass
class Optim:
    lr: float = 1e-3
    schedule: object = None


@dataclasses.dataclass
class TrainConfig:
    steps: int = 100
    optim: Optim = dataclasses.field(default_factory=Optim)


def test_configs_must_be_json_able(tmp_path):
    assert canonical_config(TrainConfig()) == {
        "steps": 100,
        "optim": {"lr": 1e-3, "schedule": None},
    }
    cache = Cache(tmp_path)
    assert cache.get_or_compute("m", TrainConfig(), Counter()) == "result"
    with pytest.raises(TypeError, match=r"config\.optim\.schedule"):
        cache.get_or_compute("m", TrainConfig(optim=Optim(schedule=lambda t: t)), Counter())
    with pytest.raises(TypeError, match=r"config\.layers\[1\]"):
        cache.get_or_compute("m", {"layers": [64, {1, 2}]}, Counter())
    with pytest.raises(TypeError, match=r"config\.lr"):
        cache.get_or_compute("m", {"lr": float("nan")}, Counter())


def test_failed_write_leaves_no_entry_and_no_temp_file(tmp_path, monkeypatch):
    def broken_savez(fh, **arrays):
        fh.write(b"PK half an archive")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    compute = Counter()
    with pytest.warns(CacheWarning, match="could not be written.*disk full"):
        value = Cache(tmp_path).get_or_compute("m", {}, compute)
    assert value == "result" and compute.calls == 1  # returned, only not stored
    assert entries(tmp_path) == []
    monkeypatch.undo()
    Cache(tmp_path).get_or_compute("m", {}, compute)  # a miss: nothing half-written was kept
    assert compute.calls == 2
    assert [e.rsplit(".", 1)[-1] for e in entries(tmp_path)] == ["json", "npz"]


# --- nothing in an entry can run code ----------------------------------------------------


class Payload:
    """Unpickling this would create ``marker``."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def _key_path(cache, compute):
    cache.get_or_compute("m", {}, compute)
    (entry,) = cache.root.glob("m/*.npz")
    return entry


def test_values_round_trip_as_arrays_and_json(tmp_path):
    value = {
        "weights": {"dense/kernel": np.arange(6, dtype=np.float32).reshape(2, 3)},
        "table": [1, 2.5, float("nan"), float("-inf"), (3, "x"), None, True],
        "$odd key": np.int64(7),
        "empty": (),
    }
    cache, compute = Cache(tmp_path), Counter(value)
    cache.get_or_compute("m", {}, compute)
    got = Cache(tmp_path).get_or_compute("m", {}, Counter("unused"))
    np.testing.assert_array_equal(got["weights"]["dense/kernel"], value["weights"]["dense/kernel"])
    assert got["weights"]["dense/kernel"].dtype == np.float32
    assert got["table"][:2] == [1, 2.5] and np.isnan(got["table"][2])
    assert got["table"][3:] == [float("-inf"), (3, "x"), None, True]
    assert got["$odd key"] == 7 and type(got["$odd key"]) is np.int64 and got["empty"] == ()
    with zipfile.ZipFile(next(tmp_path.glob("m/*.npz"))) as z:
        assert all(n.endswith(".npy") for n in z.namelist())


@pytest.mark.parametrize(
    "value", [object(), {1: "int key"}, [np.array(["text"])], {"f": lambda: 0}, {1, 2}]
)
def test_values_that_are_not_data_are_refused_before_writing(tmp_path, value):
    with pytest.raises(CacheValueError):
        Cache(tmp_path).get_or_compute("m", {}, Counter(value))
    assert not list(tmp_path.glob("m/*.npz"))


def test_a_planted_pickle_never_runs(tmp_path):
    marker = tmp_path / "pwned"
    cache, compute = Cache(tmp_path / "c"), Counter([1, 2])
    entry = _key_path(cache, compute)
    # an old-format entry beside it, and the entry itself replaced by a pickle
    entry.with_suffix(".pkl").write_bytes(pickle.dumps(Payload(marker)))
    entry.write_bytes(b"actionkit-cache-v1\n" + pickle.dumps(Payload(marker)))
    with pytest.warns(CacheWarning, match="corrupt or unreadable"):
        assert cache.get_or_compute("m", {}, compute) == [1, 2]
    assert compute.calls == 2 and not marker.exists()


def test_a_planted_object_array_is_never_unpickled(tmp_path):
    marker = tmp_path / "pwned"
    cache, compute = Cache(tmp_path / "c"), Counter({"x": np.ones(3)})
    entry = _key_path(cache, compute)
    evil = np.array([Payload(marker)], dtype=object)
    with zipfile.ZipFile(entry) as z:
        members = {n: z.read(n) for n in z.namelist()}
    with open(entry, "wb") as fh:
        np.savez(fh, a0=evil)  # the array the tree points to, now an object array
    with zipfile.ZipFile(entry, "a") as z:
        for n, data in members.items():
            if n != "a0.npy":
                z.writestr(n, data)
    with pytest.warns(CacheWarning):
        got = cache.get_or_compute("m", {}, compute)
    np.testing.assert_array_equal(got["x"], np.ones(3))
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["directory", "no tree", "bad tag", "missing array"])
def test_any_unloadable_entry_is_a_recompute_not_an_exception(tmp_path, damage):
    cache, compute = Cache(tmp_path), Counter({"x": np.ones(3)})
    entry = _key_path(cache, compute)
    if damage == "directory":
        entry.unlink()
        entry.mkdir()
    else:
        with zipfile.ZipFile(entry) as z:
            members = {n: z.read(n) for n in z.namelist()}
        tree = json.loads(np.lib.format.read_array(
            __import__("io").BytesIO(members["__tree__.npy"])).tobytes())  # fmt: skip
        if damage == "no tree":
            del members["__tree__.npy"]
        elif damage == "bad tag":
            tree["value"] = {"$array": "a0", "$extra": 1}
        else:
            del members["a0.npy"]
        if damage == "bad tag":
            buf = __import__("io").BytesIO()
            np.lib.format.write_array(buf, np.frombuffer(json.dumps(tree).encode(), np.uint8))
            members["__tree__.npy"] = buf.getvalue()
        with zipfile.ZipFile(entry, "w") as z:
            for n, data in members.items():
                z.writestr(n, data)
    if damage == "directory":  # not readable, and not writable either: a warning for each
        with pytest.warns(CacheWarning, match="could not be written"):
            with pytest.warns(CacheWarning, match="corrupt or unreadable"):
                assert cache.get_or_compute("m", {}, compute)["x"].shape == (3,)
        assert compute.calls == 2 and entry.is_dir()
        return
    with pytest.warns(CacheWarning):
        assert cache.get_or_compute("m", {}, compute)["x"].shape == (3,)
    assert compute.calls == 2


def test_stale_temporaries_of_a_killed_writer_are_removed(tmp_path):
    cache, compute = Cache(tmp_path), Counter([1])
    entry = _key_path(cache, compute)
    dead = entry.parent / f".{entry.name}.999999999.abcd1234.tmp.npz"  # no such pid
    live = entry.parent / f".{entry.name}.{os.getpid()}.abcd1234.tmp.npz"  # a writer at work
    dead.write_bytes(b"half")
    live.write_bytes(b"half")
    cache.get_or_compute("m", {}, compute, force=True)
    assert not dead.exists() and live.exists()


def test_default_folder_is_the_checkouts_unless_set(monkeypatch, tmp_path):
    from actionkit.cache import default_cache_dir
    from actionkit.paths import REPO_ROOT

    monkeypatch.delenv("ACTIONKIT_CACHE", raising=False)
    monkeypatch.chdir(tmp_path)  # a notebook's kernel runs in its own folder
    assert default_cache_dir() == REPO_ROOT / ".cache" / "actionkit"
    monkeypatch.setenv("ACTIONKIT_CACHE", str(tmp_path / "elsewhere"))
    assert default_cache_dir() == tmp_path / "elsewhere"
