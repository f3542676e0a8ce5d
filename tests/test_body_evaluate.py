"""Measurements of the finished body (actionkit.body.evaluate), and the shape-space pieces
of actionkit.body.fitting: each checked against an independent computation or a law
the skinning must obey (LBS shrinks a twisted two-joint vertex by |w + (1 - w) e^(i t)|,
DQS keeps every radius), and the held-out errors against the build's own report."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near

from actionkit.body import evaluate
from actionkit.body.fitting import REGIONS, principal_components, scale_components
from actionkit.body.makehuman import build
from actionkit.body.skeleton import SMPL_JOINT_NAMES
from actionkit.body.smpl import shape_blend, smpl_forward

J = SMPL_JOINT_NAMES.index


@pytest.fixture(scope="module")
def body():
    return build.load_body()


@pytest.fixture(scope="module")
def sweep(body):
    return evaluate.twist_sweep(body, (0.0, 90.0, 135.0, 180.0))


def rodrigues(rotvec):
    """Float64 reference: ``[..., 3] -> [..., 3, 3]``, written apart from the kit's."""
    rotvec = np.asarray(rotvec, np.float64)
    t = np.linalg.norm(rotvec, axis=-1)[..., None, None]
    k = np.zeros(rotvec.shape[:-1] + (3, 3))
    x, y, z = rotvec[..., 0], rotvec[..., 1], rotvec[..., 2]
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -z, y, -x
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = z, -y, x
    safe = np.where(t == 0, 1.0, t)
    a, b = np.sin(safe) / safe, (1 - np.cos(safe)) / safe**2
    return np.eye(3) + np.where(t == 0, 0.0, a) * k + np.where(t == 0, 0.5, b) * (k @ k)


# --- distance to a bone's line ------------------------------------------------------------


def test_distance_to_line_matches_the_cross_product():
    rng = np.random.default_rng(0)
    start, end = rng.normal(size=3), rng.normal(size=3)
    points = rng.normal(size=(50, 3))
    u = (end - start) / np.linalg.norm(end - start)
    want = np.linalg.norm(np.cross(points - start, u), axis=1)
    assert_close(evaluate.distance_to_line(points, start, end), want)
    # the whole line: any two points on it give the same distances
    far = start + 3.0 * (end - start)
    assert_close(evaluate.distance_to_line(points, far, start), want, scale=10.0)
    on_line = start + np.linspace(-2, 3, 7)[:, None] * (end - start)
    assert_close(evaluate.distance_to_line(on_line, start, end), np.zeros(7), scale=10.0)


@pytest.mark.parametrize(
    "points, start, end, words",
    [
        (np.zeros((4, 2)), np.zeros(3), np.ones(3), "points"),
        (np.zeros((4, 3)), np.zeros(2), np.ones(3), "start"),
        (np.zeros((4, 3)), np.ones(3), np.ones(3), "two different points"),
    ],
)
def test_distance_to_line_errors(points, start, end, words):
    with pytest.raises(ValueError, match=words):
        evaluate.distance_to_line(points, start, end)


# --- swing and twist ------------------------------------------------------------------------


def test_swing_twist_recomposes_the_rotation():
    rng = np.random.default_rng(1)
    rotvec = 1.5 * rng.normal(size=(200, 3))
    axis = rng.normal(size=3)
    swing, twist = evaluate.swing_twist(rotvec, axis)
    assert swing.shape == (200, 3) and twist.shape == (200,)
    u = axis / np.linalg.norm(axis)
    assert_close(rodrigues(swing) @ rodrigues(twist[:, None] * u), rodrigues(rotvec), scale=4.0)
    assert_close(swing @ u, np.zeros(200), scale=4.0)  # the swing axis is perpendicular
    assert np.all(np.abs(twist) <= np.pi + 1e-12)


