"""Load and save SMPL-format model files: ``.npz`` and the official ``.pkl``.

A model file is a dict of arrays in the SMPL layout (see
:data:`actionkit.body.smpl.MODEL_KEYS`): ``v_template [V, 3]``,
``shapedirs [V, 3, S]``, ``posedirs [V, 3, 207]``, ``J_regressor [24, V]``,
``weights [V, 24]``, ``kintree_table [2, 24]``, ``f [F, 3]``; official files
add ``J [24, 3]`` (rest joints), ``bs_type`` and ``bs_style``.

The official ``.pkl`` files are Python 2 pickles whose arrays are *chumpy*
objects, and chumpy no longer imports with NumPy >= 1.24. They are read here
without chumpy by a restricted unpickler: it admits only NumPy arrays, a few
SciPy sparse matrix classes and inert stand-ins for chumpy classes, and it
refuses every other global, so a ``.pkl`` cannot run code while it loads.

Taught in ``notebooks/00_smpl_forward.ipynb``.
"""

from __future__ import annotations

import errno
import pickle
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import scipy.sparse

from .._io import atomic_open
from ..safe_npz import NpzReader
from ..safe_pickle import (
    RestrictedUnpickler,
    StandIn,
    container_globals,
    numpy_array_globals,
    restricted_load,
)
from .smpl import (
    MODEL_KEYS,
    ModelFormatError,
    SMPLModel,
    validate_model_arrays,
    validate_model_layout,
)

__all__ = [
    "SUFFIXES",
    "SMPLUnpicklingError",
    "load_model",
    "read_model_arrays",
    "save_model",
]

SUFFIXES = (".npz", ".pkl")
PICKLE_PROTOCOL = 2  # what the official files use; readable by any Python


class SMPLUnpicklingError(pickle.UnpicklingError, ValueError):
    """A ``.pkl`` model file names a global, or holds content, that the SMPL loader does
    not admit (also a ``ValueError``: a bad file, like every loader error)."""


# --- stand-ins: what the unpickler builds instead of foreign objects --------------


class _ChumpyStandIn(StandIn):
    """Stands for any chumpy class; a plain ``Ch`` keeps its array in ``state['x']``."""


class _SparseStandIn(StandIn):
    """Stands for a scipy.sparse matrix; its state holds ``data``, ``indices``, ..."""

    format = "?"  # "csc", "csr" or "coo"
    array_api = False  # True for scipy's *_array classes (vs *_matrix)


# scipy.sparse class name -> (format, is a *_array class); formats whose pickled
# state we know how to rebuild from public constructor arguments
_SPARSE_CLASSES = {
    f"{fmt}_{kind}": (fmt, kind == "array")
    for fmt in ("csc", "csr", "coo")
    for kind in ("matrix", "array")
}
MAX_SPARSE_DENSE = 2**28  # elements of a sparse matrix once densified (24 x 10^7 joints x V)

_ALLOWED_GLOBALS = {**numpy_array_globals(), **container_globals()}
_ALLOWED_TEXT = (
    "NumPy arrays of numeric dtypes, scipy.sparse csc/csr/coo matrices, chumpy objects "
    "(read as inert stand-ins), copyreg._reconstructor, object, set and frozenset"
)


class _SMPLUnpickler(RestrictedUnpickler):
    """The restricted unpickler (:mod:`actionkit.safe_pickle`) plus inert stand-ins
    for chumpy classes and scipy.sparse matrices; nothing is imported, chumpy included."""

    refused_error = SMPLUnpicklingError
    format_error = ModelFormatError
    allowed_text = _ALLOWED_TEXT

    def __init__(self, *args):
        super().__init__(*args)
        self._stand_ins: dict[tuple[str, str], type] = {}

    def find_stand_in(self, module, name):
        key = (module, name)
        is_chumpy = module == "chumpy" or module.startswith("chumpy.")
        is_sparse = (module == "scipy.sparse" or module.startswith("scipy.sparse.")) and (
            name in _SPARSE_CLASSES
        )
        if not (is_chumpy or is_sparse):
            return None
        if key not in self._stand_ins:
            attrs = {"source": f"{module}.{name}"}
            if is_sparse:
                attrs["format"], attrs["array_api"] = _SPARSE_CLASSES[name]
            base = _ChumpyStandIn if is_chumpy else _SparseStandIn
            self._stand_ins[key] = type(f"StandIn_{name}", (base,), attrs)
        return self._stand_ins[key]


