"""Fingerprints of the estimation and classifier results the figures draw, and the
numbers the estimation figures show.

The 2D-to-3D figures and the classifier figures need the chapter's trained estimators and
classifiers (a fresh clone would train them for ~15 minutes). Their numbers are committed
in ``figures/results/``: ``estimation_{dataset}.json`` and ``classifiers_cmu.json`` (the
reports' records) and ``estimate_shown.json`` (what ``estimate_bodies`` and
``estimate_joint_errors`` draw: one test clip's bodies at five frames, every LSP joint's
mean error), each with a fingerprint (:mod:`actionkit.fingerprint`) of the config, the
data and the code of the packages the numbers pass through. A checkout whose fingerprint
matches draws from them; any other, or ``--force``, recomputes and rewrites them.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

from .._io import array_from_json, array_to_json, write_json

# the packages the numbers pass through (the students' stubs compute nothing of them)
ESTIMATION_PACKAGES = ("actionkit.estimate", "actionkit.body", "actionkit.motion",
                       "actionkit.metrics", "actionkit.memory",
                       "actionkit.predict.tables")  # fmt: skip
# (of ACTOR, the evaluator and the data it reads: its training and tables do not count)
CLASSIFIER_PACKAGES = ("actionkit.predict", "actionkit.actor.evaluate", "actionkit.actor.data",
                       "actionkit.actor.rows", "actionkit.actor.body", "actionkit.actor.sources",
                       "actionkit.actor.runs", "actionkit.estimate", "actionkit.body",
                       "actionkit.motion", "actionkit.metrics", "actionkit.memory")  # fmt: skip
SHOWN_FILE = "estimate_shown.json"
SHOWN_FORMAT = "actionkit-estimate-shown-v1"


def results_folder() -> Path:
    from ..paths import REPO_ROOT

    return REPO_ROOT / "figures" / "results"


def copy_committed(folder, names, src=None) -> None:
    """The committed files ``names`` of ``src`` (default ``figures/results``) into
    ``folder`` (a figures run into another output folder keeps every number beside its
    PNGs), atomically; nothing to do when the two are one folder."""
    from .._io import atomic_open

    src, folder = Path(results_folder() if src is None else src), Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if folder.resolve() == src.resolve():
        return
    for name in names:
        with atomic_open(folder / name, "wb") as fh:
            fh.write((src / name).read_bytes())


def _fingerprint(config: dict, packages) -> str:
    from .. import fingerprint as FP
    from ..body.makehuman.build import BODY_FILE
    from ..motion.cmu import CLIPS_FILE

    modules = [m for m in FP.package_modules(*packages) if not m.endswith(".exercises")]
    return FP.fingerprint(config, modules, [BODY_FILE, CLIPS_FILE])


def estimation_fingerprint(preset: str = "default") -> str:
    """What the estimation results of ``preset`` were computed from: the regressors'
    preset, the refinement's settings, the clip the bodies figure shows, the body model,
    the CMU clips and the code of :data:`ESTIMATION_PACKAGES`."""
    from ..estimate import regressor, results
    from .estimate_figs import SHOWN_CLIP

    config = {"preset": preset, "regressor": dataclasses.asdict(regressor.PRESETS[preset]),
              "refine": dataclasses.asdict(results.DEFAULT_REFINE),
              "shown": SHOWN_CLIP}  # fmt: skip
    return _fingerprint(config, ESTIMATION_PACKAGES)


def classifiers_fingerprint(preset: str = "default") -> str:
    """What the classifier report of ``preset`` was computed from (its config, the data
    and the code of :data:`CLASSIFIER_PACKAGES`)."""
    from ..predict.classifier_runs import report_config

    return _fingerprint({"preset": preset, "report": report_config(preset).to_json()},
                        CLASSIFIER_PACKAGES)  # fmt: skip


# --- the classifier report -----------------------------------------------------------------


def committed_report(preset: str = "default", folder=None) -> dict | None:
    """The classifier report (:func:`actionkit.predict.recognition.classifier_report`'s
    dict) rebuilt from ``classifiers_cmu.json`` when its fingerprint is current, else
    ``None`` (missing, stale or unreadable: recompute)."""
    from ..predict import recognition as R
    from ..predict import tables

    folder = results_folder() if folder is None else Path(folder)
    path = folder / f"classifiers_{R.DATASET}.json"
    try:
        meta, records = tables.load_results(path)
        records = [R.check_record(r, f"{path}: records[{k}]") for k, r in enumerate(records)]
    except (OSError, ValueError):
        return None
    if meta.get("fingerprint") != classifiers_fingerprint(preset) or "stale" in meta:
        return None
    try:
        confusion = {k: np.asarray(v, np.int64) for k, v in meta["confusion"].items()}
        classes, baselines = dict(meta["classes"]), dict(meta["baselines"])
    except (KeyError, TypeError, ValueError, AttributeError):
        return None
    for name in R.CLASSIFIERS:
        c = classes.get(name)
        if not isinstance(c, list) or confusion.get(name, np.zeros(0)).shape != (len(c), len(c)):
            return None
    return {"records": [r for r in records if r["table"] != R.CURVE_TABLE],
            "curve": [r for r in records if r["table"] == R.CURVE_TABLE],
            "confusion": confusion, "classes": classes, "baselines": baselines,
            "meta": meta}  # fmt: skip


# --- the estimation report -------------------------------------------------------------------


def committed_estimation(preset: str = "default", folder=None) -> dict | None:
    """``{dataset: (records, per_class)}`` from ``estimation_{dataset}.json`` when both carry
    the current fingerprint, else ``None``."""
    from ..predict import tables

    folder = results_folder() if folder is None else Path(folder)
    want, out = estimation_fingerprint(preset), {}
    for dataset in ("synthetic", "cmu"):
        try:
            meta, records = tables.load_results(folder / f"estimation_{dataset}.json")
        except (OSError, ValueError):
            return None
        if meta.get("fingerprint") != want or not isinstance(meta.get("pa_mpjpe_per_class"), dict):
            return None
        out[dataset] = (records, meta["pa_mpjpe_per_class"])
    return out


# --- what the bodies and joint-error figures draw -------------------------------------------


def shown_from_results(results: dict, dataset: str, *, frames: int = 5) -> dict:
    """What the two figures draw of ``dataset``'s test results
    (:func:`actionkit.estimate.results.test_results`): the shown clip's name, its picked
    frames, each row's poses there and mean shape over the clip, its mean errors; and per
    estimator every LSP joint's mean error over the test split."""
    from ..estimate.results import test_clips
    from .estimate_figs import shown_clip

    i = shown_clip(results, dataset)
    name = results["clips"][i]
    clip = next(c for c in test_clips(dataset) if c.name == name)
    lo, hi = int(results["offsets"][i]), int(results["offsets"][i + 1])
    picks = np.linspace(0, hi - lo - 1, frames).round().astype(int)
    est, ref = results["estimate"], results["refined"]
    rows = {"regressor": (est["pose"][lo:hi], est["betas"][lo:hi]),
            "refinement": (ref["pose"][lo:hi], ref["betas"][lo:hi]),
            "truth": (clip.pose, np.tile(clip.betas, (hi - lo, 1)))}  # fmt: skip
    errors = results["errors"]
    return {
        "clip": name, "picks": picks.tolist(),
        "rows": {k: {"pose": np.asarray(p, np.float32)[picks],
                     "betas": np.asarray(b, np.float32).mean(0)} for k, (p, b) in rows.items()},
        "clip_error": {m: float(np.nanmean(errors[m][lo:hi])) for m in ("regressor", "refinement")},
        "joints": {m: np.nanmean(results["joint_errors"][m], axis=0).astype(np.float64)
                   for m in ("regressor", "refinement")},
        "mean_error": {m: float(np.nanmean(errors[m])) for m in ("regressor", "refinement",
                                                                 "mean_pose")},
        "clips": len(results["clips"]),
        "frames": int(np.isfinite(errors["regressor"]).sum()),
    }  # fmt: skip


