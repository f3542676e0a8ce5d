"""Split plans and what each experiment draws from them: every clip in exactly one split,
subjects kept apart where a class is split by subject, deterministic by-clip splits,
pieces cut in time that do not overlap, and keep/drop decisions that follow the lengths."""

import inspect
import json
import random

import numpy as np
import pytest

from actionkit.motion import splits, synthetic
from actionkit.motion.clip import MotionClip
from actionkit.motion.cmu import load_cmu_clips
from actionkit.motion.dataset import MotionDataset


def toy(name, action, subject, frames=120):
    return MotionClip(name=name, action=action, subject=subject, fps=30.0,
                      pose=np.zeros((frames, 72), np.float32), betas=np.zeros(10, np.float32),
                      transl=np.zeros((frames, 3), np.float32))  # fmt: skip


@pytest.fixture(scope="module")
def cmu_clips():
    return load_cmu_clips()


@pytest.fixture(scope="module")
def cmu(cmu_clips):
    return splits.cmu_plan(cmu_clips)


@pytest.fixture(scope="module")
def syn_clips():
    return [toy(f"synthetic/{s}/{a}/{t:03d}", a, s) for s in synthetic.SUBJECTS
            for a in ("walk", "wave") for t in range(2)]  # fmt: skip


@pytest.fixture(scope="module")
def syn(syn_clips):
    return splits.synthetic_plan(syn_clips)


def test_the_cmu_clips_are_what_the_plan_was_decided_on(cmu_clips):
    got = {}
    for c in cmu_clips:
        got.setdefault(c.action, []).append((c.subject, c.num_frames))
        assert c.fps == 30
    assert {a: len(v) for a, v in got.items()} == {"basketball": 9, "climb": 13, "dance": 13,
                                                   "jump": 4, "punch": 1, "run": 6,
                                                   "swordplay": 3, "walk": 11}  # fmt: skip
    assert len(splits.FIRST_RELEASE) == 35 and {c.name for c in cmu_clips} >= splits.FIRST_RELEASE
    assert sorted(t for _, t in got["run"]) == [32, 34, 35, 37, 38, 43]
    assert {s for s, _ in got["walk"]} == {"cmu02", "cmu07", "cmu08"}
    assert {s for s, _ in got["jump"]} == {"cmu01", "cmu02", "cmu16"}
    assert {s for s, _ in got["run"]} == {"cmu02", "cmu09"}


def test_synthetic_plan_is_the_subject_splits(syn, syn_clips):
    for c in syn_clips:
        assert syn.assignment[c.name] == synthetic.split_of(c.subject)
    for split, subjects in synthetic.SPLITS.items():
        assert {c.subject for c in syn.clips(syn_clips, split)} == set(subjects)
    assert {r.rule for r in syn.rules.values()} == {"by subject"}


def test_cmu_rules_per_class(cmu):
    rules = {a: r.rule for a, r in cmu.rules.items()}
    assert rules == {"basketball": "by clip + added", "climb": "by clip + added",
                     "dance": "by clip + added", "jump": "by subject", "punch": "by time",
                     "run": "by clip", "swordplay": "by clip",
                     "walk": "by subject + added"}  # fmt: skip
    assert splits.MIN_SUBJECTS == 3 and "fewer than 3" in cmu.rules["run"].why


@pytest.mark.parametrize("which", ["cmu", "syn"])
def test_every_clip_in_exactly_one_split(which, request):
    plan, clips = request.getfixturevalue(which), request.getfixturevalue(f"{which}_clips")
    pieces = plan.pieces(clips)
    names = [c.name for c in pieces]
    assert len(set(names)) == len(names) and set(names) == set(plan.assignment)
    per_split = [[c.name for c in plan.clips(clips, s)] for s in splits.SPLIT_NAMES]
    flat = [n for names_ in per_split for n in names_]
    assert sorted(flat) == sorted(names)  # each piece once, none left out
    for c in clips:  # a clip is either assigned whole or cut, never both
        assert (c.name in plan.assignment) != (c.name in plan.cuts)


@pytest.mark.parametrize("which", ["cmu", "syn"])
def test_every_class_has_training_data_in_every_split(which, request):
    plan, clips = request.getfixturevalue(which), request.getfixturevalue(f"{which}_clips")
    for action in plan.rules:
        for split in splits.SPLIT_NAMES:
            assert [c for c in plan.clips(clips, split) if c.action == action], (action, split)
        assert "no " not in plan.rules[action].why


def test_by_subject_classes_never_share_a_subject(cmu, cmu_clips, syn, syn_clips):
    for plan, clips in ((cmu, cmu_clips), (syn, syn_clips)):
        for action, rule in plan.rules.items():
            if rule.rule != "by subject":
                continue
            seen = [{c.subject for c in plan.clips(clips, s) if c.action == action}
                    for s in splits.SPLIT_NAMES]  # fmt: skip
            assert all(seen) and sum(map(len, seen)) == len(set().union(*seen)), action
    assert "cmu02 | cmu07 | cmu08;" in cmu.rules["walk"].why


