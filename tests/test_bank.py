"""The memory bank: the 1 % rule, determinism, files, and items from training clips only."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from actionkit.memory.bank import BankConfig, BankFormatError, MemoryBank, build_bank, load_bank
from actionkit.memory.dynamics import ItemSpec, cut_items
from actionkit.motion.clip import MotionClip


def _clip(name, action, seed, t=60, subject="S1"):
    rng = np.random.default_rng(seed)
    # smooth random motion: a random walk in pose space, two classes that differ in speed
    steps = rng.standard_normal((t, 72)) * (0.02 if action == "slow" else 0.08)
    pose = np.cumsum(steps, axis=0).astype(np.float32) * 0.5
    zeros = np.zeros((t, 3), np.float32)
    return MotionClip(name=name, action=action, subject=subject, fps=30.0, pose=pose,
                      betas=np.zeros(10, np.float32), transl=zeros)  # fmt: skip


@pytest.fixture(scope="module")
def clips():
    return [
        _clip(f"c/{a}/{i}", a, 10 * i + (a == "fast")) for a in ("slow", "fast") for i in range(4)
    ]


@pytest.fixture(scope="module")
def bank(clips):
    return build_bank(clips, jax.random.key(0), BankConfig(max_items=200), name="toy")


def test_items_come_from_their_class_training_clips(bank, clips):
    spec = bank.config.items
    for cls in bank.classes:
        for kind in ("short", "long"):
            mem = bank.memory(cls, kind)
            assert len(mem) > 0 and mem.items.shape[1:] == (spec.dt, 72)
            for item, c, start in zip(mem.items, mem.clips, mem.starts):
                clip = clips[c]
                assert bank.clip_names[c] == clip.name and clip.action == cls
                cut, starts = cut_items(clip.pose, spec, kind)
                np.testing.assert_array_equal(item, cut[list(starts).index(start)])


def test_the_one_percent_rule(clips):
    strict = build_bank(clips, jax.random.key(0), BankConfig(max_items=200,
                        min_cluster_fraction=0.05), name="toy")  # fmt: skip
    for cls in strict.classes:
        for kind in ("short", "long"):
            mem = strict.memory(cls, kind)
            assert (mem.counts >= 0.05 * mem.candidates).all()
            assert mem.dropped >= 0 and len(mem) + mem.dropped > 0
    loose = build_bank(clips, jax.random.key(0), BankConfig(max_items=200,
                       min_cluster_fraction=0.0), name="toy")  # fmt: skip
    for cls in loose.classes:
        m, s = loose.memory(cls, "short"), strict.memory(cls, "short")
        assert m.dropped == 0 and len(m) == len(s) + s.dropped  # the same clusters, none dropped


def test_cap_subsamples_with_the_key(clips):
    capped = build_bank(clips, jax.random.key(1), BankConfig(max_items=20), name="toy")
    mem = capped.memory("slow", "short")
    assert mem.candidates == 20 and mem.total > 20 and mem.counts.sum() <= 20


def test_same_inputs_same_bytes(bank, clips, tmp_path):
    again = build_bank(clips, jax.random.key(0), BankConfig(max_items=200), name="toy")
    a, b = bank.save(tmp_path / "a.npz").read_bytes(), again.save(tmp_path / "b.npz").read_bytes()
    assert a == b


def test_save_load_identical(bank, tmp_path):
    back = load_bank(bank.save(tmp_path / "bank.npz"))
    assert back.classes == bank.classes and back.config == bank.config
    assert back.clip_names == bank.clip_names
    for cls in bank.classes:
        for kind in ("short", "long"):
            a, b = bank.memory(cls, kind), back.memory(cls, kind)
            for field in dataclasses.fields(a):
                x, y = getattr(a, field.name), getattr(b, field.name)
                if isinstance(x, np.ndarray):
                    np.testing.assert_array_equal(x, y)
                else:
                    assert x == y, field.name


def test_agnostic_bank_pools_every_class(clips):
    pooled = build_bank(clips, jax.random.key(0), BankConfig(max_items=200), agnostic=True)
    assert pooled.agnostic and pooled.classes == ("all",)
    mem = pooled.memory("all", "short")
    sources = {clips[c].action for c in mem.clips}
    assert sources == {"slow", "fast"}


def _write(path, arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


@pytest.mark.parametrize(
    "damage, fragment",
    [
        (lambda a: a.pop("short_items"), "short_items: missing"),
        (lambda a: a.update(short_items=a["short_items"][:, :5]),
         "short_items: expected shape [N, 8, 72]"),
        (lambda a: a.update(long_counts=a["long_counts"][:-1]), "long_counts: expected shape"),
        (lambda a: a.update(short_class=a["short_class"] + 7), "short_class: expected labels"),
        (lambda a: a.update(short_items=np.full_like(a["short_items"], np.nan)), "expected finite"),
        (lambda a: a.update(header_json=np.frombuffer(b"{not json", np.uint8)), "not JSON"),
        (lambda a: a.pop("header_json"), "header_json: missing"),
    ],
)  # fmt: skip
def test_bad_bank_files_are_refused(bank, tmp_path, damage, fragment):
    path = bank.save(tmp_path / "good.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    damage(arrays)
    bad = _write(tmp_path / "bad.npz", arrays)
    with pytest.raises(BankFormatError) as err:
        load_bank(bad)
    assert str(bad) in str(err.value) and fragment in str(err.value)


def test_not_a_bank(tmp_path):
    path = tmp_path / "x.npz"
    path.write_bytes(b"not a zip")
    with pytest.raises(BankFormatError, match="expected an .npz archive"):
        load_bank(path)
    with pytest.raises(BankFormatError, match="not a memory bank"):
        MemoryBank.from_arrays({"header": {"format": "something else"}})


def test_config_round_trips_as_json():
    config = BankConfig(items=ItemSpec(dt=6, k=2, stride=3), preference=-5.0)
    assert BankConfig.from_json(config.to_json()) == config


def test_item_clips_play_each_item_at_its_real_speed(bank, clips):
    k = bank.config.items.k
    for kind, fps in (("short", 30.0), ("long", 30.0 / k)):
        mem = bank.memory("fast", kind)
        played = bank.item_clips("fast", kind)
        assert len(played) == len(mem)
        for i, c in enumerate(played):
            np.testing.assert_array_equal(c.pose, mem.items[i])
            assert c.fps == fps and c.action == "fast"
            assert c.meta["source"] == bank.clip_names[mem.clips[i]]
            assert c.meta["start"] == mem.starts[i] and c.meta["count"] == mem.counts[i]
            assert not np.any(c.transl)
