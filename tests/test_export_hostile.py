"""Broken and hostile mesh files: each is refused with a MeshFormatError naming the file.

The corpus is built here, byte by byte: OBJ text without faces or cut off, PLY
headers that lie about their counts, GLB chunks and accessors that point past
their data. Cases that could crash, hang or allocate hugely inside a parser run
in a subprocess (:func:`isolation.run_isolated`), so a crash fails one test.
Also here: meshes without faces round-trip, and so does everything
:func:`export_mesh` accepts (a property test).
"""

import json
import struct

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st
from isolation import run_isolated
from numerics import assert_near

from actionkit.viz import export
from actionkit.viz.export import MeshFormatError

# ---------------------------------------------------------------------------------------------
# building files


@pytest.fixture(scope="module")
def sphere():
    """Vertices ``[42, 3]`` float32 and faces ``[80, 3]`` int32: indices of two digits."""
    m = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.int32)


TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
TETRA_F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], np.int32)


def obj_text(vertices=TETRA_V, faces=TETRA_F) -> str:
    """A plain OBJ as another tool writes it (no export_mesh header), 1-based faces."""
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    return "\n".join(lines) + "\n"


PLY_VERTEX = "element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
PLY_FACE = "element face {n}\nproperty list uchar int vertex_indices\n"


def ply_header(fmt="binary_little_endian", vertices=4, faces=4, face=PLY_FACE) -> bytes:
    head = f"ply\nformat {fmt} 1.0\n" + PLY_VERTEX.format(n=vertices) + face.format(n=faces)
    return (head + "end_header\n").encode()


def ply_binary_body(vertices=TETRA_V, faces=TETRA_F) -> bytes:
    rows = [struct.pack("<B", len(f)) + np.asarray(f, "<i4").tobytes() for f in faces]
    return np.asarray(vertices, "<f4").tobytes() + b"".join(rows)


def ply_binary(vertices=TETRA_V, faces=TETRA_F) -> bytes:
    return ply_header(vertices=len(vertices), faces=len(faces)) + ply_binary_body(vertices, faces)


def ply_ascii_body(vertices=TETRA_V, faces=TETRA_F) -> str:
    lines = [f"{x} {y} {z}" for x, y, z in vertices]
    lines += [f"{len(f)} " + " ".join(map(str, f)) for f in faces]
    return "\n".join(lines) + "\n"


def glb_parts(data: bytes):
    """``(JSON document, BIN chunk)`` of a GLB."""
    json_length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + json_length])
    return doc, data[20 + json_length + 8 :]


def glb(doc, binary: bytes, *, raw_json: bytes | None = None) -> bytes:
    """A GLB of a JSON chunk (``doc`` or ``raw_json`` verbatim) and a BIN chunk, 4-byte padded."""
    text = raw_json if raw_json is not None else json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


@pytest.fixture(scope="module")
def tetra_glb(tmp_path_factory):
    """``(doc, BIN)`` of export_mesh's GLB of the tetrahedron with colours."""
    path = tmp_path_factory.mktemp("glb") / "tetra.glb"
    export.export_mesh(TETRA_V, TETRA_F, path, colors=np.full((4, 3), 0.5))
    return glb_parts(path.read_bytes())


def put(tmp_path, name: str, data) -> str:
    path = tmp_path / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return str(path)


def refused(path: str, *fragments: str) -> str:
    """Load in this process; assert a MeshFormatError naming the file and the fragments."""
    with pytest.raises(MeshFormatError) as info:
        export.load_mesh(path)
    message = str(info.value)
    for fragment in (path, *fragments):
        assert fragment in message, f"message lacks {fragment!r}: {message}"
    return message


def refused_isolated(path: str, *fragments: str, timeout: float = 60.0) -> None:
    """Load in a fresh interpreter (crash, hang, runaway allocation fail this test only)."""
    outcome = run_isolated(
        f"from actionkit.viz.export import load_mesh\nload_mesh({path!r})", timeout=timeout
    )
    outcome.assert_refused("MeshFormatError", path, *fragments)


# ---------------------------------------------------------------------------------------------
# OBJ: missing or cut-off faces, bad indices


def test_obj_with_vertices_but_no_faces(tmp_path):
    path = put(tmp_path, "points.obj", obj_text(faces=[]))
    refused(path, "expected face lines", "after the 4 vertices", "got none")


