"""Pose regressor files: a :class:`~actionkit.estimate.regressor.Regressor` as ``.npz``
(its parameters keyed by state path, plus a JSON header with the format, the config and
free ``info``), and the same arrays as a cache entry. No pickle; every array is checked
against the layout the header's config builds. Also reachable from
:mod:`actionkit.estimate.regressor` under the same names.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from flax import nnx

from .._io import save_npz_with_header
from ..nnx_files import merge_checked, state_arrays
from .regressor import FORMAT, Regressor, RegressorConfig

FILE_IO = "module"  # readers and writers only: out of every fingerprint (actionkit.cache)


class RegressorFormatError(ValueError):
    """A file or cache entry is not a regressor, or has a missing key or a wrong shape."""


def regressor_to_arrays(regressor: Regressor, info: Mapping | None = None) -> dict:
    """A flat dict of arrays (``"state/encoder/layers/0/kernel"``, ...) plus a JSON-able
    ``"header"`` (format, config, ``info``): what :func:`save_regressor` writes and the
    cache stores."""
    out = {"header": {"format": FORMAT, "config": regressor.config.to_json(),
                      "info": dict(info or {})}}  # fmt: skip
    out.update(state_arrays(regressor))
    return out


def regressor_from_arrays(arrays: Mapping, where: str = "regressor") -> Regressor:
    """The inverse of :func:`regressor_to_arrays`.

    The header must name this format and a valid config; the arrays must be exactly
    the ones a :class:`Regressor` of that config holds (no key missing, none extra),
    each float with its shape and finite. Anything else raises
    :class:`RegressorFormatError` naming ``where`` and the key.
    """
    header = arrays.get("header")
    if not isinstance(header, Mapping) or header.get("format") != FORMAT:
        raise RegressorFormatError(f"{where}: not a pose regressor (no {FORMAT!r} header)")
    try:
        config = RegressorConfig.from_json(header["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise RegressorFormatError(f"{where}: header config: malformed ({err})") from None
    # the layout from abstract shapes: nothing is initialised
    shapes = nnx.eval_shape(lambda: Regressor(config, rngs=nnx.Rngs(0)))
    graphdef, abstract = nnx.split(shapes)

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
    from .._io import load_npz_with_header

    arrays = load_npz_with_header(path, error=RegressorFormatError, what="pose regressor")
    return regressor_from_arrays(arrays, where=str(path))


def regressor_info(path) -> dict:
    """The ``info`` a file of :func:`save_regressor` was written with (no arrays read)."""
    from .._io import load_npz_header

    header = load_npz_header(path, error=RegressorFormatError, what="pose regressor")
    return dict(header.get("info", {}))
