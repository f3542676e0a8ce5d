"""The predictor's experiment plumbing and the exercises of notebooks 05 and 06."""

import numpy as np
import pytest

from actionkit.predict import exercises, experiments
from actionkit.predict import model as M


def test_degraded_labels_flip_the_least_confident_correct_windows():
    probs = np.array([
        [0.9, 0.1, 0.0],   # correct, confident
        [0.5, 0.4, 0.1],   # correct, least confident -> flipped to class 1
        [0.2, 0.7, 0.1],   # correct
        [0.1, 0.3, 0.6],   # wrong (true 1)
        [0.6, 0.3, 0.1],   # correct, second least confident: kept
    ])  # fmt: skip
    labels = np.array([0, 0, 1, 1, 0])
    assert np.mean(probs.argmax(-1) == labels) == 0.8
    out = experiments.degraded_labels(probs, labels, 0.6)
    np.testing.assert_array_equal(out, [0, 1, 1, 2, 0])  # one flip: 4 of 5 right -> 3
    assert np.mean(out == labels) == pytest.approx(0.6)
    assert experiments.degraded_labels(probs, labels, 0.8) is None  # its own accuracy
    assert experiments.degraded_labels(probs, labels, 0.9) is None  # above it


def test_every_variant_builds_and_tables_name_known_methods():
    for name, variant in experiments.VARIANTS.items():
        config = variant.config("tiny", 5)
        assert isinstance(config, M.PredictorConfig), name
        assert config.onehot == variant.onehot
        assert config.num_classes == (5 if variant.onehot else 0)
    known = set(experiments.VARIANTS) | set(experiments.BASELINES)
    for table, rows in experiments.TABLES.items():
        assert rows, table
        assert {source for _, source in rows} <= known, table
    assert experiments.VARIANTS["full"].k == 3 and experiments.VARIANTS["full"].action_loss
    assert not experiments.VARIANTS["bank_decode"].action_loss  # Tables 3-4: no action loss


def test_the_read_check_names_each_slip():
    assert exercises.check_read(exercises.kit_read).ok
    slips = {
        "padded items": lambda q, k, v, m: exercises._read(q, k, v, m, use_mask=False),
        "softmax": lambda q, k, v, m: exercises._read(q, k, v, m, softmax=False),
        "square root": lambda q, k, v, m: exercises._read(q, k, v, m, scale=True),
        "values": lambda q, k, v, m: exercises._read(q, k, v, m, out="keys"),
    }
    for phrase, fn in slips.items():
        verdict = exercises.check_read(fn)
        assert verdict.status == "wrong" and phrase in verdict.message, (phrase, verdict)
    assert exercises.check_read(lambda q, k, v, m: ...).status == "not done"


def test_the_interval_check_names_each_slip():
    assert exercises.check_interval(exercises.kit_interval).ok
    mean, half = exercises.kit_interval([1.0, 2.0, 3.0])
    assert mean == pytest.approx(2.0) and half == pytest.approx(4.302652729 / np.sqrt(3))
    for kwargs, phrase in ((dict(ddof=0), "n - 1"), (dict(z=True), "1.96"),
                           (dict(root=False), "square root")):  # fmt: skip
        verdict = exercises.check_interval(lambda x, kw=kwargs: exercises._interval(x, **kw))
        assert verdict.status == "wrong" and phrase in verdict.message, (kwargs, verdict)
    assert exercises.check_interval(lambda x: ...).status == "not done"


def test_table_runs_go_variant_by_variant_and_forget_compiles_only_between_variants(
    monkeypatch,
):
    # the seeds of a variant reuse its compiled steps, so nothing may clear them in between
    import jax

    from actionkit.metrics.errors import TABLE_FRAMES
    from actionkit.predict import results

    frames = max(TABLE_FRAMES)
    scores = {m: np.zeros((2, frames)) for m in ("pa_mpjpe", "pck", "pa_mpjpe_dtw", "pck_dtw")}
    events = []

    def fake_run(dataset, seed, name, preset, *, cache=None, progress=False):
        events.append(("run", name, seed))
        return {"scores": scores, "table6": {"true_labels": scores}}

    monkeypatch.setattr(results, "run", fake_run)
    monkeypatch.setattr(results, "baseline_scores",
                        lambda *a, **k: dict.fromkeys(experiments.BASELINES, scores))  # fmt: skip
    monkeypatch.setattr(jax, "clear_caches", lambda: events.append(("clear",)))
    records = results.table_records("synthetic", "default")
    assert records["table1"] and records["table6"]

    runs = [e for e in events if e[0] == "run"]
    expected = [("run", v, s) for v in results.runs_needed("synthetic")
                for s in experiments.seeds_of(v)]  # fmt: skip
    assert runs == expected
    for before, after in zip(events, events[1:]):
        if before[0] == after[0] == "run":
            assert before[1] == after[1], f"{before} -> {after} without clearing compiles"
        if after == ("clear",):
            assert before[0] == "run"
    clears = [i for i, e in enumerate(events) if e == ("clear",)]
    assert len(clears) == len(results.runs_needed("synthetic")) - 1
    for i in clears:
        assert events[i - 1][1] != events[i + 1][1]  # only where the variant changes
