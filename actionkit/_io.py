"""Atomic file writes: a reader never sees a half-written file.

Data goes to a temporary file in the target's folder, is flushed to disk, and
is renamed over the target (``os.replace`` is atomic on POSIX and Windows). An
exception or an interrupt (SIGINT, and SIGTERM where the caller turns it into
one) leaves the old file, or none, and no temp file. Only a hard kill (SIGKILL,
power loss) can leave a temporary behind; its name ``.NAME.PID.XXXX.tmpSUFFIX``
records the writing process, and :func:`remove_stale_temporaries` deletes those
whose process is gone.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np

# .NAME.PID.RANDOM.tmpSUFFIX, the names atomic_path gives its temporaries
_TEMP = re.compile(r"\.(?P<name>.+)\.(?P<pid>\d+)\.[^.]+\.tmp[^/]*\Z")
_OLD_TEMP = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp[^/]*\Z")  # before the pid was recorded


def _default_mode() -> int:
    # mkstemp makes 0600 files; a written file should get the usual 0666 & ~umask
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def new_temporary(path) -> Path:
    """An empty temporary file beside ``path``, named ``.NAME.PID.XXXX.tmpSUFFIX``.

    The suffix is kept, so writers that pick the format from the extension still do.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.{os.getpid()}.", suffix=f".tmp{path.suffix}", dir=path.parent
    )
    os.close(fd)
    return Path(tmp)


