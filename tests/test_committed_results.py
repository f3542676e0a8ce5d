"""The predictor's committed records agree with their learning curves: every learned run
the tables average has its steps, convergence and curves on file, and every committed
result is current: computed by main's code, config and data."""

import numpy as np
import pytest

from actionkit import curves
from actionkit.paths import REPO_ROOT
from actionkit.predict import experiments as E
from actionkit.predict import tables

RESULTS = REPO_ROOT / "figures" / "results"


@pytest.mark.parametrize("dataset", E.DATASETS)
def test_fresh_records_have_their_runs_curves(dataset):
    meta, _ = tables.load_results(RESULTS / f"table1_{dataset}.json")
    assert "stale" not in meta, f"table1_{dataset}.json is marked stale: recompute it"
    doc = curves.load_curves(RESULTS / f"predictor_curves_{dataset}.json")
    on_file = {(r["method"], r["seed"]): r for r in doc["runs"]}
    expected = {(name, seed) for name in E.VARIANTS for seed in E.seeds_of(name)}
    assert set(on_file) == expected
    assert set(meta["runs"]) == {f"{m}/seed{s}" for m, s in expected}
    for table in (*E.TABLES, "table6"):
        t_meta, records = tables.load_results(RESULTS / f"{table}_{dataset}.json")
        assert t_meta["runs"] == meta["runs"]
        for r in records:
            if r["method"] in E.VARIANTS:
                assert (r["method"], r["seed"]) in on_file, (table, r["method"], r["seed"])
    for (method, seed), run in on_file.items():
        summary = meta["runs"][f"{method}/seed{seed}"]
        assert summary["steps"] == run["steps"] and summary["converged"] == run["converged"]
        c = run["curves"]
        stage2 = c["stage"] == 2
        assert sum(run["steps"]) == int(c["step"][-1])
        val = c["validation_pa_mpjpe"][stage2]
        if run["best_epoch"] is not None:  # the kept epoch is the best one validated
            assert val[run["best_epoch"] - 1] == np.nanmin(val)


@pytest.mark.parametrize("dataset", E.DATASETS)
def test_fresh_records_match_the_code_that_computes_them(dataset):
    """A committed record is current: its fingerprint is main's (config, data, code)."""
    for table in (*E.TABLES, "table6"):
        meta, _ = tables.load_results(RESULTS / f"{table}_{dataset}.json")
        assert "stale" not in meta, f"{table}_{dataset}.json is marked stale: recompute it"
        assert meta.get("fingerprint") == E.fingerprint(dataset), (
            f"{table}_{dataset}.json was computed by other code, config or data than main's: "
            f"recompute it (python3 tasks.py figures --only predictor_table1_{dataset} ...)"
        )
        # the stopping rule it states is the config's, the cap included
        from actionkit.figures.predict_figs import PRESET, _stopping
        from actionkit.predict.train import TRAIN_PRESETS

        assert meta.get("stopping") == _stopping(TRAIN_PRESETS[PRESET]), table


@pytest.mark.parametrize("dataset", E.DATASETS)
def test_predictor_cap_is_at_least_three_times_every_stop(dataset):
    """Every committed predictor run stopped on its criterion, at most a third of the way to
    the stage-2 cap of the config its records were computed with (main's: the records'
    fingerprint is main's)."""
    from actionkit.predict.train import TRAIN_PRESETS

    cap = TRAIN_PRESETS["default"].max_epochs
    doc = curves.load_curves(RESULTS / f"predictor_curves_{dataset}.json")
    assert doc["meta"]["fingerprint"] == E.fingerprint(dataset)
    stops = {}
    for run in doc["runs"]:
        assert run["converged"], (run["method"], run["seed"])
        c = run["curves"]
        stops[(run["method"], run["seed"])] = float(np.max(c["epoch"][c["stage"] == 2]))
    latest = max(stops, key=stops.get)
    assert 3 * stops[latest] <= cap, (
        f"{dataset}: {latest} stopped after {stops[latest]:g} stage-2 epochs, the cap is {cap:g}")


