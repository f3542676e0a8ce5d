"""Learning curves as files: one JSON document per chapter and dataset, every run's curves
in it (``figures/results/{chapter}_curves_{dataset}.json``; the layout is documented in
``figures/results/README.md``).

A document is ``{"schema": SCHEMA, "meta": {...}, "fields": {name: meaning}, "runs": [run]}``
and a run is ``{"method": str, "seed": int, "steps": [int, ...], "converged": bool | null,
"best_epoch": int | null, "curves": {name: [number | null, ...]}}``: one point per epoch
(or evaluation), every curve of a run the same length, at most :data:`MOST_POINTS` (longer
runs are thinned to evenly spaced points, the last kept); ``null`` stands for NaN (not
measured at that point).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

SCHEMA = "actionkit-curves-v1"
MOST_POINTS = 200


def thinned(n: int, most: int = MOST_POINTS) -> np.ndarray:
    """Indices of at most ``most`` evenly spaced points of ``n``, the first and last kept."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, most)).astype(int))


def _number(x):
    x = float(x)
    return None if math.isnan(x) else x


def _check_run(run, where: str) -> dict:
    if not isinstance(run, Mapping):
        raise ValueError(f"{where}: expected a dict, got {type(run).__name__}")
    for key, kind in (("method", str), ("seed", int), ("curves", Mapping)):
        if not isinstance(run.get(key), kind) or isinstance(run.get(key), bool):
            raise ValueError(f"{where}: {key}: expected {kind.__name__}, got {run.get(key)!r}")
    lengths = {k: len(v) for k, v in run["curves"].items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"{where}: curves: expected curves of one length, got {lengths}")
    if any(n > MOST_POINTS for n in lengths.values()):
        raise ValueError(f"{where}: curves: expected at most {MOST_POINTS} points, got {lengths}")
    if run.get("converged") not in (True, False, None):
        raise ValueError(f"{where}: converged: expected true, false or null, "
                         f"got {run.get('converged')!r}")  # fmt: skip
    return dict(run)


def write_curves(path, runs: Iterable[Mapping], meta: Mapping, fields: Mapping) -> Path:
    """Write ``runs`` (each thinned to :data:`MOST_POINTS` and checked) atomically."""
    from ._io import write_json

    out = []
    for k, run in enumerate(runs):
        curves = {name: np.asarray(v, np.float64) for name, v in run["curves"].items()}
        lengths = {name: len(v) for name, v in curves.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"runs[{k}]: curves: expected curves of one length, got {lengths}")
        n = len(next(iter(curves.values()))) if curves else 0
        keep = thinned(n)
        run = {**run, "curves": {name: [_number(x) for x in v[keep]] for name, v in curves.items()}}
        out.append(_check_run(run, f"runs[{k}]"))
    unknown = {name for run in out for name in run["curves"]} - set(fields)
    if unknown:
        raise ValueError(f"fields: expected a meaning for every curve, missing {sorted(unknown)}")
    doc = {"schema": SCHEMA, "meta": dict(meta), "fields": dict(fields), "runs": out}
    return write_json(path, doc)


def _document_spec():
    """The layout of a curves file (:mod:`actionkit.schema`)."""
    from . import schema as S

    run = S.Obj({"method": S.Str(200), "seed": S.Int(0, 2**32 - 1),
                 "curves": S.Dict(S.List(S.Opt(S.Num()), max_len=MOST_POINTS), max_len=100)},
                optional={"steps": S.List(S.Int(0, 10**9), max_len=10_000),
                          "converged": S.Opt(S.Bool()),
                          "best_epoch": S.Opt(S.Int(0, 10**9))})  # fmt: skip
    return S.Obj({"schema": S.Str(choices=(SCHEMA,)), "meta": S.Dict(S.Json()),
                  "fields": S.Dict(S.Str(), max_len=100),
                  "runs": S.List(run, max_len=10_000)})  # fmt: skip


def load_curves(path) -> dict:
    """The document :func:`write_curves` wrote, checked; curves as float arrays (NaN for
    null). A ValueError names the file and what is wrong."""
    from ._io import read_json_document
    from .schema import check

    path = Path(path)
    doc = check(read_json_document(path, SCHEMA), _document_spec(), where=str(path))
    runs = []
    for k, run in enumerate(doc["runs"]):
        run = _check_run(run, f"{path}: runs[{k}]")
        run["curves"] = {name: np.array([np.nan if x is None else x for x in v], np.float64)
                         for name, v in run["curves"].items()}  # fmt: skip
        runs.append(run)
    return {**doc, "runs": runs}
