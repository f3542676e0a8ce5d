"""Fingerprints: what an expensive result was computed from, in 16 hex digits.

A fingerprint hashes three things: the experiment's **config** (canonical JSON), the
**data** it read (each file's sha256) and the **code** that computed it: the modules an
experiment lists, each reduced to its syntax tree without docstrings, so that rewording a
docstring or a comment, or reformatting, leaves it unchanged, and changing a constant, an
expression or a default does not. A committed result whose recorded fingerprint equals
the one computed from the checkout is current; any other is stale.

A module's readers and writers of its own files are not part of that code: each module
names them in ``FILE_IO`` (see :func:`~actionkit.cache.source_digest`), and a module of
nothing else says ``FILE_IO = "module"``. Their round trips are checked exact by
``tests/test_io_roundtrips.py``, so the numbers cannot depend on them, and a reader can be
hardened without making every committed result stale.

The cache (:mod:`actionkit.cache`) keys its entries on the same trees
(:func:`~actionkit.cache.source_digest`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from .cache import FILE_IO_DIGEST, _dumps, _resolve_module, canonical_config, source_digest

_DIGITS = 16


def package_modules(*packages: str) -> list[str]:
    """Every module of the named packages (``"actionkit.predict"``, ...), sorted, found on
    disk (a package's own ``__init__`` included), without importing them."""
    out = []
    for name in packages:
        pkg = _resolve_module(name)
        if not hasattr(pkg, "__path__"):
            out.append(pkg.__name__)
            continue
        root = Path(pkg.__path__[0])
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out.append(".".join([pkg.__name__, *parts]))
    return sorted(set(out))


def code_digest(modules: Iterable) -> str:
    """One digest of the listed modules' trees (order and repeats do not matter)."""
    names = sorted({m if isinstance(m, str) else m.__name__ for m in modules})
    h = hashlib.sha256()
    for name in names:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.origin or not os.path.isfile(spec.origin):
            raise ValueError(f"modules: {name!r} has no source file")
        digest = source_digest(Path(spec.origin).read_text(encoding="utf-8"), spec.origin)
        if digest != FILE_IO_DIGEST:  # a module of readers and writers only: left out
            h.update(f"{name} {digest}\n".encode())
    return h.hexdigest()


def file_digest(path) -> str:
    """sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint(config: Mapping, modules: Iterable, data: Iterable = ()) -> str:
    """The fingerprint of a result computed with ``config`` (JSON-able) by ``modules``
    from the files ``data``."""
    doc = {
        "config": canonical_config(dict(config)),
        "code": code_digest(modules),
        "data": sorted((Path(p).name, file_digest(p)) for p in data),
    }
    return hashlib.sha256(_dumps(doc).encode()).hexdigest()[:_DIGITS]
