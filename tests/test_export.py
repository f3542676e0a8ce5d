"""Mesh files: OBJ, PLY and GLB round trips keep vertex count, order and values."""

import numpy as np
import pytest
import trimesh
from numerics import assert_close

from actionkit.viz import export


@pytest.fixture(scope="module")
def mesh():
    """Vertices ``[164, 3]`` float32 in a shuffled order, with one duplicate and one
    unreferenced vertex (what a processing loader merges or drops), faces ``[320, 3]``."""
    rng = np.random.default_rng(0)
    m = trimesh.creation.icosphere(subdivisions=2)
    perm = rng.permutation(len(m.vertices))
    v = np.asarray(m.vertices)[perm] * rng.uniform(0.01, 1.8, (len(perm), 1))
    f = np.argsort(perm)[np.asarray(m.faces)]
    v = np.concatenate([v, v[:1], [[3.0, 3.0, 3.0]]]).astype(np.float32)
    return v, f.astype(np.int32)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_round_trip_keeps_count_order_values(tmp_path, mesh, suffix):
    v, f = mesh
    path = export.export_mesh(v, f, tmp_path / f"body{suffix}")
    lv, lf = export.load_mesh(path)
    assert lv.shape == v.shape and lv.dtype == np.float32
    # PLY and GLB store the float32 values; OBJ's 10 decimals (5e-11) then float32 rounding
    # land within one float32 step at the mesh's scale. Same order: compared row by row.
    assert_close(lv, v, ulps=1)
    np.testing.assert_array_equal(lf, f)
    assert lf.dtype == np.int32
    assert export.load_mesh(path, return_colors=True)[2] is None


@pytest.mark.parametrize("suffix", [".ply", ".glb", ".obj"])
def test_colours_are_kept(tmp_path, mesh, suffix):
    v, f = mesh
    rgb = np.random.default_rng(1).uniform(0, 1, (len(v), 3))
    path = export.export_mesh(v, f, tmp_path / f"c{suffix}", colors=rgb)
    lv, lf, colors = export.load_mesh(path, return_colors=True)
    assert colors.shape == (len(v), 4) and colors.dtype == np.uint8
    np.testing.assert_array_equal(colors[:, :3], np.round(rgb * 255).astype(np.uint8))
    assert (colors[:, 3] == 255).all()
    assert lv.shape == v.shape


def test_to_trimesh_keeps_every_vertex(mesh):
    v, f = mesh
    tm = export.to_trimesh(v, f, colors=np.zeros((len(v), 3), np.uint8))
    assert len(tm.vertices) == len(v)  # the duplicate and the unreferenced vertex stay
    np.testing.assert_array_equal(tm.vertices, v)
    np.testing.assert_array_equal(tm.faces, f)


def test_unsupported_suffix(tmp_path, mesh):
    with pytest.raises(ValueError, match=r"\.stl.*\.obj, \.ply, \.glb"):
        export.export_mesh(*mesh, tmp_path / "body.stl")
    with pytest.raises(ValueError, match="body"):
        export.load_mesh(tmp_path / "body")
    assert list(tmp_path.iterdir()) == []


def test_bad_arrays(tmp_path, mesh):
    v, f = mesh
    with pytest.raises(ValueError, match="faces"):
        export.export_mesh(v, f + len(v), tmp_path / "a.ply")
    with pytest.raises(ValueError, match="colors"):
        export.export_mesh(v, f, tmp_path / "a.ply", colors=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="vertices"):
        export.to_trimesh(v[:, :2], f)


def test_failed_export_leaves_the_old_file(tmp_path, mesh, monkeypatch):
    path = tmp_path / "body.ply"
    export.export_mesh(*mesh, path)
    before = path.read_bytes()

    def broken(self, *args, **kwargs):
        raise RuntimeError("exporter crashed")

    monkeypatch.setattr(trimesh.Trimesh, "export", broken)
    with pytest.raises(RuntimeError, match="crashed"):
        export.export_mesh(mesh[0] * 2, mesh[1], path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["body.ply"]  # no temp file left


def test_failed_rename_leaves_no_temp_file(tmp_path, mesh):
    (tmp_path / "taken.obj").mkdir()  # the final rename onto a folder fails
    with pytest.raises(OSError):
        export.export_mesh(*mesh, tmp_path / "taken.obj")
    assert [p.name for p in tmp_path.iterdir()] == ["taken.obj"]
    assert (tmp_path / "taken.obj").is_dir()


def test_obj_relative_indices_resolve(tmp_path):
    """OBJ's negative indices count back from the latest vertex; accepted where every vertex
    precedes the faces (then trimesh's reading, from the last vertex, is the same)."""
    path = tmp_path / "relative.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf -4 -3 -2\nf 1 -2 -1\n")
    v, f = export.load_mesh(path)
    assert v.shape == (4, 3)
    np.testing.assert_array_equal(f, [[0, 1, 2], [0, 2, 3]])


def test_other_tools_files_load(tmp_path):
    """Valid files not written here: ascii PLY with a quad, OBJ with texture and normal indices
    and no final newline, a GLB of two meshes (joined in file order)."""
    ply = tmp_path / "quad.ply"
    ply.write_text(
        "ply\nformat ascii 1.0\ncomment hand made\nelement vertex 4\nproperty float x\n"
        "property float y\nproperty float z\nelement face 1\n"
        "property list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
    )
    v, f = export.load_mesh(ply)
    assert v.shape == (4, 3) and f.shape == (2, 3)  # the quad as two triangles
    obj = tmp_path / "uv.obj"
    obj.write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1"
    )
    v, f = export.load_mesh(obj)
    assert f.shape == (1, 3)
    assert_close(v[f[0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    a = trimesh.creation.box()
    b = trimesh.creation.icosphere(subdivisions=1)
    glb = tmp_path / "two.glb"
    glb.write_bytes(trimesh.Scene([a, b]).export(file_type="glb"))
    v, f = export.load_mesh(glb)
    assert v.shape == (len(a.vertices) + len(b.vertices), 3)
    assert f.shape == (len(a.faces) + len(b.faces), 3) and f.max() == len(v) - 1
