"""Meshes to and from OBJ, PLY and GLB files (trimesh), keeping the vertex order.

A body mesh's vertex order *is* its correspondence: vertex ``i`` of every
pose, shape and file is the same point on the body, and the faces, skinning
weights and joint regressor index by it. trimesh by default merges duplicate
vertices and drops unreferenced ones on load and on construction; everything
here passes ``process=False`` (and ``maintain_order=True`` when loading) so a
round trip returns the same vertices in the same order and the same faces.

What each format keeps: positions and faces always; per-vertex colours in
PLY (uchar RGBA), GLB (``COLOR_0``) and OBJ (trimesh's ``v x y z r g b``
extension, which not every viewer reads, and which has no alpha, so OBJ export
refuses translucent colours). Positions keep the input's float type in PLY,
are float32 in GLB and have 10 decimals in OBJ text; :func:`load_mesh` returns
float32, so export refuses coordinates beyond float32's range. GLB is glTF's
binary form: metres and Y up, the kit's own conventions, so viewers show the
body upright. A mesh without faces (a point set) round-trips as well: it is
written as points (a GLB ``POINTS`` primitive, a PLY without faces, an OBJ whose
first line states ``0 faces``).

Reading is hardened against broken and hostile files. trimesh parses; around
it this package checks what trimesh does not: first a cheap scan of the raw
bytes (the PLY header against the bytes present, GLB chunks and accessor
bounds, OBJ record shapes and face indices), then the parsed arrays (finite
vertices, face indices in range, counts as declared). Every refusal is a
:class:`MeshFormatError` reading ``<file>: [<where>: ]expected ..., got ...``.
Limits far above a body mesh's ~7k-14k vertices bound the work and memory a
file can ask for:

- ``MAX_FILE_BYTES`` = 2 GiB, checked before reading (an OBJ of ``MAX_VERTICES``
  vertices with colours and ``MAX_FACES`` faces is about 1.5 GB).
- ``MAX_VERTICES`` = 10^7 vertices and ``MAX_FACES`` = 2 * 10^7 triangles (a
  closed mesh has about twice as many triangles as vertices); ``MAX_FACES``
  also bounds the rows of PLY elements other than ``vertex``.
- ``MAX_PLY_HEADER_BYTES`` = 64 KiB, and ``MAX_LIST_LENGTH`` = 1024 entries in
  one PLY list (a polygon's corners).

:func:`export_mesh` refuses what these limits would refuse on reading, so
whatever it writes loads back. Files are written atomically
(:func:`actionkit._io.atomic_open`).

This package holds the public API; the raw-file scans live in its private modules
``_obj``, ``_ply`` and ``_glb``, which read the limits above from here at call time (so
changing ``actionkit.viz.export.MAX_VERTICES`` bounds them too), and ``_common`` holds what they
share with it (:class:`MeshFormatError`, the refusal's shape).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..._io import atomic_open
from ._common import MeshFormatError, _Declared, _refuse
from ._glb import _scan_glb
from ._obj import _obj_header, _scan_obj
from ._ply import _scan_ply

MeshFormatError.__module__ = __name__  # its public home, as tracebacks and docs name it

FORMATS = {".obj": "obj", ".ply": "ply", ".glb": "glb"}

MAX_FILE_BYTES = 2 * 2**30
MAX_VERTICES = 10_000_000
MAX_FACES = 20_000_000
MAX_PLY_HEADER_BYTES = 64 * 2**10
MAX_LIST_LENGTH = 1024

_FLOAT32_MAX = float(np.finfo(np.float32).max)


# ---------------------------------------------------------------------------------------------
# arrays and export


def _check(vertices, faces, colors):
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or not np.issubdtype(v.dtype, np.floating):
        raise ValueError(f"vertices: expected [V, 3] floats, got {v.shape} {v.dtype}")
    if not np.isfinite(v).all():
        raise ValueError("vertices: expected finite coordinates")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces: expected [F, 3] integer indices, got {f.shape} {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces: indices must lie in [0, {len(v)}), got [{f.min()}, {f.max()}]")
    if colors is not None:
        c = np.asarray(colors)
        if c.shape not in ((len(v), 3), (len(v), 4)):
            raise ValueError(f"colors: expected [{len(v)}, 3|4], got {c.shape}")
        if c.dtype != np.uint8:  # floats in [0, 1] -> 8-bit, what every format stores
            c = np.round(np.clip(c.astype(np.float64), 0.0, 1.0) * 255).astype(np.uint8)
        colors = c
    return v, f, colors


def to_trimesh(vertices, faces, colors=None):
    """A ``trimesh.Trimesh`` with the vertices in the given order (``process=False``).

    Args:
      vertices: ``[V, 3]`` floats.
      faces: ``[F, 3]`` vertex indices.
      colors: optional ``[V, 3|4]`` RGB(A), floats in [0, 1] or uint8.
    """
    import trimesh

    v, f, c = _check(vertices, faces, colors)
    return trimesh.Trimesh(vertices=v, faces=f, vertex_colors=c, process=False, validate=False)


def _file_type(path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(
            f"path: cannot tell the mesh format from {Path(path).name!r}; expected a name ending "
            f"in {', '.join(FORMATS)}"
        )
    return FORMATS[suffix]


def _check_counts(path, num_vertices: int, num_faces: int) -> None:
    if num_vertices > MAX_VERTICES or num_faces > MAX_FACES:
        raise _refuse(
            path,
            f"at most MAX_VERTICES = {MAX_VERTICES} vertices and MAX_FACES = {MAX_FACES} faces",
            f"{num_vertices} and {num_faces}",
        )


def _check_exportable(v, f, colors, file_type: str, path) -> None:
    """Refuse what :func:`load_mesh` could not give back: the round trip must hold."""
    if len(v) == 0:
        raise _refuse(path, "at least one vertex", "none")
    _check_counts(path, len(v), len(f))
    peak = float(np.abs(v).max())
    if peak > _FLOAT32_MAX:  # load_mesh returns float32
        raise _refuse(
            path, f"|coordinates| <= {_FLOAT32_MAX:.4g} (float32)", f"{peak:.4g}", "vertices"
        )
    if file_type == "obj" and colors is not None and colors.shape[1] == 4:
        translucent = int(np.count_nonzero(colors[:, 3] != 255))
        if translucent:
            raise _refuse(
                path,
                "alpha 255 (OBJ keeps RGB only; write .ply or .glb)",
                f"{translucent} translucent vertices",
                "colors",
            )


def _encode(v, f, colors, file_type: str) -> bytes:
    """The file's bytes; a mesh without faces is written as points (each format's own form)."""
    import trimesh

    if len(f):
        geometry = trimesh.Trimesh(
            vertices=v, faces=f, vertex_colors=colors, process=False, validate=False
        )
    else:
        geometry = trimesh.PointCloud(v, colors=colors)
    if file_type == "obj":
        # no normals: their indices would let a loader split vertices; 10 decimals keep
        # float32 positions (1e-10 m, far below float32's ~1e-7 relative step)
        data = geometry.export(
            file_type="obj",
            include_normals=False,
            include_texture=False,
            digits=10,
            header=_obj_header(len(v), len(f)),
        )
    else:
        data = geometry.export(file_type=file_type)
    return data.encode("utf-8") if isinstance(data, str) else data


def export_mesh(vertices, faces, path, colors=None) -> Path:
    """Write a mesh as OBJ, PLY (binary) or GLB, chosen by ``path``'s suffix, atomically.

    Args as in :func:`to_trimesh`; ``faces`` may be ``[0, 3]`` (points). Returns the path.
    Raises, before writing anything, ``ValueError`` for any other suffix or bad arrays, and
    :class:`MeshFormatError` for a mesh the file could not give back: no vertices, more than
    the limits, coordinates beyond float32, translucent colours in OBJ.
    """
    file_type = _file_type(path)
    v, f, c = _check(vertices, faces, colors)
    _check_exportable(v, f, c, file_type, path)
    # encode in memory first: a failing exporter never touches the file
    data = _encode(v, f, c, file_type)
    if len(data) > MAX_FILE_BYTES:
        raise _refuse(
            path, f"at most MAX_FILE_BYTES = {MAX_FILE_BYTES} bytes", f"{len(data)} once encoded"
        )
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return path


# ---------------------------------------------------------------------------------------------
# loading


def load_mesh(path, *, return_colors: bool = False):
    """Read an OBJ, PLY or GLB mesh, vertices in file order.

    Returns ``(vertices [V, 3] float32, faces [F, 3] int32)``, and
    ``colors [V, 4] uint8`` RGBA (or ``None`` where the file has none) as a
    third item with ``return_colors=True``. A GLB holding several meshes is
    joined into one, in the file's order. A file of points gives ``F = 0``.

    Raises :class:`MeshFormatError` for a broken, cut-off or over-limit file
    (see the module docstring), ``ValueError`` for an unknown suffix and
    ``OSError`` when the file cannot be read.
    """
    file_type = _file_type(path)
    data = _read(path)
    declared = _SCANS[file_type](data, path)
    v, f, colors = _parse(data, file_type, path)
    _check_loaded(v, f, colors, declared, path)
    f = f.astype(np.int32)  # exact: indices < MAX_VERTICES < 2**31
    return (v, f, colors) if return_colors else (v, f)


def _read(path) -> bytes:
    size = os.stat(path).st_size
    if size > MAX_FILE_BYTES:
        raise _refuse(path, f"at most MAX_FILE_BYTES = {MAX_FILE_BYTES} bytes", f"a file of {size}")
    with open(path, "rb") as fh:
        data = fh.read(MAX_FILE_BYTES + 1)  # the file may have grown since the stat
    if len(data) > MAX_FILE_BYTES:
        raise _refuse(path, f"at most MAX_FILE_BYTES = {MAX_FILE_BYTES} bytes", "more")
    if not data:
        raise _refuse(path, "a mesh", "an empty file (0 bytes)")
    return data


def _parse(data: bytes, file_type: str, path):
    """trimesh's reading of ``data``: ``(vertices [V, 3] float32, faces [F, 3] int64,
    colors [V, 4] uint8 | None)``; whatever trimesh raises becomes a MeshFormatError."""
    import trimesh

    try:
        # maintain_order keeps OBJ's order; skip_materials: only vertex colours are read
        scene = trimesh.load_scene(
            io.BytesIO(data),
            file_type=file_type,
            process=False,
            maintain_order=True,
            skip_materials=True,
        )
        return _join(scene.dump(), path)
    except MeshFormatError:
        raise
    except Exception as err:  # garbage makes trimesh raise anything, MemoryError included
        raise _refuse(
            path,
            f"a valid {file_type.upper()} file",
            f"one trimesh cannot read ({type(err).__name__}: {err})",
        ) from err


def _join(geometries, path):
    """One mesh from a scene's geometries (transforms applied), in the file's order."""
    import trimesh

    meshes = [g for g in geometries if isinstance(g, trimesh.Trimesh)]
    points = [g for g in geometries if isinstance(g, trimesh.PointCloud)]
    others = sorted({type(g).__name__ for g in geometries} - {"Trimesh", "PointCloud"})
    if others or (meshes and points):
        kinds = ", ".join([f"{len(meshes)} meshes", f"{len(points)} point sets", *others])
        raise _refuse(path, "triangle meshes or else points", kinds)
    if not meshes and not points:
        raise _refuse(path, "a mesh", "a file without geometry")
    with np.errstate(over="ignore"):  # beyond float32 becomes inf, refused by _check_loaded
        return _mesh_arrays(meshes) if meshes else _point_arrays(points)


def _mesh_arrays(meshes):
    import trimesh

    mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
    colors = None
    if mesh.visual.kind == "vertex":
        colors = np.asarray(mesh.visual.vertex_colors, np.uint8)
    v = np.asarray(mesh.vertices, np.float32).reshape(-1, 3)
    return v, np.asarray(mesh.faces, np.int64).reshape(-1, 3), colors


def _point_arrays(points):
    v = np.concatenate([np.asarray(p.vertices, np.float32).reshape(-1, 3) for p in points])
    colors = [np.asarray(p.colors, np.uint8) for p in points]  # empty where a set has none
    colored = all(len(c) == len(p.vertices) for c, p in zip(colors, points))
    return v, np.zeros((0, 3), np.int64), np.concatenate(colors) if colored else None


def _check_loaded(v, f, colors, declared: _Declared, path) -> None:
    """Refuse parsed arrays that are not a mesh, or not the mesh the file declared."""
    if len(v) == 0:
        raise _refuse(path, "at least one vertex", "none")
    _check_counts(path, len(v), len(f))
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        i = int(np.argmin(finite))
        raise _refuse(
            path,
            "finite vertex coordinates (float32)",
            f"{np.count_nonzero(~finite)} vertices with nan/inf, the first vertex {i} = "
            f"{v[i].tolist()}",
        )
    bad = ((f < 0) | (f >= len(v))).any(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise _refuse(
            path,
            f"face indices in [0, {len(v)})",
            f"face {i} = {f[i].tolist()} ({np.count_nonzero(bad)} faces out of range)",
        )
    if declared.vertices is not None and len(v) != declared.vertices:
        raise _refuse(
            path, f"{declared.vertices} vertices as the file declares", f"{len(v)} from trimesh"
        )
    if declared.triangles is not None and len(f) != declared.triangles:
        raise _refuse(
            path, f"{declared.triangles} triangles as the file declares", f"{len(f)} from trimesh"
        )
    if colors is not None and colors.shape != (len(v), 4):
        raise _refuse(path, f"colours [{len(v)}, 4]", str(list(colors.shape)))


_SCANS = {"obj": _scan_obj, "ply": _scan_ply, "glb": _scan_glb}
