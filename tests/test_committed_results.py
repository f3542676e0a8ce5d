"""The predictor's committed records agree with their learning curves: every learned run
the tables average has its steps, convergence and curves on file (records marked stale are
waiting to be recomputed and are skipped)."""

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
    if "stale" in meta:
        pytest.skip(f"{dataset}: records marked stale ({meta['stale'].get('why', '')[:60]}...)")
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
