"""The OBJ scan: a cheap check of the raw text before trimesh parses it (every ``v`` and
``f`` record's shape, integer face indices that name a vertex, the counts in the first line
of a file :func:`actionkit.viz.export.export_mesh` wrote), and the writer's half of that first
line (:func:`_obj_header`). Refusals are :class:`MeshFormatError`."""

from __future__ import annotations

import re

import numpy as np

from ._common import _clip, _Declared, _refuse


def _obj_header(num_vertices: int, num_faces: int) -> str:
    # the counts let load_mesh tell a cut-off file, or one without faces, from an intact one
    return f"actionkit export_mesh: {num_vertices} vertices, {num_faces} faces"


_OBJ_HEADER = re.compile(r"# actionkit export_mesh: (\d+) vertices, (\d+) faces")

_GAP = frozenset((" ", "\t", ""))  # what follows a record's letter: a space, or nothing
_NOT_INDEX = re.compile(r"[^0-9\s+-]")  # int() alone would take '1_0' and other digits
_INDEX = re.compile(r"[+-]?[0-9]+")


def _scan_obj(data: bytes, path) -> _Declared:
    """Check every ``v`` and ``f`` record (a line of the letter and a space, as trimesh finds
    them, or the letter alone): 3+ coordinates, 3+ corners, integer indices that name a
    vertex. Negative (relative) indices are accepted where they resolve in range and every
    vertex precedes the faces (trimesh resolves them against the final vertex count). A file
    export_mesh wrote states its counts in its first line; those are checked too. The checks
    run over all records at once; only an error walks them one by one."""
    # the same normalisation trimesh applies before it looks for records
    text = data.decode("utf-8", errors="replace").strip().replace("\r\n", "\n")
    lines = text.replace("\\\n", "").split("\n")
    records = {
        key: [line for line in lines if line[:1] == key and line[1:2] in _GAP] for key in "vf"
    }
    for key, what in (("v", "a vertex 'v x y z'"), ("f", "a face of 3 or more vertex indices")):
        short = np.fromiter(map(len, map(str.split, records[key])), np.int64) < 4
        if short.any():
            k = int(np.argmax(short))
            raise _refuse(
                path,
                what,
                f"{_clip(records[key][k])} (file cut off?)",
                f"line {_line_number(lines, key, k)}",
            )
    num_v, faces = len(records["v"]), records["f"]
    if num_v == 0:
        raise _refuse(path, "vertex lines ('v x y z')", "none")
    corners = " ".join([line[1:] for line in faces])
    plain = "/" not in corners  # no v/vt/vn triplets: trimesh then keeps the file's vertices
    index = _obj_indices(corners, plain)
    if index is None or ((index == 0) | (index > num_v) | (index < -num_v)).any():
        k, expected, got = _obj_bad_face(faces, num_v)
        raise _refuse(path, expected, got, f"line {_line_number(lines, 'f', k)}")
    if (index < 0).any():
        first_face = _line_number(lines, "f", 0)
        last_vertex = _line_number(lines, "v", num_v - 1)
        if last_vertex > first_face:
            raise _refuse(
                path,
                "every vertex before the faces, for relative (negative) indices",
                f"a vertex on line {last_vertex}",
                f"line {first_face}",
            )
    triangles = len(index) - 2 * len(faces)  # an n-gon is n - 2 triangles
    _check_obj_header(data, lines[0], num_v, triangles, path)
    return _Declared(vertices=num_v if plain else None, triangles=triangles)


def _obj_indices(corners: str, plain: bool) -> np.ndarray | None:
    """The vertex indices ``[N]`` of the face corners ``'i j k ...'`` (``'i/t/n'`` unless
    ``plain``), or None where one is not an integer."""
    heads = corners if plain else re.sub(r"/\S*", "", corners)
    if _NOT_INDEX.search(heads):
        return None
    heads = heads.split()
    try:
        return np.fromiter(map(int, heads), np.int64, len(heads))
    except (ValueError, OverflowError):
        return None


def _line_number(lines, key: str, k: int) -> int:
    """The 1-based line number of the ``k``-th ``key`` record (for messages)."""
    seen = -1
    for number, line in enumerate(lines, 1):
        if line[:1] == key and line[1:2] in _GAP:
            seen += 1
            if seen == k:
                return number
    raise AssertionError(f"no {key} record {k}")


def _obj_bad_face(faces, num_v: int) -> tuple[int, str, str]:
    """``(which face record, expected, got)`` for the first bad index (the error path)."""
    for k, line in enumerate(faces):
        for corner in line.split()[1:]:
            head = corner.split("/", 1)[0]
            if not _INDEX.fullmatch(head):
                return k, "integer vertex indices", f"{_clip(head, 40)} in {_clip(line)}"
            index = int(head)
            if index == 0 or not -num_v <= index <= num_v:
                return (
                    k,
                    f"face indices 1..{num_v} or -1..-{num_v} (the file has {num_v} vertices)",
                    f"face index {index}",
                )
    return 0, "integer vertex indices", "a face this scan could not place"  # not reached


def _check_obj_header(data: bytes, first: str, num_v: int, triangles: int, path) -> None:
    """The counts an export_mesh file states; any other file must have faces."""
    match = _OBJ_HEADER.fullmatch(first.strip())
    if match is None:
        if triangles == 0:
            raise _refuse(
                path,
                f"face lines ('f i j k') after the {num_v} vertices (only a "
                f"file export_mesh wrote may have none)",
                "none (file cut off?)",
            )
        return
    stated = (int(match[1]), int(match[2]))
    ends = data.endswith(b"\n")
    if (num_v, triangles) != stated or not ends:
        raise _refuse(
            path,
            f"{stated[0]} vertices and {stated[1]} faces ending in a newline, "
            f"as its first line states",
            f"{num_v} and {triangles}{'' if ends else ' and no final newline'} (file cut off?)",
        )
