"""Flax nnx modules as flat arrays plus a JSON header, and back, every array checked.

A trained model is stored as ``.npz`` (no pickle): one array per variable of the module's
state, keyed ``state/<path>``, and a ``"header"`` holding the file format, the config the
module is rebuilt from, and free-form info. The reader rebuilds an abstract module from the
config (no parameters are initialised) and checks every key, shape, dtype and value
against it before anything is merged.

Used by :mod:`actionkit.actor`. The file itself is read by
:func:`actionkit._io.load_npz_with_header`, which every reader of the kit's model files
shares; the regressor, the predictor and its classifiers parse their own headers and
configs, and share :func:`state_arrays` and :func:`merge_checked` with this module (each
with its own dtype rule and messages).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from flax import nnx


class ModuleFormatError(ValueError):
    """Not a file of the expected format, or a key missing, extra or malformed."""


def _flat_key(path) -> str:
    return "state/" + "/".join(str(p) for p in path)


def state_arrays(module: nnx.Module) -> dict[str, np.ndarray]:
    """The module's state as a flat dict of arrays keyed ``state/<path>``."""
    return {_flat_key(path): np.asarray(var.get_value())
            for path, var in nnx.to_flat_state(nnx.state(module))}  # fmt: skip


def merge_checked(graphdef, abstract, arrays: Mapping, check: Callable, *, where: str,
                  error: type[ValueError], missing: str = "missing",
                  ignore: tuple[str, ...] = ("header",)):  # fmt: skip
    """The module of ``graphdef`` with its state read from ``arrays`` (what
    :func:`state_arrays` gives), laid out as the abstract state ``abstract``.

    Every key of the layout must be present (else ``error("{where}: {key}: {missing}")``);
    ``check(key, array, want)`` vets each array against the abstract value ``want`` (and
    raises ``error`` naming ``where`` and the key); keys outside the layout other than
    ``ignore`` are refused. Arrays are cast to the layout's dtypes before merging.
    """
    flat, expected = [], set()
    for path, var in nnx.to_flat_state(abstract):
        key = _flat_key(path)
        expected.add(key)
        want = var.get_value()
        if key not in arrays:
            raise error(f"{where}: {key}: {missing}")
        a = np.asarray(arrays[key])
        check(key, a, want)
        flat.append((path, var.replace(jnp.asarray(a, want.dtype))))
    extra = sorted(k for k in arrays if k not in ignore and k not in expected)
    if extra:
        raise error(f"{where}: unexpected keys {extra[:5]}")
    return nnx.merge(graphdef, nnx.from_flat_state(flat))


def module_to_arrays(module: nnx.Module, *, format: str, config: Mapping,
                     info: Mapping | None = None) -> dict:  # fmt: skip
    """A flat dict of arrays plus a JSON-able ``"header"`` (format, config, info)."""
    out = {"header": {"format": format, "config": dict(config), "info": dict(info or {})}}
    out.update(state_arrays(module))
    return out


def module_from_arrays(arrays: Mapping, *, format: str, build: Callable[[dict], nnx.Module],
                       where: str = "module",
                       error: type[ValueError] = ModuleFormatError):  # fmt: skip
    """The inverse of :func:`module_to_arrays`.

    ``build(config)`` constructs the module from the header's config (it runs under
    :func:`nnx.eval_shape`, so no parameters are drawn); a config it rejects with
    ``TypeError``/``ValueError``/``KeyError`` is reported as malformed.
    Returns ``(module, header)``.
    """
    header = arrays.get("header")
    if not isinstance(header, Mapping) or header.get("format") != format:
        raise error(f"{where}: not a {format!r} file (its header names another format)")
    config = header.get("config")
    if not isinstance(config, Mapping):
        raise error(f"{where}: header config: expected a mapping, got {type(config).__name__}")
    try:
        graphdef, abstract = nnx.split(nnx.eval_shape(lambda: build(dict(config))))
    except (KeyError, TypeError, ValueError) as err:
        raise error(f"{where}: header config: malformed ({err})") from None

    def check(key, a, want):
        kind_ok = a.dtype.kind in ("fi" if jnp.issubdtype(want.dtype, jnp.floating) else "iub")
        if a.shape != tuple(want.shape) or not kind_ok or (
                a.dtype.kind == "f" and not np.isfinite(a).all()):  # fmt: skip
            raise error(
                f"{where}: {key}: expected finite {want.dtype} {list(want.shape)}, "
                f"got {a.dtype} {list(a.shape)}"
            )

    module = merge_checked(graphdef, abstract, arrays, check, where=where, error=error)
    return module, dict(header)


def save_module(path, module: nnx.Module, *, format: str, config: Mapping,
                info: Mapping | None = None) -> Path:  # fmt: skip
    """Write ``module`` as ``.npz`` (arrays + JSON header), atomically."""
    from ._io import save_npz_with_header

    arrays = module_to_arrays(module, format=format, config=config, info=info)
    return save_npz_with_header(path, arrays)


def load_module(path, *, format: str, build: Callable[[dict], nnx.Module],
                error: type[ValueError] = ModuleFormatError):  # fmt: skip
    """Read a file of :func:`save_module` (no pickle; checked). Returns ``(module, header)``."""
    from ._io import load_npz_with_header

    arrays = load_npz_with_header(path, error=error, what=f"{format!r} file")
    return module_from_arrays(arrays, format=format, build=build, where=str(path), error=error)