# --- stand-ins -> arrays -----------------------------------------------------------


def _state_dict(obj, path, key) -> dict:
    state = obj.state
    # pickle passes (dict_state, slot_state) for classes with __slots__
    if (
        isinstance(state, tuple)
        and len(state) == 2
        and all(isinstance(part, dict | None) for part in state)
    ):
        state = {**(state[0] or {}), **(state[1] or {})}
    if not isinstance(state, dict):
        raise ModelFormatError(
            f"{path}: {key}: expected the pickled state of {obj.source} to be a dict, "
            f"got {type(state).__name__}"
        )
    return state


def _chumpy_to_array(obj, path, key) -> np.ndarray:
    # a plain chumpy.Ch keeps its value in 'x'; operator nodes (ch_ops.add, ...)
    # only hold their operands and would need chumpy to evaluate
    for _ in range(100):  # Ch(x=Ch(...)) nests; stop on a cycle
        state = _state_dict(obj, path, key)
        if "x" not in state:
            raise ModelFormatError(
                f"{path}: {key}: a chumpy {obj.source} object without an array under 'x' "
                f"(state keys {sorted(map(str, state))[:20]}); only plain chumpy.Ch arrays "
                "can be read without chumpy: convert the file where chumpy works"
            )
        obj = state["x"]
        if isinstance(obj, np.ndarray):
            return obj
        if not isinstance(obj, _ChumpyStandIn):
            raise ModelFormatError(
                f"{path}: {key}: expected a NumPy array under a chumpy object's 'x', "
                f"got {type(obj).__name__}"
            )
    raise ModelFormatError(f"{path}: {key}: chumpy objects nested too deep under 'x'")


def _index_array(value, path, key, part) -> np.ndarray:
    if not (isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype.kind in "iu"):
        got = (
            f"{value.dtype} {value.shape}"
            if isinstance(value, np.ndarray)
            else type(value).__name__
        )
        raise ModelFormatError(
            f"{path}: {key}: sparse {part}: expected a 1-D integer array, got {got}"
        )
    return value.astype(np.int64)


def _sparse_to_matrix(obj, path, key):
    """Rebuild a pickled scipy.sparse matrix after checking its structure and bounds.

    scipy's constructors do not check index bounds, and ``toarray()`` then writes
    out of bounds: every index is checked here first.
    """
    state = _state_dict(obj, path, key)
    shape = state.get("_shape", state.get("shape"))  # '_shape' since scipy 0.14
    need = ("data", "indices", "indptr") if obj.format != "coo" else ("data",)
    missing = [k for k in need if k not in state] + ([] if shape is not None else ["_shape"])
    if obj.format == "coo" and "coords" not in state and not {"row", "col"} <= set(state):
        missing.append("coords (or row and col)")
    if missing:
        raise ModelFormatError(
            f"{path}: {key}: pickled {obj.source} lacks {missing} "
            f"(state keys {sorted(map(str, state))[:20]})"
        )
    fail = lambda what: ModelFormatError(f"{path}: {key}: pickled {obj.source}: {what}")  # noqa: E731
    if not (isinstance(shape, tuple | list) and len(shape) == 2
            and all(type(n) is int and n >= 0 for n in shape)):  # fmt: skip
        raise fail(f"expected a shape of two non-negative ints, got {type(shape).__name__}")
    rows, cols = shape
    if rows * cols > MAX_SPARSE_DENSE:
        raise fail(
            f"shape {rows} x {cols} is over the limit of {MAX_SPARSE_DENSE} elements once dense"
        )
    data = state["data"]
    if not (isinstance(data, np.ndarray) and data.ndim == 1 and data.dtype.kind in "biuf"):
        raise fail("data: expected a 1-D numeric array")
    cls = getattr(scipy.sparse, f"{obj.format}_{'array' if obj.array_api else 'matrix'}")
    if obj.format == "coo":
        row, col = state["coords"] if "coords" in state else (state["row"], state["col"])
        row = _index_array(row, path, key, "row")
        col = _index_array(col, path, key, "col")
        if not len(row) == len(col) == len(data):
            raise fail(f"row, col and data differ in length ({len(row)}, {len(col)}, {len(data)})")
        for name, idx, n in (("row", row, rows), ("col", col, cols)):
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise fail(f"{name} indices expected in [0, {n}), got [{idx.min()}, {idx.max()}]")
        return cls((data, (row, col)), shape=(rows, cols))
    indices = _index_array(state["indices"], path, key, "indices")
    indptr = _index_array(state["indptr"], path, key, "indptr")
    major, minor = (cols, rows) if obj.format == "csc" else (rows, cols)
    if len(indptr) != major + 1:
        raise fail(f"indptr: expected {major + 1} entries, got {len(indptr)}")
    if indptr[0] != 0 or np.any(np.diff(indptr) < 0) or indptr[-1] != len(indices):
        raise fail(f"indptr: expected 0 ... {len(indices)}, non-decreasing")
    if len(data) != len(indices):
        raise fail(f"data and indices differ in length ({len(data)}, {len(indices)})")
    if indices.size and (indices.min() < 0 or indices.max() >= minor):
        raise fail(f"indices expected in [0, {minor}), got [{indices.min()}, {indices.max()}]")
    return cls((data, indices, indptr), shape=(rows, cols))