@pytest.mark.parametrize("last", ["f 1 2", "f 3", "f "])
def test_obj_last_face_with_fewer_than_three_indices(tmp_path, last):
    path = put(tmp_path, "short.obj", obj_text() + last + "\n")
    refused(
        path,
        "line 9: expected a face of 3 or more vertex indices",
        f"got {last.strip()!r} (file cut off?)",
    )


@pytest.mark.parametrize(
    "cut", ["final newline", "mid-number", "mid-face", "in vertices", "before faces"]
)
def test_obj_written_by_export_and_cut_off(tmp_path, sphere, cut):
    """export_mesh states the counts in its first line, so any cut is caught."""
    v, f = sphere
    data = export.export_mesh(v, f, tmp_path / "whole.obj").read_bytes()
    first_face = data.index(b"\nf ") + 1
    last_line = data.rindex(b"\nf ") + 1
    end = len(data.rstrip(b"\n"))
    at = {
        "final newline": end,
        "mid-number": end - 1,  # '... 12 31\n' -> '... 12 3': three indices, one wrong
        "mid-face": last_line + 4,
        "in vertices": first_face // 2,
        "before faces": first_face,
    }[cut]
    path = put(tmp_path, "cut.obj", data[:at])
    refused(path, "file cut off?")


def test_obj_cut_mid_number_with_three_indices_left(tmp_path, sphere):
    v, f = sphere
    data = export.export_mesh(v, f, tmp_path / "whole.obj").read_bytes()
    cut = data.rstrip(b"\n")[:-1]
    assert len(cut.rsplit(b"\n", 1)[1].split()) == 4  # 'f a b c': still looks like a face
    refused(put(tmp_path, "cut.obj", cut), "expected 42 vertices and 80 faces", "no final newline")


@pytest.mark.parametrize(
    "face, index",
    [
        ("f 1 2 5", "5"),
        ("f 1 2 999999999999", "999999999999"),
        ("f -1 -2 -9", "-9"),
        ("f 0 1 2", "0"),
    ],
)
def test_obj_face_index_outside_the_vertices(tmp_path, face, index):
    path = put(tmp_path, "index.obj", obj_text() + face + "\n")
    refused(
        path,
        "line 9: expected face indices 1..4 or -1..-4 (the file has 4 vertices)",
        f"got face index {index}",
    )


def test_obj_relative_index_before_more_vertices(tmp_path):
    """trimesh resolves negative indices against the final count; the OBJ meaning is the count
    so far. They differ when vertices follow faces: refused rather than read wrong."""
    text = obj_text(faces=[]) + "f -3 -2 -1\nv 5 5 5\n"
    refused(
        put(tmp_path, "relative.obj", text),
        "line 5: expected every vertex before the faces",
        "got a vertex on line 6",
    )


def test_obj_non_integer_index_and_short_vertex(tmp_path):
    refused(put(tmp_path, "word.obj", obj_text() + "f 1 2 x\n"), "expected integer vertex indices")
    refused(put(tmp_path, "float.obj", obj_text() + "f 1 2 3.5\n"), "'3.5'")
    text = obj_text().replace("v 0.0 0.0 1.0", "v 0.0 0.0")
    refused(put(tmp_path, "vertex.obj", text), "line 4: expected a vertex 'v x y z'")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e39"])
def test_obj_non_finite_vertex(tmp_path, value):
    text = obj_text().replace("v 0.0 1.0 0.0", f"v 0.0 {value} 0.0")
    refused(
        put(tmp_path, "nan.obj", text),
        "expected finite vertex coordinates",
        "the first vertex 2 = [0.0,",
    )


# ---------------------------------------------------------------------------------------------
# PLY: headers that lie, bodies cut short, bad types and indices


def test_ply_declaring_a_trillion_vertices(tmp_path):
    path = put(tmp_path, "huge.ply", ply_header(vertices=10**12) + ply_binary_body())
    refused_isolated(
        path,
        "header line 3: expected at most MAX_VERTICES = 10000000 rows",
        "got element 'vertex' declaring 1000000000000",
    )
    path = put(
        tmp_path, "huge_ascii.ply", ply_header("ascii", vertices=10**12).decode() + ply_ascii_body()
    )
    refused_isolated(path, "MAX_VERTICES = 10000000 rows", "declaring 1000000000000")


