"""The predictor's results: records on disk, their mean and confidence interval over
seeds, and the tables and figures made from them (``figures/results/README.md``).

A **record** is one number: a method's score on one dataset, one seed, one metric, one
future frame, with or without DTW::

    {"table": "table1", "method": "constant", "dataset": "synthetic", "seed": 0,
     "metric": "pa_mpjpe", "horizon": 30, "dtw": False, "value": 102.8,
     "config_hash": "3f2a9c0b1d4e"}

(extra keys, e.g. ``"note"``, are kept). Units: PA-MPJPE in mm, PCK a fraction in
[0, 1] (tables and figures show it as a percent). ``horizon`` is the 1-based future
frame. A NaN value is written as JSON ``null`` and read back as NaN.

- :func:`write_results` / :func:`load_results`: one JSON file per table and dataset,
  ``{"schema": SCHEMA, "meta": {...}, "records": [...]}``, written atomically, every
  record checked on the way in;
- :func:`aggregate`: per (table, dataset, method, metric, dtw, horizon), the mean over
  seeds and the 95 % confidence half-width by Student's t,
  ``t_{0.975, n-1} * sd / sqrt(n)`` (sd with ``ddof=1``; NaN when n < 2). Sun et al.
  report single numbers; the kit reports an interval so a reader can see which
  differences a second seed would keep;
- :func:`markdown_table` and :func:`table_figure`: methods by future frames.

Taught in the predictor chapter's notebook (coming).
"""

from __future__ import annotations

import hashlib
import json
import math
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..metrics import TABLE_FRAMES

SCHEMA = "actionkit-predictor-results-v1"
# readers and writers of this module's files: out of every fingerprint (actionkit.cache)
FILE_IO = ("_is_int", "_is_value", "check_record", "_check_ranges", "_json_value",
           "write_results", "load_results")
DATASETS = ("synthetic", "cmu")
PREDICTOR_METRICS = ("pa_mpjpe", "pck")
# ACTOR's chapter writes its records in the same schema (its horizon: the frames scored)
ACTOR_METRICS = ("fid_train", "fid_test", "accuracy", "diversity", "multimodality")
# the estimation and classifier reports share the schema too: per-frame errors of
# the 2D-to-3D stage (horizon 1: the frame itself) and classifiers' test accuracies
REPORT_METRICS = ("mpjpe", "balanced_accuracy")
METRICS = PREDICTOR_METRICS + ACTOR_METRICS + REPORT_METRICS
GROUP = ("table", "dataset", "method", "metric", "dtw", "horizon")
METRIC_LABELS = {"pa_mpjpe": "PA-MPJPE", "pck": "PCK", "fid_train": "FID (train)",
                 "fid_test": "FID (test)", "accuracy": "Accuracy", "diversity": "Diversity",
                 "multimodality": "Multimodality", "mpjpe": "MPJPE",
                 "balanced_accuracy": "Balanced accuracy"}  # fmt: skip
UNITS = {"pa_mpjpe": "mm", "pck": "%", "fid_train": "", "fid_test": "", "accuracy": "%",
         "diversity": "", "multimodality": "", "mpjpe": "mm", "balanced_accuracy": "%"}  # fmt: skip
SCALE = {"pa_mpjpe": 1.0, "pck": 100.0, "fid_train": 1.0, "fid_test": 1.0, "accuracy": 100.0,
         "diversity": 1.0, "multimodality": 1.0, "mpjpe": 1.0,
         "balanced_accuracy": 100.0}  # record units -> table units  # fmt: skip
# None: a "→" metric, closer to the real data's value is better
LOWER_IS_BETTER = {"pa_mpjpe": True, "pck": False, "fid_train": True, "fid_test": True,
                   "accuracy": False, "diversity": None, "multimodality": None,
                   "mpjpe": True, "balanced_accuracy": False}  # fmt: skip
DASH = "–"


