"""The mixed (synthetic + CMU) regressor: its CMU folds, its window draws, which clips it
trains on, and the out-of-fold routing of both datasets' estimates."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from actionkit.estimate import mixed, train
from actionkit.estimate import regressor as reg
from actionkit.estimate.mixed import MixConfig
from actionkit.motion.splits import SplitPlan

CONFIG = reg.PRESETS["test"]


def _plans():
    from actionkit.memory.sources import dataset_clips

    return {d: dataset_clips(d)[1] for d in mixed.DATASETS}


# --- folds ----------------------------------------------------------------------------------


def test_cmu_folds_are_disjoint_and_cover_the_training_clips():
    plan = _plans()["cmu"]
    folds = mixed.cmu_folds(plan)
    assert len(folds) == mixed.CMU_FOLDS == len(train.FOLDS)
    names = [n for f in folds for n in f]
    assert len(names) == len(set(names))  # disjoint
    assert set(names) == {n for n, s in plan.assignment.items() if s == "train"}  # covering
    assert abs(len(folds[0]) - len(folds[1])) <= 1
    assert mixed.cmu_folds(plan) == folds  # deterministic
    # a class of two or more training clips is in both folds
    for action in {n.split("/")[1] for n in names}:
        members = [n for n in names if n.split("/")[1] == action]
        if len({mixed.source_clip(n) for n in members}) >= 2:
            assert all(any(n.split("/")[1] == action for n in f) for f in folds), action


def test_cmu_folds_deal_clips_per_class_and_keep_pieces_together():
    assignment = {"cmu/a/01": "train", "cmu/a/02": "train", "cmu/a/03": "train",
                  "cmu/a/04": "test", "cmu/b/05[0:60]": "train", "cmu/b/05[60:80]": "train",
                  "cmu/b/05[80:100]": "validation", "cmu/c/06": "train"}  # fmt: skip
    plan = SplitPlan("cmu", assignment, {})
    folds = mixed.cmu_folds(plan)
    # a: 01 -> 0, 02 -> 1, 03 -> 0; b (one clip, both pieces) -> 1; c -> 0
    assert folds == (("cmu/a/01", "cmu/a/03", "cmu/c/06"),
                     ("cmu/a/02", "cmu/b/05[0:60]", "cmu/b/05[60:80]"))  # fmt: skip


# --- window draws ---------------------------------------------------------------------------


def test_clip_weights_give_each_dataset_and_class_its_share():
    def clip(action, frames):
        return type("C", (), {"action": action, "num_frames": frames})()

    syn = [clip("walk", 40), clip("run", 20)]
    real = [clip("walk", 100), clip("walk", 40), clip("climb", 200)]
    w = mixed.clip_weights(syn, real, MixConfig(cmu_share=0.25), window=10)
    assert np.isclose(w[:2].sum(), 0.75) and np.isclose(w[2:].sum(), 0.25)
    assert np.isclose(w[0] / w[1], 31 / 11)  # in proportion to their windows
    w = mixed.clip_weights(syn, real, MixConfig(cmu_share=0.5, class_power=0.0), window=10)
    assert np.isclose(w[2] + w[3], 0.25) and np.isclose(w[4], 0.25)  # per class alike
    assert np.isclose(w[2] / w[3], 91 / 31)  # in a class, in proportion to the windows
    w = mixed.clip_weights(syn, real, MixConfig(cmu_share=0.5, class_power=0.5), window=10)
    assert np.isclose((w[2] + w[3]) / w[4], np.sqrt(122 / 191))
    w = mixed.clip_weights(syn, real, MixConfig(cmu_share=None), window=10)
    assert np.allclose(w, [31, 11, 91, 31, 191])  # every window alike
    assert np.allclose(mixed.clip_weights(syn, [], MixConfig(0.5), window=10)[:2].sum(), 1.0)
    with pytest.raises(ValueError, match="cmu_share"):
        MixConfig(cmu_share=1.5)


def test_weighted_windows_stay_inside_a_clip_and_follow_the_weights():
    lengths = [20, 35, 16, 50]  # the third has one 16-frame window
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    window = 16
    tags = np.concatenate([np.full(n, i, np.float32) for i, n in enumerate(lengths)])
    frames = train.Batch(*(jnp.asarray(tags) for _ in range(6)))  # each frame: its clip
    clips = [type("C", (), {"num_frames": n})() for n in lengths]
    probs = train.window_probabilities(clips, window, weights)
    starts = np.concatenate([off + np.arange(n - window + 1) for off, n in
                             zip(np.cumsum([0] + lengths[:-1]), lengths)])  # fmt: skip
    assert probs.shape == starts.shape and np.isclose(probs.sum(), 1.0)
    drawn = train.sample_batch(frames, jnp.asarray(starts), jax.random.key(0), jnp.asarray(probs),
                               batch_size=4096, window=window).keypoints2d  # [B, W]  # fmt: skip
    drawn = np.asarray(drawn)
    assert (drawn == drawn[:, :1]).all()  # never across two clips
    share = np.bincount(drawn[:, 0].astype(int), minlength=4) / len(drawn)
    assert np.allclose(share, weights, atol=0.03), share
    with pytest.raises(ValueError, match="weights"):
        train.window_probabilities(clips, window, [1.0, 1.0])


# --- what the mixed regressors train on ---------------------------------------------------


def test_the_mixed_loader_never_draws_a_validation_or_test_clip(stand_in_2d, monkeypatch,
                                                               tmp_path):  # fmt: skip
    from actionkit.cache import Cache

    plans = _plans()
    folds = mixed.cmu_folds(plans["cmu"])
    seen = {}

    def fake_train(clips, key, config, *, weights=None, **kw):
        seen["clips"], seen["weights"] = list(clips), np.asarray(weights)
        history = {"loss": np.zeros(1), "mpjpe_mm": np.zeros(1), "seconds": 0.0}
        return reg.Regressor(config, rngs=nnx.Rngs(0)), history

    monkeypatch.setattr(train, "train_regressor", fake_train)
    cache = Cache(tmp_path)
    for held_out in (None, 0, 1):
        mixed.cached_mixed_regressor(held_out, CONFIG, cache=cache)
        names = [c.name for c in seen["clips"]]
        for clip in seen["clips"]:
            dataset = "cmu" if clip.name.startswith("cmu/") else "synthetic"
            assert plans[dataset].assignment[clip.name] == "train", clip.name
            if held_out is not None:  # and none of the held-out fold
                assert mixed.fold_of(clip, folds) != held_out, clip.name
        real = [n.startswith("cmu/") for n in names]
        assert any(real) and not all(real)  # both datasets
        # every window's probability comes from these clips alone, CMU's share as MIX says
        assert np.isclose(seen["weights"][np.array(real)].sum(), mixed.MIX.cmu_share)
        expected = {n for n, s in plans["cmu"].assignment.items() if s == "train"}
        expected |= {n for n, s in plans["synthetic"].assignment.items() if s == "train"}
        if held_out is not None:
            expected -= set(folds[held_out])
            expected -= {n for n in expected if n.split("/")[1] in train.FOLDS[held_out]}
        assert set(names) == expected
    mixed.cached_mixed_regressor(None, CONFIG, cache=cache)
    assert [e["hit"] for e in cache.events] == [False, False, False, True]


def test_mixed_estimates_route_every_clip_out_of_fold(stand_in_2d, monkeypatch):
    plans = _plans()
    folds = mixed.cmu_folds(plans["cmu"])
    trained_on = {k: {c.name for c in sum(mixed.training_set(k), [])} for k in (None, 0, 1)}
    monkeypatch.setattr(mixed, "cached_mixed_regressor",
                        lambda held_out, config, mix, **kw: held_out)  # fmt: skip
    monkeypatch.setattr(reg, "estimate", lambda regressor, clip: regressor)
    for dataset in mixed.DATASETS:
        routed = train.estimates(dataset, preset="test")  # the default: mixed
        assert set(routed) == set(plans[dataset].assignment)
        for name, held_out in routed.items():
            if plans[dataset].assignment[name] == "train":
                assert held_out is not None and name not in trained_on[held_out], name
            else:
                assert held_out is None, name
        # every training clip is seen by exactly one of the fold regressors
        train_names = {n for n, s in plans[dataset].assignment.items() if s == "train"}
        assert all(sum(n in trained_on[k] for k in (0, 1)) == 1 for n in train_names)
    with pytest.raises(ValueError, match="training"):
        train.estimates("cmu", training="real")
    assert folds  # the CMU plan has training clips in folds



# --- the report ------------------------------------------------------------------------------


def test_the_report_scores_the_whole_test_split_and_the_first_release(tmp_path):
    from actionkit.estimate import report
    from actionkit.motion import splits
    from actionkit.predict import tables

    plan = _plans()["cmu"]
    first = splits.first_release_test(plan)
    tested = sorted(n for n, s in plan.assignment.items() if s == "test")
    assert set(first) < set(tested)  # the added clips put some in test
    lengths = np.arange(len(tested)) + 3
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    # each frame's error: 1 on the first release's test clips, 3 on the added ones
    per_frame = np.concatenate([np.full(n, 1.0 if name in first else 3.0)
                                for name, n in zip(tested, lengths)])  # fmt: skip
    per_frame[0] = np.nan  # a frame without enough visible joints does not count
    found = {"clips": tested, "offsets": offsets, "actions": [n.split("/")[1] for n in tested],
             "errors": {m: dict.fromkeys(report.METHODS, per_frame) for m in report.METRICS}}
    records, per_class = report.dataset_records("cmu", found)
    assert {r["split"] for r in records} == {"test", "test_first_release"}
    assert len(records) == 2 * len(report.METHODS) * len(report.METRICS)
    for r in records:
        if r["split"] == "test_first_release":
            assert r["value"] == 1.0 and r["clips"] == len(first)
        else:
            frames = np.isfinite(per_frame)
            assert np.isclose(r["value"], per_frame[frames].mean()) and r["clips"] == len(tested)
            assert r["frames"] == frames.sum()
    path = tables.write_results(tmp_path / "estimation_cmu.json", records, {"per_class": 1})
    _, loaded = tables.load_results(path)
    assert {(r["method"], r["metric"], r["split"]) for r in loaded} == {
        (m, k, s) for m in report.METHODS for k in report.METRICS
        for s in ("test", "test_first_release")}  # fmt: skip
    assert set(per_class["refinement"]) == {n.split("/")[1] for n in tested}