def test_swing_twist_of_pure_twists_and_swings():
    axis = np.array([0.0, 0.6, 0.8])
    swing, twist = evaluate.swing_twist(-1.2 * axis, axis)
    assert_close(twist, -1.2, scale=4.0)
    assert_close(swing, np.zeros(3), scale=4.0)
    side = np.array([1.0, 0.0, 0.0])  # perpendicular to axis
    swing, twist = evaluate.swing_twist(0.9 * side, axis)
    assert_close(twist, 0.0, scale=4.0)
    assert_close(swing, 0.9 * side, scale=4.0)
    swing, twist = evaluate.swing_twist(np.pi * side, axis)  # a half turn: no defined twist
    assert_close(twist, 0.0, scale=4.0)
    assert_close(np.linalg.norm(swing), np.pi, scale=4.0)


def test_the_notebooks_elbow_rotation_is_mostly_twist_and_swing():
    # (60, 0, 110) degrees reads like "twist 60, bend 110", but is one 125 degree rotation
    swing, twist = evaluate.swing_twist(np.radians([60.0, 0.0, 110.0]), [1.0, 0.0, 0.0])
    assert_near(np.degrees(twist), 85.6, atol=0.05, why="rounded to 0.1 degree")
    assert_near(np.degrees(np.linalg.norm(swing)), 102.5, atol=0.05, why="rounded to 0.1 degree")


def test_swing_twist_errors():
    with pytest.raises(ValueError, match="non-zero"):
        evaluate.swing_twist(np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"\[\.\.\., 3\]"):
        evaluate.swing_twist(np.ones(4), np.ones(3))


# --- one joint posed --------------------------------------------------------------------------


def test_bone_axis_and_twist_pose(body):
    origin, direction = evaluate.bone_axis(body, "left_elbow")
    rest = np.asarray(body.J_regressor, np.float64) @ np.asarray(body.v_template, np.float64)
    assert_close(origin, rest[J("left_elbow")], dtype=np.float32)
    toward = rest[J("left_wrist")] - rest[J("left_elbow")]
    assert_close(direction, toward / np.linalg.norm(toward), dtype=np.float32)
    pose = evaluate.twist_pose(body, "left_elbow", 2.0).reshape(24, 3)
    assert_close(pose[J("left_elbow")], 2.0 * direction, dtype=np.float32)
    assert not np.delete(pose, J("left_elbow"), axis=0).any()
    for joint, words in (("spine3", "3 children"), ("pelvis", r"\[1, 24\)"), ("elbow", "names")):
        with pytest.raises(ValueError, match=words):
            evaluate.bone_axis(body, joint)


def test_bend_pose():
    pose = evaluate.bend_pose("left_knee", 0.5, axis=(2.0, 0.0, 0.0)).reshape(24, 3)
    assert_close(pose[J("left_knee")], [0.5, 0.0, 0.0])
    assert np.count_nonzero(pose) == 1
    with pytest.raises(ValueError, match="axis"):
        evaluate.bend_pose("left_knee", 0.5, axis=(0.0, 0.0, 0.0))


# --- three skinnings ----------------------------------------------------------------------------


def test_skinnings_agree_with_smpl_forward_and_at_rest(body):
    poses = np.stack([evaluate.twist_pose(body, "left_elbow", 1.0), np.zeros(72, np.float32)])
    out = evaluate.skinnings(body, poses)
    assert out["lbs"].shape == (2, body.num_vertices, 3) and out["joints"].shape == (2, 24, 3)
    assert_close(out["corrected"], smpl_forward(body, jnp.asarray(poses)).vertices, scale=2.0)
    template = np.asarray(body.v_template)
    for method in evaluate.METHODS:  # the rest pose: every skinning gives the template
        assert_close(out[method][1], template, scale=2.0, err_msg=method)
    with pytest.raises(ValueError, match="72"):
        evaluate.skinnings(body, np.zeros(71))


