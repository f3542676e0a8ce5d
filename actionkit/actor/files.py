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

from ..nnx_files import ModuleFormatError
from . import model as M

FILE_IO = "module"  # readers and writers only: out of every fingerprint (actionkit.cache)


def _format() -> str:
    # imported when called: train.py imports this module at its end, so importing
    # train here at the top would be circular when this module is imported first
    from .train import FORMAT

    return FORMAT


class ActorFormatError(ModuleFormatError):
    """Not an ACTOR file, or a config out of bounds, or a key missing, extra or malformed."""


def config_spec():
    """The layout of an ACTOR file's config (:mod:`actionkit.schema`): every size that
    builds bounded well above the ``full`` preset (256 wide, 1024 feed-forward, 8 layers)."""
    from .. import schema as S

    return S.dataclass_spec(M.ActorConfig, {
        "num_classes": S.Int(1, 10_000), "max_frames": S.Int(1, 100_000),
        "latent": S.Int(1, 8192), "ff": S.Int(1, 65_536), "heads": S.Int(1, 256),
        "layers": S.Int(1, 64), "dropout": S.Num(0.0, 1.0)})  # fmt: skip


def _build(config: dict) -> M.Actor:
    return M.Actor(M.ActorConfig(**config), rngs=nnx.Rngs(0))


def actor_to_arrays(model: M.Actor, info: Mapping | None = None) -> dict:
    from ..nnx_files import module_to_arrays

    return module_to_arrays(model, format=_format(), config=dataclasses.asdict(model.config),
                            info=info)  # fmt: skip


def actor_from_arrays(arrays: Mapping, where: str = "actor") -> M.Actor:
    from ..nnx_files import module_from_arrays

    return module_from_arrays(arrays, format=_format(), build=_build, where=where,
                              error=ActorFormatError, config_spec=config_spec())[0]  # fmt: skip


def save_actor(model: M.Actor, path, info: Mapping | None = None) -> Path:
    """Write ``model`` as ``.npz`` (arrays + a JSON header), atomically."""
    from ..nnx_files import save_module

    return save_module(path, model, format=_format(), config=dataclasses.asdict(model.config),
                       info=info)  # fmt: skip


def load_actor(path) -> M.Actor:
    """Read a file of :func:`save_actor` (no pickle; every array checked)."""
    return load_actor_with_header(path)[0]


def load_actor_with_header(path) -> tuple[M.Actor, dict]:
    """``(model, header)`` of a file of :func:`save_actor`: the header's ``info`` says what
    the model was trained from (the committed samples model's fingerprint)."""
    from ..nnx_files import load_module

    return load_module(path, format=_format(), build=_build, error=ActorFormatError,
                       config_spec=config_spec())  # fmt: skip


def _register() -> None:
    # so that every reader of ACTOR files through actionkit.nnx_files (the committed
    # model's included) checks the config against these bounds before building
    from ..nnx_files import CONFIG_SPECS

    CONFIG_SPECS[_format()] = config_spec


_register()