@pytest.mark.parametrize("fmt", ["binary_little_endian", "ascii"])
def test_ply_declaring_more_vertices_than_present(tmp_path, fmt):
    body = ply_binary_body() if fmt != "ascii" else ply_ascii_body().encode()
    path = put(tmp_path, "more.ply", ply_header(fmt, vertices=5_000_000) + body)
    needs = "60000000 bytes" if fmt != "ascii" else "5000000 lines"
    refused_isolated(path, f"expected {needs} from", "for element 'vertex'", "(truncated)")


def test_ply_without_end_header(tmp_path):
    data = ply_header().replace(b"end_header\n", b"") + ply_binary_body()
    refused(
        put(tmp_path, "open.ply", data),
        "expected an 'end_header' line",
        "MAX_PLY_HEADER_BYTES = 65536",
    )


@pytest.mark.parametrize(
    "declaration",
    [
        "property quad x",
        "property list uchar quad vertex_indices",
        "property list float int vertex_indices",
    ],
)
def test_ply_unknown_property_type(tmp_path, declaration):
    head = ply_header().replace(b"property float x", declaration.encode())
    if "list" in declaration:
        head = ply_header().replace(b"property list uchar int vertex_indices", declaration.encode())
    refused(
        put(tmp_path, "type.ply", head + ply_binary_body()), "expected a", "property type", "got '"
    )


@pytest.mark.parametrize("keep", [0.999, 0.9, 0.6, 0.3])
def test_ply_binary_body_cut_off(tmp_path, sphere, keep):
    v, f = sphere
    data = export.export_mesh(v, f, tmp_path / "whole.ply").read_bytes()
    body = data.index(b"end_header\n") + 11
    cut = data[: body + int((len(data) - body) * keep)]
    refused(put(tmp_path, "cut.ply", cut), "rows of", "(truncated)")


def test_ply_binary_trailing_bytes(tmp_path):
    refused(put(tmp_path, "tail.ply", ply_binary() + b"\0" * 7), "7 more bytes")


def test_ply_absurd_list_length(tmp_path):
    face = "element face {n}\nproperty list uint int vertex_indices\n"
    row = struct.pack("<I", 4_000_000_000) + np.arange(3, dtype="<i4").tobytes()
    data = ply_header(faces=1, face=face) + ply_binary_body(faces=[]) + row
    refused_isolated(
        put(tmp_path, "list.ply", data),
        "face 0: expected 0 to MAX_LIST_LENGTH = "
        "1024 entries in list 'vertex_indices', got a length of 4000000000",
    )
    text = ply_header("ascii", faces=1).decode() + ply_ascii_body(faces=[]) + "200000000 0 1 2\n"
    refused_isolated(put(tmp_path, "list_ascii.ply", text), "got a length of 200000000")


def test_ply_binary_lists_of_mixed_lengths(tmp_path):
    """A triangle, then a 2-gon and 4 stray bytes: the size of two triangles, which trimesh
    would read as two (it takes every list's length from the first row)."""
    body = ply_binary_body(faces=[[0, 1, 2], [0, 1]]) + struct.pack("<i", 3)
    refused(
        put(tmp_path, "mixed.ply", ply_header(faces=2) + body),
        "face 1: expected 3 entries in list 'vertex_indices' like row 0",
        "got 2",
    )


def test_ply_face_with_two_corners(tmp_path):
    data = ply_header(faces=1) + ply_binary_body(faces=[[0, 1]])
    refused(put(tmp_path, "two.ply", data), "face 0: expected at least 3 corners, got 2")
    text = ply_header("ascii", faces=1).decode() + ply_ascii_body(faces=[[0, 1]])
    refused(put(tmp_path, "two_ascii.ply", text), "face 0: expected at least 3 corners, got 2")


@pytest.mark.parametrize("face", [[0, 1, 4], [0, -1, 2], [7, 8, 9]])
def test_ply_binary_face_index_out_of_range(tmp_path, face):
    faces = [[0, 1, 2], face]
    refused(
        put(tmp_path, "index.ply", ply_binary(faces=faces)),
        "face 1: expected vertex indices in [0, 4)",
        str(face),
    )


@pytest.mark.parametrize("face", [[0, 1, 4], [0, -1, 2]])
def test_ply_ascii_face_index_out_of_range(tmp_path, face):
    text = ply_header("ascii", faces=2).decode() + ply_ascii_body(faces=[[0, 1, 2], face])
    refused(put(tmp_path, "index.ply", text), "expected face indices in [0, 4)", "face 1")