def config_hash(config: Mapping) -> str:
    """The first 12 hex digits of the SHA-256 of ``config`` as canonical JSON (sorted keys,
    no spaces): the same settings give the same hash on any machine."""
    try:
        text = json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as err:
        raise ValueError(f"config: expected a JSON-serialisable dict, got {err}") from None
    return hashlib.sha256(text.encode()).hexdigest()[:12]


# --- records -----------------------------------------------------------------------------


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def _is_value(x) -> bool:
    """None (NaN on disk), or a finite number or NaN (infinities have no JSON)."""
    if x is None or _is_int(x):
        return True
    return isinstance(x, (float, np.floating)) and not math.isinf(x)


_FIELDS = {  # key: (check, what it must be)
    "table": (lambda x: isinstance(x, str) and x != "", "a non-empty string, e.g. 'table1'"),
    "method": (lambda x: isinstance(x, str) and x != "", "a non-empty string"),
    "dataset": (lambda x: x in DATASETS, f"one of {DATASETS}"),
    "seed": (_is_int, "an int"),
    "metric": (lambda x: x in METRICS, f"one of {METRICS}"),
    "horizon": (lambda x: _is_int(x) and x >= 1, "an int >= 1 (a 1-based future frame)"),
    "dtw": (lambda x: isinstance(x, (bool, np.bool_)), "a bool"),
    "value": (_is_value, "a finite number, NaN or null (NaN on disk)"),
    "config_hash": (lambda x: isinstance(x, str) and x != "", "a non-empty string"),
}
RECORD_KEYS = tuple(_FIELDS)


def check_record(record, where: str = "record") -> dict:
    """``record`` as a plain dict of Python values (NaN for a null value), or a ValueError
    naming the key, what it must be and what it was."""
    if not isinstance(record, Mapping):
        raise ValueError(f"{where}: expected a dict, got {type(record).__name__}")
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise ValueError(
            f"{where}: missing the keys {missing} (a record needs {list(RECORD_KEYS)})"
        )
    for key, (ok, what) in _FIELDS.items():
        if not ok(record[key]):
            raise ValueError(f"{where}: {key}: expected {what}, got {str(record[key])[:80]!r}")
    _check_ranges(record, where)
    out = dict(record)
    out["seed"], out["horizon"] = int(out["seed"]), int(out["horizon"])
    out["dtw"] = bool(out["dtw"])
    out["value"] = math.nan if out["value"] is None else float(out["value"])
    return out


def _check_ranges(record: Mapping, where: str) -> None:
    """Each field within what its metric can take: a PCK or an accuracy in [0, 1], an error,
    FID, diversity or multimodality >= 0; a horizon within what its table scores (the
    predictor's 1-30 future frames, ACTOR's and the classifiers' sequence lengths); a
    seed in [0, 2**32); names of at most 200 characters."""
    metric, value, horizon = record["metric"], record["value"], record["horizon"]
    fraction = metric in ("pck", "accuracy", "balanced_accuracy")
    lo, hi = (0.0, 1.0) if fraction else (0.0, 1e9)
    if value is not None and not math.isnan(value) and not lo <= value <= hi:
        raise ValueError(f"{where}: value: expected a {metric} in [{lo:g}, {hi:g}], got {value!r}")
    longest = 30 if metric in PREDICTOR_METRICS + ("mpjpe",) else 10_000
    if not horizon <= longest:
        raise ValueError(f"{where}: horizon: expected an int in [1, {longest}] for {metric}, "
                         f"got {str(horizon)[:40]}")  # fmt: skip
    if not 0 <= record["seed"] < 2**32:
        raise ValueError(f"{where}: seed: expected an int in [0, 2**32), "
                         f"got {str(record['seed'])[:40]}")  # fmt: skip
    for key in ("table", "method", "config_hash"):
        if len(record[key]) > 200:
            raise ValueError(f"{where}: {key}: expected at most 200 characters, "
                             f"got {len(record[key])}")  # fmt: skip