def _resolve(value, path, key):
    if isinstance(value, _ChumpyStandIn):
        return _chumpy_to_array(value, path, key)
    if isinstance(value, _SparseStandIn):
        return _sparse_to_matrix(value, path, key)
    if isinstance(value, StandIn):  # an array or dtype whose state never came
        raise ModelFormatError(f"{path}: {key}: a {value.source} without its data")
    return value


# --- reading -----------------------------------------------------------------------


def _read_npz(path: Path, keys) -> dict:
    """Only ``keys`` are read (all members for ``None``), each header checked first;
    for a model (``keys`` covering MODEL_KEYS) the whole layout is checked before any data."""
    with NpzReader(path, error=ModelFormatError) as npz:
        if not npz.keys:  # e.g. a bare .npy renamed to .npz (not a zip at all fails above)
            raise ModelFormatError(f"{path}: expected an .npz archive of SMPL arrays, it has none")
        wanted = npz.keys if keys is None else [k for k in keys if k in npz]
        headers = {k: npz.header(k) for k in wanted}
        if set(MODEL_KEYS) <= set(keys or ()):
            try:
                validate_model_layout(headers)
            except ModelFormatError as err:
                raise ModelFormatError(f"{path}: {err}") from None
        return {k: npz.read(k) for k in wanted}


def _read_pkl(path: Path, keys) -> dict:
    obj = restricted_load(path, _SMPLUnpickler, _ALLOWED_GLOBALS, "a pickled dict of SMPL arrays")
    if not isinstance(obj, dict):
        raise ModelFormatError(
            f"{path}: expected a pickled dict of SMPL arrays, got a {type(obj).__name__}"
        )
    wanted = obj if keys is None else [k for k in keys if k in obj]
    return {key: _resolve(obj[key], path, key) for key in wanted}


