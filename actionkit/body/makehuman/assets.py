"""Readers for the packaged CC0 MakeHuman assets (numpy only, no JAX).

Everything here is in **mesh coordinates**: the units and axes of ``base.obj``,
i.e. decimetres, Y up, the body facing +Z, its left side at +X, origin near the
crotch. (The rig files use Blender space instead, Z up and metres:
``blender = (x, -z, y) * 0.1`` of mesh ``(x, y, z)``; see :func:`mesh_to_blender`.)

Shapes: ``N = 19158`` vertices of the whole mesh (body + helper geometry + joint
cubes), ``J = 31`` rig bones, ``K`` joints (distinct bone end points) or target
entries, ``...`` any leading batch dims.

Vertex groups in ``basemesh_vertex_groups.json`` are lists of ``[start, end]``
ranges with ``end`` **inclusive** (``"body": [[0, 13379]]`` is 13,380 vertices;
``JointCubes`` ends at 19157, the last vertex; single vertices appear as
``[7008, 7008]``). The tests check every range against the obj's ``g`` groups.

Loaders are cached and return read-only arrays: callers share one copy, so an
accidental in-place edit raises instead of corrupting everyone's data.
"""

from __future__ import annotations

import dataclasses
import functools
import gzip
import io
import json
from pathlib import Path

import numpy as np

from ...paths import DATA_DIR

ASSET_DIR = DATA_DIR / "makehuman"
TARGET_DIR = ASSET_DIR / "targets"
DECIMETRE = 0.1  # metres per mesh unit

BODY_GROUP = "body"


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# ------------------------------------------------------------------ coordinates


def mesh_to_blender(p) -> np.ndarray:
    """Mesh coordinates (dm, Y up) -> Blender space (m, Z up). ``p: [..., 3]``."""
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1) * DECIMETRE


def blender_to_mesh(p) -> np.ndarray:
    """Blender space (m, Z up) -> mesh coordinates (dm, Y up). ``p: [..., 3]``."""
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1) / DECIMETRE


# ------------------------------------------------------------------ base mesh


@dataclasses.dataclass(frozen=True)
class BaseMesh:
    """The hm08 base mesh as stored in ``base.obj`` (rest pose, arms lowered).

    Attributes:
      vertices: ``[N, 3]`` float64, mesh coordinates (decimetres, Y up).
      groups: vertex group name -> ``[n]`` int64 vertex indices, from
        ``basemesh_vertex_groups.json`` (``body``, ``joint-*`` cubes, ``helper-*``,
        and the unions ``Left``/``Right``/``Mid``/``HelperGeometry``/``JointCubes``).
      obj_groups: obj ``g`` group -> ``[n]`` int64 sorted indices of the vertices its
        faces use (the obj only groups faces; this is what the json groups should match).
      body_quads: ``[Q, 4]`` int64 quads of the ``body`` group, full-mesh vertex indices,
        in file order and winding. hm08 has only quads (Q = 13,378).
      body_triangles: ``[T, 3]`` int64 triangles of the ``body`` group; triangles in the
        obj land here and larger polygons are fan-split into triangles here. Empty
        (``[0, 3]``) for hm08, but kept so callers triangulating the body never
        silently drop a face.
      body_vertices: ``[13380]`` int64 indices of the body vertices (sorted).
    """

    vertices: np.ndarray
    groups: dict[str, np.ndarray]
    obj_groups: dict[str, np.ndarray]
    body_quads: np.ndarray
    body_triangles: np.ndarray
    body_vertices: np.ndarray


def _parse_obj(path: Path):
    """-> (vertices [N, 3], {group: (quads [Q, 4], triangles [T, 3])}), 0-based indices."""
    coords: list[str] = []
    faces: dict[str, tuple[list, list]] = {}
    group = "default"  # faces before any `g` line
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        tag, rest = (line.split(None, 1) + ["", ""])[:2]  # any whitespace after the tag
        if tag == "v":
            coords.append(rest)
        elif tag == "g":
            group = rest.strip()
        elif tag == "f":
            try:
                # "v", "v/vt", "v//vn" or "v/vt/vn": the vertex index comes first
                idx = [int(tok.split("/")[0]) - 1 for tok in rest.split()]
            except ValueError as err:
                raise ValueError(f"{path}:{lineno}: bad face line {line!r}") from err
            if len(idx) < 3 or min(idx) < 0:
                # relative (negative) indices are legal OBJ but unused by MakeHuman
                raise ValueError(f"{path}:{lineno}: expected >= 3 positive indices: {line!r}")
            quads, tris = faces.setdefault(group, ([], []))
            if len(idx) == 4:
                quads.append(idx)
            else:  # a triangle, or an n-gon fanned into n - 2 triangles
                tris.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    vertices = np.array(" ".join(coords).split(), dtype=np.float64)
    if vertices.size != 3 * len(coords):
        raise ValueError(f"{path}: every `v` line must hold exactly 3 coordinates")
    vertices = vertices.reshape(-1, 3)
    out = {
        g: (np.array(q, dtype=np.int64).reshape(-1, 4), np.array(t, dtype=np.int64).reshape(-1, 3))
        for g, (q, t) in faces.items()
    }
    for g, (q, t) in out.items():
        if max(q.max(initial=-1), t.max(initial=-1)) >= len(vertices):
            raise ValueError(f"{path}: group {g!r} uses a vertex index beyond {len(vertices)}")
    return vertices, out