def test_heldout_errors_reproduce_the_build_report(body):
    errors = evaluate.skinning_errors(body, evaluate.heldout_poses())
    pb = build.load_report()["pose_blend_shapes"]
    assert errors["num_poses"] == pb["num_holdout"] == 300
    for region in REGIONS:
        assert errors["num_vertices"][region] == pb[f"{region}_num_vertices"]
        for ours, theirs in (("lbs", "lbs"), ("corrected", "fit")):
            for stat in ("mean", "p95"):
                want = pb[f"{region}_{theirs}_{stat}_mm"]
                assert_near(errors[ours][region][f"{stat}_mm"], want, atol=1e-3 * want + 1e-4,
                            why="the same poses and model as the build's fit; only the float32 "
                                "batching differs", err_msg=f"{region} {ours} {stat}")  # fmt: skip
    assert_near(errors["lbs"]["body"]["p95_mm"], pb["lbs_p95_mm"], atol=1e-3 * pb["lbs_p95_mm"],
                why="the same poses and model as the build's fit")  # fmt: skip
    for method in ("lbs", "corrected"):
        for region, s in errors[method].items():
            assert s["mean_mm"] <= s["p95_mm"] <= s["max_mm"], (method, region)
    for region in errors["lbs"]:  # the correctives help everywhere, at the 95th percentile
        assert errors["corrected"][region]["p95_mm"] < errors["lbs"][region]["p95_mm"], region


def test_skinning_errors_without_correctives(body):
    plain = dataclasses.replace(body, posedirs=jnp.zeros_like(body.posedirs))
    poses = evaluate.heldout_poses()[:7]
    errors = evaluate.skinning_errors(plain, poses, batch=3)  # a padded last batch
    assert errors["num_poses"] == 7
    for region, s in errors["lbs"].items():
        assert errors["corrected"][region] == s, region
    with pytest.raises(ValueError, match="poses"):
        evaluate.skinning_errors(body, np.zeros((0, 72)))
    with pytest.raises(ValueError, match="batch"):
        evaluate.skinning_errors(body, poses, batch=0)


def test_heldout_poses_are_the_builds_last_fifth():
    cfg = dataclasses.replace(build.PRESETS["test"])
    poses = evaluate.heldout_poses(cfg)
    assert poses.shape == (round(0.2 * cfg.num_pose_samples), 72)
    assert not poses.reshape(-1, 24, 3)[:, 0].any()  # the root is never posed


# --- the candy wrapper ---------------------------------------------------------------------------


def test_lbs_shrinks_a_two_joint_vertex_as_the_blend_of_rotations_predicts(body, sweep):
    w = np.asarray(body.weights, np.float64)[sweep.vertices]
    parent, joint = J("left_shoulder"), J("left_elbow")
    two = np.flatnonzero(np.isclose(w[:, parent] + w[:, joint], 1.0, atol=1e-6))
    assert len(two) > 10, "the elbow's blend zone has vertices on exactly these two joints"
    # the shoulder's transform is the identity, the elbow's a rotation about the bone's line:
    # the part across the line scales by |w_s + w_e e^(i t)|
    for a, angle in enumerate(np.radians(sweep.angles_deg)):
        ws, we = w[two, parent], w[two, joint]
        factor = np.sqrt(ws**2 + we**2 + 2 * ws * we * np.cos(angle))
        want = factor * sweep.vertex_rest_mm[two]
        assert_close(sweep.vertex_radius_mm["lbs"][a, two], want, scale=1e3, dtype=np.float32,
                     err_msg=f"{sweep.angles_deg[a]} degrees")  # fmt: skip


def test_dqs_keeps_every_radius_and_lbs_collapses(sweep):
    for a in range(len(sweep.angles_deg)):
        assert_close(sweep.vertex_radius_mm["dqs"][a], sweep.vertex_rest_mm, scale=1e3,
                     dtype=np.float32)  # fmt: skip
    assert_close(sweep.radius_mm["lbs"][0], sweep.rest_mm, scale=1e3, dtype=np.float32)
    lbs, _ = sweep.narrowest("lbs")
    corrected, _ = sweep.narrowest("corrected")
    assert np.all(np.diff(lbs) < 0), "the more twist, the narrower"
    assert lbs[-1] < 0.3, "a half turn collapses the elbow to under 30% of its radius"
    assert np.all(corrected[1:] > lbs[1:]), "the correctives help, if not much"


