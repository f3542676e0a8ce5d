"""The packaged MakeHuman assets and the macro shape space: facts checked against the files."""

import gzip
import json
import math
import time

import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numerics import assert_close, assert_near

from actionkit.body.makehuman import assets as A
from actionkit.body.makehuman import macro as M
from actionkit.body.skeleton import validate_parents

N_VERTICES = 19158
N_BODY = 13380


@pytest.fixture(scope="module")
def mesh():
    return A.load_base_mesh()


@pytest.fixture(scope="module")
def rig():
    return A.load_rig()


# ------------------------------------------------------------------ base mesh


def test_obj_counts(mesh):
    assert mesh.vertices.shape == (N_VERTICES, 3) and mesh.vertices.dtype == np.float64
    assert mesh.body_quads.shape == (13378, 4)
    assert mesh.body_triangles.shape == (0, 3)  # hm08's body is all quads
    np.testing.assert_array_equal(mesh.body_vertices, np.arange(N_BODY))
    # the body faces use every body vertex and nothing else
    np.testing.assert_array_equal(np.unique(mesh.body_quads), mesh.body_vertices)
    assert not mesh.vertices.flags.writeable  # cached and shared: read-only


def test_obj_parser_keeps_triangles_and_fans_ngons(tmp_path):
    p = tmp_path / "t.obj"
    p.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 2 0\nvt 0 0\n"
        "g a\nf 1/1 2/1 3/1 4/1\nf 1 2 3\ng b\nf 1 2 3 4 5\n"
    )
    vertices, faces = A._parse_obj(p)
    assert vertices.shape == (5, 3)
    np.testing.assert_array_equal(faces["a"][0], [[0, 1, 2, 3]])
    np.testing.assert_array_equal(faces["a"][1], [[0, 1, 2]])
    np.testing.assert_array_equal(faces["b"][1], [[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    p.write_text("v 0 0 0\nf 1 2 x\n")
    with pytest.raises(ValueError, match="t.obj:2"):
        A._parse_obj(p)


def test_vertex_group_ranges_are_inclusive_and_match_the_obj(mesh):
    raw = json.loads((A.ASSET_DIR / "mesh_metadata" / "basemesh_vertex_groups.json").read_text())
    assert raw["body"] == [[0, N_BODY - 1]]  # end inclusive: 13,380 vertices
    assert len(mesh.groups["body"]) == N_BODY
    # every obj `g` group's face vertices are exactly the json group of that name
    for name, verts in mesh.obj_groups.items():
        np.testing.assert_array_equal(mesh.groups[name], verts, err_msg=name)
    # the json-only groups are unions/partitions
    g = mesh.groups
    assert set(g) - set(mesh.obj_groups) == {"Left", "Right", "Mid", "HelperGeometry", "JointCubes"}
    sides = np.concatenate([g["Left"], g["Right"], g["Mid"]])
    np.testing.assert_array_equal(np.sort(sides), np.arange(N_VERTICES))
    parts = np.concatenate([g["body"], g["HelperGeometry"], g["JointCubes"]])
    np.testing.assert_array_equal(np.sort(parts), np.arange(N_VERTICES))
    cubes = [v for k, v in mesh.obj_groups.items() if k.startswith("joint-")]
    assert {len(v) for v in cubes} == {8}
    np.testing.assert_array_equal(np.unique(np.concatenate(cubes)), g["JointCubes"])


def test_mesh_orientation_and_size(mesh):
    body = mesh.vertices[mesh.body_vertices]
    # Y up: the feet are the lowest points, the crown of the head the highest
    assert_close(body[:, 1].min(), -8.1676)  # as written in base.obj
    assert_close(body[:, 1].max(), 8.4913)
    assert_close(M.stature(mesh.vertices, mesh), 1.66589)  # metres: (8.4913 + 8.1676) dm
    # faces +Z: the nose tip is the head's most forward point, on the mid line
    head = body[body[:, 1] > 6.5]
    nose = head[head[:, 2].argmax()]
    assert nose[2] > 1.5 and nose[0] == 0.0
    # and the toes point +Z too
    feet = body[body[:, 1] < -7.5]
    assert feet[:, 2].max() > 1.5 > -feet[:, 2].min()
    # the body's left is +X
    assert (mesh.vertices[mesh.groups["Left"], 0] > 0).all()
    assert (mesh.vertices[mesh.groups["Right"], 0] < 0).all()


def test_mirror_is_an_exact_x_flip(mesh):
    mirror = A.load_mirror()
    assert mirror.shape == (N_VERTICES,)
    np.testing.assert_array_equal(mirror[mirror], np.arange(N_VERTICES))
    v = mesh.vertices
    np.testing.assert_array_equal(v[mirror], v * [-1, 1, 1])


def test_coordinate_conversion_round_trips():
    p = np.random.default_rng(0).normal(size=(5, 3))
    assert_close(A.blender_to_mesh(A.mesh_to_blender(p)), p)
    assert_close(A.mesh_to_blender([1.0, 2.0, 3.0]), [0.1, -0.3, 0.2])


# ------------------------------------------------------------------ rig, weights, pose


def test_rig_is_topological(rig, mesh):
    names = A.bone_names(rig)
    assert len(names) == 31 and names[0] == "Hips" and rig["Hips"].parent is None
    validate_parents(A.bone_parents(rig), 31)  # every parent before its children
    for bone in rig.values():
        for end in (bone.head, bone.tail):
            if end.strategy == "CUBE":
                assert len(mesh.groups[end.name]) == 8
            else:
                assert end.strategy == "MEAN" and end.vertex_indices


def test_joint_positions_of_the_base_mesh(rig, mesh):
    joints = A.joint_positions(mesh.vertices, mesh, rig)
    cube = mesh.groups["joint-l-knee"]
    assert_close(joints["joint-l-knee"], mesh.vertices[cube].mean(0))
    # batched vertices give batched joints
    both = A.joint_positions(np.stack([mesh.vertices, mesh.vertices + 1.0]), mesh, rig)
    assert_close(
        both["joint-head"][1] - both["joint-head"][0], 1.0, scale=np.abs(mesh.vertices).max() + 1.0
    )  # a difference of coordinates
    # the rig's default positions are NOT those of base.obj but of MakeHuman's
    # default human (base + the ethnic targets in equal thirds, see the next test);
    # on the bare base mesh they are off by up to ~6 cm
    errs = [
        np.linalg.norm(A.blender_to_mesh(end.default_position) - joints[end.name])
        for b in rig.values()
        for end in (b.head, b.tail)
    ]
    assert 0.3 < max(errs) < 0.7  # decimetres


@pytest.mark.skipif(
    not M.race_targets_available(), reason="ethnic targets not packaged: no default human"
)
def test_joint_positions_match_the_rig_defaults(rig, mesh):
    # measured with the ethnic targets: max 1.3 mm (the two-vertex neck joint), mean 0.04 mm
    joints = A.joint_positions(M.shape_vertices(M.MacroParams()), mesh, rig)
    for bone in rig.values():
        for end in (bone.head, bone.tail):
            expected = A.blender_to_mesh(end.default_position)
            assert_near(joints[end.name], expected, atol=0.02, err_msg=end.name,
                        why="the rig stores the default human's joints: measured max "
                            "1.3 mm, bound 2 mm (0.02 dm)")  # fmt: skip


def test_weights(rig, mesh):
    names, W = A.load_weights(mesh, rig)
    assert names == A.bone_names(rig)
    assert W.shape == (N_VERTICES, 31)
    assert (W >= 0).all()
    assert ((W > 0).sum(1) <= 8).all()
    assert_close(W.sum(1), 1.0, scale=1.0)  # normalised in float64
    _, raw = A.load_weights(mesh, rig, normalize=False)
    assert_near(
        raw.sum(1),
        1.0,
        atol=2e-4,
        why="raw rows sum to 1 up to the file's rounding (found: 0.99990 .. 1.0000002)",
    )
    # every bone drives some body vertex
    assert (raw[mesh.body_vertices].max(0) > 0).all()


def test_tpose(rig):
    pose = A.load_tpose()
    assert set(pose) <= set(rig) and len(pose) == 10
    for angles in pose.values():
        assert angles.shape == (3,) and (np.abs(angles) < math.pi).all()
    # left and right mirror each other: same x, opposite y and z
    assert_close(pose["LeftArm"], pose["RightArm"] * [1, -1, -1])


# ------------------------------------------------------------------ targets


def test_read_target(tmp_path):
    p = tmp_path / "a.target.gz"
    with gzip.open(p, "wt") as f:
        f.write("# a comment\n3 0.1 -0.2 .3\n\n7 1 2 3  # trailing comment\n")
    idx, d = A.read_target(p)
    np.testing.assert_array_equal(idx, [3, 7])
    assert_close(d, [[0.1, -0.2, 0.3], [1, 2, 3]])
    assert A.read_target(p)[0] is idx  # cached
    empty = tmp_path / "empty.target"
    empty.write_text("# nothing\n")
    assert A.read_target(empty)[0].shape == (0,) and A.read_target(empty)[1].shape == (0, 3)


@pytest.mark.parametrize("bad", ["4 1 2", "4 1 2 x", "4.5 1 2 3", "-1 0 0 0", "4 1 2 3 5"])
def test_malformed_target_line_names_file_and_line(tmp_path, bad):
    p = tmp_path / "bad.target"
    p.write_text(f"# header\n1 0 0 0\n{bad}\n2 0 0 0\n")
    with pytest.raises(ValueError, match=r"bad\.target:3: .*" + bad.split()[0]):
        A.read_target(p)


def test_every_adult_target_is_packaged_and_readable():
    basis = M.load_target_basis()
    n_race = 12 if M.race_targets_available() else 0
    assert len(basis.names) == 36 + 72 + 72 + n_race
    assert basis.offsets.shape == (len(basis.names), N_VERTICES, 3)
    assert not any("baby" in n or "child" in n for n in basis.names)
    # the all-average universal targets are empty files: the base mesh is average
    for sex in ("female", "male"):
        assert (
            A.read_target(
                M.MACRO_DIR / f"universal-{sex}-young-averagemuscle-averageweight.target.gz"
            )[0].size
            == 0
        )


params_st = st.builds(
    M.MacroParams,
    gender=st.floats(0, 1),
    age=st.floats(0.5, 1),
    muscle=st.floats(0, 1),
    weight=st.floats(0, 1),
    height=st.floats(0, 1),
    proportions=st.floats(0, 1),
)


def _total(weights, prefix):
    return sum(w for name, w in weights.items() if name.startswith(prefix))


@given(params_st)
def test_target_weights_partition(params):
    w = M.target_weights(params)
    assert all(v > 0 for v in w.values())
    assert all((M.MACRO_DIR / name).exists() for name in w)
    # gender x age x muscle x weight: both sides always have files -> sums to 1
    assert_close(_total(w, "universal-"), 1.0)
    if M.race_targets_available():
        assert_close(sum(v for n, v in w.items() if n.split("-")[0] in M.RACES), 1.0)
    # height / proportions: the average side has no file -> sum = the other side's weight
    for var, folder in (("height", "height/"), ("proportions", "proportions/")):
        side = sum(x for _, x in M.variable_components(var, getattr(params, var)))
        assert_close(_total(w, folder), side, err_msg=var)


def test_variable_components_follow_macro_json():
    # read the numbers from macro.json, as the code does: linear within each part
    for var, spec in M.macro_config()["macrotargets"].items():
        for part in spec["parts"]:
            lo, hi = part["lowest"], part["highest"]
            for t in (0.25, 0.5):
                got = dict(M.variable_components(var, lo + t * (hi - lo)))
                if part["low"]:
                    assert_close(got[part["low"]], 1 - t, scale=1.0)
                if part["high"]:
                    assert_close(got[part["high"]], t, scale=1.0)


def test_gender_moves_weight_from_female_to_male_files():
    def female_share(g):
        w = M.target_weights(M.MacroParams(gender=g, muscle=0.9, height=0.9))
        fem = sum(v for n, v in w.items() if "female" in n)
        return fem / sum(v for n, v in w.items() if "male" in n)  # "male" is in "female" too

    assert female_share(0.0) > 0.98 and female_share(1.0) < 0.02
    assert female_share(0.0) > female_share(0.3) > female_share(0.7) > female_share(1.0)
    assert_close(female_share(0.5), 0.5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"age": 0.3}, "age=0.3"),
        ({"gender": 1.5}, "gender=1.5"),
        ({"height": float("nan")}, "height"),
    ],
)
def test_macro_params_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        M.MacroParams(**kwargs)