def load_vertex_groups() -> dict[str, np.ndarray]:
    """``basemesh_vertex_groups.json`` as group -> ``[n]`` int64 indices (inclusive ranges)."""
    raw = json.loads((ASSET_DIR / "mesh_metadata" / "basemesh_vertex_groups.json").read_text())
    return {
        name: _readonly(np.concatenate([np.arange(a, b + 1) for a, b in ranges]).astype(np.int64))
        for name, ranges in raw.items()
    }


@functools.cache
def load_base_mesh() -> BaseMesh:
    """Parse ``base.obj`` and the vertex groups once (about 0.1 s); cached, read-only."""
    vertices, faces = _parse_obj(ASSET_DIR / "base.obj")
    obj_groups = {
        g: _readonly(np.unique(np.concatenate([q.ravel(), t.ravel()])))
        for g, (q, t) in faces.items()
    }
    quads, tris = faces[BODY_GROUP]
    return BaseMesh(
        vertices=_readonly(vertices),
        groups=load_vertex_groups(),
        obj_groups=obj_groups,
        body_quads=_readonly(quads),
        body_triangles=_readonly(tris),
        body_vertices=obj_groups[BODY_GROUP],
    )


def load_mirror() -> np.ndarray:
    """``[N]`` int64: the left/right mirror twin of each vertex (itself on the mid line).

    From ``hm08.mirror`` (lines ``"i j side"``, side ``l``/``r``/``m``); the map is an
    involution (``m[m] == arange(N)``), checked in the tests.
    """
    table = np.loadtxt(ASSET_DIR / "mesh_metadata" / "hm08.mirror", usecols=(0, 1), dtype=np.int64)
    mirror = np.full(table[:, 0].max() + 1, -1, dtype=np.int64)
    mirror[table[:, 0]] = table[:, 1]
    if (mirror < 0).any():
        raise ValueError(f"hm08.mirror: no twin for vertices {np.flatnonzero(mirror < 0)[:5]}...")
    return mirror


# ------------------------------------------------------------------ rig


@dataclasses.dataclass(frozen=True)
class JointSpec:
    """Where a bone end sits, as the rig file says.

    Attributes:
      name: the joint's id: the cube group's name for ``CUBE`` joints, else
        ``"mean-<i>-<j>-..."`` from the vertex indices (so the Neck tail and the
        Neck1 head, which average the same two vertices, are one joint).
      strategy: ``"CUBE"`` (mean of the ``joint-*`` cube's 8 vertices) or ``"MEAN"``
        (mean of ``vertex_indices``).
      vertex_indices: for ``MEAN`` joints, the vertices to average; else ``None``.
      default_position: ``[3]`` the file's position for the base mesh, **Blender space,
        metres** (convert with :func:`blender_to_mesh`).
    """

    name: str
    strategy: str
    vertex_indices: tuple[int, ...] | None
    default_position: np.ndarray


@dataclasses.dataclass(frozen=True)
class Bone:
    """One rig bone: ``parent`` is ``None`` for the root; ``roll`` is Blender's edit-bone
    roll in radians (the twist of the bone's local axes about head -> tail)."""

    name: str
    parent: str | None
    head: JointSpec
    tail: JointSpec
    roll: float


def _joint_spec(raw: dict, where: str) -> JointSpec:
    pos = _readonly(np.asarray(raw["default_position"], dtype=np.float64))
    if raw["strategy"] == "CUBE":
        return JointSpec(raw["cube_name"], "CUBE", None, pos)
    if raw["strategy"] == "MEAN":
        idx = tuple(int(i) for i in raw["vertex_indices"])
        return JointSpec("mean-" + "-".join(map(str, idx)), "MEAN", idx, pos)
    raise ValueError(f"rig.cmu_mb.json: {where}: unknown strategy {raw['strategy']!r}")


