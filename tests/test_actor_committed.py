"""ACTOR's committed results: current files are drawn from and nothing trains; a stale or
foreign one is recomputed; the samples model round-trips exactly."""

import jax
import numpy as np
import pytest
from flax import nnx

from actionkit import curves
from actionkit.actor import committed as A
from actionkit.actor import experiments as X
from actionkit.actor import model as M
from actionkit.figures import actor_figs
from actionkit.figures.registry import FigureContext
from actionkit.predict import tables


def _write(folder, dataset, fingerprint, stale=False):
    meta = {"classes": ["a", "b"], "fingerprint": fingerprint, "runs": []}
    if stale:
        meta["stale"] = {"why": "a test"}
    rec = {"table": X.SWEEP_TABLE, "method": "lp1_lv1", "dataset": dataset, "seed": 0,
           "metric": "accuracy", "horizon": 60, "dtw": False, "value": 0.9,
           "config_hash": "0123456789ab"}  # fmt: skip
    sweep, sources, curves_file = (folder / n for n in A.result_files(dataset))
    tables.write_results(sweep, [rec], meta)
    tables.write_results(sources, [{**rec, "table": X.SOURCES_TABLE, "method": "actor"}], meta)
    run = {"method": "lp1_lv1", "seed": 0, "steps": [500], "converged": True, "best_epoch": 2,
           "curves": {"step": [250.0, 500.0], "criterion": [2.0, 1.0]}}  # fmt: skip
    curves.write_curves(curves_file, [run], {"fingerprint": fingerprint},
                        {"step": "step", "criterion": "FID"})  # fmt: skip


def test_current_files_are_read_and_stale_or_foreign_ones_are_not(tmp_path):
    want = A.fingerprint("synthetic")
    _write(tmp_path, "synthetic", want)
    found = A.committed_results("synthetic", folder=tmp_path)
    assert found is not None and found["classes"] == ("a", "b")
    assert [r["method"] for r in found["sources"]] == ["actor"]
    np.testing.assert_array_equal(found["curves"][0]["curves"]["criterion"], [2.0, 1.0])
    _write(tmp_path, "synthetic", "0" * 16)
    assert A.committed_results("synthetic", folder=tmp_path) is None
    _write(tmp_path, "synthetic", want, stale=True)
    assert A.committed_results("synthetic", folder=tmp_path) is None
    _write(tmp_path, "synthetic", want)
    records = tables.load_results(tmp_path / A.result_files("synthetic")[0])[1]
    tables.write_results(tmp_path / A.result_files("synthetic")[0], records,
                         {"fingerprint": want, "classes": "ab"})  # fmt: skip
    assert A.committed_results("synthetic", folder=tmp_path) is None  # classes not a list
    (tmp_path / A.result_files("synthetic")[2]).write_text("{not json", encoding="utf-8")
    assert A.committed_results("synthetic", folder=tmp_path) is None


def test_the_figures_draw_current_files_without_training(tmp_path, monkeypatch):
    monkeypatch.setattr(A, "results_folder", lambda: tmp_path / "committed")
    (tmp_path / "committed").mkdir()
    _write(tmp_path / "committed", "cmu", A.fingerprint("cmu"))

    def no_training(*args, **kwargs):
        raise AssertionError("trained although the committed files are current")

    monkeypatch.setattr(X, "run_dataset", no_training)
    monkeypatch.setattr(actor_figs, "markdown", lambda out, dataset: f"# {dataset}\n")
    ctx = FigureContext(key=jax.random.key(0), seed=0, cache=object(), out_dir=tmp_path / "out")
    (tmp_path / "out").mkdir()
    out = actor_figs.dataset_results(ctx, "cmu")
    actor_figs._RESULTS.clear()
    assert out["classes"] == ("a", "b")
    for name in A.result_files("cmu"):  # copied beside the other figures' results
        assert (tmp_path / "out" / "results" / name).read_bytes() == (
            tmp_path / "committed" / name).read_bytes()
    assert (tmp_path / "out" / "actor_tables_cmu.md").read_text(encoding="utf-8") == "# cmu\n"


def test_the_samples_model_round_trips_and_a_foreign_one_is_refused(tmp_path):
    model = M.Actor(M.preset_config("tiny", 3, 20), rngs=nnx.Rngs(3))
    A.save_model(model, "synthetic", folder=tmp_path)
    back = A.committed_model("synthetic", folder=tmp_path)
    assert back is not None and back.config == model.config
    for a, b in zip(jax.tree.leaves(nnx.state(model)), jax.tree.leaves(nnx.state(back))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert A.committed_model("synthetic", preset="tiny", folder=tmp_path) is None  # other preset
    path = A.model_file("synthetic", tmp_path)
    path.write_bytes(path.read_bytes()[:100])  # truncated: recompute, no exception
    assert A.committed_model("synthetic", folder=tmp_path) is None


@pytest.mark.parametrize("edit", [
    {"train": [0.5]},  # one share for two actions
    {"generated": [[0.1, 1.5]]},  # a share above 1
    {"actions": "wave"},
    {"per_class": 0},
])  # fmt: skip
def test_malformed_side_shares_are_refused_by_key(edit):
    doc = {"actions": ["wave", "kick"], "train": [0.2, 0.3], "generated": [[0.1, 0.2]],
           "per_class": 10, **edit}  # fmt: skip
    with pytest.raises(ValueError, match=rf"here: {next(iter(edit))}"):
        A.check_sides(doc, "here")
