"""The predictor's files: its parameters as arrays plus a JSON header (format, config,
free-form info), written atomically as ``.npz`` and read back without pickle, every array
checked against the config's shapes."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from flax import nnx

from ..nnx_files import merge_checked, state_arrays
from . import model as M

FORMAT = "actionkit-predictor-v1"
# readers and writers of this module's files: out of every fingerprint (actionkit.cache)
FILE_IO = "module"


def config_to_json(config: M.PredictorConfig) -> dict:
    return dataclasses.asdict(config)


def predictor_to_arrays(model: M.Predictor, info: Mapping | None = None) -> dict:
    """A flat dict of arrays plus a JSON-able ``"header"`` (format, config, info)."""
    out = {
        "header": {
            "format": FORMAT,
            "config": config_to_json(model.config),
            "info": dict(info or {}),
        }
    }
    out.update(state_arrays(model))
    return out


class PredictorFormatError(ValueError):
    """Not a predictor file, or a key missing, extra or of the wrong shape."""


def predictor_from_arrays(arrays: Mapping, where: str = "predictor") -> M.Predictor:
    """The inverse of :func:`predictor_to_arrays`, every array checked."""
    header = arrays.get("header")
    if not isinstance(header, Mapping) or header.get("format") != FORMAT:
        raise PredictorFormatError(f"{where}: not a predictor (no {FORMAT!r} header)")
    try:
        config = M.PredictorConfig(**header["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise PredictorFormatError(f"{where}: header config: malformed ({err})") from None
    graphdef, abstract = nnx.split(nnx.eval_shape(lambda: M.Predictor(config, rngs=nnx.Rngs(0))))

    def check(key, a, want):
        if a.shape != tuple(want.shape) or a.dtype.kind not in "fi" or not np.isfinite(a).all():
            raise PredictorFormatError(
                f"{where}: {key}: expected finite {list(want.shape)} "
                f"numbers, got {a.dtype} {list(a.shape)}"
            )

    return merge_checked(graphdef, abstract, arrays, check, where=where,
                         error=PredictorFormatError)  # fmt: skip


def save_predictor(model: M.Predictor, path, info: Mapping | None = None) -> Path:
    """Write ``model`` as ``.npz`` (arrays + JSON header), atomically."""
    from .._io import save_npz_with_header

    return save_npz_with_header(path, predictor_to_arrays(model, info))


def load_predictor(path) -> M.Predictor:
    """Read a file of :func:`save_predictor` (no pickle; checked)."""
    from .._io import load_npz_with_header

    arrays = load_npz_with_header(path, error=PredictorFormatError, what="predictor")
    return predictor_from_arrays(arrays, where=str(path))