def test_twist_sweep_uses_the_given_distance(body, sweep):
    def doubled_distance(points, start, end):
        return 2 * evaluate.distance_to_line(points, start, end)

    doubled = evaluate.twist_sweep(body, sweep.angles_deg, distance=doubled_distance)
    assert_close(doubled.rest_mm, 2 * sweep.rest_mm)
    assert_close(doubled.radius_mm["lbs"], 2 * sweep.radius_mm["lbs"])
    with pytest.raises(ValueError, match="radii"):
        evaluate.twist_sweep(body, (90.0,), distance=lambda p, a, b: np.zeros(3))
    with pytest.raises(ValueError, match="span"):
        evaluate.twist_sweep(body, (90.0,), span=(0.5, 0.1))


def test_dqs_bulges_at_a_bend_where_lbs_does_not(body):
    bulge = evaluate.bend_bulge(body, (60.0, 120.0))
    assert bulge["num_vertices"] > 10
    assert bulge["dqs"]["out_mm"][1] > 3 * bulge["lbs"]["out_mm"][1] > 0
    for method in evaluate.METHODS:
        assert np.all(bulge[method]["in_mm"] <= 0) and np.all(bulge[method]["out_mm"] >= 0)
    with pytest.raises(ValueError, match="parent and one child"):
        evaluate.bend_bulge(body, joint="left_hand")


# --- the shape space ------------------------------------------------------------------------


def test_shape_component_sizes(body):
    sizes = evaluate.shape_component_sizes(body, sigma=2.0)
    assert sizes["height_cm"].shape == sizes["arm_span_cm"].shape == (body.num_betas, 2)
    v = np.asarray(shape_blend(body.v_template, body.shapedirs, jnp.asarray([2.0])), np.float64)
    t = np.asarray(body.v_template, np.float64)
    assert_close(sizes["height_cm"][0, 1], 100 * (np.ptp(v[:, 1]) - np.ptp(t[:, 1])), scale=200.0,
                 dtype=np.float32)  # fmt: skip
    assert_close(sizes["arm_span_cm"][0, 1], 100 * (np.ptp(v[:, 0]) - np.ptp(t[:, 0])),
                 scale=200.0, dtype=np.float32)  # fmt: skip
    # the first component is overall size: the largest change in both, growing together
    assert np.argmax(np.abs(sizes["height_cm"][:, 1])) == 0
    assert np.argmax(np.abs(sizes["arm_span_cm"][:, 1])) == 0
    assert np.sign(sizes["height_cm"][0, 1]) == np.sign(sizes["arm_span_cm"][0, 1])
    assert_close(evaluate.statures(body, np.zeros(3)), np.ptp(t[:, 1]), dtype=np.float32)


def test_principal_components_and_scaling_rebuild_the_builds_shape_space():
    rng = np.random.default_rng(2)
    bodies = rng.normal(size=(9, 40, 3)) * np.linspace(0.5, 2.0, 3)
    template, shapedirs, ratio = build.shape_space(bodies, 4)
    mean, comps, sing = principal_components(bodies)
    assert comps.shape == (8, 120) and sing.shape == (8,)
    assert_close(np.linalg.norm(comps, axis=1), np.ones(8))
    assert np.all(np.diff(sing) <= 0)
    assert_close(mean, template)
    dirs = scale_components(comps[:4], sing[:4], len(bodies)).T.reshape(40, 3, 4)
    assert_close(dirs, shapedirs)
    assert_close(sing**2 / np.sum(sing**2), ratio)
    with pytest.raises(ValueError, match="N >= 2"):
        principal_components(bodies[:1])
    with pytest.raises(ValueError, match="singular_values"):
        scale_components(comps[:4], sing[:3], 9)