def test_editing_a_loss_constant_makes_the_records_stale(tmp_path):
    """A copy of the package with one loss weight changed computes another fingerprint (its
    records would be stale); rewording a docstring does not."""
    import shutil
    import subprocess
    import sys

    import actionkit

    src = REPO_ROOT / "actionkit"

    def fingerprint_of(edit) -> str:
        root = tmp_path / f"copy{len(list(tmp_path.iterdir()))}"
        skip = shutil.ignore_patterns("__pycache__", "data")
        shutil.copytree(src, root / "actionkit", ignore=skip)
        (root / "actionkit" / "data").symlink_to(src / "data")  # 40 MB not copied
        for name, change in edit.items():
            module = root / "actionkit" / name
            text = module.read_text(encoding="utf-8")
            assert change(text) != text, name
            module.write_text(change(text), encoding="utf-8")
        code = ("from actionkit.predict import experiments as E; "
                "from actionkit.actor import committed as A; "
                "print(E.fingerprint('synthetic'), A.fingerprint('synthetic'))")  # fmt: skip
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**__import__("os").environ, "PYTHONPATH": str(root)},
                             check=True, cwd=root)  # fmt: skip
        return tuple(out.stdout.split())

    from actionkit.actor import committed as A

    main = (E.fingerprint("synthetic"), A.fingerprint("synthetic"))
    assert actionkit.__file__.startswith(str(src))
    weight = '"latent": 1.0'  # Eq. 8's weight in the predictor's train.WEIGHTS
    # one copy, one edit per chapter: neither chapter's fingerprint hashes the other's training
    changed = fingerprint_of({
        "predict/train.py": lambda t: t.replace(weight, '"latent": 2.0', 1),
        "actor/train.py": lambda t: t.replace("LAMBDA_KL = 1e-5", "LAMBDA_KL = 2e-5", 1),
    })  # fmt: skip
    assert changed[0] != main[0] and changed[1] != main[1]
    reworded = fingerprint_of({
        "predict/losses.py": lambda t: t.replace('"""The predictor', '"""The predictor,', 1),
        "actor/train.py": lambda t: t.replace("LAMBDA_KL = 1e-5", "LAMBDA_KL = 1e-5  # KL", 1),
    })  # fmt: skip
    assert reworded == main


def test_committed_shown_predictions_match_main():
    """The predictions the bodies and attention figures draw from are main's too."""
    from actionkit.figures import predict_shown as S

    path = RESULTS / S.FILE
    if not path.exists():
        pytest.skip(f"{S.FILE} not committed yet")
    meta, shown = S.read(path)
    assert meta["fingerprint"] == S.fingerprints(), (
        f"{S.FILE} was computed by other code, config or data than main's: recompute it "
        "(python3 tasks.py figures --only predictor_bodies predictor_attention)"
    )
    for dataset, classes in S.SHOWN.items():
        assert len(shown[dataset]["windows"]) == len(classes)
        names = shown[dataset]["classes"]
        assert [names[w["label"]] for w in shown[dataset]["windows"]] == list(classes)


def test_shown_predictions_round_trip_exactly(tmp_path):
    """Written and read back, every float32 is the same float32 (the figure drawn from the
    file is the one drawn from the models); a foreign file is refused by name."""
    from actionkit.figures import predict_shown as S

    rng = np.random.default_rng(0)
    shown = {"synthetic": {"classes": ["a", "b"], "windows": [
        {"label": 1, "obs_pose": rng.standard_normal((3, 72)).astype(np.float32),
         "rows": {"ours": {"pose": (1e-7 * rng.standard_normal((5, 72))).astype(np.float32)}}}]},
        "attention": {"best": np.array([3, 1, 2], np.int64),
                      "weights": rng.random((44, 7)).astype(np.float32)}}  # fmt: skip
    with np.printoptions(precision=3):  # another test's print options must not matter
        path = S.write(tmp_path / S.FILE, shown, {"synthetic": "0" * 16})
    meta, back = S.read(path)
    assert meta["fingerprint"] == {"synthetic": "0" * 16}
    w, v = shown["synthetic"]["windows"][0], back["synthetic"]["windows"][0]
    for a, b in ((w["obs_pose"], v["obs_pose"]),
                 (w["rows"]["ours"]["pose"], v["rows"]["ours"]["pose"]),
                 (shown["attention"]["weights"], back["attention"]["weights"]),
                 (shown["attention"]["best"], back["attention"]["best"])):  # fmt: skip
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    assert back["synthetic"]["classes"] == ["a", "b"] and v["label"] == 1
    (tmp_path / "other.json").write_text('{"format": "something-else"}')
    with pytest.raises(ValueError, match="other.json.*format"):
        S.read(tmp_path / "other.json")


