"""ACTOR's experiment plumbing: who a seed trains, the records it writes, the side probe."""

import numpy as np
import pytest
from scipy import stats

from actionkit.actor import body as B
from actionkit.actor import evaluate as E
from actionkit.actor import experiments as X
from actionkit.actor import probes
from actionkit.actor.rows import motion_rows
from actionkit.predict import tables

LEFT_ELBOW, RIGHT_ELBOW, LEFT_KNEE, RIGHT_KNEE = 18, 19, 4, 5


@pytest.fixture(scope="module")
def body():
    from actionkit.body.makehuman.build import load_body

    return B.motion_body(load_body(), num_vertices=32)


def test_a_seed_trains_the_grid_then_each_estimated_source_at_one_one():
    group = X.members()
    assert len(X.CELLS) == 9 and len(set(X.CELLS)) == 9
    assert group[:9] == tuple(("true", c) for c in X.CELLS)
    assert group[9:] == (("regressor", (1.0, 1.0)), ("refinement", (1.0, 1.0)))
    assert X.members(sources=False) == group[:9]
    assert [X.cell_name(c) for c in ((0.5, 2.0), (1.0, 1.0))] == ["lp0.5_lv2", "lp1_lv1"]
    assert X.source_name("true", True) == "real"
    assert X.source_name("regressor", False) == "actor*regressor"


def test_the_first_sweep_seeds_train_the_grid_the_others_one_one():
    cfg = X.ExperimentConfig(seeds=3, sweep_seeds=2)
    assert X.seed_members(cfg, 0) == X.seed_members(cfg, 1) == X.members()
    assert X.seed_members(cfg, 2) == (("true", (1.0, 1.0)), *X.members()[9:])
    assert X.seed_members(cfg, 2, sources=False) == (("true", (1.0, 1.0)),)
    assert X.seed_members(X.ExperimentConfig(seeds=3), 2) == X.members()  # None: all seeds
    for bad in (0, 4, 1.5, True):
        with pytest.raises(ValueError, match="sweep_seeds"):
            X.ExperimentConfig(seeds=3, sweep_seeds=bad)


def test_records_hold_the_mean_and_the_interval_over_repetitions():
    rng = np.random.default_rng(0)
    scores = [{m: float(v) for m, v in zip(E.SCORES, rng.random(len(E.SCORES)))}
              for _ in range(5)]  # fmt: skip
    recs = X._records(scores, table=X.SWEEP_TABLE, method="lp1_lv1", dataset="synthetic",
                      seed=2, config_hash="abc", lambda_p=1.0, lambda_v=1.0)  # fmt: skip
    assert [r["metric"] for r in recs] == list(E.SCORES)
    for r in recs:
        tables.check_record(r)
        v = np.array([s[r["metric"]] for s in scores])
        half = stats.t.ppf(0.975, 4) * v.std(ddof=1) / np.sqrt(5)
        assert r["value"] == pytest.approx(v.mean(), rel=1e-12)
        assert r["rep_ci95"] == pytest.approx(half, rel=1e-9)
        assert (r["seed"], r["horizon"], r["repetitions"]) == (2, X.EVAL_FRAMES, 5)
    one = X._records(scores[:1], table=X.SWEEP_TABLE, method="real", dataset="cmu", seed=0,
                     config_hash="abc")  # fmt: skip
    assert all(r["rep_ci95"] is None for r in one)  # no interval from one repetition


def test_experiment_config_rejects_bad_sizes():
    with pytest.raises(ValueError, match="per_class"):
        X.ExperimentConfig(per_class=1)
    with pytest.raises(ValueError, match="seeds"):
        X.ExperimentConfig(seeds=0)
    with pytest.raises(ValueError, match="model"):
        X.ExperimentConfig(model="huge")
    with pytest.raises(ValueError, match="preset"):
        X.preset("huge")


def _swing(joint: int, frames: int = 40, root_turn: float = 0.0) -> np.ndarray:
    """Rows of a body that bends one joint back and forth (and turns and walks, if asked)."""
    t = np.linspace(0.0, 2 * np.pi, frames)
    pose = np.zeros((frames, 72), np.float32)
    pose[:, 3 * joint] = 1.2 * np.sin(t)
    pose[:, 1] = root_turn * t  # the root's heading: the probe must ignore it
    transl = np.stack([0.5 * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    return motion_rows(pose, transl)


@pytest.mark.parametrize("root_turn", [0.0, 1.0])
def test_left_sided_sees_the_side_that_moves(body, root_turn):
    x = np.stack(
        [_swing(LEFT_ELBOW, root_turn=root_turn), _swing(RIGHT_ELBOW, root_turn=root_turn)]
    )
    np.testing.assert_array_equal(probes.left_sided(body, x, "wave"), [True, False])
    k = np.stack([_swing(LEFT_KNEE, root_turn=root_turn), _swing(RIGHT_KNEE, root_turn=root_turn)])
    np.testing.assert_array_equal(probes.left_sided(body, k, "kick"), [True, False])
    # the kick is read at the ankles: a waving arm says nothing about it
    np.testing.assert_array_equal(probes.left_sided(body, x, "kick").sum(), 0)


def test_left_sided_rejects_bad_shapes(body):
    with pytest.raises(ValueError, match=r"\[N, T, 25, 6\]"):
        probes.left_sided(body, np.zeros((2, 10, 24, 6)), "wave")
    with pytest.raises(ValueError, match=r"\[N, T, 25, 6\]"):
        X.joints_of(body, np.zeros((10, 25, 6)))


def test_dataset_steps_override_only_their_dataset():
    cfg = X.ExperimentConfig(dataset_steps=(("cmu", 750),))
    base = X.train_config(cfg, "synthetic")
    assert base == X.train_config(X.ExperimentConfig(), "synthetic")
    assert X.train_config(cfg, "cmu").steps == 750
    assert X.train_config(cfg, "cmu").learning_rate == base.learning_rate
    # another dataset's cached scores do not depend on the override; this one's do
    plain = X._score_settings(X.ExperimentConfig(), "synthetic")
    assert X._score_settings(cfg, "synthetic") == plain
    assert X._score_settings(cfg, "cmu") == {**plain, "steps": 750}
    with pytest.raises(ValueError, match="dataset_steps"):
        X.ExperimentConfig(dataset_steps=(("cmu", 0),))
    with pytest.raises(ValueError, match="dataset_steps"):
        X.ExperimentConfig(dataset_steps=("cmu",))