def _floats(doc, where: str) -> np.ndarray:
    return array_from_json(doc, where, ("float32", "float64"))


def write_shown(path, shown: dict, fingerprint: str) -> Path:
    """``shown`` (``{dataset: shown_from_results(...)}``) as JSON, atomically; each float32
    as the double it exactly is."""
    out = {}
    for dataset, s in shown.items():
        rows = {k: {"pose": array_to_json(r["pose"]), "betas": array_to_json(r["betas"])}
                for k, r in s["rows"].items()}  # fmt: skip
        joints = {k: array_to_json(v) for k, v in s["joints"].items()}
        out[dataset] = {**s, "rows": rows, "joints": joints}
    return write_json(path, {"format": SHOWN_FORMAT, "fingerprint": fingerprint, "shown": out})


def read_shown(path) -> tuple[str, dict]:
    """``(fingerprint, shown)`` of a file :func:`write_shown` wrote; a ValueError names the
    file and the key."""
    from .._io import read_json_file

    path = Path(path)
    doc = read_json_file(path)  # a regular file of strict UTF-8 JSON, bounded
    if not isinstance(doc, dict) or doc.get("format") != SHOWN_FORMAT:
        raise ValueError(f"{path}: format: expected {SHOWN_FORMAT!r}")
    if not isinstance(doc.get("shown"), dict) or not isinstance(doc.get("fingerprint"), str):
        raise ValueError(f"{path}: expected a fingerprint string and a shown object")
    out = {}
    for dataset, s in doc["shown"].items():
        where = f"{path}: shown.{dataset}"
        try:
            out[dataset] = {
                "clip": str(s["clip"]), "picks": [int(p) for p in s["picks"]],
                "rows": {k: {"pose": _floats(r["pose"], f"{where}.rows.{k}.pose"),
                             "betas": _floats(r["betas"], f"{where}.rows.{k}.betas")}
                         for k, r in s["rows"].items()},
                "clip_error": {k: float(v) for k, v in s["clip_error"].items()},
                "joints": {k: _floats(v, f"{where}.joints.{k}")
                           for k, v in s["joints"].items()},
                "mean_error": {k: float(v) for k, v in s["mean_error"].items()},
                "clips": int(s["clips"]), "frames": int(s["frames"]),
            }  # fmt: skip
        except (KeyError, TypeError, AttributeError) as err:
            raise ValueError(f"{where}: malformed ({type(err).__name__}: {err})") from None
    return doc["fingerprint"], out


