"""ACTOR model files: an :class:`~actionkit.actor.model.Actor` as ``.npz`` through
:mod:`actionkit.nnx_files` (its parameters keyed by state path, plus a JSON header with
the format, the config and free ``info``). No pickle; every array is checked. Also
reachable from :mod:`actionkit.actor.train` under the same names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

from flax import nnx

from . import model as M
from .train import FORMAT

FILE_IO = "module"  # readers and writers only: out of every fingerprint (actionkit.cache)


def _build(config: dict) -> M.Actor:
    return M.Actor(M.ActorConfig(**config), rngs=nnx.Rngs(0))


def actor_to_arrays(model: M.Actor, info: Mapping | None = None) -> dict:
    from ..nnx_files import module_to_arrays

    return module_to_arrays(model, format=FORMAT, config=dataclasses.asdict(model.config),
                            info=info)  # fmt: skip


def actor_from_arrays(arrays: Mapping, where: str = "actor") -> M.Actor:
    from ..nnx_files import module_from_arrays

    return module_from_arrays(arrays, format=FORMAT, build=_build, where=where)[0]


def save_actor(model: M.Actor, path, info: Mapping | None = None) -> Path:
    """Write ``model`` as ``.npz`` (arrays + a JSON header), atomically."""
    from ..nnx_files import save_module

    return save_module(path, model, format=FORMAT, config=dataclasses.asdict(model.config),
                       info=info)  # fmt: skip


def load_actor(path) -> M.Actor:
    """Read a file of :func:`save_actor` (no pickle; every array checked)."""
    from ..nnx_files import load_module

    return load_module(path, format=FORMAT, build=_build)[0]
