"""The GLB scan: the binary glTF header and chunks, then the JSON document's buffers,
buffer views, accessors, primitives and node tree checked so that trimesh never reads
outside the file's bytes nor builds more than ``MAX_VERTICES`` vertices (nodes that instance
one mesh many times included). The limits are read from :mod:`actionkit.viz.export` at call
time, where a user may change them. Refusals are :class:`MeshFormatError`."""

from __future__ import annotations

import json
import struct

import numpy as np

from .. import export  # the limits, read at call time: a user (or a test) may change them
from ._common import MeshFormatError, _clip, _Declared, _refuse

_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942
_GLB_COMPONENTS = {5120: "i1", 5121: "u1", 5122: "i2", 5123: "u2", 5125: "u4", 5126: "f4"}
_GLB_TYPES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _scan_glb(data: bytes, path) -> _Declared:
    """Check the header and chunks, then that every accessor lies inside its buffer view and
    buffer, every index inside its primitive, and the nodes form a tree."""
    if len(data) < 20:
        raise _refuse(path, "a 12-byte GLB header and a JSON chunk", f"{len(data)} bytes")
    magic, version, length = struct.unpack_from("<4sII", data)
    if magic != b"glTF" or version != 2:
        raise _refuse(path, "the GLB header b'glTF' version 2", f"{magic!r} version {version}")
    if length != len(data):
        raise _refuse(path, f"{length} bytes, as the GLB header declares", f"a file of {len(data)}")
    doc, binary = _glb_chunks(data, path)
    _GlbCheck(doc, binary, path).run()
    return _Declared()


