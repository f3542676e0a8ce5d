"""The PLY scan: the header read and bounded (``MAX_PLY_HEADER_BYTES``, ``MAX_VERTICES``,
``MAX_FACES``, ``MAX_LIST_LENGTH``, read from :mod:`actionkit.viz.export` at call time), then
the ASCII or binary body checked to hold exactly the rows, values and in-range face indices
the header declares, before trimesh parses it. Refusals are :class:`MeshFormatError`."""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from .. import export  # the limits, read at call time: a user (or a test) may change them
from ._common import _clip, _Declared, _refuse

# the property types trimesh reads (the PLY specification's and common aliases)
_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "int64": "i8",
    "uint64": "u8",
    "float16": "f2",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_END_HEADER = re.compile(rb"(?:^|\n)end_header[ \t\r]*\n")
_ASCII_BLOCK = 1 << 16  # ascii rows checked at once: bounds the temporary token lists


@dataclasses.dataclass
class _PlyProperty:
    name: str
    dtype: np.dtype
    count_dtype: np.dtype | None = None  # a list property's length type; None: a scalar


@dataclasses.dataclass
class _PlyElement:
    name: str
    count: int
    properties: list

    def corners(self) -> _PlyProperty | None:
        """A face element's vertex index list, by the names trimesh looks for (or its only
        list); None for other elements."""
        lists = [p for p in self.properties if p.count_dtype is not None]
        named = [p for p in lists if p.name in ("vertex_indices", "vertex_index")]
        return (named or lists or [None])[0] if self.name == "face" else None


def _scan_ply(data: bytes, path) -> _Declared:
    """Read the header, bound its counts, and check the body holds exactly what it declares."""
    endian, elements, body = _ply_header(data, path)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    names = [p.name for p in vertex.properties] if vertex else []
    if vertex is None or vertex.count == 0 or not {"x", "y", "z"} <= set(names):
        raise _refuse(
            path,
            "a 'vertex' element with rows and x, y, z properties",
            f"{vertex.count if vertex else 'no'} rows of {names}",
        )
    face = next((e for e in elements if e.name == "face" and e.count), None)
    corners = face.corners() if face else None
    if face and (corners is None or corners.dtype.kind == "f"):
        got = f"a {corners.dtype.name} list" if corners else "no list"
        raise _refuse(path, "a list of integer vertex indices in element 'face'", got)
    if endian is None:
        triangles = _ply_ascii_body(data, body, elements, path)
    else:
        triangles = _ply_binary_body(data, body, endian, elements, vertex.count, path)
    return _Declared(vertices=vertex.count, triangles=triangles)


def _ply_header(data: bytes, path):
    """``(endian, or None for ascii; [_PlyElement]; where the body starts)``."""
    if not data.startswith(b"ply"):
        raise _refuse(path, "a PLY file starting with 'ply'", _clip(data, 16))
    end = _END_HEADER.search(data, 0, export.MAX_PLY_HEADER_BYTES)
    if end is None:
        raise _refuse(
            path,
            f"an 'end_header' line within MAX_PLY_HEADER_BYTES = "
            f"{export.MAX_PLY_HEADER_BYTES} bytes",
            "none",
        )
    try:
        lines = [line.split() for line in data[: end.start()].decode("ascii").split("\n")]
    except UnicodeDecodeError as err:
        raise _refuse(
            path, "an ASCII header", f"byte {err.object[err.start]:#x} at offset {err.start}"
        ) from None
    if (
        lines[0] != ["ply"]
        or len(lines) < 2
        or len(lines[1]) != 3
        or lines[1][0] != "format"
        or lines[1][1] not in _PLY_FORMATS
        or lines[1][2] != "1.0"
    ):
        raise _refuse(
            path,
            "'ply' then 'format ascii|binary_little_endian|binary_big_endian 1.0'",
            _clip(" / ".join(" ".join(t) for t in lines[:2])),
        )
    elements = []
    for number, tokens in enumerate(lines[2:], 3):
        where = f"header line {number}"
        if not tokens or tokens[0] in ("comment", "obj_info"):
            continue
        if tokens[0] == "element":
            elements.append(_ply_element(tokens, elements, where, path))
        elif tokens[0] == "property" and elements:
            prop = _ply_property(tokens, where, path)
            if prop.name in {p.name for p in elements[-1].properties}:
                raise _refuse(path, "each property once", f"{prop.name!r} again", where)
            elements[-1].properties.append(prop)
        else:
            raise _refuse(
                path,
                "'element', 'property' (after an element) or 'comment'",
                _clip(" ".join(tokens)),
                where,
            )
    return _PLY_FORMATS[lines[1][1]], elements, end.end()


