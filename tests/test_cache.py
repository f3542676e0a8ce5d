"""The on-disk result cache: keys, hits, misses, corruption and atomic writes."""

import dataclasses
import importlib.util
import json
import pickle

import pytest

import actionkit
from actionkit.cache import Cache, CacheWarning, canonical_config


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
    src.write_text("LR = 0.2\n")  # the code the result depends on changed
    cache.get_or_compute("model", {}, compute, code=[module])
    assert compute.calls == 2
    monkeypatch.setattr(actionkit, "__version__", "999.0")
    cache.get_or_compute("model", {}, compute, code=[module])
    assert compute.calls == 3
    # module names work as well as module objects
    cache.get_or_compute("model", {}, compute, code=["actionkit.skeleton"])
    cache.get_or_compute("model", {}, compute, code=["actionkit.skeleton"])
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
    (pkl,) = tmp_path.glob("m/*.pkl")
    data = bytearray(pkl.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "flip_byte":
        data[len(data) // 2] ^= 0x01  # still unpickles, but to the wrong numbers
    elif damage == "empty":
        data = b""
    else:
        data = b"not a cache entry at all" * 10
    pkl.write_bytes(bytes(data))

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
    def broken_dump(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(pickle, "dump", broken_dump)
    compute = Counter()
    with pytest.raises(OSError, match="disk full"):
        Cache(tmp_path).get_or_compute("m", {}, compute)
    assert entries(tmp_path) == []
    monkeypatch.undo()
    Cache(tmp_path).get_or_compute("m", {}, compute)  # a miss: nothing half-written was kept
    assert compute.calls == 2
    assert [e.rsplit(".", 1)[-1] for e in entries(tmp_path)] == ["json", "pkl"]