def test_ply_ascii_too_few_or_bad_lines(tmp_path):
    body = ply_ascii_body().splitlines()
    head = ply_header("ascii").decode()
    refused(
        put(tmp_path, "few.ply", head + "\n".join(body[:-2]) + "\n"),
        "expected 4 lines from body line 5 for element 'face', got a body of 6 lines",
    )
    short_row = head + "\n".join(body[:1] + ["0.5 0.5"] + body[2:]) + "\n"
    refused(put(tmp_path, "row.ply", short_row), "vertex 1: expected 3 values, got 2")
    word = head + "\n".join(body[:1] + ["0.5 zero 0.5"] + body[2:]) + "\n"
    refused(put(tmp_path, "word.ply", word), "vertex 1: expected numbers")
    refused(put(tmp_path, "extra.ply", head + "\n".join(body + body) + "\n"), "got 8 more")


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_ply_non_finite_vertex(tmp_path, value):
    v = TETRA_V.copy()
    v[3, 1] = value
    refused(put(tmp_path, "nan.ply", ply_binary(vertices=v)), "expected finite vertex", "vertex 3")
    text = ply_header("ascii").decode() + ply_ascii_body(vertices=v)
    refused(put(tmp_path, "nan_ascii.ply", text), "expected finite vertex", "vertex 3")


def test_ply_bad_header_lines(tmp_path):
    body = ply_binary_body()
    refused(put(tmp_path, "magic.ply", b"plz\n" + ply_header()[4:] + body), "starting with 'ply'")
    refused(
        put(tmp_path, "fmt.ply", ply_header().replace(b"binary_little_endian", b"zip") + body),
        "expected 'ply' then 'format",
    )
    refused(
        put(tmp_path, "count.ply", ply_header().replace(b"vertex 4", b"vertex -4") + body),
        "expected 'element <name> <count>'",
    )
    orphan = ply_header().replace(
        b"format binary_little_endian 1.0\n", b"format binary_little_endian 1.0\nproperty float w\n"
    )
    refused(put(tmp_path, "orphan.ply", orphan + body), "header line 3")
    refused(
        put(
            tmp_path,
            "bytes.ply",
            ply_header().replace(b"property float x", b"property float \xff") + body,
        ),
        "expected an ASCII header",
    )
    refused(
        put(tmp_path, "novertex.ply", ply_header().replace(b"property float z\n", b"") + body),
        "expected a 'vertex' element",
        "x, y, z",
    )


# ---------------------------------------------------------------------------------------------
# GLB: header, chunks, accessors


def test_glb_bad_magic_version_or_length(tmp_path, tetra_glb):
    data = glb(*tetra_glb)
    refused(put(tmp_path, "magic.glb", b"glTX" + data[4:]), "expected the GLB header b'glTF'")
    refused(put(tmp_path, "v1.glb", data[:4] + struct.pack("<I", 1) + data[8:]), "version 1")
    longer = data[:8] + struct.pack("<I", len(data) + 100) + data[12:]
    refused(
        put(tmp_path, "long.glb", longer),
        f"expected {len(data) + 100} bytes",
        f"got a file of {len(data)}",
    )
    refused(put(tmp_path, "cut.glb", data[: len(data) - 10]), "as the GLB header declares")
    refused(put(tmp_path, "tiny.glb", data[:15]), "expected a 12-byte GLB header", "got 15 bytes")


def test_glb_bad_json_chunk(tmp_path, tetra_glb):
    doc, binary = tetra_glb
    refused(
        put(tmp_path, "json.glb", glb(doc, binary, raw_json=b'{"accessors": [')), "unreadable JSON"
    )
    refused(
        put(tmp_path, "list.glb", glb(doc, binary, raw_json=b"[1, 2]")),
        "expected a JSON object in the JSON chunk, got list",
    )
    data = glb(doc, binary)
    refused(
        put(tmp_path, "type.glb", data[:16] + b"BLOB" + data[20:]),
        "expected a JSON chunk (0x4e4f534a) first",
    )
    huge = data[:12] + struct.pack("<I", 10**9) + data[16:]
    refused(put(tmp_path, "chunk.glb", huge), "expected 1000000000 bytes of JSON chunk")
    refused(
        put(tmp_path, "types.glb", glb({**doc, "accessors": {"0": 1}}, binary)),
        "GLB accessors: expected a list of objects",
    )


