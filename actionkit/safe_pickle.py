"""Read NumPy arrays out of untrusted pickles without running code or trusting bytes.

SMPL's official ``.pkl`` model files and ACTOR's HumanAct12 release are pickles,
and a pickle is a program: an ordinary ``pickle.load`` runs whatever callable
the file names. :class:`RestrictedUnpickler` runs none of them. It is a
subclass of Python's own opcode interpreter (``pickle._Unpickler``, the pure
Python one, because only that one lets every opcode be checked) in which

- a global resolves only through an allow-list; everything NumPy-shaped
  resolves to an *inert stand-in* or to a checking function of this module,
  never to a NumPy callable;
- an array is made by this module, from a shape, a numeric dtype and exactly
  ``prod(shape) * itemsize`` raw bytes, all checked first. Object, structured,
  string, datetime and void dtypes are refused, so no array can carry pointers
  taken from the file;
- ``BUILD`` (set an object's state) is refused on everything but a stand-in,
  so a file cannot overwrite attributes of an admitted function;
- set members and dict keys must be plain scalars (``str``, ``int``, ...), so a
  file cannot make hashing walk a shared-reference tuple bomb;
- every length the file declares (frames, bytes, strings) is checked against
  the bytes actually left in the file before anything is allocated.

Errors: refusals raise the reader's :class:`pickle.UnpicklingError` subclass;
a file that is not a well-formed pickle raises its ``ValueError`` subclass.
Both messages name the file. Used by :mod:`actionkit.body.smpl_io` and
:mod:`actionkit.motion.humanact12`.
"""

from __future__ import annotations

import os
import pickle
import re
import struct
from pathlib import Path

import numpy as np

__all__ = [
    "ALLOWED_KINDS",
    "MAX_PICKLE_BYTES",
    "RestrictedUnpickler",
    "StandIn",
    "numpy_array_globals",
]

MAX_PICKLE_BYTES = 4 * 2**30  # 4 GiB; SMPL-family pickles are 40-300 MB
MAX_ARRAY_DIMS = 32  # NumPy's own limit is 64
# bool, signed and unsigned ints, floats, complex: plain bytes, no pointers
ALLOWED_KINDS = frozenset("biufc")
_SCALARS = (str, bytes, int, float, bool, type(None))


class StandIn:
    """Inert placeholder for a pickled object of an admitted class.

    It runs nothing: it records the constructor arguments and, at ``BUILD``,
    the pickled state; readers turn it into NumPy / SciPy objects afterwards,
    after checking what it holds.
    """

    source = "?"  # "module.name" of the class it stands for; set per subclass

    def __new__(cls, *args, **kwargs):
        obj = object.__new__(cls)
        obj.args, obj.state, obj.built = args, None, False
        return obj

    def __init__(self, *args, **kwargs):  # pickle's REDUCE calls cls(*args)
        pass

    def __setstate__(self, state):  # pickle's BUILD: keep the state, apply nothing
        self.state, self.built = state, True

    def __repr__(self):
        return f"<stand-in for {self.source}>"


class _PendingArray(StandIn):
    """What ``numpy ... _reconstruct(ndarray, shape, typecode)`` makes: an array
    whose shape, dtype and bytes come with the following ``BUILD``."""

    source = "numpy.ndarray"


class _PendingDtype(StandIn):
    """What ``numpy.dtype(code, align, copy)`` makes; ``BUILD`` brings its byte order."""

    source = "numpy.dtype"


class _NdarrayName:
    """``numpy.ndarray`` as a pickle names it: only an argument of ``_reconstruct``."""

    def __new__(cls, *args, **kwargs):
        raise _Refused("numpy.ndarray: only numpy's _reconstruct may take it; it is never called")


# --- checks on what the file declares --------------------------------------------------


class _Refused(pickle.UnpicklingError, ValueError):
    """Raised inside the unpickler; the reader re-raises it with its own class and path."""


class _Malformed(ValueError):
    """A structural error in the pickle; re-raised as the reader's format error."""


