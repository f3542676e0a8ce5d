"""Pose regressor files: a :class:`~actionkit.estimate.regressor.Regressor` as ``.npz``
(its parameters keyed by state path, plus a JSON header with the format, the config and
free ``info``), and the same arrays as a cache entry. No pickle; every array is checked
against the layout the header's config builds. Also reachable from
:mod:`actionkit.estimate.regressor` under the same names.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from flax import nnx

from .._io import save_npz_with_header
from ..nnx_files import merge_checked, state_arrays

if TYPE_CHECKING:
    from .regressor import Regressor

FILE_IO = "module"  # readers and writers only: out of every fingerprint (actionkit.cache)


def _regressor():
    # imported when called: regressor.py imports this module at its end, so importing it
    # here at the top would be circular when this module is imported first
    from . import regressor

    return regressor


class RegressorFormatError(ValueError):
    """A file or cache entry is not a regressor, or has a missing key or a wrong shape."""


def config_spec():
    """The layout of a regressor file's config (:mod:`actionkit.schema`): every size that
    builds or allocates bounded well above the ``gpu`` preset (512 wide, 3 layers)."""
    from .. import schema as S

    return S.dataclass_spec(_regressor().RegressorConfig, {
        "width": S.Int(1, 16_384), "encoder_layers": S.Int(1, 64), "blocks": S.Int(1, 64),
        "kernel": S.Int(1, 64), "groups": S.Int(1, 16_384), "ief_width": S.Int(1, 65_536),
        "ief_steps": S.Int(1, 64), "window": S.Int(1, 100_000), "batch_size": S.Int(1, 10**6),
        "steps": S.Int(1, 10**9)})  # fmt: skip


def _checked_header(header, where: str):
    """The header's config, the header checked first (format, bounds, no unknown key)."""
    from ..nnx_files import check_header

    check_header(header, format=_regressor().FORMAT, config_spec=config_spec(), where=where,
                 error=RegressorFormatError, what="pose regressor")  # fmt: skip
    try:
        return _regressor().RegressorConfig.from_json(header["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise RegressorFormatError(f"{where}: header config: malformed ({err})") from None


def _build(config: dict):
    R = _regressor()
    return R.Regressor(R.RegressorConfig.from_json(config), rngs=nnx.Rngs(0))


def _layout(config, where: str):
    from ..nnx_files import abstract_module

    return abstract_module(_build, config.to_json(), where=where, error=RegressorFormatError)


def regressor_to_arrays(regressor: Regressor, info: Mapping | None = None) -> dict:
    """A flat dict of arrays (``"state/encoder/layers/0/kernel"``, ...) plus a JSON-able
    ``"header"`` (format, config, ``info``): what :func:`save_regressor` writes and the
    cache stores."""
    out = {"header": {"format": _regressor().FORMAT, "config": regressor.config.to_json(),
                      "info": dict(info or {})}}  # fmt: skip
    out.update(state_arrays(regressor))
    return out


def regressor_from_arrays(arrays: Mapping, where: str = "regressor", layout=None) -> Regressor:
    """The inverse of :func:`regressor_to_arrays`.

    The header must name this format and a valid config; the arrays must be exactly
    the ones a :class:`Regressor` of that config holds (no key missing, none extra),
    each float with its shape and finite. Anything else raises
    :class:`RegressorFormatError` naming ``where`` and the key.
    """
    if layout is None:  # (graphdef, abstract) from abstract shapes: nothing is initialised
        layout = _layout(_checked_header(arrays.get("header"), where), where)
    graphdef, abstract = layout

    def check(key, a, want):
        if a.shape != tuple(want.shape):
            raise RegressorFormatError(f"{where}: {key}: expected shape {list(want.shape)}, "
                                       f"got {list(a.shape)}")  # fmt: skip
        if a.dtype.kind != "f":
            raise RegressorFormatError(f"{where}: {key}: expected floats, got {a.dtype}")
        if not np.isfinite(a).all():
            raise RegressorFormatError(f"{where}: {key}: expected finite values")

    return merge_checked(graphdef, abstract, arrays, check, where=where,
                         error=RegressorFormatError)  # fmt: skip


def save_regressor(regressor: Regressor, path, info: Mapping | None = None) -> Path:
    """Write ``regressor`` as ``.npz`` (its arrays + the JSON header as bytes), atomically."""
    return save_npz_with_header(path, regressor_to_arrays(regressor, info))


def load_regressor(path) -> Regressor:
    """Read a file of :func:`save_regressor` (checked, no pickle; see
    :func:`regressor_from_arrays`); :class:`RegressorFormatError` otherwise."""
    from ..nnx_files import read_model_arrays

    # the header checked, and the layout built abstractly, before any array is read
    arrays, layout = read_model_arrays(
        path, lambda header: _layout(_checked_header(header, str(path)), str(path)),
        error=RegressorFormatError, what="pose regressor")  # fmt: skip
    return regressor_from_arrays(arrays, where=str(path), layout=layout)


def regressor_info(path) -> dict:
    """The ``info`` a file of :func:`save_regressor` was written with (no arrays read)."""
    from .._io import load_npz_header

    header = load_npz_header(path, error=RegressorFormatError, what="pose regressor")
    _checked_header(header, str(path))  # a file of another format is refused, not read
    return dict(header["info"])