def _ply_element(tokens, elements, where: str, path) -> _PlyElement:
    if len(tokens) != 3 or not tokens[2].isdigit():
        raise _refuse(path, "'element <name> <count>'", _clip(" ".join(tokens)), where)
    if tokens[1] in {e.name for e in elements}:
        raise _refuse(path, "each element once", f"{tokens[1]!r} again", where)
    name, count = tokens[1], int(tokens[2])
    limit = (
        ("MAX_VERTICES", export.MAX_VERTICES)
        if name == "vertex"
        else ("MAX_FACES", export.MAX_FACES)
    )
    if count > limit[1]:
        raise _refuse(
            path,
            f"at most {limit[0]} = {limit[1]} rows",
            f"element {name!r} declaring {count}",
            where,
        )
    return _PlyElement(name, count, [])


def _ply_property(tokens, where: str, path) -> _PlyProperty:
    def dtype(name: str, integer: bool = False) -> np.dtype:
        known = [t for t, code in _PLY_TYPES.items() if not (integer and code[0] == "f")]
        if name not in known:
            kind = "an integer" if integer else "a"
            raise _refuse(path, f"{kind} property type ({', '.join(known)})", _clip(name), where)
        return np.dtype(_PLY_TYPES[name])

    if len(tokens) == 3 and tokens[1] != "list":
        return _PlyProperty(tokens[2], dtype(tokens[1]))
    if len(tokens) == 5 and tokens[1] == "list":
        return _PlyProperty(tokens[4], dtype(tokens[3]), dtype(tokens[2], integer=True))
    raise _refuse(
        path,
        "'property <type> <name>' or 'property list <length type> <type> <name>'",
        _clip(" ".join(tokens)),
        where,
    )


def _check_list_length(length: int, element: _PlyElement, prop: _PlyProperty, row: int, path):
    where = f"{element.name} {row}"
    if not 0 <= length <= export.MAX_LIST_LENGTH:
        raise _refuse(
            path,
            f"0 to MAX_LIST_LENGTH = {export.MAX_LIST_LENGTH} entries in list {prop.name!r}",
            f"a length of {length}",
            where,
        )
    if prop is element.corners() and length < 3:
        raise _refuse(path, "at least 3 corners", str(length), where)


def _ply_binary_body(data: bytes, pos: int, endian: str, elements, num_vertices: int, path):
    """Walk the binary body element by element; the number of triangles its faces make."""
    triangles = 0
    for element in elements:
        if element.count == 0:
            continue
        row = _ply_row_dtype(data, pos, endian, element, path)
        need = element.count * row.itemsize
        if pos + need > len(data):
            raise _refuse(
                path,
                f"{need} bytes from byte {pos} for element {element.name!r} "
                f"({element.count} rows of {row.itemsize})",
                f"{len(data) - pos} (truncated)",
            )
        rows = np.frombuffer(data, row, element.count, pos)
        triangles += _ply_binary_lists(rows, element, num_vertices, path)
        pos += need
    if pos != len(data):
        raise _refuse(
            path,
            f"the body to end at byte {pos}, after the declared elements",
            f"{len(data) - pos} more bytes",
        )
    return triangles


def _ply_row_dtype(data: bytes, pos: int, endian: str, element: _PlyElement, path) -> np.dtype:
    """One row's structured dtype. List lengths are the first row's: trimesh reads binary
    lists as all of one length, which :func:`_ply_binary_lists` then checks."""
    fields, at = [], pos
    for prop in element.properties:
        if prop.count_dtype is None:
            fields.append((prop.name, prop.dtype.newbyteorder(endian)))
            at += prop.dtype.itemsize
            continue
        length_dtype = prop.count_dtype.newbyteorder(endian)
        if at + length_dtype.itemsize > len(data):
            raise _refuse(
                path,
                f"element {element.name!r} from byte {pos}",
                f"{len(data) - pos} bytes left (truncated)",
            )
        length = int(np.frombuffer(data, length_dtype, 1, at)[0])
        _check_list_length(length, element, prop, 0, path)
        fields += [
            (f"{prop.name} length", length_dtype),
            (prop.name, prop.dtype.newbyteorder(endian), (length,)),
        ]
        at += length_dtype.itemsize + length * prop.dtype.itemsize
    return np.dtype(fields)