def _dtype_from(code, byteorder="=") -> np.dtype:
    """A numeric dtype from a pickled type code like ``'f8'`` and a byte order."""
    if isinstance(code, bytes):
        code = code.decode("latin1")
    if not isinstance(code, str) or not re.fullmatch(r"[biufc]\d{1,2}", code):
        raise _Refused(
            f"numpy.dtype: only numeric type codes like 'f8', 'i4', 'b1' are admitted, "
            f"got {code!r:.40}"
        )
    try:
        dtype = np.dtype(code)
    except TypeError:
        raise _Refused(f"numpy.dtype: {code!r} is not a NumPy type code") from None
    if byteorder not in ("<", ">", "=", "|"):
        raise _Refused(f"numpy.dtype: byte order expected one of < > = |, got {byteorder!r:.20}")
    if byteorder in ("<", ">"):
        dtype = dtype.newbyteorder(byteorder)
    return _check_dtype(dtype)


def _check_dtype(dtype) -> np.dtype:
    if not isinstance(dtype, np.dtype):
        raise _Refused(f"expected a numpy dtype, got {type(dtype).__name__}")
    if dtype.kind not in ALLOWED_KINDS or dtype.fields is not None or dtype.subdtype is not None:
        raise _Refused(
            f"numpy dtype {dtype.str!r}: only plain numeric dtypes (bool, int, uint, float, "
            "complex) are admitted, no object, structured, string or datetime dtypes"
        )
    return dtype


def _build_dtype(pending: _PendingDtype) -> np.dtype:
    """Check a pending dtype's arguments and state, and make the real dtype."""
    args = pending.args
    if not 1 <= len(args) <= 3:
        raise _Refused(f"numpy.dtype: expected (code, align, copy), got {len(args)} arguments")
    _dtype_from(args[0])  # the type code first: it names what is wrong best
    state = pending.state
    byteorder = "="
    if state is not None:
        # (version, byteorder, subarray, names, fields, elsize, alignment, flags[, metadata])
        if not isinstance(state, tuple) or len(state) not in (8, 9):
            raise _Refused("numpy.dtype: expected an 8- or 9-item state tuple")
        _, byteorder, subarray, names, fields = state[:5]
        if subarray is not None or names is not None or fields is not None:
            raise _Refused("numpy.dtype: sub-arrays and fields (structured dtypes) are refused")
        if not all(isinstance(x, int) and -1 <= x <= 64 for x in state[5:7]):
            raise _Refused("numpy.dtype: element size and alignment must be plain")
        if state[7] not in (0, None) or (len(state) == 9 and state[8] is not None):
            raise _Refused("numpy.dtype: flags and metadata of numeric dtypes are 0 and None")
        if isinstance(byteorder, bytes):
            byteorder = byteorder.decode("latin1")
    return _dtype_from(args[0], byteorder)


def _as_dtype(value) -> np.dtype:
    if isinstance(value, _PendingDtype):
        return _build_dtype(value)  # a dtype pickled without a BUILD: native order
    return _check_dtype(value)


def _as_shape(shape, what: str) -> tuple[int, ...]:
    if not isinstance(shape, tuple | list) or len(shape) > MAX_ARRAY_DIMS:
        raise _Refused(f"{what}: expected a shape tuple of at most {MAX_ARRAY_DIMS} ints")
    if not all(type(n) is int and n >= 0 for n in shape):
        raise _Refused(f"{what}: expected non-negative int dimensions in the shape")
    return tuple(shape)


def _raw_bytes(data, what: str) -> bytes | bytearray:
    if isinstance(data, str):  # Python 2 str read as latin1: one char per byte
        try:
            return data.encode("latin1")
        except UnicodeEncodeError:
            raise _Refused(f"{what}: raw data holds characters beyond latin1") from None
    if isinstance(data, bytes | bytearray):
        return data
    # a list here is how NumPy pickles object arrays: refused
    raise _Refused(f"{what}: expected raw bytes for the array data, got {type(data).__name__}")


def _array_from_bytes(data, dtype: np.dtype, shape: tuple[int, ...], fortran: bool, what: str):
    count = 1
    for n in shape:
        count *= n  # Python ints: no overflow
    if count * dtype.itemsize != len(data):
        raise _Refused(
            f"{what}: shape {shape} of {dtype.str} needs {count * dtype.itemsize} bytes, "
            f"the file holds {len(data)}"
        )
    flat = np.frombuffer(data, dtype=dtype, count=count)
    return flat.reshape(shape, order="F" if fortran else "C").copy(order="K")