def make_records(values: Mapping[int, float], *, table: str, method: str, dataset: str,
                 seed: int, metric: str, dtw: bool, config_hash: str,
                 **extra) -> list[dict]:  # fmt: skip
    """One record per horizon of ``values`` ``{horizon: value}`` (e.g.
    :func:`actionkit.predict.evaluate.at_horizons`'s output), the rest shared."""
    common = dict(table=table, method=method, dataset=dataset, seed=seed, metric=metric,
                  dtw=dtw, config_hash=config_hash, **extra)  # fmt: skip
    return [check_record({**common, "horizon": h, "value": float(v)}, f"values[{h}]")
            for h, v in values.items()]  # fmt: skip


def _json_value(x):
    if isinstance(x, (float, np.floating)):
        return None if math.isnan(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_results(path, records: Iterable[Mapping], meta: Mapping) -> Path:
    """Write ``records`` (each checked, :func:`check_record`) and ``meta`` to ``path`` as
    ``{"schema": SCHEMA, "meta": meta, "records": [...]}``, atomically; returns the path."""
    from .._io import write_json

    records = [check_record(r, f"records[{k}]") for k, r in enumerate(records)]
    if not isinstance(meta, Mapping):
        raise ValueError(f"meta: expected a dict, got {type(meta).__name__}")
    doc = {"schema": SCHEMA, "meta": {k: _json_value(v) for k, v in meta.items()},
           "records": [{k: _json_value(v) for k, v in r.items()} for r in records]}  # fmt: skip
    return write_json(path, doc)


def load_results(path) -> tuple[dict, list[dict]]:
    """``(meta, records)`` from a file :func:`write_results` wrote; a ValueError names the
    file and what is wrong with it (schema, a record's key or type)."""
    from .._io import read_json_document

    path = Path(path)
    doc = read_json_document(path, SCHEMA)
    if set(doc) != {"schema", "meta", "records"}:
        raise ValueError(f"{path}: expected the keys meta, records, schema, got {sorted(doc)}")
    for key, kind in (("meta", dict), ("records", list)):
        if not isinstance(doc.get(key), kind):
            raise ValueError(f"{path}: {key}: expected a JSON {kind.__name__}, "
                             f"got {type(doc.get(key)).__name__}")  # fmt: skip
    records, seen = [], {}
    for k, r in enumerate(doc["records"]):
        record = check_record(r, f"{path}: records[{k}]")
        # the same record twice: every key but the value equal (extra keys such as the
        # split tell records of one group and seed apart)
        group = json.dumps({k: v for k, v in record.items() if k != "value"}, sort_keys=True)
        if group in seen:
            raise ValueError(f"{path}: records[{k}]: the same keys as records[{seen[group]}] "
                             f"(table, dataset, method, metric, dtw, horizon, seed, and "
                             f"any others); expected one record of each")  # fmt: skip
        seen[group] = k
        records.append(record)
    return doc["meta"], records


# --- aggregation ----------------------------------------------------------------------------


def t_interval(values: Sequence[float]) -> tuple[float, float, float, int]:
    """``(mean, half-width of the 95 % CI, sd, n)`` of ``values`` (Student's t, ``ddof=1``);
    the half-width and sd are NaN when ``n < 2``."""
    from scipy import stats

    x = np.asarray(values, np.float64)
    n = len(x)
    mean = float(np.mean(x)) if n else math.nan
    if n < 2:
        return mean, math.nan, math.nan, n
    sd = float(np.std(x, ddof=1))
    return mean, float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)), sd, n


def aggregate(records: Iterable[Mapping]) -> list[dict]:
    """Rows: one per (table, dataset, method, metric, dtw, horizon), sorted, each with
    those keys and ``mean``, ``ci95`` (half-width), ``sd``, ``n`` (seeds), ``seeds`` and
    ``config_hashes`` (sorted). A NaN value makes its row's mean NaN (a seed that failed
    to score is not silently dropped). Two records of one group and seed are an error."""
    groups: dict[tuple, dict[int, Mapping]] = {}
    hashes: dict[tuple, set] = {}
    for k, r in enumerate(records):
        r = check_record(r, f"records[{k}]")
        key = tuple(r[g] for g in GROUP)
        seen = groups.setdefault(key, {})
        if r["seed"] in seen:
            raise ValueError(f"records[{k}]: a second record of {dict(zip(GROUP, key))} "
                             f"for seed {r['seed']}")  # fmt: skip
        seen[r["seed"]] = r
        hashes.setdefault(key, set()).add(r["config_hash"])
    rows = []
    for key in sorted(groups):  # str, str, str, str, bool, int: each position one type
        by_seed = groups[key]
        seeds = sorted(by_seed)
        mean, ci, sd, n = t_interval([by_seed[s]["value"] for s in seeds])
        rows.append({**dict(zip(GROUP, key)), "mean": mean, "ci95": ci, "sd": sd, "n": n,
                     "seeds": seeds, "config_hashes": sorted(hashes[key])})  # fmt: skip
    return rows