def test_by_clip_splits_are_deterministic(cmu, cmu_clips):
    shuffled = list(cmu_clips)
    random.Random(0).shuffle(shuffled)
    assert splits.cmu_plan(shuffled).to_dict() == cmu.to_dict()
    # name order: the last clip to test, the one before to validation
    basketball = {s: [c.name for c in cmu.clips(cmu_clips, s) if c.action == "basketball"]
                  for s in splits.SPLIT_NAMES}  # fmt: skip
    assert basketball == {
        "train": ["cmu/basketball/06_02", "cmu/basketball/06_03", "cmu/basketball/06_06",
                  "cmu/basketball/06_08", "cmu/basketball/06_11", "cmu/basketball/06_12",
                  "cmu/basketball/06_13"],
        "validation": ["cmu/basketball/06_14"],
        "test": ["cmu/basketball/06_15"],
    }  # fmt: skip


def test_the_first_release_keeps_its_split(cmu, cmu_clips):
    # the 35 clips of the first release are split as they were before any clip was added,
    # so their test clips stay a fixed test set
    first = [c for c in cmu_clips if c.name in splits.FIRST_RELEASE]
    alone = splits.cmu_plan(first)
    for name, split in alone.assignment.items():
        assert cmu.assignment[name] == split, name
    assert sorted(splits.first_release_test(cmu)) == sorted(
        n for n, s in alone.assignment.items() if s == "test")
    assert sorted(splits.first_release_test(cmu)) == [
        "cmu/basketball/06_15", "cmu/climb/01_14", "cmu/dance/05_14", "cmu/jump/16_01_cmunames",
        "cmu/jump/16_02_cmunames", "cmu/punch/02_05[370:463]", "cmu/run/09_09",
        "cmu/swordplay/02_09", "cmu/walk/08_01", "cmu/walk/08_03"]  # fmt: skip


def test_added_clips_go_where_their_class_needs_frames():
    # class a: three fixed clips of 100 frames (train, validation, test), then added ones
    fixed = {"x/a/1", "x/a/2", "x/a/3"}
    clips = [toy(n, "a", "p", 100) for n in sorted(fixed)]
    clips += [toy("x/a/4", "a", "p", 300), toy("x/a/5", "a", "p", 100),
              toy("x/a/6", "a", "p", 100)]  # fmt: skip
    plan = splits.cmu_plan(clips, fixed=fixed)
    # 800 frames: 480 / 160 / 160 wanted; 4 -> train (380 short), then 5 and 6 -> train
    # (80 short vs 60 and 60), then validation (60 short vs test's 60: the tie to validation)
    assert [plan.assignment[f"x/a/{i}"] for i in range(1, 7)] == [
        "train", "validation", "test", "train", "train", "validation"]
    assert "added" in plan.rules["a"].rule
    # a class with no fixed clip is split by the first release's rule alone
    other = [toy(f"x/b/{i}", "b", "q", 50) for i in range(4)]
    plan = splits.cmu_plan(clips + other, fixed=fixed)
    assert [plan.assignment[f"x/b/{i}"] for i in range(4)] == [
        "train", "train", "validation", "test"]


def test_a_class_of_two_clips_says_its_validation_split_is_empty():
    clips = [toy("x/a/1", "a", "p"), toy("x/a/2", "a", "p"), *(toy(f"x/b/{i}", "b", "p")
                                                               for i in range(3))]  # fmt: skip
    plan = splits.cmu_plan(clips)
    assert [plan.assignment[n] for n in ("x/a/1", "x/a/2")] == ["train", "test"]
    assert plan.rules["a"].why.endswith("no validation clips")
    assert "no " not in plan.rules["b"].why
    use = splits.usage(plan, clips, "predictor")
    assert not use["a"]["kept"] and "no validation clips" in use["a"]["why"]


def test_pieces_cut_in_time_are_contiguous_and_do_not_overlap(cmu, cmu_clips):
    (punch,) = [c for c in cmu_clips if c.action == "punch"]
    cuts = cmu.cuts[punch.name]
    assert [s for s, _, _ in cuts] == list(splits.SPLIT_NAMES)
    bounds = [(a, b) for _, a, b in cuts]
    assert bounds[0][0] == 0 and bounds[-1][1] == punch.num_frames
    assert all(b0 == a1 for (_, b0), (a1, _) in zip(bounds, bounds[1:]))  # no gap, no overlap
    assert all(a < b for a, b in bounds)
    assert bounds == [(0, 278), (278, 370), (370, 463)]  # 60/20/20 %
    for split, a, b in cuts:
        (piece,) = [c for c in cmu.clips(cmu_clips, split) if c.action == "punch"]
        assert piece.name == f"{punch.name}[{a}:{b}]" and piece.meta["piece_of"] == punch.name
        assert piece.meta["frames"] == [a, b] and piece.subject == punch.subject
        np.testing.assert_array_equal(piece.pose, punch.pose[a:b])
        np.testing.assert_array_equal(piece.transl, punch.transl[a:b])