def test_age_years():
    assert M.MacroParams(age=0.5).age_years == 25 and M.MacroParams(age=1).age_years == 90


# ------------------------------------------------------------------ shapes


def test_sampling_and_shapes_are_deterministic_and_fast():
    start = time.perf_counter()
    pop = M.sample_adults(jax.random.key(0), 300)
    assert pop == M.sample_adults(jax.random.key(0), 300)
    assert pop != M.sample_adults(jax.random.key(1), 300)
    ages = np.array([p.age for p in pop])
    assert ages.min() >= 0.5 and ages.max() < 1.0
    genders = np.array([p.gender for p in pop])
    assert (genders < 0.2).sum() > 30 and (genders > 0.8).sum() > 30  # both sexes covered
    V = M.shape_vertices_batch(pop)
    assert V.shape == (300, N_VERTICES, 3)
    assert time.perf_counter() - start < 20  # measured: ~2 s including the basis load
    # displacements (< 1 dm) summed in float32 over ~200 targets, in BLAS's order: 64 ulps
    disp = np.abs(M.shape_vertices(pop[7]) - A.load_base_mesh().vertices).max()
    assert_close(V[7], M.shape_vertices(pop[7]), scale=disp, ulps=64, dtype=np.float32)
    np.testing.assert_array_equal(M.shape_vertices(pop[7]), M.shape_vertices(pop[7]))
    assert np.isfinite(V).all()


