""".npz archives read with every declared size checked before anything is allocated.

``np.load`` on an ``.npz`` trusts the file: an array header may declare a
shape of 10^12 elements (allocated, then read), and a 2 MB archive may hold a
member that inflates to gigabytes, which is decompressed as soon as that key
is read. :class:`NpzReader` opens the archive with :mod:`zipfile`, parses each
member's ``.npy`` header with NumPy's own header reader, and only then, for the
keys asked for, checks

- the dtype: plain numeric (bool, int, uint, float, complex) unless a reader
  admits more; never object dtypes (no pickle is ever involved);
- the shape against ``max_bytes`` (per array) and against the member's size
  recorded in the archive;
- that the member holds exactly the bytes its header declares (the read stops
  there, so a deflate bomb is never inflated past the declared size, and the
  archive's CRC is checked).

Members that are not asked for are never decompressed. Errors are the
reader's ``error`` class (a ``ValueError``), naming the file, the key and the
limit. Used by the model loader (:mod:`actionkit.body.smpl_io`), the clip files
(:mod:`actionkit.motion.clip`) and the result cache (:mod:`actionkit.cache`).
"""

from __future__ import annotations

import dataclasses
import errno
import math
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["MAX_ARRAY_BYTES", "NUMERIC_KINDS", "ArrayHeader", "NpzFormatError", "NpzReader"]

MAX_ARRAY_BYTES = 2**31  # 2 GiB per array: SMPL-X's posedirs in float64 are 122 MB
MAX_MEMBERS = 10_000  # an archive of clips holds a few hundred arrays
NUMERIC_KINDS = frozenset("biufc")  # bool, int, uint, float, complex
_MAX_HEADER = 10_000  # bytes; NumPy's own default limit for a .npy header


class NpzFormatError(ValueError):
    """An ``.npz`` archive is malformed, or declares more than a limit allows."""


@dataclasses.dataclass(frozen=True)
class ArrayHeader:
    """What a member's ``.npy`` header declares, before any data is read."""

    shape: tuple[int, ...]
    dtype: np.dtype
    fortran_order: bool

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * self.dtype.itemsize


class NpzReader:
    """An ``.npz`` archive opened for checked reading (a context manager).

    Args:
      path: the archive.
      error: the exception class raised for malformed content (default
        :class:`NpzFormatError`); readers pass their own format error.
      kinds: dtype kinds admitted (default numeric; ``"U"`` admits text arrays).
      max_bytes: the largest array read, in bytes.
    """

    def __init__(self, path, *, error: type[ValueError] = NpzFormatError,
                 kinds=NUMERIC_KINDS, max_bytes: int = MAX_ARRAY_BYTES):  # fmt: skip
        self.path = Path(path)
        self.error, self.kinds, self.max_bytes = error, frozenset(kinds), max_bytes
        if not self.path.exists():
            raise FileNotFoundError(errno.ENOENT, "no such file", str(self.path))
        try:
            self._zip = zipfile.ZipFile(self.path)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
            raise error(
                f"{self.path}: expected an .npz archive, could not open it ({err})"
            ) from None
        infos = self._zip.infolist()
        if len(infos) > MAX_MEMBERS:
            self._zip.close()
            raise error(f"{self.path}: holds {len(infos)} members, over the limit of {MAX_MEMBERS}")
        self._members = {
            i.filename[: -len(".npy")]: i for i in infos if i.filename.endswith(".npy")
        }
        self._headers: dict[str, ArrayHeader] = {}

    def __enter__(self) -> NpzReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._zip.close()

    @property
    def keys(self) -> list[str]:
        """The array names in the archive (member names without ``.npy``)."""
        return list(self._members)

    def __contains__(self, key) -> bool:
        return key in self._members

    def _fail(self, key: str, what: str):
        return self.error(f"{self.path}: {key}: {what}")

    def header(self, key: str) -> ArrayHeader:
        """The declared shape and dtype of ``key``, checked against the limits."""
        if key in self._headers:
            return self._headers[key]
        if key not in self._members:
            raise KeyError(key)
        try:
            with self._zip.open(self._members[key]) as fh:
                head = self._read_header(fh, key)
        except (zipfile.BadZipFile, OSError, EOFError, ValueError) as err:
            if isinstance(err, self.error) and str(self.path) in str(err):
                raise
            raise self._fail(key, f"could not read the array header ({err})") from None
        self._headers[key] = head
        return head

    def _read_header(self, fh, key: str) -> ArrayHeader:
        fmt = np.lib.format
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fh, max_header_size=_MAX_HEADER)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(fh, max_header_size=_MAX_HEADER)
        else:  # 3.0 only adds utf-8 field names: structured dtypes, refused anyway
            raise self._fail(key, f"expected .npy format 1.0 or 2.0, got {version}")
        if dtype.hasobject or dtype.kind not in self.kinds or dtype.fields is not None:
            raise self._fail(
                key,
                f"expected a plain array of kind {''.join(sorted(self.kinds))}, got dtype "
                f"{dtype.str!r} (object and structured arrays are never read)",
            )
        head = ArrayHeader(tuple(int(n) for n in shape), dtype, bool(fortran))
        if head.nbytes > self.max_bytes:
            raise self._fail(
                key, f"declares shape {head.shape} of {dtype.str} = {head.nbytes} bytes, over "
                f"the limit of {self.max_bytes} bytes",
            )  # fmt: skip
        declared = self._members[key].file_size
        if head.nbytes > declared:
            raise self._fail(
                key, f"declares shape {head.shape} ({head.nbytes} bytes) but the archive "
                f"records a {declared}-byte member",
            )  # fmt: skip
        return head

    def read(self, key: str) -> np.ndarray:
        """The array ``key``: header checked first, exactly its bytes read."""
        head = self.header(key)
        out = np.empty(head.shape, head.dtype, order="F" if head.fortran_order else "C")
        try:
            with self._zip.open(self._members[key]) as fh:
                self._read_header(fh, key)  # skip past it, checked again
                # a byte view of the array's own memory: the data is read once, in place
                got = fh.readinto(out.reshape(-1, order="A").view(np.uint8)) if out.size else 0
                if got != head.nbytes:
                    raise self._fail(
                        key, f"holds {got} bytes of data, its header declares {head.nbytes}"
                    )
                if fh.read(1):  # also makes zipfile check the member's CRC
                    raise self._fail(key, "holds more data than its header declares")
        except (zipfile.BadZipFile, OSError, EOFError, ValueError) as err:
            if isinstance(err, self.error) and str(self.path) in str(err):
                raise
            raise self._fail(key, f"could not read the array ({err})") from None
        return out

    def read_all(self, keys=None) -> dict[str, np.ndarray]:
        """``{key: array}`` for ``keys`` (default: every member)."""
        return {k: self.read(k) for k in (self.keys if keys is None else keys)}
