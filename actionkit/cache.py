"""An on-disk cache for expensive results (trained models, metric tables, ...).

Figure functions call ``ctx.cache.get_or_compute(name, config, compute)``: the
first ``actionkit figures`` run computes and stores the result, later runs only
redraw, and ``actionkit figures --force`` recomputes.

An entry's key is a sha256 over a canonical JSON of the result's ``name``, its
``config`` and a *code version*: a hash of the modules that compute it (their
syntax trees, docstrings out) plus ``actionkit.__version__``. Editing that code, or
the config, therefore misses the old entry instead of returning a stale result;
rewording a docstring or a comment does not.

Layout: ``ROOT/NAME/KEY.npz`` holds the value and ``ROOT/NAME/KEY.json`` says,
for humans (and for the figures' time estimate), what it is and how long it
took. Nothing in an entry can run code: a value is a tree of dicts, lists,
tuples, strings, numbers and numeric arrays (trained parameters are a flat
dict of arrays), stored as JSON for the structure and ``.npy`` members for the
arrays, read back with :mod:`actionkit.safe_npz` (no pickle anywhere). A
sha256 over the members detects a truncated or corrupted entry; any entry
that fails to load, for whatever reason, is recomputed with a
:class:`CacheWarning`, never raised. The digest is not a signature: safety
comes from the format, which holds data only.
"""

from __future__ import annotations

import ast
import dataclasses
import datetime
import functools
import hashlib
import importlib
import inspect
import json
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import ModuleType

from ._io import atomic_open, remove_stale_temporaries

FORMAT = "actionkit-cache-v2"  # v1 entries were pickles; they are never read
_TREE, _DIGEST = "__tree__", "__sha256__"
_MEMBER = re.compile(r"a[0-9]{1,9}")  # the arrays of a value, as _encode names them


def default_cache_dir() -> Path:
    """``$ACTIONKIT_CACHE`` if set; else ``.cache/actionkit`` in the checkout's root when
    the kit runs from a checkout, so the figures command and every notebook (whatever
    its folder) share one cache; else ``.cache/actionkit`` in the cwd."""
    if os.environ.get("ACTIONKIT_CACHE"):
        return Path(os.environ["ACTIONKIT_CACHE"])
    from .paths import REPO_ROOT

    if (REPO_ROOT / "pyproject.toml").is_file() and (REPO_ROOT / "notebooks").is_dir():
        return REPO_ROOT / ".cache" / "actionkit"
    return Path(".cache/actionkit")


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


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):  # fmt: skip
            node.body = body[1:] or [ast.Pass()]
    return tree


# A module may name the definitions that only read or write its files (their readers and
# writers, format errors, header checks) in a top-level ``FILE_IO = ("load_bank",
# "MemoryBank.save", ...)``, or be file I/O through and through (``FILE_IO = "module"``).
# Those are left out of its digest: hardening a reader does not make every result it never
# computed stale. tests/test_io_roundtrips.py checks that each one's round trip is exact.
FILE_IO_NAME = "FILE_IO"
FILE_IO_MODULE = "module"  # the value that leaves a whole module out
FILE_IO_DIGEST = "file-io"  # the digest of such a module (callers skip it)


