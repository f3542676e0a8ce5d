"""The handful of predictions the predictor's picture figures draw, as one committed file.

``predictor_bodies`` (Sun et al.'s Figure 4: observed frames, then truth, the PHD-style
baseline and the full model) and ``predictor_attention`` (the full model's read weights
over one window) draw a few windows' poses, but computing them takes the full model and
the PHD-style baseline of seed 0 on both datasets and the windows they predict: minutes
of training on a fresh clone. :data:`FILE` in ``figures/results/`` holds exactly what the
two figures draw, with each dataset's fingerprint (:func:`actionkit.predict.experiments.
fingerprint`: the config, the data's sha256 and the code the predictor's numbers pass
through). A checkout whose fingerprints match draws from it and trains nothing; otherwise
(or under ``--force``) the figures compute it and write it afresh beside the PNGs.

The file is JSON: each float32 written as the double it exactly is, which reads back to
the same float32, so a figure drawn from the file is the figure drawn from the models.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._io import ARRAY_KEYS, array_from_json, array_to_json
from .registry import FigureContext

PRESET = "default"
SHOWN = {"synthetic": ("kick", "golf_swing"), "cmu": ("jump", "climb")}
ATTENTION_DATASET = "synthetic"  # the attention figure's window: its first shown class
FILE = "predictor_shown.json"
FORMAT = "actionkit-predictor-shown-v1"
_SHOWN: dict = {}


def shown_windows(windows, classes) -> list[int]:
    """The first test window of each class in ``classes`` that starts a clip's motion
    (the window with the most movement among the class's first clip's windows)."""
    out = []
    for cls in classes:
        idx = np.flatnonzero(windows.label == windows.classes.index(cls))
        motion = [np.abs(np.diff(windows.pose[i], axis=0)).sum() for i in idx]
        out.append(int(idx[int(np.argmax(motion))]))
    return out


def _trained(ctx, dataset: str, name: str, seed: int = 0):
    from ..predict import experiments as E
    from ..predict import train as T

    result = E.run(dataset, seed, name, PRESET, cache=ctx.cache, progress=True)
    return T.predictor_from_arrays(result["model"], where=f"run {dataset}/{name}")


def window_predictions(ctx, dataset: str, index: list[int]):
    """``(test windows, {"truth" | "PHD-style" | "ours": (pose [n, 30, 72], betas
    [n, 30, 10])}, read weights, recognised classes [n])`` of test windows ``index``."""
    from ..predict import experiments as E
    from ..predict import train as T

    c = E.context(dataset, 0, PRESET, cache=ctx.cache)
    test = c["windows"]["test"].subset(np.asarray(index))
    top = np.argmax(c["probs"]["test"][np.asarray(index)], -1).astype(np.int32)
    bank = T.bank_arrays(E.bank_for(dataset, cache=ctx.cache), c["classes"])
    full, read = T.predict(
        _trained(ctx, dataset, "full"), test, bank, memory=top, label=top, with_read=True
    )
    phd = T.predict(_trained(ctx, dataset, "phd"), test, None, label=top)
    return (
        test,
        {
            "truth": (test.pose[:, 15:], np.repeat(test.betas[:, None], 30, 1)),
            "PHD-style": phd[:2],
            "ours": full[:2],
        },
        read,
        top,
    )


def compute(ctx: FigureContext) -> dict:
    """What the two figures draw, from the models (trained where the cache lacks them):
    ``{dataset: {"classes", "windows": [...]}, "attention": {...}}`` of NumPy arrays."""
    from ..metrics.errors import TABLE_FRAMES
    from ..predict import experiments as E
    from ..predict import train as T
    from ..predict.data import cached_windows

    frames = np.asarray(TABLE_FRAMES) - 1
    out: dict = {}
    for dataset, classes in SHOWN.items():
        w = cached_windows(dataset, cache=ctx.cache)["test"]
        index = shown_windows(w, classes)
        test, rows, read, top = window_predictions(ctx, dataset, index)
        out[dataset] = {
            "classes": list(test.classes),
            "windows": [
                {
                    "label": int(test.label[i]),
                    "recognised": int(top[i]),
                    "obs_pose": np.asarray(test.obs_pose[i][[0, 7, 14]], np.float32),
                    "obs_betas": np.asarray(test.obs_betas[i][[0, 7, 14]], np.float32),
                    "rows": {name: {"pose": np.asarray(p[i][frames], np.float32),
                                    "betas": np.asarray(b[i][frames], np.float32)}
                             for name, (p, b) in rows.items()},  # fmt: skip
                }
                for i in range(len(index))
            ],
        }
        if dataset == ATTENTION_DATASET:
            bank = T.bank_arrays(E.bank_for(dataset, cache=ctx.cache), out[dataset]["classes"])
            n = int(bank.short_mask[top[0]].sum())
            weights = np.asarray(read["short"][0][:, :n], np.float32)  # [T-1, n]
            best = np.argsort(-weights.sum(0))[:3]
            out["attention"] = {
                "dataset": dataset,
                "label": int(test.label[0]),
                "recognised": int(top[0]),
                "weights": weights,
                "best": best.astype(np.int64),
                "items": np.asarray(bank.short[top[0]][best], np.float32),  # [3, Δt, 72]
            }
    return out


def _to_json(value):
    if isinstance(value, np.ndarray):
        return array_to_json(value)
    if isinstance(value, dict):
        return {k: _to_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_to_json(v) for v in value]
    return value


def _from_json(value, where: str):
    if isinstance(value, dict) and set(value) == ARRAY_KEYS:
        return array_from_json(value, where, ("float32", "int64"))
    if isinstance(value, dict):
        return {k: _from_json(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_from_json(v, f"{where}[{i}]") for i, v in enumerate(value)]
    return value


def write(path, shown: dict, fingerprints: dict) -> Path:
    """``shown`` (:func:`compute`) to ``path``, atomically, with its ``fingerprints``."""
    from .._io import atomic_open

    doc = {"format": FORMAT, "meta": {"preset": PRESET, "fingerprint": dict(fingerprints)},
           "shown": _to_json(shown)}  # fmt: skip
    path = Path(path)
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, separators=(",", ":"))
        fh.write("\n")
    return path


def read(path) -> tuple[dict, dict]:
    """``(meta, shown)`` from a file :func:`write` wrote; ``ValueError`` naming the file
    when it is not one."""
    from .._io import read_json_file

    doc = read_json_file(path)  # a regular file of strict UTF-8 JSON, bounded
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{path}: expected format {FORMAT!r}, got {got!r}")
    return doc["meta"], _from_json(doc["shown"], str(path))


def fingerprints() -> dict:
    from ..predict import experiments as E

    return {dataset: E.fingerprint(dataset, PRESET) for dataset in SHOWN}


def committed(folder=None) -> dict | None:
    """The committed shown data when every dataset's fingerprint is the checkout's; else
    ``None`` (missing, stale or unreadable: compute it)."""
    from ..paths import REPO_ROOT

    path = Path(folder if folder is not None else REPO_ROOT / "figures" / "results") / FILE
    try:
        meta, shown = read(path)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return shown if meta.get("fingerprint") == fingerprints() else None


def shown(ctx: FigureContext) -> dict:
    """What the figures draw: the committed file when current (not under ``--force``),
    else computed and written to ``ctx.out_dir / "results"`` (once per process)."""
    key = id(ctx.cache)
    if key in _SHOWN:
        return _SHOWN[key]
    found = None if ctx.force else committed()
    if found is not None:
        print("predictor: the committed predictor_shown.json matches this checkout's code, "
              "config and data (fingerprint); the bodies and the read attention are drawn "
              "from it, nothing trained (--force retrains)", flush=True)  # fmt: skip
    else:
        found = compute(ctx)
    if ctx.out_dir is not None:  # beside the PNGs, like every record (the same bytes)
        folder = ctx.out_dir / "results"
        folder.mkdir(parents=True, exist_ok=True)
        write(folder / FILE, found, fingerprints())
    _SHOWN[key] = found
    return found