def test_keep_and_drop_follow_from_the_lengths(cmu, cmu_clips):
    pieces = cmu.pieces(cmu_clips)
    for name, exp in splits.EXPERIMENTS.items():
        use = splits.usage(cmu, cmu_clips, name)
        assert set(use) == set(cmu.rules)
        for action, u in use.items():
            long = {s: [c.num_frames for c in pieces if c.action == action
                        and cmu.assignment[c.name] == s and c.num_frames >= exp.frames]
                    for s in exp.splits}  # fmt: skip
            assert u["kept"] == all(long.values()), (name, action)
            assert u["clips"] == {s: len(v) for s, v in long.items()}
            assert u["windows"] == {s: sum(t - exp.frames + 1 for t in v) for s, v in long.items()}
            assert u["why"].startswith("kept" if u["kept"] else "dropped")
    # run's clips are 32-43 frames: too short for a 15 + 30 window and a 60-frame crop,
    # long enough for a 22-frame memory item and, per frame, for estimation
    kept = {n: {a for a, u in splits.usage(cmu, cmu_clips, n).items() if u["kept"]}
            for n in splits.EXPERIMENTS}  # fmt: skip
    everything = set(cmu.rules)
    assert kept["predictor"] == kept["actor"] == everything - {"run"}
    assert kept["memory_bank"] == kept["estimation"] == everything
    why = splits.usage(cmu, cmu_clips, "predictor")["run"]["why"]
    assert why == "dropped: its clips are 32–43 frames, a window needs 45"
    assert splits.EXPERIMENTS["memory_bank"].frames == splits.K * (splits.DELTA_T - 1) + 1 == 22
    assert splits.EXPERIMENTS["predictor"].frames == 45
    assert splits.EXPERIMENTS["memory_bank"].splits == ("train",)


def test_actor_at_its_longest_duration_drops_the_short_classes(cmu, cmu_clips):
    use = splits.usage(cmu, cmu_clips, "actor", frames=100)
    assert {a for a, u in use.items() if not u["kept"]} == {"punch", "run", "walk"}
    assert use["punch"]["why"] == "dropped: its test clips are 93 frames, a crop needs 100"
    dropped = splits.summary(cmu, cmu_clips, ["actor"])["experiments"]["actor"]["dropped_at"]
    assert set(dropped) == set(splits.ACTOR_DURATIONS) and set(dropped[40]) == {"run"}


def test_the_synthetic_clips_are_long_enough_for_every_experiment(syn, syn_clips):
    default = inspect.signature(synthetic.generate_clip).parameters["num_frames"].default
    assert default == synthetic.NUM_FRAMES == 120
    assert inspect.signature(synthetic.generate_dataset).parameters["num_frames"].default == 120
    longest = max(max(e.durations or (e.frames,)) for e in splits.EXPERIMENTS.values())
    assert synthetic.NUM_FRAMES >= longest == 100
    for name in splits.EXPERIMENTS:
        assert all(u["kept"] for u in splits.usage(syn, syn_clips, name).values())


@pytest.mark.parametrize("which", ["cmu", "syn"])
def test_describe_mentions_every_class_and_experiment(which, request):
    plan, clips = request.getfixturevalue(which), request.getfixturevalue(f"{which}_clips")
    text = splits.describe(plan, clips)
    info = splits.summary(plan, clips)
    json.dumps(info)  # plain dicts
    for name in splits.EXPERIMENTS:
        assert f"\n{name}: " in text
    if which == "cmu":
        for action in plan.rules:
            assert text.count(f"  {action} ") == 1 + len(splits.EXPERIMENTS), action
        assert "dropped: its clips are 32–43 frames, a window needs 45" in text
    else:  # identical classes share one row
        assert "all 2 classes" in text and set(info["classes"]) == {"walk", "wave"}


def test_split_by_makes_the_plans_datasets(cmu, cmu_clips):
    data = MotionDataset(cmu_clips)
    parts = {s: data.split_by(cmu, s) for s in splits.SPLIT_NAMES}
    assert sum(len(p) for p in parts.values()) == len(cmu_clips) + 2  # punch in three pieces
    for s, part in parts.items():
        assert part.actions == data.actions and part.num_classes == 8
        assert [c.name for c in part.clips] == [c.name for c in cmu.clips(cmu_clips, s)]
    assert "cmu/punch/02_05[370:463]" in [c.name for c in parts["test"].clips]
    assert len(data.split(["cmu09"])) == 5  # the subject split still works


def test_errors(cmu, cmu_clips):
    with pytest.raises(KeyError, match="not in the cmu plan"):
        cmu.clips([toy("other/x", "walk", "p")], "train")
    with pytest.raises(ValueError, match="split: expected one of"):
        cmu.clips(cmu_clips, "val")
    with pytest.raises(ValueError, match="experiment: expected one of"):
        splits.usage(cmu, cmu_clips, "ACTOR")
    with pytest.raises(ValueError, match="unique names"):
        splits.cmu_plan([toy("x", "a", "p"), toy("x", "a", "q")])
    with pytest.raises(KeyError, match="in no split"):
        splits.synthetic_plan([toy("x", "a", "S2")])
