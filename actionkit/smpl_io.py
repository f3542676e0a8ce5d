"""Load and save SMPL-format model files: ``.npz`` and the official ``.pkl``.

A model file is a dict of arrays in the SMPL layout (see
:data:`actionkit.body_model.MODEL_KEYS`): ``v_template [V, 3]``,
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
import zipfile
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import scipy.sparse

from ._io import atomic_open
from .body_model import ModelFormatError, SMPLModel

__all__ = [
    "SUFFIXES",
    "SMPLUnpicklingError",
    "load_model",
    "read_model_arrays",
    "save_model",
]

SUFFIXES = (".npz", ".pkl")
PICKLE_PROTOCOL = 2  # what the official files use; readable by any Python


class SMPLUnpicklingError(pickle.UnpicklingError):
    """A ``.pkl`` model file names a global that the SMPL loader does not admit."""


# --- stand-ins: what the unpickler builds instead of foreign objects --------------


class _StandIn:
    """Inert placeholder for a pickled object of an admitted foreign class.

    It runs nothing: it only records the constructor arguments and the pickled
    state, which are turned into NumPy / SciPy objects after unpickling.
    """

    source = "?"  # "module.name" of the class it stands for; set per subclass

    def __new__(cls, *args, **kwargs):
        obj = object.__new__(cls)
        obj.args, obj.state = args, None
        return obj

    def __init__(self, *args, **kwargs):  # pickle's REDUCE may call cls(*args)
        pass

    def __setstate__(self, state):  # pickle's BUILD: keep the state, apply nothing
        self.state = state

    def __repr__(self):
        return f"<stand-in for {self.source}>"


class _ChumpyStandIn(_StandIn):
    """Stands for any chumpy class; a plain ``Ch`` keeps its array in ``state['x']``."""


class _SparseStandIn(_StandIn):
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


# --- the callables a model pickle may name -----------------------------------------

# NumPy's own reconstructors, asked from NumPy itself: this finds them in
# numpy._core (NumPy 2) or numpy.core (NumPy 1) without importing numpy.core,
# which warns under NumPy 2.
_np_reconstruct = np.ndarray.__reduce__(np.zeros(1))[0]
_np_scalar = np.float64(0).__reduce__()[0]
_np_frombuffer = np.zeros(1).__reduce_ex__(5)[0]


def _reconstruct_ndarray(subtype, shape, dtype):
    # the only array class a model pickle can name is ndarray; refuse anything else
    if subtype is not np.ndarray:
        raise SMPLUnpicklingError(f"numpy _reconstruct: expected numpy.ndarray, got {subtype!r}")
    return _np_reconstruct(subtype, shape, dtype)


def _reconstructor(cls, base, state):
    """``copyreg._reconstructor`` limited to ``object.__new__`` of stand-ins.

    Protocol 0/1 pickles build plain-class instances with it; the real one calls
    ``base.__init__(obj, state)`` for any base, which could run code.
    """
    ok_cls = cls is object or (isinstance(cls, type) and issubclass(cls, _StandIn))
    if not (ok_cls and base is object and state is None):
        raise SMPLUnpicklingError(
            f"copyreg._reconstructor: only builds stand-ins from object, got "
            f"cls={cls!r}, base={base!r}, state={type(state).__name__}"
        )
    return cls.__new__(cls)


def _latin1_bytes(text, encoding="latin1"):
    # Python 3 writes bytes (the raw data of arrays) into protocol <= 2 pickles
    # as _codecs.encode(str, "latin1"); admit exactly that call
    if (
        not (isinstance(text, str) and isinstance(encoding, str))
        or encoding.lower().replace("-", "") != "latin1"
    ):
        raise SMPLUnpicklingError(
            f"_codecs.encode: only encodes text to latin1 bytes, got {type(text).__name__}, "
            f"{encoding!r}"
        )
    return text.encode("latin1")


def numpy_array_globals() -> dict[tuple[str, str], object]:
    """The globals a pickle of plain NumPy arrays names, mapped to safe callables.

    Arrays of every protocol (``_reconstruct`` builds only ``ndarray``), scalars,
    dtypes, and the latin1 bytes trick of protocol <= 2. Shared by the restricted
    unpicklers of this module and of :mod:`actionkit.motion.humanact12`.
    """
    table: dict[tuple[str, str], object] = {
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
        ("_codecs", "encode"): _latin1_bytes,
    }
    for core in ("numpy.core", "numpy._core"):  # NumPy 1 and NumPy 2 names
        table[(f"{core}.multiarray", "_reconstruct")] = _reconstruct_ndarray
        table[(f"{core}.multiarray", "scalar")] = _np_scalar
        table[(f"{core}.numeric", "_frombuffer")] = _np_frombuffer  # protocol 5 arrays
    return table


def _allowed_globals() -> dict[tuple[str, str], object]:
    table = numpy_array_globals()
    for builtins in ("__builtin__", "builtins"):  # Python 2 and Python 3 names
        table[(builtins, "object")] = object
        # chumpy's state holds a set (_dirty_vars); protocol 2 pickles build it by name
        table[(builtins, "set")] = set
        table[(builtins, "frozenset")] = frozenset
    for copyreg in ("copy_reg", "copyreg"):
        table[(copyreg, "_reconstructor")] = _reconstructor
    return table


_ALLOWED_GLOBALS = _allowed_globals()
_ALLOWED_TEXT = (
    "NumPy arrays and dtypes, scipy.sparse csc/csr/coo matrices, chumpy objects "
    "(read as inert stand-ins), copyreg._reconstructor, object, set and frozenset"
)


class _SMPLUnpickler(pickle.Unpickler):
    """Unpickler for SMPL model files that resolves only admitted globals.

    Every global a pickle names (``GLOBAL``, ``STACK_GLOBAL``, extension codes)
    goes through :meth:`find_class`, so the objects below are all a file can
    call: nothing is imported, chumpy included.
    """

    def __init__(self, file, path):
        super().__init__(file, encoding="latin1")  # Python 2 str -> latin1 keeps bytes
        self._path = path
        self._stand_ins: dict[tuple[str, str], type] = {}

    def find_class(self, module, name):
        key = (module, name)
        if key in _ALLOWED_GLOBALS:
            return _ALLOWED_GLOBALS[key]
        is_chumpy = module == "chumpy" or module.startswith("chumpy.")
        is_sparse = (module == "scipy.sparse" or module.startswith("scipy.sparse.")) and (
            name in _SPARSE_CLASSES
        )
        if is_chumpy or is_sparse:
            if key not in self._stand_ins:
                attrs = {"source": f"{module}.{name}"}
                if is_sparse:
                    attrs["format"], attrs["array_api"] = _SPARSE_CLASSES[name]
                base = _ChumpyStandIn if is_chumpy else _SparseStandIn
                self._stand_ins[key] = type(f"StandIn_{name}", (base,), attrs)
            return self._stand_ins[key]
        raise SMPLUnpicklingError(
            f"{self._path}: refused to load {module}.{name} from the pickle; an SMPL "
            f"model file may only hold {_ALLOWED_TEXT}"
        )

    def persistent_load(self, pid):
        raise SMPLUnpicklingError(f"{self._path}: refused a persistent id; model files have none")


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
                f"(state keys {sorted(map(str, state))}); only plain chumpy.Ch arrays can "
                "be read without chumpy: convert the file where chumpy works"
            )
        obj = state["x"]
        if not isinstance(obj, _ChumpyStandIn):
            return np.asarray(obj)
    raise ModelFormatError(f"{path}: {key}: chumpy objects nested too deep under 'x'")


def _sparse_to_matrix(obj, path, key):
    state = _state_dict(obj, path, key)
    shape = state.get("_shape", state.get("shape"))  # '_shape' since scipy 0.14
    need = ("data", "indices", "indptr") if obj.format != "coo" else ("data",)
    missing = [k for k in need if k not in state] + ([] if shape is not None else ["_shape"])
    if obj.format == "coo" and "coords" not in state and not {"row", "col"} <= set(state):
        missing.append("coords (or row and col)")
    if missing:
        raise ModelFormatError(
            f"{path}: {key}: pickled {obj.source} lacks {missing} "
            f"(state keys {sorted(map(str, state))})"
        )
    cls = getattr(scipy.sparse, f"{obj.format}_{'array' if obj.array_api else 'matrix'}")
    try:
        shape = tuple(int(n) for n in shape)
        data = np.asarray(state["data"])
        if obj.format == "coo":
            row, col = state["coords"] if "coords" in state else (state["row"], state["col"])
            return cls((data, (np.asarray(row), np.asarray(col))), shape=shape)
        return cls((data, np.asarray(state["indices"]), np.asarray(state["indptr"])), shape=shape)
    except (ValueError, TypeError) as err:
        raise ModelFormatError(
            f"{path}: {key}: pickled {obj.source} is inconsistent: {err}"
        ) from None


def _resolve(value, path, key):
    if isinstance(value, _ChumpyStandIn):
        return _chumpy_to_array(value, path, key)
    if isinstance(value, _SparseStandIn):
        return _sparse_to_matrix(value, path, key)
    return value


# --- reading -----------------------------------------------------------------------


def _read_npz(path: Path) -> dict:
    try:
        npz = np.load(path, allow_pickle=False)  # no pickled objects: no code runs
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as err:
        raise ModelFormatError(
            f"{path}: expected an .npz archive of SMPL arrays, could not read it ({err})"
        ) from None
    if not isinstance(npz, np.lib.npyio.NpzFile):  # a bare .npy renamed to .npz
        raise ModelFormatError(
            f"{path}: expected an .npz archive of SMPL arrays, got a single {type(npz).__name__}"
        )
    with npz:
        arrays = {}
        for key in npz.files:
            try:
                arrays[key] = npz[key]
            except (ValueError, OSError, zipfile.BadZipFile) as err:
                raise ModelFormatError(f"{path}: {key}: could not read the array ({err})") from None
    return arrays


# what garbage bytes make the unpickler raise (besides our refusals)
_NOT_A_PICKLE = (
    pickle.UnpicklingError, EOFError, ValueError, TypeError, KeyError, IndexError,
    AttributeError, OverflowError, RecursionError, MemoryError,
)  # fmt: skip


def _read_pkl(path: Path) -> dict:
    with open(path, "rb") as fh:
        try:
            obj = _SMPLUnpickler(fh, path).load()
        except SMPLUnpicklingError as err:
            if str(path) in str(err):
                raise
            raise SMPLUnpicklingError(f"{path}: {err}") from None
        except _NOT_A_PICKLE as err:  # truncated, or not a pickle at all
            raise ModelFormatError(
                f"{path}: expected a pickled dict of SMPL arrays, could not unpickle it "
                f"({type(err).__name__}: {err})"
            ) from None
    if not isinstance(obj, dict):
        raise ModelFormatError(
            f"{path}: expected a pickled dict of SMPL arrays, got a {type(obj).__name__}"
        )
    return {key: _resolve(value, path, key) for key, value in obj.items()}


def read_model_arrays(path) -> dict:
    """The raw arrays of an SMPL model file (``.npz`` or ``.pkl``).

    Returns a dict key -> ``np.ndarray`` as stored (dtype and shape kept); in a
    ``.pkl``, ``J_regressor`` stays a ``scipy.sparse`` matrix, chumpy arrays
    become ``np.ndarray`` and extra entries (``J``, ``bs_type``, ``bs_style``,
    ``J_regressor_prior``, ...) are kept as they are. Nothing is validated.

    Raises:
      FileNotFoundError: no file at ``path``.
      ModelFormatError: the file is not a model file (unknown suffix, not an
        archive / pickle of a dict, a chumpy object without an array, ...).
      SMPLUnpicklingError: a ``.pkl`` names a class that is not admitted.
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
    return _read_npz(path) if suffix == ".npz" else _read_pkl(path)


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
      or misshapen array, the key with the expected and received shape),
      SMPLUnpicklingError (see :func:`read_model_arrays`).
    """
    arrays = read_model_arrays(path)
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
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"path: expected a name ending in {' or '.join(SUFFIXES)}, got {path.name!r}"
        )
    arrays = model.to_arrays()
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
