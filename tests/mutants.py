"""Seeded mutants of the kit's own file formats, loaded one after another in one process.

Run by ``tests/test_file_mutations.py`` in a subprocess with a memory limit and a time
limit (``tests/isolation.py``): ``python -m tests.mutants FORMAT COUNT SEED`` writes one
valid file of ``FORMAT`` with the kit's own writer, checks that its valid variants load
(the file itself, its keys reordered, its JSON re-indented), then makes ``COUNT`` mutants
of it (truncations, bit flips, edits of one JSON value) and loads each. It prints a JSON
summary: how many mutants loaded cleanly, how many the format's error refused, and every
other ending (another exception type: a bug) with its message.
"""

from __future__ import annotations

import importlib
import io
import json
import sys
import tempfile
import warnings
import zipfile
from pathlib import Path

import numpy as np

# what a mutated JSON value becomes: wrong types, bad sizes, non-finite and huge numbers
_REPLACEMENTS = [-1, 0, 10**30, 2**64, 1e300, -3.5, "x", "", None, True, [], {}, [1, 2],
                 {"k": 1}, "NaN", "Infinity", 10**9, 7, 0.5]  # fmt: skip
_RAW = ["NaN", "Infinity", "-Infinity", "1" * 5000, "[" * 2000 + "]" * 2000, "1e99999"]


# --- valid files ------------------------------------------------------------------------


def _zeros(build):
    """A module of ``build()``'s layout with every parameter zero: initialising the real
    thing costs seconds of tracing, and a file's format does not care about the values."""
    import jax.numpy as jnp
    from flax import nnx

    graphdef, abstract = nnx.split(nnx.eval_shape(build))
    state = nnx.from_flat_state([(p, v.replace(jnp.zeros(v.get_value().shape,
                                                         v.get_value().dtype)))
                                 for p, v in nnx.to_flat_state(abstract)])  # fmt: skip
    return nnx.merge(graphdef, state)


def _bank(path):
    from actionkit.memory.bank import MemoryBank
    from actionkit.memory.dynamics import POSE_SIZE

    rng = np.random.default_rng(0)
    arrays = {}
    for kind in ("short", "long"):
        n = 5
        arrays[f"{kind}_items"] = rng.normal(size=(n, 8, POSE_SIZE)).astype(np.float32)
        arrays[f"{kind}_class"] = np.array([0, 0, 1, 1, 1], np.int32)
        arrays[f"{kind}_counts"] = np.arange(1, n + 1, dtype=np.int32)
        arrays[f"{kind}_clips"] = np.array([0, 1, 2, 0, 1], np.int32)
        arrays[f"{kind}_starts"] = np.arange(n, dtype=np.int32) * 4
    run = {"candidates": 40, "total": 40, "n_iter": 30, "converged": True, "dropped": 0}
    from actionkit.memory.bank import BankConfig

    arrays["header"] = {"format": "actionkit-memory-bank-v1", "name": "mutants",
                        "classes": ["walk", "run"], "clip_names": ["a", "b", "c"],
                        "config": BankConfig().to_json(),
                        "runs": {"short": [run, run], "long": [run, run]}}  # fmt: skip
    MemoryBank.from_arrays(arrays).save(path)


def _prior(path):
    import jax.numpy as jnp

    from actionkit.estimate.prior import PosePrior

    c, d = 2, 3
    prior = PosePrior(jnp.full((c,), 0.5), jnp.zeros((c, d)), jnp.tile(jnp.eye(d), (c, 1, 1)))
    prior.save(path)


def _regressor(path):
    from flax import nnx

    from actionkit.estimate import regressor as R

    model = _zeros(lambda: R.Regressor(R.PRESETS["test"], rngs=nnx.Rngs(0)))
    R.save_regressor(model, path, info={"n": 1})


def _predictor(path):
    from flax import nnx

    from actionkit.predict import files
    from actionkit.predict import model as M

    files.save_predictor(_zeros(lambda: M.Predictor(M.PRESETS["tiny"], rngs=nnx.Rngs(0))), path)


def _actor(path):
    from flax import nnx

    from actionkit.actor import files
    from actionkit.actor import model as M

    model = _zeros(lambda: M.Actor(M.preset_config("tiny", 3, 20), rngs=nnx.Rngs(0)))
    files.save_actor(model, path)