def read_model_arrays(path, keys=None) -> dict:
    """The raw arrays of an SMPL model file (``.npz`` or ``.pkl``).

    Args:
      path: the file.
      keys: the entries to return (those present); ``None`` for all of them.
        From an ``.npz`` only these are read.

    Returns a dict key -> ``np.ndarray`` as stored (dtype and shape kept); in a
    ``.pkl``, ``J_regressor`` stays a ``scipy.sparse`` matrix (its indices
    checked), chumpy arrays become ``np.ndarray`` and extra entries (``J``,
    ``bs_type``, ``bs_style``, ``J_regressor_prior``, ...) are kept as they are.
    Arrays are numeric only; values are not validated here (:func:`load_model` does).

    Raises:
      FileNotFoundError: no file at ``path``.
      ModelFormatError: the file is not a model file (unknown suffix, not an
        archive / pickle of a dict, a chumpy object without an array, a sparse
        matrix with bad indices, a size over a limit, ...).
      SMPLUnpicklingError: a ``.pkl`` names a class or holds content that is not admitted.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ModelFormatError(
            f"{path}: expected an SMPL model file ending in {' or '.join(SUFFIXES)}, "
            f"got suffix {path.suffix!r}"
        )
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, "no SMPL model file here", str(path))
    keys = None if keys is None else list(keys)
    return _read_npz(path, keys) if suffix == ".npz" else _read_pkl(path, keys)


def load_model(path, dtype=jnp.float32) -> SMPLModel:
    """Load an SMPL-format model file (``.npz`` or official ``.pkl``).

    Args:
      path: the file; ``.pkl`` files may hold chumpy arrays (chumpy not needed).
      dtype: float dtype of the model's arrays (faces are always int32).

    Returns:
      :class:`SMPLModel` with ``v_template [V, 3]``, ``shapedirs [V, 3, S]``,
      ``posedirs [V, 3, 207]``, ``J_regressor [24, V]`` (dense),
      ``weights [V, 24]``, ``faces [F, 3]`` and 24 ``parents``.

    Raises:
      FileNotFoundError, ModelFormatError (naming the file and, for a missing
      or misshapen array, the key with the expected and received shape; for
      non-finite values, a fractional joint index or a size over a limit, the
      key and the value or limit), SMPLUnpicklingError (see :func:`read_model_arrays`).
    """
    arrays = read_model_arrays(path, keys=MODEL_KEYS)
    try:
        return SMPLModel.from_arrays(arrays, dtype=dtype)
    except ModelFormatError as err:
        raise ModelFormatError(f"{path}: {err}") from None


# --- writing -----------------------------------------------------------------------


def save_model(model: SMPLModel, path) -> Path:
    """Write ``model`` in the SMPL file layout to ``path`` (``.npz`` or ``.pkl``).

    Keys: ``v_template [V, 3]``, ``shapedirs [V, 3, S]``, ``posedirs [V, 3, 207]``,
    ``J_regressor [24, V]``, ``weights [V, 24]``, ``kintree_table [2, 24]``
    (root parent ``2**32 - 1``), ``f [F, 3]`` (uint32) and ``J [24, 3]``, the
    rest joints ``J_regressor @ v_template``, in the model's float dtype.

    ``.npz`` is uncompressed ``np.savez`` (``J_regressor`` dense). ``.pkl`` is
    a protocol-2 pickle of a dict of plain NumPy arrays, ``J_regressor`` as a
    ``scipy.sparse.csc_matrix`` and ``bs_type``/``bs_style`` strings, like the
    official files but without chumpy; it loads with :func:`load_model` and
    with ``pickle.load(f, encoding="latin1")``. The write is atomic. Loading
    the file back gives bit-identical arrays (up to the sign of zeros in
    ``J_regressor`` in a ``.pkl``, which the sparse matrix does not keep).

    Returns:
      ``path`` as a :class:`~pathlib.Path`.

    Raises:
      ModelFormatError: the model is one :func:`load_model` would refuse
        (non-finite values, ...); nothing is written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"path: expected a name ending in {' or '.join(SUFFIXES)}, got {path.name!r}"
        )
    arrays = model.to_arrays()
    try:  # refuse to write what load_model would refuse to read
        validate_model_arrays(arrays, dtype=model.dtype)
    except ModelFormatError as err:
        raise ModelFormatError(f"model: {err}; nothing was written to {path}") from None
    # official files carry the template's rest joints; readers such as smplx ignore them
    arrays["J"] = arrays["J_regressor"] @ arrays["v_template"]
    if suffix == ".npz":
        # a file object, not a name: np.savez would append ".npz" to "x.NPZ"
        with atomic_open(path, "wb") as fh:
            np.savez(fh, **arrays)
    else:
        arrays["J_regressor"] = scipy.sparse.csc_matrix(arrays["J_regressor"])
        arrays["bs_type"], arrays["bs_style"] = "lrotmin", "lbs"  # as the official files say
        with atomic_open(path, "wb") as fh:
            pickle.dump(arrays, fh, protocol=PICKLE_PROTOCOL)
    return path