def _build_array(pending: _PendingArray) -> np.ndarray:
    state = pending.state
    # ndarray state: (version, shape, dtype, is_fortran, data); version-less 4-tuples too
    if isinstance(state, tuple) and len(state) == 5:
        state = state[1:]
    if not isinstance(state, tuple) or len(state) != 4:
        raise _Refused("numpy.ndarray: expected a (version, shape, dtype, fortran, data) state")
    shape, dtype, fortran, data = state
    shape = _as_shape(shape, "numpy.ndarray")
    dtype = _as_dtype(dtype)
    if not isinstance(fortran, bool | int):
        raise _Refused("numpy.ndarray: the Fortran-order flag must be a bool")
    return _array_from_bytes(_raw_bytes(data, "numpy.ndarray"), dtype, shape, bool(fortran),
                             "numpy.ndarray")  # fmt: skip


# --- the callables a NumPy pickle may name ---------------------------------------------


def _reconstruct(subtype, shape, typecode):
    # protocol <= 4 arrays: _reconstruct(ndarray, (0,), b'b'), then BUILD with the data
    if subtype is not _NdarrayName:
        raise _Refused(f"numpy _reconstruct: expected numpy.ndarray, got {subtype!r:.60}")
    return _PendingArray(shape, typecode)


def _scalar(dtype, data=None):
    dtype = _as_dtype(dtype)
    return _array_from_bytes(_raw_bytes(data, "numpy scalar"), dtype, (), False,
                             "numpy scalar")[()]  # fmt: skip


def _frombuffer(buffer, dtype, shape, order="C"):
    # protocol 5 arrays: _frombuffer(bytes-like, dtype, shape, order)
    if order not in ("C", "F"):
        raise _Refused(f"numpy _frombuffer: order expected 'C' or 'F', got {order!r:.10}")
    return _array_from_bytes(_raw_bytes(buffer, "numpy _frombuffer"), _as_dtype(dtype),
                             _as_shape(shape, "numpy _frombuffer"), order == "F",
                             "numpy _frombuffer")  # fmt: skip


def _latin1_bytes(text, encoding="latin1"):
    # Python 3 writes bytes into protocol <= 2 pickles as _codecs.encode(str, "latin1")
    if (
        not (isinstance(text, str) and isinstance(encoding, str))
        or encoding.lower().replace("-", "") != "latin1"
    ):
        raise _Refused(
            f"_codecs.encode: only encodes text to latin1 bytes, got {type(text).__name__}, "
            f"{encoding!r:.20}"
        )
    return text.encode("latin1")


def _empty_bytes(*args):
    # protocol <= 2 writes b"" as __builtin__.bytes() (e.g. the data of an empty array)
    if args:
        raise _Refused("bytes: only bytes() with no arguments is admitted")
    return b""


def _scalar_items(items, what: str):
    items = list(items) if isinstance(items, tuple | list | set | frozenset) else None
    if items is None or not all(isinstance(x, _SCALARS) for x in items):
        raise _Refused(f"{what}: members must be plain str / bytes / int / float / None")
    return items


def _make_set(items=()):
    return set(_scalar_items(items, "set"))


def _make_frozenset(items=()):
    return frozenset(_scalar_items(items, "frozenset"))


def _object_reconstructor(cls, base, state):
    """``copyreg._reconstructor`` limited to ``object.__new__`` of stand-ins.

    Protocol 0/1 pickles build plain-class instances with it; the real one calls
    ``base.__init__(obj, state)`` for any base, which could run code.
    """
    ok_cls = isinstance(cls, type) and issubclass(cls, StandIn)
    if not (ok_cls and base is object and state is None):
        raise _Refused(
            f"copyreg._reconstructor: only builds stand-ins from object, got "
            f"cls={cls!r:.60}, base={base!r:.60}, state={type(state).__name__}"
        )
    return cls.__new__(cls)