def commit_temporary(tmp, path) -> None:
    """Flush ``tmp`` to disk, give it the usual permissions and rename it over ``path``."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.chmod(tmp, _default_mode())
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success rename it to ``path``.

    For writers that want a file name rather than a file object
    (``np.savez``, ``fig.savefig``, ...).
    """
    tmp = new_temporary(path)
    try:
        yield tmp
        commit_temporary(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", **kwargs):
    """``open()`` for writing, made atomic (``mode`` is ``"w"`` or ``"wb"``)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"mode: expected 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temporaries(folder, *, recursive: bool = False, older_than_s: float = 86400.0):
    """Delete the temporaries of :func:`atomic_path` left in ``folder`` by killed writers.

    A temporary is stale when the process that wrote it no longer runs, or (for
    a folder shared between machines, where the pid means nothing) when it is
    older than ``older_than_s``. A live writer's temporary is left alone.
    Returns the paths removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    now = time.time()
    for path in folder.rglob(".*.tmp*") if recursive else folder.glob(".*.tmp*"):
        m = _TEMP.match(path.name)
        if m is None and not _OLD_TEMP.match(path.name):
            continue
        try:
            old = now - path.stat().st_mtime > older_than_s
            if old or m is None or not _alive(int(m["pid"])):
                path.unlink()
                removed.append(path)
        except FileNotFoundError:  # another cleaner got there first
            continue
    return removed


def save_npz_with_header(path, arrays: dict) -> Path:
    """Write ``arrays`` as ``.npz``, atomically; its ``"header"`` entry (JSON-able) goes in as
    the UTF-8 bytes of its JSON, under ``"header_json"`` (the kit's files hold no pickle)."""
    import json

    import numpy as np

    arrays = dict(arrays)
    header = json.dumps(arrays.pop("header"), allow_nan=False).encode()
    arrays["header_json"] = np.frombuffer(header, np.uint8)
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


FLOAT32_MAX = float(np.finfo(np.float32).max)


def as_float32(a, where: str, error: type[ValueError] = ValueError) -> np.ndarray:
    """``a`` (a float array read from a file) as float32, or ``error`` naming ``where``: its
    values finite and within float32's range, so a float64 file's 1e300 is refused, not
    turned into inf by the cast."""
    a = np.asarray(a)
    if a.dtype.kind != "f":
        raise error(f"{where}: expected floats, got dtype {a.dtype}")
    if not np.isfinite(a).all():
        raise error(f"{where}: expected finite values, got NaN or inf")
    if a.dtype.itemsize > 4 and a.size and float(np.abs(a).max()) > FLOAT32_MAX:
        raise error(f"{where}: expected values within float32's range (|x| <= {FLOAT32_MAX:.3g}), "
                    f"got {float(np.abs(a).max()):.3g}")  # fmt: skip
    return a.astype(np.float32)


MAX_HEADER_BYTES = 2**20  # a header is a config and some info: a megabyte is generous


def _header_json(npz, path, error, what: str):
    """The parsed ``header_json`` of an open :class:`~actionkit.safe_npz.NpzReader`: UTF-8,
    strict JSON (no NaN, no 5,000-digit number, nested at most 32 deep), an object."""
    from .schema import parse_json

    if "header_json" not in npz:
        raise error(f"{path}: header_json: missing; not a {what}")
    head = npz.header("header_json")
    if head.dtype != np.uint8 or head.ndim != 1 or head.shape[0] > MAX_HEADER_BYTES:
        raise error(f"{path}: header_json: expected uint8 bytes [N], N <= {MAX_HEADER_BYTES}, "
                    f"got {head.dtype} {list(head.shape)}")  # fmt: skip
    header = parse_json(npz.read("header_json").tobytes(), where=f"{path}: header_json",
                        error=error)  # fmt: skip
    if not isinstance(header, dict):
        raise error(f"{path}: header_json: expected a JSON object, got {type(header).__name__}")
    return header


def load_npz_with_header(path, *, error: type[Exception], what: str, keys=None) -> dict:
    """Read a file of :func:`save_npz_with_header`: its arrays plus ``"header"``, the parsed
    JSON. No pickle; every member's ``.npy`` header is checked before its bytes are read.

    ``error`` is the reader's format error, ``what`` names the kind of file in its messages
    ("not a pose prior"). ``keys`` names the arrays the format holds: a collection, or a
    function of the parsed header (which checks it, and so runs before any array is read).
    A member outside them is refused by name, and never inflated; a missing one is refused
    too. ``None`` reads every member. A missing file raises :class:`FileNotFoundError`.
    """
    from .safe_npz import NpzReader

    path = Path(path)
    with NpzReader(path, error=error) as npz:
        header = _header_json(npz, path, error, what)
        present = [k for k in npz.keys if k != "header_json"]
        if keys is not None:
            wanted = set(keys(header) if callable(keys) else keys)
            extra = sorted(set(present) - wanted)
            if extra:
                raise error(f"{path}: unexpected keys {extra[:5]}: not arrays of a {what} "
                            f"({len(extra)} such members, none read)")  # fmt: skip
            missing = sorted(wanted - set(present))
            if missing:
                raise error(f"{path}: {missing[0]}: missing ({len(missing)} arrays missing)")
        arrays = npz.read_all(present)
    arrays["header"] = header
    return arrays


def load_npz_header(path, *, error: type[Exception], what: str):
    """Only the parsed header of a file of :func:`save_npz_with_header` (no arrays read)."""
    from .safe_npz import NpzReader

    path = Path(path)
    with NpzReader(path, error=error) as npz:
        return _header_json(npz, path, error, what)


def write_json(path, doc) -> Path:
    """``doc`` as strict JSON (no NaN; one space indent), written atomically."""
    import json

    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    path = Path(path)
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


MAX_JSON_BYTES = 64 * 2**20  # the largest JSON file the kit reads: its records are ~1 MB


def read_json_file(path, *, error: type[ValueError] = ValueError,
                   max_bytes: int = MAX_JSON_BYTES):  # fmt: skip
    """The JSON value in the regular file ``path``, read strictly (UTF-8, no NaN, numbers of
    at most 40 characters, nested at most 32 deep; see :func:`actionkit.schema.parse_json`),
    or ``error`` naming the file. A FIFO or a device is refused before it is read; a
    missing file raises :class:`FileNotFoundError`."""
    from .safe_npz import open_regular
    from .schema import parse_json

    path = Path(path)
    with open_regular(path, error) as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > max_bytes:
            raise error(f"{path}: {size} bytes, over the limit of {max_bytes} for a JSON file")
        data = fh.read(max_bytes + 1)
    return parse_json(data, where=str(path), error=error)


def read_json_document(path, schema: str, *, error: type[ValueError] = ValueError) -> dict:
    """The JSON object in ``path`` whose ``"schema"`` is ``schema``; ``error`` (a ValueError)
    names the file and what is wrong (not a regular file, not UTF-8 or JSON, not an object,
    another schema)."""
    path = Path(path)
    doc = read_json_file(path, error=error)
    if not isinstance(doc, dict) or doc.get("schema") != schema:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise error(f"{path}: schema: expected {schema!r}, got {str(got)[:80]!r}")
    return doc


# --- arrays in JSON ----------------------------------------------------------------------
# {"dtype", "shape", "values"}: each float32 as the double it exactly is, so it reads back
# to the same bits (its repr does too; str() of a NumPy scalar follows print options)
ARRAY_KEYS = frozenset({"dtype", "shape", "values"})
MAX_JSON_ARRAY = 10_000_000  # numbers in one array: far above any the kit writes


def array_to_json(a) -> dict:
    """A NumPy array as ``{"dtype", "shape", "values"}`` (values flattened, C order)."""
    a = np.asarray(a)
    return {"dtype": str(a.dtype), "shape": list(a.shape), "values": a.ravel().tolist()}


def array_from_json(doc, where: str, dtypes=("float32", "float64", "int64")) -> np.ndarray:
    """The array :func:`array_to_json` wrote; a ValueError names ``where`` and what is wrong
    (another dtype, a shape that is not a list of sizes, a count that does not match it, a
    value that is not a finite number of the dtype's kind)."""
    if not isinstance(doc, dict) or set(doc) != ARRAY_KEYS:
        raise ValueError(f"{where}: expected an object with keys dtype, shape, values, "
                         f"got {str(doc)[:80]}")  # fmt: skip
    if doc["dtype"] not in dtypes:
        raise ValueError(f"{where}: dtype: expected one of {list(dtypes)}, got {doc['dtype']!r}")
    shape, values = doc["shape"], doc["values"]
    if not (isinstance(shape, list) and len(shape) <= 32
            and all(type(n) is int and 0 <= n <= MAX_JSON_ARRAY for n in shape)):  # fmt: skip
        raise ValueError(f"{where}: shape: expected a list of sizes, got {str(shape)[:80]}")
    size = math.prod(shape)
    if not isinstance(values, list) or len(values) != size or size > MAX_JSON_ARRAY:
        got = len(values) if isinstance(values, list) else type(values).__name__
        raise ValueError(f"{where}: values: expected a list of {size} numbers, got {got}")
    integer = np.dtype(doc["dtype"]).kind in "iu"
    kinds = (int,) if integer else (int, float)
    if not all(type(x) in kinds and (integer or math.isfinite(x)) for x in values):
        kind = "integers" if integer else "finite numbers"
        raise ValueError(f"{where}: values: expected {kind}")
    if integer:
        info = np.iinfo(doc["dtype"])
        if values and not (info.min <= min(values) and max(values) <= info.max):
            raise ValueError(f"{where}: values: outside {doc['dtype']}'s range")
        return np.asarray(values, doc["dtype"]).reshape(shape)
    out = np.asarray(values, np.float64)
    if doc["dtype"] == "float32" and np.any(np.abs(out) > np.finfo(np.float32).max):
        raise ValueError(f"{where}: values: outside float32's range")
    return out.astype(doc["dtype"]).reshape(shape)