def committed_shown(preset: str = "default", folder=None) -> dict | None:
    """``estimate_shown.json``'s numbers when its fingerprint is current, else ``None``."""
    folder = results_folder() if folder is None else Path(folder)
    try:
        fingerprint, shown = read_shown(folder / SHOWN_FILE)
    except (OSError, ValueError):
        return None
    if fingerprint != estimation_fingerprint(preset) or set(shown) != {"synthetic", "cmu"}:
        return None
    return shown


# --- which figures draw from committed results (for the time-left estimate) ---------------


@functools.cache
def current(kind: str, dataset: str = "") -> bool:
    """Whether the committed results of ``kind`` (``"predictor"``, ``"predictor_shown"``,
    ``"actor"``, ``"actor_model"``, ``"actor_sides"``, ``"estimation"``,
    ``"estimate_shown"``, ``"classifiers"``; per ``dataset`` where they have one) are
    current, so their figures compute nothing. Memoised per process (a fingerprint hashes
    the packages' sources): the figures' time-left estimate asks, nothing that draws."""
    from ..actor import committed as A
    from . import predict_figs, predict_shown

    checks = {
        "predictor": lambda: predict_figs.committed_records(dataset),
        "predictor_shown": predict_shown.committed,
        "actor": lambda: A.committed_results(dataset),
        "actor_model": lambda: A.committed_model(dataset),
        "actor_sides": A.committed_sides,
        "estimation": committed_estimation,
        "estimate_shown": committed_shown,
        "classifiers": committed_report,
    }
    if kind not in checks:
        raise ValueError(f"kind: expected one of {sorted(checks)}, got {kind!r}")
    return checks[kind]() is not None