def _results(path):
    from actionkit.predict import tables

    records = [{"table": "table1", "method": m, "dataset": "synthetic", "seed": s,
                "metric": metric, "horizon": h, "dtw": False, "value": v, "config_hash": "abc"}
               for m in ("ours", "constant") for s in (0, 1)
               for metric, v in (("pa_mpjpe", 50.0), ("pck", 0.9)) for h in (1, 10, 30)]
    tables.write_results(path, records, {"preset": "tiny", "note": "mutants"})


def _curves(path):
    from actionkit.curves import write_curves

    runs = [{"method": "ours", "seed": s, "steps": [100], "converged": True, "best_epoch": 3,
             "curves": {"train": [1.0, 0.5, 0.25, 0.2], "val": [1.1, 0.6, float("nan"), 0.3]}}
            for s in (0, 1)]  # fmt: skip
    write_curves(path, runs, {"dataset": "synthetic"}, {"train": "loss", "val": "loss"})


def _manifest(path):
    entry = {"id": "fig", "file": "fig.png", "function": "m:f", "seed": 0, "title": "t",
             "wall_time_s": 1.0, "draw_time_s": 0.5, "sha256": "0" * 64,
             "cache": [{"name": "m", "key": "k" * 64, "compute_s": 2.0}],
             "versions": {"numpy": "2"}}  # fmt: skip
    path.write_text(json.dumps({"generated_by": "actionkit figures", "figures": [entry]}))


def _cache(path):
    from actionkit.cache import Cache

    root = path.parent / "cache_root"
    cache = Cache(root)
    cache.get_or_compute("m", {"a": 1}, lambda: {"x": np.arange(6.0).reshape(2, 3),
                                                   "t": (1, "s", None), "f": float("nan")})
    (entry,) = root.rglob("*.npz")
    path.write_bytes(entry.read_bytes())


# --- readers: each returns normally or raises the format's error --------------------------

LOADERS = {  # format: (module, reader, the reader's error)
    "bank": ("actionkit.memory.bank", "load_bank", "BankFormatError"),
    "prior": ("actionkit.estimate.prior", "load_prior", "PriorFormatError"),
    "regressor": ("actionkit.estimate.regressor", "load_regressor", "RegressorFormatError"),
    "predictor": ("actionkit.predict.files", "load_predictor", "PredictorFormatError"),
    "actor": ("actionkit.actor.files", "load_actor", "ActorFormatError"),
    "results": ("actionkit.predict.tables", "load_results", "ValueError"),  # names the file
    "curves": ("actionkit.curves", "load_curves", "ValueError"),
    "manifest": ("actionkit.figures.runner", "load_manifest", "ManifestError"),
}


def reader(fmt: str):
    module, name, _ = LOADERS[fmt]
    return getattr(importlib.import_module(module), name)


def error(fmt: str) -> type[ValueError]:
    module, _, name = LOADERS[fmt]
    return ValueError if name == "ValueError" else getattr(importlib.import_module(module), name)


def _load(fmt: str, path: Path):
    if fmt == "cache":  # never an exception: a warning and a miss
        from actionkit.cache import Cache

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return Cache(path.parent)._load(path)
    if fmt == "regressor":  # its header-only reader too
        from actionkit.estimate.regressor import regressor_info

        regressor_info(path)
    return reader(fmt)(path)


def _errors(fmt: str) -> tuple[type, ...]:
    return () if fmt == "cache" else (error(fmt),)


WRITERS = {"bank": _bank, "prior": _prior, "regressor": _regressor, "predictor": _predictor,
           "actor": _actor, "results": _results, "curves": _curves, "manifest": _manifest,
           "cache": _cache}  # fmt: skip
NPZ = {"bank", "prior", "regressor", "predictor", "actor", "cache"}


# --- mutations ------------------------------------------------------------------------------


def _leaves(value, path=()):
    """Every path into a JSON value (a key or an index per level), the root excluded."""
    out = []
    items = value.items() if isinstance(value, dict) else enumerate(value) \
        if isinstance(value, list) else ()  # fmt: skip
    for k, v in items:
        out.append((*path, k))
        if len(out) < 5000:
            out.extend(_leaves(v, (*path, k)))
    return out


