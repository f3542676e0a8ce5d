"""An on-disk cache for expensive results (trained models, metric tables, ...).

Figure functions call ``ctx.cache.get_or_compute(name, config, compute)``: the
first ``actionkit figures`` run computes and stores the result, later runs only
redraw, and ``actionkit figures --force`` recomputes.

An entry's key is a sha256 over a canonical JSON of the result's ``name``, its
``config`` and a *code version*: a hash of the source files of the modules that
compute it plus ``actionkit.__version__``. Editing that code, or the config,
therefore misses the old entry instead of returning a stale result.

Layout: ``ROOT/NAME/KEY.pkl`` holds the value and ``ROOT/NAME/KEY.json`` says,
for humans, what it is. The ``.pkl`` file is ``MAGIC + pickle + sha256(pickle)``,
so a truncated or corrupted entry is detected and recomputed, never returned.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import importlib
import inspect
import json
import math
import os
import pickle
import re
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import ModuleType

from ._io import atomic_open

_MAGIC = b"actionkit-cache-v1\n"
_DIGEST_SIZE = hashlib.sha256().digest_size  # 32 bytes


def default_cache_dir() -> Path:
    """``$ACTIONKIT_CACHE`` if set, else ``.cache/actionkit`` (relative to the cwd)."""
    return Path(os.environ.get("ACTIONKIT_CACHE") or ".cache/actionkit")


class CacheWarning(UserWarning):
    """An entry could not be read and is recomputed."""


def canonical_config(config, _where: str = "config"):
    """``config`` as plain JSON values (dicts, lists, str, int, float, bool, None).

    Dataclasses become dicts of their fields, tuples become lists and numpy
    scalars become Python numbers. Anything else raises ``TypeError`` naming the
    offending field, e.g. ``config.optimizer.schedule``, because a value
    without a stable JSON form has no stable cache key.
    """
    if config is None or isinstance(config, (bool, str)):
        return config
    if isinstance(config, int):
        return int(config)  # IntEnum and friends -> plain int
    if isinstance(config, float):
        # json would write NaN/Infinity, which is not JSON and compares unequal to itself
        if not math.isfinite(config):
            raise TypeError(f"{_where}: expected a finite float, got {config!r}")
        return float(config)
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {
            f.name: canonical_config(getattr(config, f.name), f"{_where}.{f.name}")
            for f in dataclasses.fields(config)
        }
    if isinstance(config, Mapping):
        out = {}
        for k, v in config.items():
            if not isinstance(k, str):
                raise TypeError(f"{_where}: expected str keys, got {k!r}")
            out[k] = canonical_config(v, f"{_where}.{k}")
        return out
    if isinstance(config, (list, tuple)):
        return [canonical_config(v, f"{_where}[{i}]") for i, v in enumerate(config)]
    if type(config).__module__ == "numpy" and getattr(config, "shape", None) == ():
        return canonical_config(config.item(), _where)  # np.float32(0.1), np.int64(3)
    raise TypeError(
        f"{_where}: {type(config).__name__} is not JSON-able; use dicts, lists, "
        f"str, int, float, bool, None or dataclasses of those (got {config!r:.80})"
    )


def _dumps(obj) -> str:
    """The one canonical JSON text of ``obj``: sorted keys, no spaces."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def _resolve_module(mod) -> ModuleType:
    if isinstance(mod, ModuleType):
        return mod
    if isinstance(mod, str):
        return importlib.import_module(mod)
    raise TypeError(f"code: expected modules or module names, got {mod!r}")


def code_version(modules: Iterable = (), compute: Callable | None = None) -> str:
    """Hash of the source of ``modules`` (objects or names) and of ``actionkit.__version__``.

    A module without a source file (``__main__`` in a notebook) contributes
    ``compute``'s own source instead, which is the best stand-in available.
    """
    from . import __version__

    h = hashlib.sha256(f"actionkit {__version__}\n".encode())
    by_name = {m.__name__: m for m in map(_resolve_module, modules)}
    for name, mod in sorted(by_name.items()):  # order-free: code=(a, b) == code=(b, a)
        h.update(f"module {name}\n".encode())
        path = getattr(mod, "__file__", None)
        if path and os.path.exists(path):
            h.update(Path(path).read_bytes())
        elif compute is not None:
            try:
                h.update(inspect.getsource(compute).encode())
            except (OSError, TypeError):  # defined at an interactive prompt
                h.update(compute.__code__.co_code)
    return h.hexdigest()


