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

The archive must be a regular file (a FIFO or a device is refused before anything is
read). Its zip directory is checked before any member is inflated: no duplicate names, no
encrypted member or compression other than stored and deflated, every member inside the
file and declaring no more bytes than its compressed size can give. Members that are not
asked for are never decompressed. Errors are the
reader's ``error`` class (a ``ValueError``), naming the file, the key and the
limit. Used by the model loader (:mod:`actionkit.body.smpl_io`), the clip files
(:mod:`actionkit.motion.clip`) and the result cache (:mod:`actionkit.cache`).
"""

from __future__ import annotations

import collections
import dataclasses
import errno
import math
import os
import stat
import struct
import tokenize
import zipfile
import zlib
from pathlib import Path

import numpy as np

__all__ = ["MAX_ARRAY_BYTES", "NUMERIC_KINDS", "ArrayHeader", "NpzFormatError", "NpzReader",
           "open_regular"]

MAX_ARRAY_BYTES = 2**31  # 2 GiB per array: SMPL-X's posedirs in float64 are 122 MB
MAX_MEMBERS = 10_000  # an archive of clips holds a few hundred arrays
NUMERIC_KINDS = frozenset("biufc")  # bool, int, uint, float, complex
_MAX_HEADER = 10_000  # bytes; NumPy's own default limit for a .npy header
_MAX_NDIM = 32  # NumPy's own limit is 64; the kit's arrays have at most 5 axes
_MAX_DEFLATE_RATIO = 1032  # deflate's largest expansion: 258 bytes from 2 bits
# what zipfile and zlib raise on damaged archives (RuntimeError: an unreadable member)
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError,
               NotImplementedError, RuntimeError, struct.error, zlib.error,
               OverflowError)  # fmt: skip


def _file_kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return name
    return "not a regular file"


def open_regular(path, error: type[ValueError] = ValueError):
    """``path`` opened for binary reading, refused with ``error`` unless it is a regular file.

    Opened with ``O_NONBLOCK`` and checked with ``fstat`` on the descriptor: a FIFO cannot
    block the open, and what is checked is what is read (no race with a rename). A missing
    file raises :class:`FileNotFoundError`.
    """
    path = Path(path)
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise FileNotFoundError(errno.ENOENT, "no such file", str(path)) from None
    except IsADirectoryError:  # where the system refuses to open a directory at all
        raise error(f"{path}: expected a regular file, got a directory") from None
    except OSError as err:
        raise error(f"{path}: could not open it ({err.strerror})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise error(f"{path}: expected a regular file, got {_file_kind(mode)}")
    return os.fdopen(fd, "rb")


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
        fh = open_regular(self.path, error)
        self.size = os.fstat(fh.fileno()).st_size
        try:
            self._zip = zipfile.ZipFile(fh)
        except _ZIP_ERRORS as err:
            fh.close()
            raise error(
                f"{self.path}: expected an .npz archive, could not open it ({err})"
            ) from None
        self._fh = fh
        infos = self._zip.infolist()
        try:
            if len(infos) > MAX_MEMBERS:
                raise error(f"{self.path}: holds {len(infos)} members, over the limit of "
                            f"{MAX_MEMBERS}")  # fmt: skip
            seen = collections.Counter(i.filename for i in infos)
            twice = sorted(name for name, n in seen.items() if n > 1)
            if twice:
                raise error(f"{self.path}: {twice[0]}: the archive holds {seen[twice[0]]} members "
                            f"of this name; expected one")  # fmt: skip
            for info in infos:
                self._check_member(info)
        except BaseException:
            self.close()
            raise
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
        self._fh.close()

    def _check_member(self, info: zipfile.ZipInfo) -> None:
        """Refuse what the zip directory declares wrongly, before any member is inflated."""
        name = info.filename
        if info.flag_bits & 0x1:
            raise self.error(f"{self.path}: {name}: an encrypted member; expected plain or "
                             f"deflated data")  # fmt: skip
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise self.error(f"{self.path}: {name}: compression method {info.compress_type}; "
                             f"expected 0 (stored) or 8 (deflated)")  # fmt: skip
        if info.header_offset + info.compress_size > self.size:
            raise self.error(f"{self.path}: {name}: declares {info.compress_size} bytes at offset "
                             f"{info.header_offset}, past the end of the {self.size}-byte "
                             f"file")  # fmt: skip
        stored = info.compress_type == zipfile.ZIP_STORED
        most = info.compress_size if stored else _MAX_DEFLATE_RATIO * info.compress_size + 1024
        if info.file_size > most:
            raise self.error(f"{self.path}: {name}: declares {info.file_size} bytes from "
                             f"{info.compress_size} {'stored' if stored else 'deflated'} ones, "
                             f"more than that method can give")  # fmt: skip

    @property
    def keys(self) -> list[str]:
        """The array names in the archive (member names without ``.npy``)."""
        return list(self._members)

    def __contains__(self, key) -> bool:
        return key in self._members

    def deflated(self, key: str) -> bool:
        """Whether member ``key`` is stored deflated (``np.savez_compressed``), not plain."""
        return self._members[key].compress_type == zipfile.ZIP_DEFLATED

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
        except _ZIP_ERRORS as err:
            if isinstance(err, self.error) and str(self.path) in str(err):
                raise
            raise self._fail(key, f"could not read the array header ({err})") from None
        self._headers[key] = head
        return head

    def _read_header(self, fh, key: str) -> ArrayHeader:
        fmt = np.lib.format
        version = fmt.read_magic(fh)
        if version not in ((1, 0), (2, 0)):  # 3.0 only adds utf-8 field names: structured
            raise self._fail(key, f"expected .npy format 1.0 or 2.0, got {version}")
        read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        try:  # the header is a Python literal: malformed text fails in the parser's own ways
            shape, fortran, dtype = read(fh, max_header_size=_MAX_HEADER)
        except (SyntaxError, tokenize.TokenError, TypeError, ValueError, OverflowError,
                RecursionError, MemoryError, KeyError, IndexError,
                AttributeError) as err:  # fmt: skip
            raise self._fail(key, f"malformed .npy header ({type(err).__name__}: "
                                  f"{str(err)[:120]})") from None  # fmt: skip
        if len(shape) > _MAX_NDIM or any(n < 0 for n in shape):
            raise self._fail(key, f"declares shape {tuple(shape)[:8]}; expected at most "
                                  f"{_MAX_NDIM} sizes, none negative")  # fmt: skip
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
        try:
            out = np.empty(head.shape, head.dtype, order="F" if head.fortran_order else "C")
        except MemoryError:
            raise self._fail(key, f"could not allocate the {head.nbytes} bytes its header "
                                  f"declares") from None  # fmt: skip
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
        except _ZIP_ERRORS as err:
            if isinstance(err, self.error) and str(self.path) in str(err):
                raise
            raise self._fail(key, f"could not read the array ({err})") from None
        return out

    def read_all(self, keys=None) -> dict[str, np.ndarray]:
        """``{key: array}`` for ``keys`` (default: every member)."""
        return {k: self.read(k) for k in (self.keys if keys is None else keys)}