def test_default_params_give_the_base_mesh_without_ethnic_targets(mesh):
    v = M.shape_vertices(M.MacroParams())
    if not M.race_targets_available():
        # every average target is empty and the tiny max-muscle/weight share is 2e-5
        assert_near(
            v,
            mesh.vertices,
            atol=1e-3,
            why="the 2e-5 max-muscle/weight share moves no vertex by 1e-3 dm",
        )
    base = np.zeros_like(mesh.vertices)
    # the same float32 displacement, added to the base in float64 or not
    assert_close(M.shape_vertices(M.MacroParams(), base), v - mesh.vertices,
                 scale=np.abs(mesh.vertices).max())  # fmt: skip


def test_tall_man_is_taller_than_short_woman(mesh):
    tall = M.stature(M.shape_vertices(M.MacroParams(gender=1, height=1)), mesh)
    short = M.stature(M.shape_vertices(M.MacroParams(gender=0, height=0)), mesh)
    assert tall > 2.2 and short < 1.4  # metres (measured 2.37 and 1.31)
    # the feet stay on the same floor: height targets grow the body upwards
    for v in (M.shape_vertices(M.MacroParams(height=h)) for h in (0, 1)):
        assert_near(
            v[mesh.body_vertices, 1].min(),
            -8.17,
            atol=0.05,
            why="height targets grow the body upwards: the soles move < 0.05 dm",
        )