def cache_key(name: str, config, version: str) -> str:
    """sha256 (hex) over the canonical JSON of ``{name, config, code}``."""
    text = _dumps({"name": name, "config": canonical_config(config), "code": version})
    return hashlib.sha256(text.encode()).hexdigest()


class _HashingWriter:
    """File wrapper that hashes what passes through, so ``pickle.dump`` can stream."""

    def __init__(self, fh):
        self.fh, self.sha = fh, hashlib.sha256()

    def write(self, data) -> int:
        self.sha.update(data)
        return self.fh.write(data)


class Cache:
    """Results stored under ``root``, keyed by name, config and code version.

    Args:
      root: folder of the cache (created on first write); ``None`` for
        :func:`default_cache_dir`.
      force: default of ``get_or_compute(force=...)``; ``actionkit figures
        --force`` sets it so every cached result of the run is recomputed.
    """

    def __init__(self, root=None, *, force: bool = False):
        self.root = Path(root) if root is not None else default_cache_dir()
        self.force = force

    def __repr__(self) -> str:
        return f"Cache({str(self.root)!r}, force={self.force})"

    def path(self, name: str, key: str) -> Path:
        """Where the entry ``key`` of ``name`` lives (``.pkl``; the sidecar is ``.json``)."""
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip(".") or "_"
        return self.root / safe / f"{key}.pkl"

    def get_or_compute(
        self,
        name: str,
        config,
        compute: Callable[[], object],
        *,
        code: Iterable = (),
        force: bool | None = None,
    ):
        """The stored result for ``(name, config, code)``, computing it on a miss.

        Args:
          name: what is computed, e.g. ``"mlp_predictor"``; also the sub-folder.
          config: JSON-able description of the inputs (dataclasses allowed).
          compute: zero-argument callable that returns a picklable result.
          code: modules (objects or names) whose source the result depends on,
            in addition to the module that defines ``compute``.
          force: recompute and overwrite even on a hit (default: ``self.force``).
        """
        force = self.force if force is None else force
        modules = list(code)
        own = sys.modules.get(getattr(compute, "__module__", None) or "")
        if own is not None:
            modules.append(own)
        cfg = canonical_config(config)
        version = code_version(modules, compute)
        key = cache_key(name, cfg, version)
        path = self.path(name, key)
        if not force:
            found, value = self._load(path)
            if found:
                return value
        start = time.perf_counter()
        value = compute()
        seconds = time.perf_counter() - start
        self._store(path, value)
        sidecar = {
            "name": name,
            "config": cfg,
            "key": key,
            "code_version": version,
            "code": sorted({_resolve_module(m).__name__ for m in modules}),
            "compute": f"{getattr(compute, '__module__', '?')}:"
            f"{getattr(compute, '__qualname__', repr(compute))}",
            "compute_seconds": round(seconds, 3),
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
        with atomic_open(path.with_suffix(".json"), "w") as fh:
            json.dump(sidecar, fh, indent=2, sort_keys=True)
            fh.write("\n")
        return value

    def _store(self, path: Path, value) -> None:
        with atomic_open(path, "wb") as fh:
            fh.write(_MAGIC)
            writer = _HashingWriter(fh)
            pickle.dump(value, writer, protocol=pickle.HIGHEST_PROTOCOL)
            fh.write(writer.sha.digest())

    def _load(self, path: Path) -> tuple[bool, object]:
        """``(True, value)`` on a good entry; ``(False, None)`` when missing or unreadable."""
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return False, None
        except OSError as err:
            warnings.warn(f"cache entry {path} unreadable ({err}); recomputing", CacheWarning, 3)
            return False, None
        payload = data[len(_MAGIC) : -_DIGEST_SIZE]
        ok = (
            len(data) >= len(_MAGIC) + _DIGEST_SIZE
            and data.startswith(_MAGIC)
            and hashlib.sha256(payload).digest() == data[-_DIGEST_SIZE:]
        )
        if not ok:
            warnings.warn(
                f"cache entry {path} is corrupt or truncated; recomputing", CacheWarning, 3
            )
            return False, None
        try:
            return True, pickle.loads(payload)
        except Exception as err:  # noqa: BLE001 - intact bytes, but e.g. a class that moved
            warnings.warn(
                f"cache entry {path} cannot be unpickled ({err!r}); recomputing", CacheWarning, 3
            )
            return False, None
