"""The estimation stage's test numbers as ``figures/results/estimation_{dataset}.json``.

:func:`estimation_report` scores, on each dataset's test split (and on CMU also on the
first release's test clips, :func:`actionkit.motion.splits.first_release_test`, the
fixed set earlier numbers were measured on):

===========================  ==========================================================
``regressor_synthetic``      the first release's regressor, trained on the synthetic
                             training clips only (:func:`~.train.cached_regressor`)
``regressor_mixed``          the regressor trained on synthetic and CMU training clips
                             (:mod:`actionkit.estimate.mixed`)
``refinement``               the refinement of ``regressor_mixed``'s estimates
                             (:func:`actionkit.estimate.results.test_results`)
``mean_pose``                the mixed training clips' mean pose, every frame
===========================  ==========================================================

each as PA-MPJPE and MPJPE (mm, 14 LSP joints, frames with more than 6 visible; MPJPE
with the hips' midpoint moved onto the truth's, no other alignment), the mean over
every scored frame. The records follow ``figures/results/README.md``'s schema
(:func:`actionkit.predict.tables.write_results`): table ``"estimation"``, horizon 1
(the frame itself), no DTW, and the extra keys ``split`` (``"test"`` or
``"test_first_release"``), ``clips`` and ``frames``; ``meta`` holds each method's
PA-MPJPE per class.

The figures job writes them with the figure that draws them
(``actionkit figures --only estimate_regressors``; every trained model comes from the
result cache).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..paths import REPO_ROOT

RESULTS_DIR = REPO_ROOT / "figures" / "results"
TABLE = "estimation"
METHODS = ("regressor_synthetic", "regressor_mixed", "refinement", "mean_pose")
METRICS = ("pa_mpjpe", "mpjpe")


def _mean(errors) -> float:
    from ..metrics import mean_error

    return float(mean_error(np.asarray(errors, np.float64)))


def dataset_errors(dataset: str, *, cache=None, preset: str = "default",
                   progress: bool = False) -> dict:  # fmt: skip
    """Per-frame test errors of every method of :data:`METHODS` on ``dataset``.

    Returns ``clips`` (names), ``offsets`` ``[n + 1]``, ``actions`` (per clip) and
    ``errors`` ``{metric: {method: [F]}}`` (mm).
    """
    from ..body.makehuman.build import load_body
    from . import regressor, results, train

    tested = results.test_results(dataset, cache=cache, preset=preset, training="mixed",
                                  progress=progress)  # fmt: skip
    clips = {c.name: c for c in results.test_clips(dataset)}
    clips = [clips[n] for n in tested["clips"]]
    errors = {"pa_mpjpe": {}, "mpjpe": {}}
    for ours, theirs in (("regressor_mixed", "regressor"), ("refinement", "refinement"),
                         ("mean_pose", "mean_pose")):  # fmt: skip
        errors["pa_mpjpe"][ours] = tested["errors"][theirs]
        errors["mpjpe"][ours] = tested["mpjpe"][theirs]
    # the first release's regressor: its estimates of the test clips are those of the
    # regressor of every synthetic training subject (train.estimates(training="synthetic"))
    first = train.cached_regressor(f"pose_regressor_{preset}", train.TRAIN_SUBJECTS, preset,
                                   cache=cache, progress=progress)  # fmt: skip
    model = load_body()
    pa, root = [], []
    for clip in clips:
        est = regressor.estimate(first, clip)
        err, _, root_err = results.score(model, est.pose, est.betas, clip, with_mpjpe=True)
        pa.append(err)
        root.append(root_err)
    errors["pa_mpjpe"]["regressor_synthetic"] = np.concatenate(pa)
    errors["mpjpe"]["regressor_synthetic"] = np.concatenate(root)
    return {"clips": tested["clips"], "offsets": np.asarray(tested["offsets"]),
            "actions": [c.action for c in clips], "errors": errors}  # fmt: skip


def _frames(found: dict, names) -> np.ndarray:
    """``[F]`` bool: the frames of the clips ``names`` in ``found``'s per-frame arrays."""
    keep = np.zeros(int(found["offsets"][-1]), bool)
    names = set(names)
    for i, name in enumerate(found["clips"]):
        if name in names:
            keep[found["offsets"][i] : found["offsets"][i + 1]] = True
    return keep


def dataset_records(dataset: str, found: dict, *, preset: str = "default") -> tuple[list, dict]:
    """``(records, per_class)`` of :func:`dataset_errors`'s ``found``."""
    from ..memory import sources
    from ..motion import splits
    from ..predict import tables
    from . import mixed, regressor, results, train

    settings = {"preset": preset, "config": regressor.resolve_config(preset).to_json(),
                "mix": mixed.MIX.to_json(), "refine": dataclasses.asdict(results.DEFAULT_REFINE),
                "seed": train.REGRESSOR_SEED}  # fmt: skip
    digest = tables.config_hash(settings)
    chosen = {"test": found["clips"]}
    if dataset == "cmu":
        chosen["test_first_release"] = splits.first_release_test(sources.dataset_clips("cmu")[1])
    records = []
    for split, names in chosen.items():
        keep = _frames(found, names)
        for metric in METRICS:
            for method in METHODS:
                err = found["errors"][metric][method][keep]
                records.append({
                    "table": TABLE, "method": method, "dataset": dataset,
                    "seed": train.REGRESSOR_SEED, "metric": metric, "horizon": 1, "dtw": False,
                    "value": _mean(err), "config_hash": digest, "split": split,
                    "clips": len(set(names) & set(found["clips"])),
                    "frames": int(np.isfinite(err).sum()),
                })  # fmt: skip
    per_frame_action = np.repeat(found["actions"], np.diff(found["offsets"]))
    per_class = {m: {a: _mean(found["errors"]["pa_mpjpe"][m][per_frame_action == a])
                     for a in sorted(set(found["actions"]))} for m in METHODS}  # fmt: skip
    # NaN (a class without a scored frame) has no JSON: null, as a record's value
    per_class = {m: {a: (None if np.isnan(v) else v) for a, v in d.items()}
                 for m, d in per_class.items()}  # fmt: skip
    return records, per_class


def estimation_report(cache=None, preset: str = "default", *, folder=None,
                      datasets=("synthetic", "cmu"),
                      progress: bool = False) -> dict[str, Path]:  # fmt: skip
    """Compute and write ``estimation_{dataset}.json`` into ``folder`` (default
    ``figures/results``) for each of ``datasets``; returns ``{dataset: path}``."""
    from ..predict import tables
    from . import mixed

    folder = Path(folder) if folder is not None else RESULTS_DIR
    out = {}
    for dataset in datasets:
        found = dataset_errors(dataset, cache=cache, preset=preset, progress=progress)
        records, per_class = dataset_records(dataset, found, preset=preset)
        meta = {"dataset": dataset, "preset": preset, "mix": mixed.MIX.to_json(),
                "methods": dict(zip(METHODS, (
                    "regressor trained on synthetic training clips only (first release)",
                    "regressor trained on synthetic and CMU training clips",
                    "refinement of regressor_mixed's estimates",
                    "mean pose of the mixed training clips, every frame"))),
                "mpjpe": "mm, 14 LSP joints (visible ones), pelvis = hips' midpoint aligned",
                "pa_mpjpe_per_class": per_class,
                "produced_by": "actionkit.estimate.report.estimation_report"}  # fmt: skip
        out[dataset] = tables.write_results(folder / f"{TABLE}_{dataset}.json", records, meta)
    return out