def _select(rows, metric: str, dtw: bool, table, dataset) -> dict[tuple[str, int], dict]:
    """``{(method, horizon): row}`` of the rows of one metric and DTW setting."""
    if metric not in METRICS:
        raise ValueError(f"metric: expected one of {METRICS}, got {metric!r}")
    chosen = [r for r in rows if r["metric"] == metric and bool(r["dtw"]) == bool(dtw)
              and (table is None or r["table"] == table)
              and (dataset is None or r["dataset"] == dataset)]  # fmt: skip
    for field, asked in (("table", table), ("dataset", dataset)):
        found = sorted({r[field] for r in chosen})
        if asked is None and len(found) > 1:
            raise ValueError(f"rows: hold several {field}s {found}; pass {field}= to pick one")
    out = {}
    for r in chosen:
        out[(r["method"], int(r["horizon"]))] = r
    return out


def _cell(row, scale: float, digits: int) -> str:
    if row is None or not math.isfinite(row["mean"]):
        return DASH
    mean = f"{row['mean'] * scale:.{digits}f}"
    return mean if not math.isfinite(row["ci95"]) else f"{mean} ± {row['ci95'] * scale:.{digits}f}"


def _shown(cells: Mapping, methods, horizons) -> dict:
    """The cells of ``methods`` at ``horizons``."""
    hs = {int(h) for h in horizons}
    return {k: r for k, r in cells.items() if k[0] in methods and k[1] in hs}


def _seed_counts(cells: Mapping) -> str:
    ns = sorted({r["n"] for r in cells.values()})
    if not ns:
        return "n = 0 seeds"
    return f"n = {ns[0]} seeds" if len(ns) == 1 else f"n = {ns[0]}–{ns[-1]} seeds"


def markdown_table(rows, *, metric: str, dtw: bool, methods: Sequence[str],
                   horizons: Sequence[int] = TABLE_FRAMES, title: str | None = None,
                   unit: str | None = None, table: str | None = None,
                   dataset: str | None = None, digits: int = 1) -> str:  # fmt: skip
    """A markdown table of :func:`aggregate`'s ``rows``: one row per method (in the order
    of ``methods``), one column per future frame, cells ``"62.5 ± 1.3"`` (mean ± 95 % CI
    half-width; PCK in percent); a method without a number at a frame shows "–", and
    one scored with a single seed shows its mean alone.

    ``table`` / ``dataset`` pick among rows of several (required when there are several);
    ``unit`` defaults to mm (PA-MPJPE) or % (PCK).
    """
    cells = _select(rows, metric, dtw, table, dataset)
    shown = _shown(cells, methods, horizons)
    unit = UNITS[metric] if unit is None else unit
    arrow = "↓" if LOWER_IS_BETTER[metric] else "↑"
    head = f"{METRIC_LABELS[metric]} ({unit}) {arrow}{' with DTW' if dtw else ''}"
    lines = [f"### {title}", ""] if title else []
    lines.append(f"| {head} | " + " | ".join(f"frame {h}" for h in horizons) + " |")
    lines.append("|---|" + "---:|" * len(horizons))
    for m in methods:
        row = [_cell(cells.get((m, int(h))), SCALE[metric], digits) for h in horizons]
        lines.append(f"| {m} | " + " | ".join(row) + " |")
    lines += ["", f"mean ± 95 % CI (Student t, {_seed_counts(shown)}); {DASH}: no number"]
    return "\n".join(lines) + "\n"