def test_glb_deeply_nested_json(tmp_path, tetra_glb):
    nested = b'{"asset": ' + b"[" * 200_000 + b"]" * 200_000 + b"}"
    path = put(tmp_path, "nested.glb", glb(None, tetra_glb[1], raw_json=nested))
    refused_isolated(path, "unreadable JSON", "RecursionError")


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"accessors": {1: {"count": 1_000_000}}}, "accessor 1: expected 1000000 items"),
        ({"accessors": {1: {"byteOffset": 2**40}}}, "accessor 1: expected 4 items"),
        ({"accessors": {0: {"count": 10**12}}}, "accessor 0: expected a count 1..3 * MAX_FACES"),
        (
            {"bufferViews": {1: {"byteLength": 10**9}}},
            "bufferView 1: expected bytes 48..1000000048",
        ),
        ({"bufferViews": {2: {"byteStride": 10**6}}}, "bufferView 2: expected byteStride 4..252"),
        ({"buffers": {0: {"byteLength": 10**9}}}, "buffer 0: expected at most the BIN chunk's"),
        ({"buffers": {0: {"uri": "/etc/passwd"}}}, "buffer 0: expected the GLB's own BIN chunk"),
        (
            {"accessors": {1: {"bufferView": 7}}},
            "accessor 1: expected 'bufferView' to be an integer",
        ),
        ({"accessors": {1: {"componentType": 5130}}}, "accessor 1: expected a glTF componentType"),
    ],
)
def test_glb_accessor_outside_its_buffer(tmp_path, tetra_glb, change, fragment):
    doc, binary = json.loads(json.dumps(tetra_glb[0])), tetra_glb[1]
    for key, items in change.items():
        for index, fields in items.items():
            doc[key][index].update(fields)
    refused_isolated(put(tmp_path, "outside.glb", glb(doc, binary)), fragment)


@pytest.mark.parametrize("index", [4, 2**32 - 1])
def test_glb_index_beyond_the_vertices(tmp_path, tetra_glb, index):
    doc, binary = tetra_glb
    indices = np.frombuffer(binary[:48], "<u4").copy()
    indices[7] = index
    data = glb(doc, indices.tobytes() + binary[48:])
    refused_isolated(
        put(tmp_path, "index.glb", data), f"expected indices below its 4 vertices, got {index}"
    )


@pytest.mark.parametrize("value", [np.nan, -np.inf])
def test_glb_non_finite_vertex(tmp_path, tetra_glb, value):
    doc, binary = tetra_glb
    positions = np.frombuffer(binary[48:96], "<f4").copy()
    positions[4] = value
    data = glb(doc, binary[:48] + positions.tobytes() + binary[96:])
    refused(put(tmp_path, "nan.glb", data), "expected finite vertex coordinates", "vertex 1")


def test_glb_node_cycle_and_shared_child(tmp_path, tetra_glb):
    doc, binary = tetra_glb
    cycle = {**doc, "nodes": [{"mesh": 0, "children": [1]}, {"children": [2]}, {"children": [1]}]}
    refused_isolated(put(tmp_path, "cycle.glb", glb(cycle, binary)), "expected a tree")
    loop = {**doc, "nodes": [{"mesh": 0}, {"children": [2]}, {"children": [1]}]}
    refused_isolated(put(tmp_path, "loop.glb", glb(loop, binary)), "got a cycle of children")
    self_loop = {**doc, "nodes": [{"mesh": 0, "children": [0]}]}
    refused_isolated(put(tmp_path, "self.glb", glb(self_loop, binary)), "expected a tree")


def test_glb_instancing_beyond_the_vertex_limit(tmp_path, tetra_glb):
    """Many nodes drawing one mesh multiply its vertices: bounded before trimesh builds them."""
    doc, binary = tetra_glb
    many = {**doc, "nodes": [{"children": list(range(1, 6))}] + [{"mesh": 0}] * 5}
    path = put(tmp_path, "many.glb", glb(many, binary))
    outcome = run_isolated(
        f"""
        from actionkit.viz import export
        export.MAX_VERTICES = 19  # 5 nodes x 4 vertices
        export.load_mesh({path!r})
    """,
        timeout=60,
    )
    outcome.assert_refused("MeshFormatError", path, "MAX_VERTICES = 19", "instance 20")


