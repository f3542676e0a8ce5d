"""Meshes to and from OBJ, PLY and GLB files (trimesh), keeping the vertex order.

A body mesh's vertex order *is* its correspondence: vertex ``i`` of every
pose, shape and file is the same point on the body, and the faces, skinning
weights and joint regressor index by it. trimesh by default merges duplicate
vertices and drops unreferenced ones on load and on construction; everything
here passes ``process=False`` (and ``maintain_order=True`` when loading) so a
round trip returns the same vertices in the same order and the same faces.

What each format keeps: positions and faces always; per-vertex colours in
PLY (uchar RGBA), GLB (``COLOR_0``) and OBJ (trimesh's ``v x y z r g b``
extension, which not every viewer reads). Positions are float64 in PLY,
float32 in GLB, and 10 decimals in OBJ text. GLB is glTF's binary form:
metres and Y up, the kit's own conventions, so viewers show the body upright.

Files are written atomically (:func:`actionkit._io.atomic_open`).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ._io import atomic_open

FORMATS = {".obj": "obj", ".ply": "ply", ".glb": "glb"}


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


def export_mesh(vertices, faces, path, colors=None) -> Path:
    """Write a mesh as OBJ, PLY (binary) or GLB, chosen by ``path``'s suffix, atomically.

    Args as in :func:`to_trimesh`. Returns the path. Raises ``ValueError`` for
    any other suffix (before writing anything).
    """
    file_type = _file_type(path)
    mesh = to_trimesh(vertices, faces, colors)
    # encode in memory first: a failing exporter never touches the file
    if file_type == "obj":
        # no normals: their indices would let a loader split vertices; 10 decimals keep
        # float32 positions (1e-10 m, far below float32's ~1e-7 relative step)
        data = mesh.export(file_type="obj", include_normals=False, include_texture=False, digits=10)
    else:
        data = mesh.export(file_type=file_type)
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def load_mesh(path, *, return_colors: bool = False):
    """Read an OBJ, PLY or GLB mesh, vertices in file order.

    Returns ``(vertices [V, 3] float32, faces [F, 3] int32)``, and
    ``colors [V, 4] uint8`` RGBA (or ``None`` where the file has none) as a
    third item with ``return_colors=True``. A GLB holding several meshes is
    joined into one, in the file's order.
    """
    import trimesh

    file_type = _file_type(path)
    with open(path, "rb") as fh:
        data = fh.read()
    # force="mesh" turns a GLB's scene into one mesh; maintain_order keeps OBJ's order
    mesh = trimesh.load(io.BytesIO(data), file_type=file_type, force="mesh", process=False,
                        maintain_order=True)  # fmt: skip
    v = np.asarray(mesh.vertices, np.float32)
    f = np.asarray(mesh.faces, np.int32).reshape(-1, 3)
    if not return_colors:
        return v, f
    colors = None
    if mesh.visual.kind == "vertex":
        colors = np.asarray(mesh.visual.vertex_colors, np.uint8)
    return v, f, colors