def _file_io(tree: ast.Module, where: str):
    """``(names, node)`` of a module's ``FILE_IO`` declaration (``(None, None)`` if none)."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
        elif isinstance(node, ast.AnnAssign):
            target = node.target
        else:
            continue
        if isinstance(target, ast.Name) and target.id == FILE_IO_NAME:
            try:
                value = ast.literal_eval(node.value)
            except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
                value = None
            if value == FILE_IO_MODULE:
                return value, node
            if not (isinstance(value, tuple | list)
                    and all(isinstance(v, str) and v for v in value)):  # fmt: skip
                raise ValueError(f"{where}: {FILE_IO_NAME}: expected {FILE_IO_MODULE!r} or a "
                                 f"tuple of definition names, got {ast.unparse(node.value)}")
            return tuple(value), node
    return None, None


def _without_file_io(tree: ast.Module, where: str) -> ast.Module | None:
    """``tree`` without its ``FILE_IO`` declaration and the definitions it names (top-level
    functions and classes, or ``Class.method``); ``None`` for a file-I/O module. A name
    that is not defined there raises, so a typo cannot leave code in the digest unnoticed."""
    names, decl = _file_io(tree, where)
    if names is None:
        return tree
    if names == FILE_IO_MODULE:
        return None
    defs = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
    top = {n.name: n for n in tree.body if isinstance(n, defs)}
    drop = set()
    for name in names:
        owner, _, method = name.partition(".")
        node = top.get(owner)
        if node is not None and method:
            node = next((m for m in node.body if isinstance(m, defs) and m.name == method), None)
        if node is None:
            raise ValueError(f"{where}: {FILE_IO_NAME}: {name!r} is not a top-level function, "
                             f"class or method there")  # fmt: skip
        drop.add(id(node))
    drop.add(id(decl))
    for node in [tree, *top.values()]:
        node.body = [n for n in node.body if id(n) not in drop] or [ast.Pass()]
    return tree


def source_digest(source: str, where: str = "source") -> str:
    """sha256 of ``source``'s syntax tree without docstrings (comments and layout are not
    in the tree either) and without the definitions its ``FILE_IO`` names;
    :data:`FILE_IO_DIGEST` for a module that is file I/O as a whole. A ``SyntaxError``
    names ``where``."""
    try:
        return _tree_digest(source, where)
    except SyntaxError as e:
        raise ValueError(f"{where}: not Python source ({e.msg}, line {e.lineno})") from None


@functools.lru_cache(maxsize=1024)
def _tree_digest(source: str, where: str) -> str:
    # memoised: a figures run fingerprints the same few hundred modules again and again
    tree = _without_file_io(ast.parse(source), where)
    if tree is None:
        return FILE_IO_DIGEST
    dump = ast.dump(_strip_docstrings(tree), annotate_fields=True, include_attributes=False)
    return hashlib.sha256(dump.encode()).hexdigest()


def code_version(modules: Iterable = (), compute: Callable | None = None) -> str:
    """Hash of the source of ``modules`` (objects or names) and of ``actionkit.__version__``.
    A module counts by its syntax tree without docstrings (:func:`source_digest`): a
    reworded docstring or comment keeps every entry, a changed expression does not.

    A module without a source file (``__main__`` in a notebook) contributes
    ``compute``'s own source instead, which is the best stand-in available.
    """
    from . import __version__

    h = hashlib.sha256(f"actionkit {__version__}\n".encode())
    by_name = {m.__name__: m for m in map(_resolve_module, modules)}
    for name, mod in sorted(by_name.items()):  # order-free: code=(a, b) == code=(b, a)
        path = getattr(mod, "__file__", None)
        if path and os.path.exists(path):
            digest = source_digest(Path(path).read_text(encoding="utf-8"), path)
            if digest == FILE_IO_DIGEST:  # a module of readers and writers only
                continue
            h.update(f"module {name}\n".encode())
            h.update(digest.encode())
        elif compute is not None:
            h.update(f"module {name}\n".encode())
            try:
                h.update(inspect.getsource(compute).encode())
            except (OSError, TypeError):  # defined at an interactive prompt
                h.update(compute.__code__.co_code)
    return h.hexdigest()


def cache_key(name: str, config, version: str) -> str:
    """sha256 (hex) over the canonical JSON of ``{name, config, code}``."""
    text = _dumps({"name": name, "config": canonical_config(config), "code": version})
    return hashlib.sha256(text.encode()).hexdigest()


# --- values as JSON + arrays --------------------------------------------------------


class CacheValueError(TypeError):
    """A computed value the cache cannot store (names where in the value it sits)."""


def _encode(value, arrays: dict, where: str = "value"):
    """``value`` as a JSON tree; its arrays go to ``arrays`` under ``a0, a1, ...``."""
    import numpy as np

    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else {"$float": repr(float(value))}
    if isinstance(value, np.generic) and value.dtype.kind in "biufc":
        name = f"a{len(arrays)}"
        arrays[name] = np.asarray(value)
        return {"$scalar": name}
    if hasattr(value, "__array__") and not isinstance(value, Mapping):  # NumPy, JAX arrays
        array = np.asarray(value)
        if array.dtype.kind not in "biufc":
            raise CacheValueError(f"{where}: arrays must be numeric, got dtype {array.dtype}")
        name = f"a{len(arrays)}"
        arrays[name] = array
        return {"$array": name}
    if isinstance(value, list):
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        return {"$tuple": [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise CacheValueError(f"{where}: dict keys must be str, got {k!r:.40}")
            out[k] = _encode(v, arrays, f"{where}[{k!r}]")
        return {"$dict": out} if any(k.startswith("$") for k in out) else out
    raise CacheValueError(
        f"{where}: the cache stores dicts, lists, tuples, str, numbers and numeric arrays, "
        f"got {type(value).__name__} (convert it, e.g. a flax state to a dict of arrays)"
    )


def _decode(tree, arrays: dict):
    """The inverse of :func:`_encode`; raises ``ValueError`` on anything malformed."""
    if tree is None or isinstance(tree, bool | str | int | float):
        return tree
    if isinstance(tree, list):
        return [_decode(v, arrays) for v in tree]
    if not isinstance(tree, dict):
        raise ValueError(f"unexpected node {type(tree).__name__}")
    if len(tree) == 1:
        ((tag, body),) = tree.items()
        if tag in ("$array", "$scalar"):
            array = arrays[body]  # KeyError: a missing member
            return array if tag == "$array" else array[()]
        if tag == "$float":
            if body not in ("nan", "inf", "-inf"):
                raise ValueError(f"unexpected float {body!r:.20}")
            return float(body)
        if tag == "$tuple":
            return tuple(_decode(v, arrays) for v in body)
        if tag == "$dict":
            return {k: _decode(v, arrays) for k, v in body.items()}
    if any(k.startswith("$") for k in tree):
        raise ValueError("unexpected tagged node")
    return {k: _decode(v, arrays) for k, v in tree.items()}


def _digest(members: dict) -> bytes:
    """sha256 over the members' names, dtypes, shapes and bytes, in name order."""
    import numpy as np

    h = hashlib.sha256()
    for name in sorted(members):
        if name == _DIGEST:
            continue
        a = np.ascontiguousarray(members[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}\n".encode())
        h.update(a.tobytes())
    return h.digest()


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
        # one record per get_or_compute call: {name, key, hit, compute_s}; the figures
        # runner keeps them per figure to estimate the next run's time
        self.events: list[dict] = []

    def __repr__(self) -> str:
        return f"Cache({str(self.root)!r}, force={self.force})"

    def path(self, name: str, key: str) -> Path:
        """Where the entry ``key`` of ``name`` lives (``.npz``; the sidecar is ``.json``)."""
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip(".") or "_"
        return self.root / safe / f"{key}.npz"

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
          compute: zero-argument callable returning dicts / lists / tuples / str /
            numbers / numeric arrays (see :func:`_encode`); anything else raises
            :class:`CacheValueError` before anything is written.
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
                self.events.append({"name": name, "key": key, "hit": True,
                                    "compute_s": self.compute_seconds(name, key)})  # fmt: skip
                return value
        start = time.perf_counter()
        value = compute()
        seconds = time.perf_counter() - start
        self.events.append({"name": name, "key": key, "hit": False, "compute_s": round(seconds, 3)})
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
        try:
            self._store(path, value)
            with atomic_open(path.with_suffix(".json"), "w") as fh:
                json.dump(sidecar, fh, indent=2, sort_keys=True)
                fh.write("\n")
        except OSError as err:  # a directory or a device where the entry goes, a full disk
            warnings.warn(f"cache entry {path} could not be written ({type(err).__name__}: "
                          f"{str(err)[:200]}); the result is used but not stored",
                          CacheWarning, 2)  # fmt: skip
        return value

    def has(self, name: str, key: str) -> bool:
        """Whether an entry is stored (not whether it is intact)."""
        return self.path(name, key).exists()

    def compute_seconds(self, name: str, key: str) -> float | None:
        """How long the stored entry took to compute, from its sidecar (``None`` if unknown)."""
        from .safe_npz import open_regular

        try:
            with open_regular(self.path(name, key).with_suffix(".json")) as fh:
                meta = json.loads(fh.read(1 << 20))
            seconds = meta.get("compute_seconds")
            return float(seconds) if isinstance(seconds, int | float) else None
        except (OSError, ValueError, AttributeError, RecursionError):
            return None

    def _store(self, path: Path, value) -> None:
        import numpy as np

        arrays: dict = {}
        tree = _encode(value, arrays)
        members = dict(arrays)
        text = json.dumps({"format": FORMAT, "value": tree}, allow_nan=False)
        members[_TREE] = np.frombuffer(text.encode(), np.uint8)
        members[_DIGEST] = np.frombuffer(_digest(members), np.uint8)
        remove_stale_temporaries(path.parent)  # debris of a run killed while writing here
        with atomic_open(path, "wb") as fh:
            np.savez(fh, **members)
        for old in path.parent.glob("*.pkl"):  # entries of the old, pickled format
            old.unlink(missing_ok=True)

    def _load(self, path: Path) -> tuple[bool, object]:
        """``(True, value)`` on a good entry; ``(False, None)`` when missing or unreadable.

        Whatever is wrong with an entry (truncated, corrupted, edited, an old
        format, a bug in its writer), the result is a recompute and a warning.
        """
        if not os.path.lexists(path):
            return False, None
        try:  # NpzReader refuses a directory, a FIFO or a device in the entry's place
            from .safe_npz import NpzReader

            with NpzReader(path) as npz:
                # the writer stores a0, a1, ... plus the tree and the checksum, uncompressed:
                # anything else is refused before a byte of it is inflated
                odd = [k for k in npz.keys if not (_MEMBER.fullmatch(k) or k in (_TREE, _DIGEST))
                       or npz.deflated(k)]  # fmt: skip
                if odd:
                    raise ValueError(f"members {odd[:3]} are not of this cache's writer")
                members = npz.read_all()
            digest = members.get(_DIGEST)
            if digest is None or bytes(digest) != _digest(members):
                raise ValueError("its checksum does not match its contents")
            head = json.loads(bytes(members[_TREE]).decode())
            if not isinstance(head, dict) or head.get("format") != FORMAT:
                raise ValueError("it is not an entry of this cache format")
            arrays = {k: v for k, v in members.items() if k not in (_TREE, _DIGEST)}
            return True, _decode(head["value"], arrays)
        except Exception as err:  # noqa: BLE001 - any failure to load is a recompute
            warnings.warn(
                f"cache entry {path} is corrupt or unreadable ({type(err).__name__}: "
                f"{str(err)[:200]}); recomputing",
                CacheWarning,
                3,
            )
            return False, None