def numpy_array_globals() -> dict[tuple[str, str], object]:
    """The globals a pickle of plain NumPy arrays names, mapped to checking stand-ins.

    Arrays of every protocol, scalars, dtypes, and the latin1 bytes trick (and
    ``bytes()`` for empty data) of protocol <= 2, under NumPy 1 (``numpy.core``)
    and NumPy 2 (``numpy._core``) names. Nothing here is a NumPy callable.
    """
    table: dict[tuple[str, str], object] = {
        ("numpy", "ndarray"): _NdarrayName,
        ("numpy", "dtype"): _PendingDtype,
        ("_codecs", "encode"): _latin1_bytes,
        ("builtins", "bytes"): _empty_bytes,
        ("__builtin__", "bytes"): _empty_bytes,
    }
    for core in ("numpy.core", "numpy._core"):
        table[(f"{core}.multiarray", "_reconstruct")] = _reconstruct
        table[(f"{core}.multiarray", "scalar")] = _scalar
        table[(f"{core}.numeric", "_frombuffer")] = _frombuffer
    return table


def container_globals() -> dict[tuple[str, str], object]:
    """``object``, ``set``, ``frozenset`` and ``copyreg._reconstructor`` (Python 2 and 3
    names), in their checking forms: what pickles of plain classes and of chumpy need."""
    table: dict[tuple[str, str], object] = {}
    for builtins in ("__builtin__", "builtins"):
        table[(builtins, "object")] = object
        table[(builtins, "set")] = _make_set
        table[(builtins, "frozenset")] = _make_frozenset
    for copyreg in ("copy_reg", "copyreg"):
        table[(copyreg, "_reconstructor")] = _object_reconstructor
    return table


# --- the file: every declared length is checked against what is left ------------------


class _BoundedFile:
    """A binary file whose reads may not ask for more bytes than remain."""

    def __init__(self, fh, size: int):
        self._fh, self._size = fh, size

    def _left(self) -> int:
        return self._size - self._fh.tell()

    def _check(self, n: int) -> None:
        left = self._left()
        if n > left:
            raise _Malformed(f"the pickle declares {n} bytes where only {left} remain in the file")

    def read(self, n: int = -1) -> bytes:
        if n is not None and n >= 0:
            self._check(n)
        return self._fh.read(n)

    def readinto(self, buf) -> int:
        self._check(len(buf))
        return self._fh.readinto(buf)

    def readline(self) -> bytes:
        return self._fh.readline()  # a protocol-0 line is as long as its data, no longer


_Base = pickle._Unpickler  # the pure-Python interpreter: each opcode can be overridden


class RestrictedUnpickler(_Base):
    """Unpickler that admits only ``allowed`` globals and checks every opcode that
    could run code, build pointers, hash a bomb or allocate what the file declares.

    Subclasses set ``refused_error`` (an ``UnpicklingError`` subclass),
    ``format_error`` (a ``ValueError`` subclass) and ``allowed_text`` (what a file
    may hold, for messages), and may override :meth:`find_stand_in` for classes
    they read as stand-ins.
    """

    refused_error: type[pickle.UnpicklingError] = pickle.UnpicklingError
    format_error: type[ValueError] = ValueError
    allowed_text = "NumPy arrays"

    def __init__(self, fh, path, size: int, allowed: dict):
        super().__init__(_BoundedFile(fh, size), encoding="latin1")  # Python 2 str: bytes
        self._path = path
        self._allowed = allowed
        self.memo = _Memo()  # notes which keys hold a pending array or dtype

    # globals -------------------------------------------------------------------
    def find_class(self, module, name):
        if not (isinstance(module, str) and isinstance(name, str)):
            raise _Refused("a global must be named by strings")
        key = (module, name)
        if key in self._allowed:
            return self._allowed[key]
        found = self.find_stand_in(module, name)
        if found is not None:
            return found
        raise _Refused(
            f"refused to load {module}.{name} from the pickle; this file may only hold "
            f"{self.allowed_text}"
        )

    def find_stand_in(self, module: str, name: str):
        """A :class:`StandIn` subclass for ``module.name``, or ``None`` to refuse it."""
        return None

    def persistent_load(self, pid):
        raise _Refused("refused a persistent id; these files have none")

    # state: only stand-ins take it ----------------------------------------------
    def load_build(self):
        state = self.stack.pop()
        inst = self.stack[-1]
        if not isinstance(inst, StandIn):
            raise _Refused(f"refused to set the state of a {type(inst).__name__}")
        if inst.built:
            raise _Refused(f"{inst.source}: its state was set twice")
        inst.__setstate__(state)
        value = None
        if isinstance(inst, _PendingDtype):
            value = _build_dtype(inst)
        elif isinstance(inst, _PendingArray):
            value = _build_array(inst)
        if value is not None:  # the real object replaces the stand-in, on the stack and memo
            self.stack[-1] = value
            for k in self.memo.pending.pop(id(inst), ()):
                if self.memo.get(k) is inst:
                    self.memo[k] = value

    # hashing: only plain scalars --------------------------------------------------
    def _check_keys(self, items, what):
        for k in items:
            if not isinstance(k, _SCALARS):
                raise _Refused(f"{what}: keys must be str / bytes / int / float / None, "
                               f"got {type(k).__name__}")  # fmt: skip

    def load_setitem(self):
        self._check_keys([self.stack[-2]], "dict")
        super().load_setitem()

    # after a MARK the interpreter collects the marked items on a fresh ``self.stack``
    def load_setitems(self):
        self._check_keys(self.stack[::2], "dict")  # key, value, key, value, ...
        super().load_setitems()

    def load_dict(self):
        self._check_keys(self.stack[::2], "dict")
        super().load_dict()

    def load_additems(self):
        self._check_keys(self.stack, "set")
        super().load_additems()

    def load_frozenset(self):
        self._check_keys(self.stack, "frozenset")
        super().load_frozenset()

    # declared sizes ---------------------------------------------------------------
    def load_bytearray8(self):
        (n,) = struct.unpack("<Q", self.read(8))
        data = self.read(n)  # checked against the bytes left; no bytearray(n) first
        self.append(bytearray(data))

    def load_next_buffer(self):
        raise _Refused("refused out-of-band buffers; these files have none")

    dispatch = dict(_Base.dispatch)
    dispatch[pickle.BUILD[0]] = load_build
    dispatch[pickle.SETITEM[0]] = load_setitem
    dispatch[pickle.SETITEMS[0]] = load_setitems
    dispatch[pickle.DICT[0]] = load_dict
    dispatch[pickle.ADDITEMS[0]] = load_additems
    dispatch[pickle.FROZENSET[0]] = load_frozenset
    dispatch[pickle.BYTEARRAY8[0]] = load_bytearray8
    dispatch[pickle.NEXT_BUFFER[0]] = load_next_buffer