@pytest.mark.parametrize("dataset", ("synthetic", "cmu"))
def test_committed_actor_results_match_main(dataset):
    """ACTOR's committed records, curves, samples model (and the side probe) are main's:
    a fresh clone draws the chapter's figures from them and trains nothing."""
    from actionkit.actor import committed as A

    meta, _ = tables.load_results(RESULTS / f"actor_sweep_{dataset}.json")
    assert "stale" not in meta, f"actor_sweep_{dataset}.json is marked stale"
    hint = f"recompute them (python3 tasks.py figures --only actor_sweep_{dataset} ...)"
    assert meta.get("fingerprint") == A.fingerprint(dataset), f"stale ACTOR records: {hint}"
    found = A.committed_results(dataset)
    assert found is not None, f"actor_sources/actor_curves of {dataset} are stale: {hint}"
    assert A.committed_model(dataset) is not None, f"actor_model_{dataset}.npz is stale: {hint}"
    on_file = {(r["method"], r["seed"]) for r in found["curves"]}
    ran = {(_curve_name(r), r["seed"]) for r in found["meta"]["runs"]}
    assert on_file == ran
    if dataset == "synthetic":
        assert A.committed_sides() is not None, "actor_sides_synthetic.json is stale"


@pytest.mark.parametrize("dataset", ("synthetic", "cmu"))
def test_actor_cap_is_at_least_three_times_every_stop(dataset):
    """Every committed ACTOR run stopped on its criterion, at most a third of the way to the
    cap its records name: a run near the cap could have been cut short by it."""
    meta, _ = tables.load_results(RESULTS / f"actor_sweep_{dataset}.json")
    cap, runs = meta["train"]["steps"], meta["runs"]
    assert runs and all(r["converged"] for r in runs)
    latest = max(r["steps"] for r in runs)
    assert 3 * latest <= cap, f"{dataset}: a run stopped at {latest} steps, the cap is {cap}"


def _curve_name(run: dict) -> str:
    from actionkit.actor import experiments as X

    lp, lv = run["cell"][2:].split("_lv")
    return X.curve_method(run["source"], (float(lp), float(lv)))


def test_committed_estimation_and_classifier_results_match_main():
    """The 2D-to-3D and classifier figures' committed numbers are main's: a fresh clone
    draws them without training a regressor, a refinement or a classifier."""
    from actionkit.figures import committed as C

    hint = "recompute them (python3 tasks.py figures --only {} --force)"
    assert C.committed_estimation() is not None, (
        "estimation_*.json are stale: " + hint.format("estimate_regressors"))
    assert C.committed_shown() is not None, (
        f"{C.SHOWN_FILE} is stale: " + hint.format("estimate_bodies estimate_joint_errors"))
    assert C.committed_report() is not None, (
        "classifiers_cmu.json is stale: " + hint.format("classifiers_confusion_cmu"))


def test_estimate_shown_round_trips_exactly_and_refuses_malformed_files(tmp_path):
    from actionkit.figures import committed as C

    rng = np.random.default_rng(1)
    one = {"clip": "s1/kick/0", "picks": [0, 5, 9],
           "rows": {k: {"pose": (1e-3 * rng.standard_normal((3, 72))).astype(np.float32),
                        "betas": rng.standard_normal(10).astype(np.float32)}
                    for k in ("regressor", "refinement", "truth")},
           "clip_error": {"regressor": 41.25, "refinement": 30.5},
           "joints": {"regressor": rng.random(14) * 90, "refinement": rng.random(14) * 60},
           "mean_error": {"regressor": 40.0, "refinement": 31.0, "mean_pose": 80.0},
           "clips": 7, "frames": 640}  # fmt: skip
    path = C.write_shown(tmp_path / C.SHOWN_FILE, {"synthetic": one, "cmu": one}, "f" * 16)
    fingerprint, back = C.read_shown(path)
    assert fingerprint == "f" * 16
    for dataset in ("synthetic", "cmu"):
        b = back[dataset]
        for k, r in one["rows"].items():
            assert b["rows"][k]["pose"].dtype == np.float32
            np.testing.assert_array_equal(b["rows"][k]["pose"], r["pose"])
            np.testing.assert_array_equal(b["rows"][k]["betas"], r["betas"])
        np.testing.assert_array_equal(b["joints"]["regressor"], one["joints"]["regressor"])
        assert b["clip"] == one["clip"] and b["picks"] == one["picks"] and b["frames"] == 640
    assert C.committed_shown(folder=tmp_path) is None  # a foreign fingerprint: recompute
    text = path.read_text(encoding="utf-8")
    shape = '"shape": [\n       3,\n       72'
    path.write_text(text.replace(shape, shape[:-1] + "1", 1), encoding="utf-8")
    with pytest.raises(ValueError, match=r"rows\.regressor\.pose: values"):
        C.read_shown(path)
    path.write_bytes(b"\xff\xfe not utf-8")
    with pytest.raises(ValueError, match="expected UTF-8 text, got byte 0xff at offset 0"):
        C.read_shown(path)