def _edit_json(doc, rng):
    """``doc`` as text with one value replaced, one key removed or one key added."""
    doc = json.loads(json.dumps(doc))
    paths = _leaves(doc)
    path = paths[rng.integers(len(paths))]
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    action = rng.integers(4)
    raw = None
    if action == 0 and isinstance(parent, dict):
        del parent[path[-1]]
    elif action == 1 and isinstance(parent, dict):
        parent["unexpected_key"] = 1
    elif action == 2:
        raw = _RAW[rng.integers(len(_RAW))]
        parent[path[-1]] = "@@RAW@@"
    else:
        parent[path[-1]] = _REPLACEMENTS[rng.integers(len(_REPLACEMENTS))]
    text = json.dumps(doc)
    return text.replace('"@@RAW@@"', raw) if raw is not None else text


def _npz_members(data: bytes) -> list[tuple[str, bytes]]:
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return [(i.filename, z.read(i)) for i in z.infolist()]


def _npz(members) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members:
            z.writestr(name, data)
    return buf.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array)
    return buf.getvalue()


def _header_member(members):
    for i, (name, data) in enumerate(members):
        if name in ("header_json.npy", "__tree__.npy"):
            return i, json.loads(np.lib.format.read_array(io.BytesIO(data)).tobytes())
    raise ValueError("no JSON member")


def mutant(fmt: str, data: bytes, rng) -> bytes:
    """One mutant of the valid file ``data``."""
    kind = rng.integers(3)
    if kind == 0:  # truncated
        return data[: rng.integers(len(data))]
    if kind == 1:  # 1 to 8 bit flips
        out = bytearray(data)
        for _ in range(rng.integers(1, 9)):
            out[rng.integers(len(out))] ^= 1 << int(rng.integers(8))
        return bytes(out)
    if fmt not in NPZ:
        return _edit_json(json.loads(data), rng).encode()
    members = _npz_members(data)
    if rng.integers(4) == 0:  # an array member replaced: wrong dtype, shape or range
        i = int(rng.integers(len(members)))
        choice = rng.integers(4)
        a = [np.zeros(3, np.int64), np.full((2, 2), 1e300), np.zeros((0,), np.float32),
             np.array([np.nan, 1.0])][choice]  # fmt: skip
        members[i] = (members[i][0], _npy(a))
        return _npz(members)
    i, header = _header_member(members)
    text = _edit_json(header, rng).encode()
    members[i] = (members[i][0], _npy(np.frombuffer(text, np.uint8)))
    return _npz(members)


def variants(fmt: str, data: bytes) -> list[bytes]:
    """Valid rewrites of ``data``: the same content, reordered or reformatted."""
    if fmt not in NPZ:
        doc = json.loads(data)
        return [json.dumps(doc, indent=4).encode(), json.dumps(doc, separators=(",", ":"),
                sort_keys=True).encode(), b"\n  " + data + b"\n\n"]  # fmt: skip
    members = _npz_members(data)
    out = [_npz(members[::-1])]
    if fmt != "cache":  # the cache's checksum covers its tree's bytes
        i, header = _header_member(members)
        text = json.dumps(dict(reversed(list(header.items()))), indent=2).encode()
        edited = list(members)
        edited[i] = (edited[i][0], _npy(np.frombuffer(text, np.uint8)))
        out.append(_npz(edited))
    return out


def run(fmt: str, count: int, seed: int) -> dict:
    errors = _errors(fmt)
    folder = Path(tempfile.mkdtemp())
    valid = folder / ("valid.npz" if fmt in NPZ else "valid.json")
    WRITERS[fmt](valid)
    data = valid.read_bytes()
    _load(fmt, valid)
    summary = {"format": fmt, "loaded": 0, "refused": 0, "other": [], "variants": 0}
    path = valid.with_name("case" + valid.suffix)
    for v in variants(fmt, data):
        path.write_bytes(v)
        got = _load(fmt, path)
        if fmt == "cache" and not got[0]:
            raise AssertionError("a valid variant of a cache entry was not loaded")
        summary["variants"] += 1
    rng = np.random.default_rng(seed)
    for k in range(count):
        path.write_bytes(mutant(fmt, data, rng))
        try:
            _load(fmt, path)
            summary["loaded"] += 1
        except errors:
            summary["refused"] += 1
        except Exception as err:  # noqa: BLE001 - the point is to catch anything else
            summary["other"].append(f"mutant {k}: {type(err).__name__}: {str(err)[:300]}")
    return summary


if __name__ == "__main__":
    print(json.dumps(run(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))))