def table_figure(rows, *, metric: str, dtw: bool, methods: Sequence[str], title: str,
                 unit: str | None = None, horizons: Sequence[int] = TABLE_FRAMES,
                 table_horizons: Sequence[int] | None = None, table: str | None = None,
                 dataset: str | None = None, digits: int = 1):  # fmt: skip
    """The metric against the future frame, one line per method with 95 % CI error bars,
    and the numbers in a compact table under it.

    The lines run over ``horizons`` (e.g. ``range(1, 31)`` for the full curve, where the
    rows have it), each method nudged a little sideways so that error bars at one frame do
    not hide each other; the table shows ``table_horizons`` (default ``horizons``). Colours
    are the kit's categorical palette, one per method in ``methods`` order. Each line's label
    (and ``gid``) is its method. Returns a :class:`matplotlib.figure.Figure` (no pyplot).
    """
    from matplotlib.figure import Figure

    from ..figures.style import TITLE_COLOR
    from ..viz import palettes

    cells = _select(rows, metric, dtw, table, dataset)
    unit = UNITS[metric] if unit is None else unit
    scale = SCALE[metric]
    table_horizons = tuple(horizons if table_horizons is None else table_horizons)
    colors = palettes.categorical(max(len(methods), 1), lightness=0.6, chroma=0.14)

    fig = Figure(figsize=(7.0, 3.6 + 0.22 * len(methods)), layout="constrained")
    ax, below = fig.subplots(2, 1, height_ratios=(3.0, 0.3 + 0.22 * len(methods)))
    # on the figure, not the axes: the table's row labels push the axes right, and a
    # long title set on them ran off the figure's edge
    fig.suptitle(textwrap.fill(title, 72), x=0.01, ha="left", fontsize=12, color=TITLE_COLOR)
    for k, (m, color) in enumerate(zip(methods, colors)):
        have = [(h, cells[(m, int(h))]) for h in horizons if (m, int(h)) in cells]
        dodge = 0.12 * (k - (len(methods) - 1) / 2)  # a sideways nudge: the bars do not overlap
        x = np.array([h for h, _ in have], np.float64) + dodge
        y = np.array([r["mean"] * scale for _, r in have], np.float64)
        err = np.array([r["ci95"] * scale for _, r in have], np.float64)
        line = ax.plot(x, y, color=color, lw=2, marker="o", ms=4, label=m, gid=m)[0]
        if np.isfinite(err).any():
            ax.errorbar(x, y, yerr=np.where(np.isfinite(err), err, 0.0), fmt="none",
                        ecolor=line.get_color(), elinewidth=1.2, capsize=0)  # fmt: skip
    arrow = "lower is better" if LOWER_IS_BETTER[metric] else "higher is better"
    ax.set_xlabel("future frame")
    ax.set_ylabel(f"{METRIC_LABELS[metric]} ({unit}){' with DTW' if dtw else ''}, {arrow}")
    ax.set_xticks([h for h in horizons if h in table_horizons] or list(horizons))
    ax.grid(alpha=0.3)
    if methods:
        ax.legend(frameon=False, fontsize=9, loc="best")

    below.axis("off")
    shown = _shown(cells, methods, table_horizons)
    below.set_title(f"{METRIC_LABELS[metric]} ({unit}): mean ± 95 % CI (Student t, "
                    f"{_seed_counts(shown)})", fontsize=8, loc="left", color="0.35")  # fmt: skip
    text = [[_cell(cells.get((m, int(h))), scale, digits) for h in table_horizons] for m in methods]
    if methods:
        grid = below.table(cellText=text, rowLabels=list(methods),
                           colLabels=[f"frame {h}" for h in table_horizons],
                           loc="center", cellLoc="center")  # fmt: skip
        grid.auto_set_font_size(False)
        grid.set_fontsize(8)
        for k, color in enumerate(colors[: len(methods)]):
            grid[k + 1, -1].get_text().set_color(color)
    return fig