def test_glb_lines_instead_of_triangles(tmp_path, tetra_glb):
    doc = json.loads(json.dumps(tetra_glb[0]))
    doc["meshes"][0]["primitives"][0]["mode"] = 1
    refused(put(tmp_path, "lines.glb", glb(doc, tetra_glb[1])), "expected mode 4 (triangles)")


# ---------------------------------------------------------------------------------------------
# any format: empty, garbage, too large, mutated


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_empty_file(tmp_path, suffix):
    refused(put(tmp_path, f"empty{suffix}", b""), "expected a mesh, got an empty file (0 bytes)")


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_garbage_bytes(tmp_path, suffix):
    garbage = np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes()
    refused_isolated(put(tmp_path, f"garbage{suffix}", garbage), "expected")


def test_file_beyond_the_size_limit_is_not_read(tmp_path):
    path = str(tmp_path / "sparse.ply")
    outcome = run_isolated(
        f"""
        import os
        from actionkit.viz import export
        with open({path!r}, "wb") as fh:  # sparse: no disk space, and never read
            fh.truncate(export.MAX_FILE_BYTES + 1)
        export.load_mesh({path!r})
    """,
        timeout=30,
        memory_gib=1.0,
    )
    outcome.assert_refused(
        "MeshFormatError", path, "MAX_FILE_BYTES = 2147483648", "got a file of 2147483649"
    )


def test_mutated_files_load_or_are_refused(tmp_path, sphere):
    """Random truncations, byte flips and splices of valid files (a small fuzzer): each either
    loads as a valid mesh or raises MeshFormatError; no other exception, crash or hang."""
    v, f = sphere
    colors = np.random.default_rng(3).uniform(0, 1, (len(v), 3))
    paths = [
        str(export.export_mesh(v, f, tmp_path / f"s{s}", colors=colors))
        for s in (".obj", ".ply", ".glb")
    ]
    ascii_ply = tmp_path / "a.ply"
    ascii_ply.write_bytes(
        trimesh.Trimesh(v, f, process=False).export(file_type="ply", encoding="ascii")
    )
    paths.append(str(ascii_ply))
    outcome = run_isolated(
        f"""
        import os, numpy as np
        from actionkit.viz import export
        rng = np.random.default_rng(0)
        counts = {{"loaded": 0, "refused": 0}}
        for path in {paths!r}:
            data = open(path, "rb").read()
            out = path + ".mutant" + os.path.splitext(path)[1]
            for trial in range(150):
                b = bytearray(data)
                kind = trial % 3
                if kind == 0:
                    b = b[: rng.integers(0, len(b))]
                elif kind == 1:
                    for at in rng.integers(0, len(b), rng.integers(1, 8)):
                        b[at] = rng.integers(0, 256)
                else:
                    at, size = rng.integers(0, len(b)), rng.integers(1, 64)
                    b[at:at] = bytes(rng.integers(0, 256, size).astype(np.uint8))
                open(out, "wb").write(bytes(b))
                try:
                    lv, lf, lc = export.load_mesh(out, return_colors=True)
                except export.MeshFormatError:
                    counts["refused"] += 1
                    continue
                assert lv.dtype == np.float32 and np.isfinite(lv).all()
                assert lf.dtype == np.int32 and lf.shape[1:] == (3,)
                assert ((lf >= 0) & (lf < len(lv))).all()
                counts["loaded"] += 1
        print("counts", counts["loaded"], counts["refused"])
    """,
        timeout=120,
    )
    assert not outcome.crashed and outcome.raised is None, outcome.describe()
    loaded, refused_count = map(int, outcome.stdout.split("counts")[1].split()[:2])
    assert loaded + refused_count == 600 and refused_count > 300  # most mutants are broken


# ---------------------------------------------------------------------------------------------
# export: no faces, limits, and the round trip of everything it accepts


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
@pytest.mark.parametrize("with_colors", [False, True])
def test_mesh_without_faces_round_trips(tmp_path, suffix, with_colors):
    v = np.concatenate([TETRA_V, TETRA_V[:1]])  # a duplicate point stays
    rgba = np.random.default_rng(2).integers(0, 256, (len(v), 4), dtype=np.uint8)
    rgba[:, 3] = 255 if suffix == ".obj" else rgba[:, 3]
    colors = rgba if with_colors else None
    path = export.export_mesh(
        v, np.zeros((0, 3), np.int64), tmp_path / f"points{suffix}", colors=colors
    )
    lv, lf, lc = export.load_mesh(path, return_colors=True)
    np.testing.assert_array_equal(lv, v)
    assert lf.shape == (0, 3) and lf.dtype == np.int32
    if with_colors:
        np.testing.assert_array_equal(lc, rgba)
    else:
        assert lc is None


