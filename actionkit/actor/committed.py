"""What the ACTOR chapter's committed results were computed from, and reading them back.

The figures command writes every number the chapter's figures show to ``figures/results/``:
the sweep and the sources (``actor_sweep_{dataset}.json``, ``actor_sources_{dataset}.json``),
the learning curves (``actor_curves_{dataset}.json``), the side probe
(``actor_sides_synthetic.json``) and the one model the samples figure draws from (the
``(1, 1)`` true-pose model of seed 0, ``actor_model_{dataset}.npz``, ~130 KB), each with the
:func:`fingerprint` of the code, config and data that produced it. A checkout whose
fingerprint matches draws the figures from these files and trains nothing; any other
fingerprint (or ``--force``) retrains.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

# the packages an ACTOR record's numbers pass through: the data and its estimates (the
# estimator's regressor also learns from CMU clips), the body, the model, its training and
# the evaluator; the records' schema and interval code. The students' stubs compute nothing.
FINGERPRINT_PACKAGES = ("actionkit.actor", "actionkit.estimate", "actionkit.body",
                        "actionkit.motion", "actionkit.memory", "actionkit.metrics",
                        "actionkit.predict.tables")  # fmt: skip
MODEL_FORMAT_INFO = "the (1, 1) true-pose model of seed 0"


def results_folder() -> Path:
    from ..paths import REPO_ROOT

    return REPO_ROOT / "figures" / "results"


def fingerprint(dataset: str, preset: str = "default") -> str:
    """What ``dataset``'s committed ACTOR results were computed from
    (:mod:`actionkit.fingerprint`): the experiment preset, the training and model presets
    it names, the sweep's cells, the body model and the CMU clips, and the code of
    :data:`FINGERPRINT_PACKAGES`."""
    from .. import fingerprint as FP
    from ..body.makehuman.build import BODY_FILE
    from ..motion.cmu import CLIPS_FILE
    from . import experiments as X
    from . import model as M

    cfg = X.preset(preset)
    config = {
        "dataset": dataset, "preset": preset, "experiment": dataclasses.asdict(cfg),
        "train": dataclasses.asdict(X.train_config(cfg, dataset)),
        "model": dict(M.PRESETS[cfg.model]),
        "cells": [list(c) for c in X.CELLS], "durations": list(X.DURATIONS),
    }  # fmt: skip
    modules = [m for m in FP.package_modules(*FINGERPRINT_PACKAGES)
               if not m.endswith(".exercises")]  # fmt: skip
    return FP.fingerprint(config, modules, [BODY_FILE, CLIPS_FILE])


def result_files(dataset: str) -> tuple[str, ...]:
    """The committed files of ``dataset``, in ``figures/results/``."""
    from . import experiments as X

    return (f"{X.SWEEP_TABLE}_{dataset}.json", f"{X.SOURCES_TABLE}_{dataset}.json",
            f"actor_curves_{dataset}.json")  # fmt: skip


def committed_results(dataset: str, preset: str = "default", folder=None) -> dict | None:
    """``{"classes", "sweep", "sources", "meta", "curves"}`` (what
    :func:`~actionkit.actor.experiments.run_dataset` returns) from the committed files of
    ``dataset`` when all of them carry the current :func:`fingerprint`; else ``None``
    (missing, stale or unreadable: recompute)."""
    from .. import curves
    from ..predict import tables

    folder = results_folder() if folder is None else Path(folder)
    want = fingerprint(dataset, preset)
    sweep_file, sources_file, curves_file = (folder / n for n in result_files(dataset))
    try:
        meta, sweep = tables.load_results(sweep_file)
        sources_meta, sources = tables.load_results(sources_file)
        doc = curves.load_curves(curves_file)
    except (OSError, ValueError):
        return None
    for m in (meta, sources_meta, doc.get("meta")):
        if not isinstance(m, dict) or m.get("fingerprint") != want or "stale" in m:
            return None
    classes = meta.get("classes")
    if not (isinstance(classes, list) and all(isinstance(c, str) for c in classes)):
        return None
    return {"classes": tuple(classes), "sweep": sweep, "sources": sources, "meta": meta,
            "curves": doc["runs"]}  # fmt: skip


def model_file(dataset: str, folder=None) -> Path:
    return (results_folder() if folder is None else Path(folder)) / f"actor_model_{dataset}.npz"


def save_model(model, dataset: str, preset: str = "default", folder=None) -> Path:
    """Write the model the samples figure draws (``model``) with its fingerprint."""
    from . import train as T

    info = {"dataset": dataset, "preset": preset, "what": MODEL_FORMAT_INFO,
            "fingerprint": fingerprint(dataset, preset)}  # fmt: skip
    path = model_file(dataset, folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    return T.save_actor(model, path, info=info)


def committed_model(dataset: str, preset: str = "default", folder=None):
    """The committed samples model of ``dataset`` when its fingerprint is current, else
    ``None`` (missing, stale or unreadable)."""
    from .files import load_actor_with_header

    path = model_file(dataset, folder)
    if not path.is_file():
        return None
    try:
        model, header = load_actor_with_header(path)
    except (OSError, ValueError):
        return None
    info = header.get("info") or {}
    if info.get("fingerprint") != fingerprint(dataset, preset) or info.get("preset") != preset:
        return None
    return model


def committed_sides(preset: str = "default", folder=None) -> dict | None:
    """The side probe's committed shares (``actor_sides_synthetic.json``) when current."""
    from .._io import read_json_document

    path = (results_folder() if folder is None else Path(folder)) / "actor_sides_synthetic.json"
    try:
        doc = read_json_document(path, SIDES_SCHEMA)
    except (OSError, ValueError):
        return None
    if doc.get("fingerprint") != fingerprint("synthetic", preset) or doc.get("preset") != preset:
        return None
    return check_sides(doc, str(path))


def check_sides(doc, where: str) -> dict:
    """The probe's shares from ``doc``, checked: ``actions`` names, a share in [0, 1] per
    action for the training crops and per seed and action for the samples; a ValueError
    names ``where`` and the key."""
    import math

    def shares(v, key):
        ok = isinstance(v, list) and len(v) == len(actions) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            and 0.0 <= x <= 1.0 for x in v)  # fmt: skip
        if not ok:
            raise ValueError(f"{where}: {key}: expected {len(actions)} shares in [0, 1], "
                             f"got {str(v)[:80]}")  # fmt: skip
        return [float(x) for x in v]

    actions = doc.get("actions")
    if not (isinstance(actions, list) and actions and all(isinstance(a, str) for a in actions)):
        raise ValueError(f"{where}: actions: expected a non-empty list of names, got {actions!r}")
    gen = doc.get("generated")
    if not isinstance(gen, list) or not gen:
        raise ValueError(f"{where}: generated: expected a list per seed, got {str(gen)[:80]}")
    per_class = doc.get("per_class")
    if not isinstance(per_class, int) or isinstance(per_class, bool) or per_class < 1:
        raise ValueError(f"{where}: per_class: expected a positive int, got {per_class!r}")
    return {"actions": actions, "train": shares(doc.get("train"), "train"),
            "generated": [shares(g, f"generated[{s}]") for s, g in enumerate(gen)],
            "per_class": per_class}  # fmt: skip


SIDES_SCHEMA = "actionkit-actor-sides-v1"
