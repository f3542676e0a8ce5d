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

import functools
import json
from collections.abc import Callable, Mapping
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from flax import nnx


class ModuleFormatError(ValueError):
    """Not a file of the expected format, or a key missing, extra or malformed."""


# format -> a function giving the actionkit.schema spec of its config; a module that owns
# a format registers it, so a reader that passes no spec still checks the bounds
CONFIG_SPECS: dict[str, Callable] = {}


def _config_spec(format: str, given):
    from . import schema as S

    if given is not None:
        return given
    if format in CONFIG_SPECS:
        return CONFIG_SPECS[format]()
    return S.Obj({}, extra=True)  # an unregistered format: its build() checks the config


def _flat_key(path) -> str:
    return "state/" + "/".join(str(p) for p in path)


def layout_keys(abstract) -> list[str]:
    """The keys of :func:`state_arrays` for an (abstract) state: what a file must hold."""
    return [_flat_key(path) for path, _ in nnx.to_flat_state(abstract)]


def _fits(a: np.ndarray, dtype) -> bool:
    """Whether every value of ``a`` survives the cast to ``dtype`` (no float overflow to
    inf, no integer wrap-around)."""
    dtype = np.dtype(dtype)
    if not a.size or a.dtype.kind == "b":
        return True
    if dtype.kind == "f" and a.dtype.kind == "f":
        largest = float(np.finfo(dtype).max)
        return a.dtype.itemsize <= dtype.itemsize or float(np.abs(a).max()) <= largest
    if dtype.kind in "iu" and a.dtype.kind in "iu":
        info = np.iinfo(dtype)
        return info.min <= int(a.min()) and int(a.max()) <= info.max
    return True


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
        if not _fits(a, want.dtype):
            raise error(f"{where}: {key}: values outside {np.dtype(want.dtype).name}'s range "
                        f"(the cast from {a.dtype} would overflow)")  # fmt: skip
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


def check_header(header, *, format: str, config_spec, where: str,
                 error: type[ValueError] = ModuleFormatError, what: str = "") -> dict:  # fmt: skip
    """``header`` checked: it names ``format``, its ``config`` fits ``config_spec`` (an
    :mod:`actionkit.schema` spec, whose bounds keep a forged config from building a
    billion layers), its ``info`` is any bounded JSON; no other key."""
    from . import schema as S

    if not isinstance(header, Mapping) or header.get("format") != format:
        got = header.get("format") if isinstance(header, Mapping) else None
        raise error(f"{where}: not a {what or repr(format) + ' file'} (its header names "
                    f"{str(got)[:80]!r}, expected {format!r})")  # fmt: skip
    spec = S.Obj({"format": S.Str(choices=(format,)), "config": config_spec,
                  "info": S.Dict(S.Json())})
    return S.check(dict(header), spec, where=where, error=error, path="header")


@functools.lru_cache(maxsize=16)
def _abstract(build, config_json: str):
    # tracing a model's initialisers takes ~1 s for the predictor: files of one config
    # (a figures run's seeds) share the layout; it is only read, never changed
    return nnx.split(nnx.eval_shape(lambda: build(json.loads(config_json))))


def abstract_module(build: Callable[[dict], nnx.Module], config: Mapping, *, where: str,
                    error: type[ValueError] = ModuleFormatError):  # fmt: skip
    """``(graphdef, abstract state)`` of ``build(config)`` under :func:`nnx.eval_shape`
    (nothing is initialised); a config ``build`` rejects is reported as malformed."""
    try:
        return _abstract(build, json.dumps(dict(config), sort_keys=True))
    except (KeyError, TypeError, ValueError) as err:
        raise error(f"{where}: header config: malformed ({err})") from None


def module_from_arrays(arrays: Mapping, *, format: str, build: Callable[[dict], nnx.Module],
                       where: str = "module", error: type[ValueError] = ModuleFormatError,
                       config_spec=None, layout=None):  # fmt: skip
    """The inverse of :func:`module_to_arrays`.

    ``build(config)`` constructs the module from the header's config (it runs under
    :func:`nnx.eval_shape`, so no parameters are drawn); ``config_spec`` (an
    :mod:`actionkit.schema` spec) checks the config first, bounds included; a config
    ``build`` rejects with ``TypeError``/``ValueError``/``KeyError`` is reported as
    malformed. ``layout``: the ``(graphdef, abstract)`` of :func:`abstract_module` when the
    caller has built it from this header already. Returns ``(module, header)``.
    """
    header = arrays.get("header")
    if layout is None:
        spec = _config_spec(format, config_spec)
        check_header(header, format=format, config_spec=spec, where=where, error=error)
        layout = abstract_module(build, header["config"], where=where, error=error)
    graphdef, abstract = layout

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
                error: type[ValueError] = ModuleFormatError, config_spec=None):  # fmt: skip
    """Read a file of :func:`save_module` (no pickle; checked). Returns ``(module, header)``.

    The header is checked (``config_spec``) and the layout built abstractly before any
    array is read; only the layout's arrays are read, and a member outside it is refused.
    """
    spec = _config_spec(format, config_spec)

    def layout_of(header):
        check_header(header, format=format, config_spec=spec, where=str(path), error=error)
        return abstract_module(build, header["config"], where=str(path), error=error)

    arrays, layout = read_model_arrays(path, layout_of, error=error, what=f"{format!r} file")
    return module_from_arrays(arrays, format=format, build=build, where=str(path), error=error,
                              layout=layout)  # fmt: skip


def read_model_arrays(path, layout_of: Callable, *, error: type[ValueError], what: str):
    """``(arrays, layout)`` of a model file of :func:`actionkit._io.save_npz_with_header`.

    ``layout_of(header)`` checks the parsed header and returns the ``(graphdef, abstract)``
    its config builds; it runs before any array is read, and only the layout's arrays are
    read (any other member is refused by name, never inflated).
    """
    from ._io import load_npz_with_header

    layout = []

    def keys(header):
        layout.append(layout_of(header))
        return layout_keys(layout[0][1])

    arrays = load_npz_with_header(path, error=error, what=what, keys=keys)
    return arrays, layout[0]