def test_export_refuses_what_could_not_come_back(tmp_path, monkeypatch):
    with pytest.raises(MeshFormatError, match=r"empty\.ply: expected at least one vertex"):
        export.export_mesh(np.zeros((0, 3)), np.zeros((0, 3), int), tmp_path / "empty.ply")
    with pytest.raises(MeshFormatError, match=r"float32"):
        export.export_mesh(TETRA_V.astype(np.float64) * 1e300, TETRA_F, tmp_path / "big.glb")
    rgba = np.full((4, 4), 0.5)
    with pytest.raises(MeshFormatError, match=r"OBJ keeps RGB only.*4 translucent"):
        export.export_mesh(TETRA_V, TETRA_F, tmp_path / "alpha.obj", colors=rgba)
    monkeypatch.setattr(export, "MAX_VERTICES", 3)
    with pytest.raises(MeshFormatError, match=r"MAX_VERTICES = 3 .* got 4"):
        export.export_mesh(TETRA_V, TETRA_F, tmp_path / "many.obj")
    assert list(tmp_path.iterdir()) == []


def _mesh_strategy():
    """``(vertices [V, 3] float16|32|64, faces [F, 3] int32|int64 (F may be 0), colors)``."""

    @st.composite
    def build(draw):
        n = draw(st.integers(1, 12))
        dtype = draw(st.sampled_from([np.float16, np.float32, np.float64]))
        width = {np.float16: 16, np.float32: 32, np.float64: 64}[dtype]
        big = float(np.finfo(dtype).max) if dtype != np.float64 else 1e30
        coords = st.floats(-big, big, allow_nan=False, width=width)
        v = np.array(draw(st.lists(coords, min_size=3 * n, max_size=3 * n)), dtype).reshape(n, 3)
        faces = draw(st.lists(st.lists(st.integers(0, n - 1), min_size=3, max_size=3), max_size=10))
        f = np.array(faces, draw(st.sampled_from([np.int32, np.int64]))).reshape(-1, 3)
        colors = draw(st.sampled_from([None, "float", "uint8"]))
        channels = draw(st.sampled_from([3, 4]))
        if colors == "float":
            colors = np.array(
                draw(st.lists(st.floats(0, 1), min_size=channels * n, max_size=channels * n))
            ).reshape(n, channels)
        elif colors == "uint8":
            colors = np.array(
                draw(st.lists(st.integers(0, 255), min_size=channels * n, max_size=channels * n)),
                np.uint8,
            ).reshape(n, channels)
        return v, f, colors

    return build()


@given(mesh=_mesh_strategy(), suffix=st.sampled_from([".obj", ".ply", ".glb"]))
def test_everything_export_accepts_round_trips(tmp_path_factory, mesh, suffix):
    v, f, colors = mesh
    path = tmp_path_factory.mktemp("rt") / f"m{suffix}"
    try:
        export.export_mesh(v, f, path, colors=colors)
    except MeshFormatError as err:  # the one thing export may refuse for these arrays
        assert suffix == ".obj" and "OBJ keeps RGB only" in str(err)
        return
    lv, lf, lc = export.load_mesh(path, return_colors=True)
    v32 = v.astype(np.float32)
    if suffix == ".obj":
        step = float(np.abs(v32).max()) * float(np.finfo(np.float32).eps)
        assert_near(
            lv,
            v32,
            atol=5e-11 + step,
            why="OBJ keeps 10 decimals (5e-11), then float32 rounds to one step",
        )
    else:
        np.testing.assert_array_equal(lv, v32)  # PLY keeps the input's floats, GLB float32
    np.testing.assert_array_equal(lf, f)
    if colors is None:
        assert lc is None
        return
    expected = colors
    if colors.dtype != np.uint8:  # floats in [0, 1] are stored as 8 bits
        expected = np.round(np.clip(colors, 0, 1) * 255).astype(np.uint8)
    if expected.shape[1] == 3:
        expected = np.concatenate([expected, np.full((len(v), 1), 255, np.uint8)], axis=1)
    np.testing.assert_array_equal(lc, expected)