def _ply_binary_lists(rows: np.ndarray, element: _PlyElement, num_vertices: int, path) -> int:
    """Check every row's list lengths are the first row's and the face indices name vertices;
    the number of triangles (0 unless this is the face element)."""
    for prop in element.properties:
        if prop.count_dtype is None:
            continue
        lengths = rows[f"{prop.name} length"]
        odd = lengths != lengths[0]
        if odd.any():
            i = int(np.argmax(odd))
            raise _refuse(
                path,
                f"{int(lengths[0])} entries in list {prop.name!r} like row 0 "
                f"(binary PLY lists are read as one length)",
                str(int(lengths[i])),
                f"{element.name} {i}",
            )
    corners = element.corners()
    if corners is None:
        return 0
    index = rows[corners.name]
    bad = ((index < 0) | (index >= num_vertices)).any(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise _refuse(
            path, f"vertex indices in [0, {num_vertices})", str(index[i].tolist()), f"face {i}"
        )
    return element.count * (index.shape[1] - 2)


def _ply_ascii_body(data: bytes, pos: int, elements, path) -> int:
    """Check the ascii body has one line per declared row (as trimesh reads it) holding the
    declared values; the number of triangles its faces make."""
    try:
        lines = data[pos:].decode("ascii").splitlines()  # the same split as trimesh
    except UnicodeDecodeError as err:
        raise _refuse(
            path, "an ASCII body", f"byte {err.object[err.start]:#x} at offset {pos + err.start}"
        ) from None
    start = triangles = 0
    for element in elements:
        if element.count == 0:  # trimesh reads no line for it
            continue
        if start + element.count > len(lines):
            raise _refuse(
                path,
                f"{element.count} lines from body line {start + 1} for element {element.name!r}",
                f"a body of {len(lines)} lines (truncated)",
            )
        triangles += _ply_ascii_rows(lines[start : start + element.count], element, path)
        start += element.count
    extra = sum(1 for line in lines[start:] if line.strip())
    if extra:
        raise _refuse(path, f"{start} body lines, as declared", f"{extra} more")
    return triangles


def _ply_ascii_rows(lines, element: _PlyElement, path) -> int:
    """Check each row's values are numbers and as many as declared, a block of rows at a time;
    the number of triangles (0 unless this is the face element)."""
    triangles = 0
    for first in range(0, len(lines), _ASCII_BLOCK):
        block = lines[first : first + _ASCII_BLOCK]
        sizes = np.fromiter(map(len, map(str.split, block)), np.int64, len(block))
        try:
            values = np.array(" ".join(block).split(), np.float64)
        except ValueError:
            row = next(i for i, line in enumerate(block) if not _all_numbers(line))
            raise _refuse(
                path, "numbers", _clip(block[row]), f"{element.name} {first + row}"
            ) from None
        expected, block_triangles = _ply_ascii_shapes(block, sizes, values, first, element, path)
        wrong = sizes != expected
        if wrong.any():
            row = int(np.argmax(wrong))
            raise _refuse(
                path,
                f"{expected[row]} values",
                f"{sizes[row]} in {_clip(block[row])}",
                f"{element.name} {first + row}",
            )
        triangles += block_triangles
    return triangles


def _all_numbers(line: str) -> bool:
    try:
        np.array(line.split(), np.float64)
    except ValueError:
        return False
    return True


def _ply_ascii_shapes(block, sizes, values, first: int, element: _PlyElement, path):
    """``(the number of values each row should have [R], triangles)`` from the rows' list
    lengths; vectorised for at most one list property (what meshes use)."""
    props = element.properties
    lists = [k for k, p in enumerate(props) if p.count_dtype is not None]
    if not lists:
        return np.full(len(block), len(props)), 0
    if len(lists) > 1:
        return _ply_ascii_shapes_slow(block, element, first, path)
    k, prop = lists[0], props[lists[0]]
    short = sizes <= k
    if short.any():
        row = int(np.argmax(short))
        raise _refuse(
            path,
            f"a length for list {prop.name!r}",
            _clip(block[row]),
            f"{element.name} {first + row}",
        )
    lengths = values[np.cumsum(sizes) - sizes + k]
    whole = np.isfinite(lengths) & (lengths == np.floor(lengths))
    if not whole.all():
        row = int(np.argmin(whole))
        raise _refuse(
            path,
            f"an integer length for list {prop.name!r}",
            str(lengths[row]),
            f"{element.name} {first + row}",
        )
    corners = prop is element.corners()
    bad = (lengths < 0) | (lengths > export.MAX_LIST_LENGTH) | (corners & (lengths < 3))
    if bad.any():
        row = int(np.argmax(bad))
        _check_list_length(int(lengths[row]), element, prop, first + row, path)
    lengths = lengths.astype(np.int64)
    return len(props) + lengths, int((lengths - 2).sum()) if corners else 0


def _ply_ascii_shapes_slow(block, element: _PlyElement, first: int, path):
    """:func:`_ply_ascii_shapes` row by row, for elements with several list properties."""
    expected, triangles = np.zeros(len(block), np.int64), 0
    for row, line in enumerate(block):
        tokens, at = line.split(), 0
        for prop in element.properties:
            if prop.count_dtype is None:
                at += 1
                continue
            token = tokens[at] if at < len(tokens) else ""
            if not token.isdigit():
                raise _refuse(
                    path,
                    f"a length for list {prop.name!r}",
                    _clip(token, 40),
                    f"{element.name} {first + row}",
                )
            _check_list_length(int(token), element, prop, first + row, path)
            triangles += int(token) - 2 if prop is element.corners() else 0
            at += 1 + int(token)
        expected[row] = at
    return expected, triangles
