"""ACTOR's learning curves: the runs' layout, the curves file and the figure."""

from __future__ import annotations

import jax
import numpy as np

from actionkit import cache as cache_module
from actionkit import curves
from actionkit.actor import experiments as X
from actionkit.actor.fit import CURVES
from actionkit.figures import actor_figs, actor_tables
from actionkit.figures.registry import FigureContext


def _fit(k: int, n: int, rng) -> dict:
    crit = [np.abs(rng.standard_normal(n)) + 1 for _ in range(k)]
    best = [int(np.argmin(c)) for c in crit]
    steps = 250 * (np.arange(n) + 1)
    one = lambda c: {"step": steps, **{name: np.abs(rng.standard_normal(n))  # noqa: E731
                                       for name in (*CURVES, *X.VALIDATION_CURVES)
                                       if name != "step"}, "criterion": c}  # fmt: skip
    return {"curves": [one(c) for c in crit], "steps": np.full(k, steps[-1]),
            "best_step": np.array([steps[b] for b in best]),
            "converged": np.ones(k, np.int64), "history": {}}  # fmt: skip


def test_a_models_curves_run_marks_its_kept_validation(tmp_path):
    rng = np.random.default_rng(0)
    group = [("true", (1.0, 1.0)), ("regressor", (1.0, 1.0))]
    fit = _fit(2, 7, rng)
    runs = [X._curves_run(m, 0, fit, j) for j, m in enumerate(group)]
    assert [r["method"] for r in runs] == ["lp1_lv1", "actor*regressor"]
    for r, c in zip(runs, fit["curves"]):
        assert r["curves"]["criterion"][r["best_epoch"] - 1] == np.min(c["criterion"])
        assert r["converged"] is True and r["steps"] == [1750]
    path = curves.write_curves(tmp_path / "actor_curves_synthetic.json", runs, {"dataset": "x"},
                               {**CURVES, **X.VALIDATION_CURVES})  # fmt: skip
    back = curves.load_curves(path)["runs"]
    np.testing.assert_allclose(back[1]["curves"]["criterion"], fit["curves"][1]["criterion"])
    assert X._run_meta(group[1], 0, fit, 1)["best_step"] == int(fit["best_step"][1])


def test_the_curves_figure_draws_every_model_of_every_seed(tmp_path):
    rng = np.random.default_rng(1)
    group = [("true", (1.0, 1.0)), ("true", (0.5, 2.0)), ("refinement", (1.0, 1.0))]
    runs = [X._curves_run(m, s, _fit(3, 5, rng), j) for s in (0, 1)
            for j, m in enumerate(group)]  # fmt: skip
    ctx = FigureContext(key=jax.random.key(0), seed=0, cache=cache_module.Cache(tmp_path))
    actor_figs._RESULTS[(id(ctx.cache), "synthetic")] = {"curves": runs}
    try:
        fig = actor_figs.curves_figure(ctx, "synthetic")
    finally:
        actor_figs._RESULTS.pop((id(ctx.cache), "synthetic"))
    axes = fig.axes
    assert len(axes) == 4
    # a line and a kept-step marker per model and panel
    assert all(len(ax.get_lines()) == 2 * len(runs) for ax in axes)
    labels = axes[0].get_legend_handles_labels()[1]
    assert labels == ["lp1_lv1", "lp0.5_lv2", "actor*refinement"]


def test_the_latent_table_reads_each_seeds_kept_validation():
    rng = np.random.default_rng(2)
    group = [("true", (1.0, 1.0)), ("regressor", (1.0, 1.0))]
    fits = [_fit(2, 6, rng) for _ in (0, 1)]
    runs = [X._curves_run(m, s, fits[s], j) for s in (0, 1) for j, m in enumerate(group)]
    kept = actor_tables.kept_values(runs)
    want = [fits[s]["curves"][0]["accuracy_mu"][runs[2 * s]["best_epoch"] - 1] for s in (0, 1)]
    np.testing.assert_allclose(kept["lp1_lv1"]["accuracy_mu"], want)
    lines = actor_tables._latent_lines(runs)
    row = next(line for line in lines if line.startswith("| (1, 1) |"))
    assert f"| {100 * np.mean(want):.1f} |" in row and row.startswith("| (1, 1) | 2 |")
    assert any(line.startswith("| ACTOR* (regressor) | 2 |") for line in lines)


def test_the_seeds_claims_are_judged_on_the_winners_and_their_intervals():
    win = {m: {"best": "lp1_lv1", "separated": False} for m in
           ("accuracy", "diversity", "multimodality", "fid_train", "fid_test")}  # fmt: skip
    win["accuracy"] = {"best": "lp2_lv2", "separated": True}
    win["multimodality"] = {"best": "lp2_lv0.5", "separated": False}
    got = {c: (ok, sep) for c, ok, sep in actor_figs.claims(win)}
    assert got == {"(2, 2) best on accuracy": (True, True),
                   "(2, 2) best on diversity": (False, False),
                   "λ_P > λ_V best on multimodality": (True, False),
                   "(1, 1) best on FID (train)": (True, False),
                   "(1, 1) best on FID (test)": (True, False)}  # fmt: skip