@functools.cache
def _load_rig(path: str) -> tuple[Bone, ...]:
    raw = json.loads(Path(path).read_text())
    bones = {
        name: Bone(
            name=name,
            parent=b["parent"] or None,  # the file marks the root with ""
            head=_joint_spec(b["head"], f"{name}.head"),
            tail=_joint_spec(b["tail"], f"{name}.tail"),
            roll=float(b["roll"]),
        )
        for name, b in raw.items()
    }
    children: dict[str | None, list[str]] = {}
    for b in bones.values():
        if b.parent is not None and b.parent not in bones:
            raise ValueError(f"rig: bone {b.name!r} has unknown parent {b.parent!r}")
        children.setdefault(b.parent, []).append(b.name)
    roots = children.get(None, [])
    if len(roots) != 1:
        raise ValueError(f"rig: expected one root bone, got {roots}")
    # depth-first pre-order from the root, children in file order: parents come
    # before children, and each limb's chain is contiguous (Hips, LHipJoint, LeftUpLeg, ...)
    order, stack = [], roots[:]
    while stack:
        name = stack.pop()
        order.append(bones[name])
        stack.extend(reversed(children.get(name, [])))
    if len(order) != len(bones):
        raise ValueError("rig: some bones are not reachable from the root (a cycle?)")
    return tuple(order)


def load_rig() -> dict[str, Bone]:
    """The 31-bone CMU-named rig (``rig.cmu_mb.json``), in topological order.

    The order is a depth-first pre-order from ``Hips``, children in file order
    (the file itself is alphabetical, so children may precede parents there): every
    parent precedes its children, so ``bone_parents`` satisfies ``0 <= p[j] < j``.
    """
    return {b.name: b for b in _load_rig(str(ASSET_DIR / "rigs" / "rig.cmu_mb.json"))}


def bone_names(rig: dict[str, Bone] | None = None) -> list[str]:
    """The rig's bone names in its (topological) order; ``[J]``."""
    return list(rig if rig is not None else load_rig())


def bone_parents(rig: dict[str, Bone] | None = None) -> list[int]:
    """Parent index of each bone in :func:`bone_names` order, ``-1`` for the root; ``[J]``."""
    rig = rig if rig is not None else load_rig()
    index = {name: j for j, name in enumerate(rig)}
    return [-1 if b.parent is None else index[b.parent] for b in rig.values()]


def joint_regressor(mesh: BaseMesh, rig: dict[str, Bone]) -> tuple[list[str], np.ndarray]:
    """Every joint the rig uses, as a linear map from vertices.

    Returns:
      names: ``[K]`` joint names (:attr:`JointSpec.name`), in order of first use
        (bones in rig order, head before tail).
      R: ``[K, N]`` float64; ``joints = R @ vertices`` (rows average a cube's
        vertices or the ``MEAN`` vertices, so each row sums to 1). This is the
        SMPL ``J_regressor`` of this rig.
    """
    specs: dict[str, JointSpec] = {}
    for b in rig.values():
        specs.setdefault(b.head.name, b.head)
        specs.setdefault(b.tail.name, b.tail)
    R = np.zeros((len(specs), len(mesh.vertices)))
    for k, s in enumerate(specs.values()):
        if s.strategy == "CUBE":
            if s.name not in mesh.groups:
                raise ValueError(f"rig joint {s.name!r}: no such vertex group in the base mesh")
            idx = mesh.groups[s.name]
        else:
            idx = np.asarray(s.vertex_indices)
        R[k, idx] = 1.0 / len(idx)
    return list(specs), R


def joint_positions(vertices, mesh: BaseMesh, rig: dict[str, Bone]) -> dict[str, np.ndarray]:
    """Joint name -> position ``[..., 3]`` for vertices ``[..., N, 3]`` (any shape of the mesh).

    A ``CUBE`` joint is the mean of its ``joint-*`` group's vertices, a ``MEAN`` joint
    the mean of its ``vertex_indices``; mesh coordinates in, mesh coordinates out.
    """
    vertices = np.asarray(vertices)
    names, R = joint_regressor(mesh, rig)
    # joints[..., k, c] = sum_n R[k, n] * vertices[..., n, c]
    joints = np.einsum("kn,...nc->...kc", R, vertices)
    return {name: joints[..., k, :] for k, name in enumerate(names)}


# ------------------------------------------------------------------ weights and poses


@functools.cache
def _raw_weights() -> dict[str, list]:
    return json.loads((ASSET_DIR / "rigs" / "weights.cmu_mb.json").read_text())["weights"]