def _glb_chunks(data: bytes, path):
    """``(the JSON document, a dict; the BIN chunk's bytes)``."""
    json_length, json_type = struct.unpack_from("<II", data, 12)
    if json_type != _GLB_JSON:
        raise _refuse(path, f"a JSON chunk ({_GLB_JSON:#x}) first", f"type {json_type:#x}")
    if 20 + json_length > len(data):
        raise _refuse(
            path, f"{json_length} bytes of JSON chunk", f"{len(data) - 20} after its header"
        )
    try:
        doc = json.loads(data[20 : 20 + json_length].decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise _refuse(
            path, "a JSON chunk", f"unreadable JSON ({type(err).__name__}: {str(err)[:200]})"
        ) from None
    if not isinstance(doc, dict):
        raise _refuse(path, "a JSON object in the JSON chunk", type(doc).__name__)
    pos, binary = 20 + json_length, b""
    if pos < len(data):
        if pos + 8 > len(data):
            raise _refuse(path, f"an 8-byte chunk header at byte {pos}", f"{len(data) - pos}")
        bin_length, bin_type = struct.unpack_from("<II", data, pos)
        if bin_type != _GLB_BIN or pos + 8 + bin_length > len(data):
            raise _refuse(
                path,
                f"a BIN chunk ({_GLB_BIN:#x}) of {bin_length} bytes at byte {pos}",
                f"type {bin_type:#x} with {len(data) - pos - 8} bytes left",
            )
        binary = data[pos + 8 : pos + 8 + bin_length]
    return doc, binary


class _GlbCheck:
    """The glTF document's structure, checked so that trimesh never reads outside its bytes,
    nor builds more vertices than the limit."""

    def __init__(self, doc: dict, binary: bytes, path):
        self.doc, self.binary, self.path = doc, binary, path

    def fail(self, where: str, expected: str, got: str) -> MeshFormatError:
        return _refuse(self.path, expected, got, f"GLB {where}")

    def items(self, key: str) -> list:
        items = self.doc.get(key, [])
        if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
            raise self.fail(key, "a list of objects", _clip(str(items)))
        return items

    def integer(self, obj: dict, key: str, where: str, default=None, below=None) -> int:
        value = obj.get(key, default)
        if type(value) is not int or value < 0 or (below is not None and value >= below):
            bound = f" below {below}" if below is not None else ""
            raise self.fail(where, f"{key!r} to be an integer >= 0{bound}", _clip(str(value), 40))
        return value

    def run(self) -> None:
        for i, buffer in enumerate(self.items("buffers")):
            if "uri" in buffer or i > 0:
                raise self.fail(
                    f"buffer {i}",
                    "the GLB's own BIN chunk as the only buffer",
                    "one referring elsewhere",
                )
            size = self.integer(buffer, "byteLength", f"buffer {i}")
            if size > len(self.binary):
                raise self.fail(
                    f"buffer {i}",
                    f"at most the BIN chunk's {len(self.binary)} bytes",
                    f"byteLength {size}",
                )
        views = [self.view(i, v) for i, v in enumerate(self.items("bufferViews"))]
        accessors = [self.accessor(i, a, views) for i, a in enumerate(self.items("accessors"))]
        mesh_vertices = [self.mesh(i, m, accessors) for i, m in enumerate(self.items("meshes"))]
        self.nodes(mesh_vertices)

    def view(self, i: int, view: dict) -> tuple[int, int, int | None]:
        """``(start in the BIN chunk, length, stride or None)``."""
        where = f"bufferView {i}"
        buffers = self.items("buffers")
        buffer = buffers[self.integer(view, "buffer", where, below=len(buffers))]
        start = self.integer(view, "byteOffset", where, default=0)
        length = self.integer(view, "byteLength", where)
        if start + length > buffer["byteLength"]:
            raise self.fail(
                where,
                f"bytes {start}..{start + length} inside the buffer",
                f"a buffer of {buffer['byteLength']}",
            )
        stride = self.integer(view, "byteStride", where) if "byteStride" in view else None
        if stride is not None and not 4 <= stride <= 252:
            raise self.fail(where, "byteStride 4..252", str(stride))
        return start, length, stride

    def accessor(self, i: int, accessor: dict, views) -> dict:
        """The accessor's layout, its data checked to lie inside its view."""
        where = f"accessor {i}"
        if "sparse" in accessor or "bufferView" not in accessor:
            raise self.fail(
                where,
                "a plain accessor with a bufferView",
                "a sparse or bufferless one (compressed data is not supported)",
            )
        component, kind = accessor.get("componentType"), accessor.get("type")
        if component not in _GLB_COMPONENTS or kind not in _GLB_TYPES:
            raise self.fail(
                where,
                "a glTF componentType and type",
                f"{_clip(str(component), 20)} {_clip(str(kind), 20)}",
            )
        count = self.integer(accessor, "count", where)
        if not 1 <= count <= 3 * export.MAX_FACES:
            raise self.fail(where, f"a count 1..3 * MAX_FACES = {3 * export.MAX_FACES}", str(count))
        start, length, stride = views[self.integer(accessor, "bufferView", where, below=len(views))]
        offset = self.integer(accessor, "byteOffset", where, default=0)
        dtype = np.dtype(_GLB_COMPONENTS[component]).newbyteorder("<")
        item = dtype.itemsize * _GLB_TYPES[kind]
        stride = stride or item
        end = offset + stride * (count - 1) + item
        if stride < item or end > length:
            raise self.fail(
                where,
                f"{count} items of {item} bytes (stride {stride}) from byte "
                f"{offset} inside the bufferView's {length} bytes",
                f"items reaching byte {end}",
            )
        return {
            "kind": kind,
            "dtype": dtype,
            "count": count,
            "start": start + offset,
            "stride": stride,
        }

    def scalars(self, accessor: dict) -> np.ndarray:
        """A SCALAR accessor's values ``[count]`` (its bounds already checked)."""
        return np.ndarray(
            (accessor["count"],),
            accessor["dtype"],
            self.binary,
            accessor["start"],
            (accessor["stride"],),
        )

    def mesh(self, i: int, mesh: dict, accessors) -> int:
        """Check each primitive; the mesh's number of vertices."""
        primitives = mesh.get("primitives")
        if not isinstance(primitives, list) or not all(isinstance(p, dict) for p in primitives):
            raise self.fail(f"mesh {i}", "a list of primitives", _clip(str(primitives)))
        total = 0
        for j, primitive in enumerate(primitives):
            where = f"mesh {i} primitive {j}"
            mode, attributes = primitive.get("mode", 4), primitive.get("attributes")
            if mode not in (0, 4) or not isinstance(attributes, dict):
                raise self.fail(
                    where,
                    "mode 4 (triangles) or 0 (points), with attributes",
                    f"mode {str(mode)[:20]}",
                )
            for name in attributes:
                self.integer(attributes, name, where, below=len(accessors))
            if "POSITION" not in attributes:
                raise self.fail(where, "a POSITION attribute", "none")
            position = accessors[attributes["POSITION"]]
            if position["kind"] != "VEC3" or position["dtype"] != np.float32:
                raise self.fail(
                    where, "POSITION as float VEC3", f"{position['dtype'].name} {position['kind']}"
                )
            total += position["count"]
            if "indices" in primitive:
                self.indices(where, accessors, primitive, mode, position["count"])
        return total

    def indices(self, where: str, accessors, primitive: dict, mode: int, num_vertices: int):
        index = accessors[self.integer(primitive, "indices", where, below=len(accessors))]
        if index["kind"] != "SCALAR" or index["dtype"].kind != "u":
            raise self.fail(
                where, "indices as unsigned SCALAR", f"{index['dtype'].name} {index['kind']}"
            )
        if mode == 4 and index["count"] % 3:
            raise self.fail(where, "a multiple of 3 triangle indices", str(index["count"]))
        top = int(self.scalars(index).max())
        if top >= num_vertices:
            raise self.fail(where, f"indices below its {num_vertices} vertices", str(top))

    def nodes(self, mesh_vertices) -> None:
        """A forest of nodes (so each is drawn once) within MAX_VERTICES vertices in all."""
        nodes = self.items("nodes")
        parent = [None] * len(nodes)
        instanced = 0 if nodes else sum(mesh_vertices)
        for i, node in enumerate(nodes):
            if "mesh" in node:
                instanced += mesh_vertices[
                    self.integer(node, "mesh", f"node {i}", below=len(mesh_vertices))
                ]
            children = node.get("children", [])
            if not isinstance(children, list):
                raise self.fail(f"node {i}", "a list of children", _clip(str(children)))
            for child in children:
                if type(child) is not int or not 0 <= child < len(nodes):
                    raise self.fail(
                        f"node {i}", f"child indices below {len(nodes)}", _clip(str(child), 40)
                    )
                if parent[child] is not None or child == i:
                    raise self.fail(
                        f"node {child}",
                        "a tree: each node the child of at most one other, not of itself",
                        f"a second parent, node {i}",
                    )
                parent[child] = i
        self.acyclic(parent)
        if instanced > export.MAX_VERTICES:
            raise self.fail(
                "nodes",
                f"at most MAX_VERTICES = {export.MAX_VERTICES} vertices in all",
                f"nodes that instance {instanced}",
            )

    def acyclic(self, parent) -> None:
        """With one parent each, a node is on a cycle iff walking up never reaches a root."""
        rooted = [p is None for p in parent]
        for i in range(len(parent)):
            chain, at = [], i
            while not rooted[at]:
                if len(chain) > len(parent):
                    raise self.fail(f"node {i}", "a tree of nodes", "a cycle of children")
                chain.append(at)
                at = parent[at]
            for k in chain:  # each node is walked up once in all
                rooted[k] = True
