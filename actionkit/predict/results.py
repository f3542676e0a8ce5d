"""Tables 1-6 as records (:mod:`actionkit.predict.tables`) from the runs of
:mod:`actionkit.predict.experiments`: one record per method, seed, metric, future frame
and DTW flag. Kept apart from the runs so that changing how records are assembled does not
invalidate the cached runs (a cache entry's key includes its module's source).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .experiments import (
    BASELINES,
    SEEDS,
    TABLES,
    VARIANTS,
    baseline_scores,
    context,
    run,
    seeds_of,
)


def _records(table, method, dataset, seed, scores, *, dtw_too: bool, config_hash: str):
    from ..metrics.errors import TABLE_FRAMES

    out = []
    for metric in ("pa_mpjpe", "pck"):
        for dtw in (False, True) if dtw_too else (False,):
            values = scores[f"{metric}_dtw" if dtw else metric]
            for h in TABLE_FRAMES:
                out.append(
                    {
                        "table": table,
                        "method": method,
                        "dataset": dataset,
                        "seed": seed,
                        "metric": metric,
                        "horizon": int(h),
                        "dtw": dtw,
                        "value": float(np.nanmean(values[:, h - 1])),
                        "config_hash": config_hash,
                    }
                )
    return out


def runs_needed(dataset: str) -> list[str]:
    return list(VARIANTS)


def table_records(
    dataset: str, preset: str = "default", seeds=SEEDS, *, cache=None, progress: bool = False
) -> dict[str, list[dict]]:
    """``{table: records}`` for Tables 1-6 and the decoding table on ``dataset``, training
    what the cache lacks."""
    from .tables import config_hash

    records = {t: [] for t in (*TABLES, "table6")}
    base = baseline_scores(dataset, preset, cache=cache, progress=progress)
    # variant by variant: the seeds of one variant share its compiled programs (a run's
    # compiles, ~1 min, are about half of a short run); each variant starts afresh, as
    # dozens of compiled steps (11 variants x shapes) exhaust the process's memory maps
    jobs = [(s, v) for v in runs_needed(dataset) for s in seeds if s in seeds_of(v, seeds)]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc=f"predictor tables {dataset}", unit="run")
    results = {}
    for i, (seed, name) in enumerate(jobs):
        if i and jobs[i - 1][1] != name:
            import jax

            jax.clear_caches()
        results[(seed, name)] = run(dataset, seed, name, preset, cache=cache, progress=progress)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    for table, rows in TABLES.items():
        for method, source in rows:
            if source in BASELINES:
                h = config_hash({"baseline": source, "dataset": dataset})
                records[table] += _records(
                    table,
                    method,
                    dataset,
                    0,
                    base[source],
                    dtw_too=table == "table1",
                    config_hash=h,
                )
                continue
            for seed in seeds_of(source, seeds):
                r = results[(seed, source)]
                h = config_hash({"variant": dataclasses.asdict(VARIANTS[source]), "preset": preset})
                records[table] += _records(
                    table,
                    method,
                    dataset,
                    seed,
                    r["scores"],
                    dtw_too=table == "table1",
                    config_hash=h,
                )
    for seed in seeds:
        t6 = results[(seed, "full")]["table6"]
        h = config_hash({"variant": "full", "preset": preset, "table": 6})
        for mode, scores in t6.items():
            records["table6"] += _records(
                "table6", mode, dataset, seed, scores, dtw_too=False, config_hash=h
            )
    return records


def recogniser_accuracy(dataset: str, seed: int, preset: str = "default", *, cache=None) -> float:
    from .classifiers import accuracy

    ctx = context(dataset, seed, preset, cache=cache)
    return float(accuracy(ctx["probs"]["test"], ctx["windows"]["test"].label))


def run_summaries(
    dataset: str, preset: str = "default", seeds=SEEDS, *, cache=None, progress: bool = False
) -> list[dict]:
    """Every run's steps, convergence and curves (:mod:`actionkit.curves`' run layout),
    training what the cache lacks."""
    out = []
    for name in runs_needed(dataset):
        for seed in seeds_of(name, seeds):
            r = run(dataset, seed, name, preset, cache=cache, progress=progress)
            converged, best = int(r["converged"]), int(r["best_epoch"])
            out.append({
                "method": name,
                "seed": int(seed),
                "steps": [int(s) for s in np.asarray(r["steps"]).reshape(-1)],
                "converged": None if converged < 0 else bool(converged),
                "best_epoch": None if best < 0 else best,
                "curves": {k: np.asarray(v, np.float64) for k, v in r["curves"].items()},
            })  # fmt: skip
    return out