def load_weights(
    mesh: BaseMesh, rig: dict[str, Bone] | None = None, *, normalize: bool = True
) -> tuple[list[str], np.ndarray]:
    """Linear-blend-skinning weights of the rig, dense over all mesh vertices.

    The file maps bone -> ``[[vertex, weight], ...]`` (at most 8 bones per vertex,
    no zero or duplicate entries). Every one of the 19,158 vertices has weights; the
    raw row sums lie in [0.99990, 1.0000002] (rounding in the file), so with
    ``normalize=True`` (default) each row is divided by its sum to make it exactly 1.

    Returns:
      names: ``[J]`` bone names in rig order (:func:`bone_names`).
      W: ``[N, J]`` float64, ``W[v, j]`` the weight of bone ``j`` on vertex ``v``.
    """
    rig = rig if rig is not None else load_rig()
    names = bone_names(rig)
    raw = _raw_weights()
    if set(raw) != set(names):
        raise ValueError(f"weights vs rig bones differ: {sorted(set(raw) ^ set(names))}")
    W = np.zeros((len(mesh.vertices), len(names)))
    for j, name in enumerate(names):
        entries = np.asarray(raw[name], dtype=np.float64).reshape(-1, 2)
        W[entries[:, 0].astype(np.int64), j] = entries[:, 1]
    if normalize:
        total = W.sum(axis=1, keepdims=True)
        if (total <= 0).any():
            raise ValueError(f"{int((total <= 0).sum())} vertices have no skinning weight")
        W /= total
    return names, W


def load_tpose() -> dict[str, np.ndarray]:
    """Bone -> ``[3]`` rotation (radians) from the arms-lowered rest pose to a T-pose.

    From ``poses/t-pose.json`` (``bone_rotations``; its ``bone_translations`` is
    empty). The values are Blender pose-bone Euler angles (XYZ order, in each
    bone's local rest frame, as MPFB saves them); only the 10 bones that move are
    listed (hips, shoulders, arms, forearms, upper legs), all others stay at rest.
    """
    raw = json.loads((ASSET_DIR / "poses" / "t-pose.json").read_text())
    if raw.get("bone_translations"):
        raise ValueError("t-pose.json: bone translations are not supported")
    return {b: _readonly(np.asarray(r, dtype=np.float64)) for b, r in raw["bone_rotations"].items()}


# ------------------------------------------------------------------ targets


def _bad_target_line(text: str) -> tuple[int, str] | None:
    """The first line (1-based number, text) that is not ``"index dx dy dz"``, if any."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        toks = line.split("#", 1)[0].split()
        if not toks:
            continue
        try:
            ok = (
                len(toks) == 4
                and int(toks[0]) >= 0
                and all(np.isfinite(float(t)) for t in toks[1:])
            )
        except ValueError:
            ok = False
        if not ok:
            return lineno, line
    return None


@functools.cache
def _read_target(path: str) -> tuple[np.ndarray, np.ndarray]:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        text = f.read()
    if not any(line.split("#", 1)[0].strip() for line in text.splitlines()):
        # an empty target is legal: the average shapes are the base mesh itself
        return _readonly(np.zeros(0, np.int64)), _readonly(np.zeros((0, 3)))
    try:
        # numpy's C parser does all 2.6 M lines of the macro targets in ~0.5 s
        data = np.loadtxt(io.StringIO(text), comments="#", ndmin=2, dtype=np.float64)
        ok = data.shape[1] == 4 and np.isfinite(data).all()
        idx = data[:, 0].astype(np.int64)
        ok = ok and (idx == data[:, 0]).all() and (idx >= 0).all()
    except ValueError:
        ok = False
    if not ok:
        bad = _bad_target_line(text)
        where = f"{path}:{bad[0]}" if bad else path
        raise ValueError(
            f"{where}: expected 'index dx dy dz', got {bad[1] if bad else text[:80]!r}"
        )
    if len(np.unique(idx)) != len(idx):
        raise ValueError(f"{path}: a vertex index appears twice")
    return _readonly(idx), _readonly(data[:, 1:].copy())


def read_target(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a MakeHuman ``.target`` / ``.target.gz`` file (cached per resolved path).

    Lines are ``"index dx dy dz"``: a vertex index and its offset in mesh units
    (decimetres); ``#`` starts a comment; an empty file is a zero target.

    Returns:
      indices: ``[K]`` int64 vertex indices (unique).
      offsets: ``[K, 3]`` float64 offsets, mesh coordinates.

    Raises:
      ValueError: naming the file and 1-based line number of a malformed line.
    """
    return _read_target(str(Path(path).resolve()))
