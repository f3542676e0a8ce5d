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


def config_spec():
    """The layout of a predictor file's config (:mod:`actionkit.schema`): every width
    bounded well above the ``full`` preset's (1024 for θ)."""
    from .. import schema as S

    return S.dataclass_spec(M.PredictorConfig, {
        "theta_width": S.Int(1, 16_384), "beta_width": S.Int(1, 16_384),
        "camera_width": S.Int(1, 16_384), "key_width": S.Int(1, 16_384),
        "temporal": S.Str(choices=M.TEMPORALS), "conv_layers": S.Int(1, 64),
        "num_classes": S.Int(0, 10_000)})  # fmt: skip


def _checked_header(header, where: str) -> M.PredictorConfig:
    from ..nnx_files import check_header

    check_header(header, format=FORMAT, config_spec=config_spec(), where=where,
                 error=PredictorFormatError, what="predictor")  # fmt: skip
    try:
        return M.PredictorConfig(**header["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise PredictorFormatError(f"{where}: header config: malformed ({err})") from None


def _build(config: dict) -> M.Predictor:
    return M.Predictor(M.PredictorConfig(**config), rngs=nnx.Rngs(0))


def _layout(config: M.PredictorConfig, where: str):
    from ..nnx_files import abstract_module

    return abstract_module(_build, config_to_json(config), where=where,
                           error=PredictorFormatError)  # fmt: skip


def predictor_from_arrays(arrays: Mapping, where: str = "predictor",
                          layout=None) -> M.Predictor:  # fmt: skip
    """The inverse of :func:`predictor_to_arrays`, every array checked (``layout``: the
    abstract layout when the caller built it from this header already)."""
    if layout is None:
        layout = _layout(_checked_header(arrays.get("header"), where), where)
    graphdef, abstract = layout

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
    from ..nnx_files import read_model_arrays

    # the header checked, and the layout built abstractly, before any array is read
    arrays, layout = read_model_arrays(
        path, lambda header: _layout(_checked_header(header, str(path)), str(path)),
        error=PredictorFormatError, what="predictor")  # fmt: skip
    return predictor_from_arrays(arrays, where=str(path), layout=layout)