class _Memo(dict):
    """The unpickler's memo, noting under which keys a pending stand-in is stored,
    so that its real array or dtype can replace it there after ``BUILD``."""

    def __init__(self):
        super().__init__()
        self.pending: dict[int, list] = {}  # id(stand-in) -> memo keys

    def __setitem__(self, key, value):
        super().__setitem__(key, value)
        if isinstance(value, _PendingArray | _PendingDtype):
            self.pending.setdefault(id(value), []).append(key)


# what garbage bytes make the interpreter raise (besides the refusals above)
_NOT_A_PICKLE = (
    pickle.UnpicklingError, EOFError, ValueError, TypeError, KeyError, IndexError,
    AttributeError, OverflowError, RecursionError, MemoryError, struct.error,
    UnicodeDecodeError, _Malformed,
)  # fmt: skip


def restricted_load(path, unpickler_cls: type[RestrictedUnpickler], allowed: dict,
                    what: str, max_bytes: int = MAX_PICKLE_BYTES):  # fmt: skip
    """Unpickle ``path`` with ``unpickler_cls``; errors name the file.

    Raises ``unpickler_cls.refused_error`` for refused content and
    ``unpickler_cls.format_error`` for a file that is not a pickle of ``what``.
    """
    path = Path(path)
    refused, malformed = unpickler_cls.refused_error, unpickler_cls.format_error
    size = os.stat(path).st_size
    if size > max_bytes:
        raise malformed(f"{path}: {size} bytes is over the limit of {max_bytes} for {what}")
    with open(path, "rb") as fh:
        try:
            return unpickler_cls(fh, path, size, allowed).load()
        except _Refused as err:
            raise refused(f"{path}: {err}") from None
        except refused as err:
            raise refused(f"{path}: {err}" if str(path) not in str(err) else str(err)) from None
        except _Malformed as err:  # a declared length beyond the file
            raise malformed(f"{path}: expected {what}: {err}") from None
        except _NOT_A_PICKLE as err:  # truncated, or not a pickle at all
            if isinstance(err, malformed) and str(path) in str(err):
                raise
            raise malformed(
                f"{path}: expected {what}, could not unpickle it ({type(err).__name__}: "
                f"{str(err)[:300]})"
            ) from None
