"""Motion metrics: LSP joints against the full forward pass, Procrustes against an
independent NumPy solution and a rotation search, the protocol's visibility rules,
PCK on constructed cases, and DTW against an enumeration of every path."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

import actionkit as ak
from actionkit.body.makehuman.build import load_body
from actionkit.metrics import (
    LSP_NAMES,
    SMPL_TO_LSP,
    accumulated_cost,
    at_frames,
    dtw_align,
    dtw_path,
    head_top_vertex,
    lsp_from_smpl,
    lsp_joints,
    mean_error,
    mpjpe,
    pa_mpjpe,
    pck,
    per_frame,
    per_target_frame,
    procrustes_align,
    procrustes_transform,
)

LEADS = [(), (2, 3)]
forward = jax.jit(ak.smpl_forward)  # one compile per shape, not one per primitive
KIT_HEAD_TOP = 3686  # stated in head_top_vertex's docstring


@pytest.fixture(scope="module")
def body():
    return load_body()


def random_joints(seed, lead=(), num_j=14):
    """A rough body-sized point cloud ``[..., J, 3]`` in metres (float32)."""
    rng = np.random.default_rng(seed)
    return (0.4 * rng.standard_normal(lead + (num_j, 3))).astype(np.float32)


def similarity(points, seed):
    """``points`` moved by a random scale, rotation and translation (float64)."""
    rng = np.random.default_rng(seed)
    lead = points.shape[:-2]
    rot = Rotation.random(int(np.prod(lead, dtype=int)), random_state=seed).as_matrix()
    rot = rot.reshape(lead + (3, 3))
    scale = rng.uniform(0.5, 2.0, lead + (1, 1))
    trans = rng.uniform(-2.0, 2.0, lead + (1, 3))
    return scale * np.einsum("...ab,...jb->...ja", rot, points) + trans


def numpy_procrustes(p, q):
    """Independent float64 reference (HMR's column layout): ``[J, 3]`` x 2 ->
    ``(scale, R, t)`` minimising ``sum |scale R p + t - q|^2`` with ``det R = +1``."""
    x1, x2 = p.T - p.T.mean(1, keepdims=True), q.T - q.T.mean(1, keepdims=True)
    k = x1 @ x2.T
    u, _, vh = np.linalg.svd(k)
    z = np.eye(3)
    z[-1, -1] = np.sign(np.linalg.det(u @ vh))
    rot = vh.T @ z @ u.T
    scale = np.trace(rot @ k) / np.sum(x1**2)
    return scale, rot, q.mean(0) - scale * rot @ p.mean(0)


def best_for_rotation(rot, p, q):
    """Least squared error over scale >= 0 and translation for a fixed rotation."""
    x, y = p - p.mean(0), q - q.mean(0)
    rx = x @ rot.T
    scale = max(0.0, np.sum(rx * y) / np.sum(rx * rx))
    return np.sum((scale * rx - y) ** 2)


def rotation_search(p, q, seed=0):
    """The proper-rotation optimum by brute force: the best of 5,000 random rotations,
    polished by BFGS over the rotation vector. Returns its squared error."""
    rots = Rotation.random(5000, random_state=seed)
    errs = [best_for_rotation(r, p, q) for r in rots.as_matrix()]
    start = rots[int(np.argmin(errs))].as_rotvec()
    f = lambda w: best_for_rotation(Rotation.from_rotvec(w).as_matrix(), p, q)  # noqa: E731
    return minimize(f, start, method="BFGS", options={"gtol": 1e-12}).fun


# --- the 14 joints ---------------------------------------------------------------------


def test_lsp_names_and_smpl_indices():
    assert len(LSP_NAMES) == 14 and LSP_NAMES[-1] == "head_top"
    assert [ak.SMPL_JOINT_NAMES[i] for i in SMPL_TO_LSP] == list(LSP_NAMES[:13])
    assert SMPL_TO_LSP[12] == ak.SMPL_JOINT_NAMES.index("neck")


def test_head_top_vertex_rule(body, toy_model):
    assert head_top_vertex(body) == KIT_HEAD_TOP
    for model in (body, toy_model):
        w, v = np.asarray(model.weights), np.asarray(model.v_template)
        head = np.flatnonzero(w.argmax(1) == ak.SMPL_JOINT_NAMES.index("head"))
        top = head_top_vertex(model)
        assert top in head and v[top, 1] == v[head, 1].max()
    # on the kit's body it is also the highest vertex of all: the crown
    assert np.asarray(body.v_template)[:, 1].argmax() == KIT_HEAD_TOP


def test_head_top_vertex_needs_a_head_vertex(toy_model):
    no_head = toy_model.weights.at[:, ak.SMPL_JOINT_NAMES.index("head")].set(0.0)
    with pytest.raises(ValueError, match="model: expected some vertex .* head joint"):
        head_top_vertex(dataclasses.replace(toy_model, weights=no_head))


@pytest.mark.parametrize("lead", LEADS)
@pytest.mark.parametrize("which", ["kit", "toy"])
def test_lsp_joints_match_full_forward(which, lead, body, toy_model):
    model = body if which == "kit" else toy_model
    rng = np.random.default_rng(len(lead))
    pose = (0.5 * rng.standard_normal(lead + (72,))).astype(np.float32)
    betas = rng.standard_normal(lead + (model.num_betas,)).astype(np.float32)
    transl = rng.standard_normal(lead + (3,)).astype(np.float32)
    out = forward(model, pose, betas, transl)
    want = lsp_from_smpl(out.joints, out.vertices[..., head_top_vertex(model), :])
    got = lsp_joints(model, pose, betas, transl)
    assert got.shape == lead + (14, 3) and got.dtype == jnp.float32
    # the same sums in another order (regressor applied to shapedirs first), through
    # a 7-bone chain: rounding at the size of the posed coordinates
    assert_close(got, want, scale=np.abs(want).max(), ulps=64)


def test_lsp_joints_defaults_jit_and_fewer_betas(body):
    rng = np.random.default_rng(7)
    pose = (0.5 * rng.standard_normal((4, 72))).astype(np.float32)
    top = head_top_vertex(body)
    out = forward(body, pose)
    want = lsp_from_smpl(out.joints, out.vertices[..., top, :])
    # lsp_joints is jitted with the model as an argument: the head-top rule runs traced
    assert_close(lsp_joints(body, pose), want, scale=1.0)
    betas = rng.standard_normal((1, 3)).astype(np.float32)  # 3 of 10, broadcast over frames
    out = forward(body, pose, betas)
    got = lsp_joints(body, pose, betas, head_top=top)
    assert_close(got, lsp_from_smpl(out.joints, out.vertices[..., top, :]), scale=1.0, ulps=64)


def test_lsp_joints_errors_name_the_argument(toy_model):
    pose = np.zeros((2, 72), np.float32)
    with pytest.raises(ValueError, match=r"pose: expected shape \[\.\.\., 72\], got \(2, 71\)"):
        lsp_joints(toy_model, np.zeros((2, 71), np.float32))
    with pytest.raises(ValueError, match=r"betas: .*S <= 10.*got \(2, 11\)"):
        lsp_joints(toy_model, pose, np.zeros((2, 11), np.float32))
    with pytest.raises(ValueError, match=r"transl: expected shape \[\.\.\., 3\], got \(2, 2\)"):
        lsp_joints(toy_model, pose, None, np.zeros((2, 2), np.float32))
    with pytest.raises(ValueError, match=r"leading dims must broadcast: got pose \(2, 72\)"):
        lsp_joints(toy_model, pose, np.zeros((3, 10), np.float32))
    with pytest.raises(ValueError, match=r"head_top: expected a vertex index in \[0, 300\)"):
        lsp_joints(toy_model, pose, head_top=300)
    with pytest.raises(ValueError, match=r"joints24: expected shape \[\.\.\., 24, 3\]"):
        lsp_from_smpl(np.zeros((14, 3)), np.zeros(3))
    with pytest.raises(ValueError, match=r"head_top: expected shape \[\.\.\., 3\], got \(2,\)"):
        lsp_from_smpl(np.zeros((24, 3)), np.zeros(2))


# --- Procrustes and PA-MPJPE -----------------------------------------------------------


@pytest.mark.parametrize("lead", LEADS)
def test_pa_mpjpe_zero_for_identical_and_similarity_invariant(lead):
    target = random_joints(0, lead)
    pred = target + 0.05 * random_joints(1, lead)
    err = pa_mpjpe(pred, target)
    assert err.shape == lead
    # 1 m coordinates in float32, read in mm
    assert_close(pa_mpjpe(target, target), np.zeros(lead), scale=1000.0)
    moved = similarity(pred.astype(np.float64), seed=2).astype(np.float32)
    # intermediates up to ~5 m (scale 2, translation 2), read in mm
    assert_close(pa_mpjpe(moved, target), err, scale=5000.0)
    assert np.all(np.asarray(err) > 1.0)


@pytest.mark.parametrize("lead", LEADS)
def test_procrustes_matches_numpy_reference(lead):
    target = random_joints(3, lead)
    pred = similarity(target + 0.1 * random_joints(4, lead), seed=5).astype(np.float32)
    scale, rot, trans = procrustes_transform(pred, target)
    aligned = procrustes_align(pred, target)
    assert scale.shape == lead and rot.shape == lead + (3, 3) and trans.shape == lead + (3,)
    flat = lambda a: np.asarray(a, np.float64).reshape(-1, 14, 3)  # noqa: E731
    for k, (p, q) in enumerate(zip(flat(pred), flat(target))):
        s_ref, r_ref, t_ref = numpy_procrustes(p, q)
        # float32 SVD of a 3x3 covariance of ~1 m points: a few hundred roundings
        assert_close(np.asarray(scale).reshape(-1)[k], s_ref, scale=1.0, ulps=256)
        assert_close(np.asarray(rot).reshape(-1, 3, 3)[k], r_ref, scale=1.0, ulps=256)
        assert_close(np.asarray(trans).reshape(-1, 3)[k], t_ref, scale=5.0, ulps=256)
        want = s_ref * p @ r_ref.T + t_ref
        assert_close(np.asarray(aligned).reshape(-1, 14, 3)[k], want, scale=5.0, ulps=256)
        assert np.linalg.det(np.asarray(rot).reshape(-1, 3, 3)[k]) > 0.99


def test_procrustes_equals_rotation_search():
    target = random_joints(6).astype(np.float64)
    pred = similarity(target + 0.15 * random_joints(7), seed=8)
    aligned = np.asarray(procrustes_align(pred.astype(np.float32), target.astype(np.float32)))
    ours = np.sum((aligned - target) ** 2)
    searched = rotation_search(pred, target)
    assert ours <= searched + 1e-5
    assert_near(ours, searched, atol=1e-5, why="BFGS from the best of 5,000 rotations "
                "polishes the optimum to ~1e-8 m^2; float32 alignment adds ~1e-6")  # fmt: skip


def test_reflection_is_not_allowed():
    # the target is the prediction mirrored (x -> -x): a reflection would fit exactly
    pred = random_joints(9).astype(np.float64)
    target = pred * np.array([-1.0, 1.0, 1.0])
    x, y = pred - pred.mean(0), target - target.mean(0)
    u, s, vt = np.linalg.svd(y.T @ x)
    mirror = u @ vt  # the unconstrained orthogonal fit has det -1 and no error
    assert np.linalg.det(mirror) < 0
    assert_close(np.sum(s) / np.sum(x * x) * x @ mirror.T, y, scale=1.0, dtype=np.float64)

    _, rot, _ = procrustes_transform(pred.astype(np.float32), target.astype(np.float32))
    assert_close(np.linalg.det(np.asarray(rot, np.float64)), 1.0, scale=1.0, dtype=np.float32)
    aligned = np.asarray(procrustes_align(pred.astype(np.float32), target.astype(np.float32)))
    ours = np.sum((aligned - target) ** 2)
    searched = rotation_search(pred, target)
    assert ours > 0.1  # a mirrored body cannot be aligned away
    assert ours <= searched + 1e-5
    assert_near(ours, searched, atol=1e-5, why="the proper-rotation optimum by search, "
                "polished by BFGS to ~1e-8 m^2; float32 alignment adds ~1e-6")  # fmt: skip
    s_ref, r_ref, t_ref = numpy_procrustes(pred, target)
    want = 1000 * np.linalg.norm(s_ref * pred @ r_ref.T + t_ref - target, axis=-1).mean()
    assert_close(pa_mpjpe(pred, target), want, scale=1000.0, ulps=256)


def test_weights_restrict_the_fit_to_visible_joints():
    target = random_joints(10)
    pred = similarity(target + 0.05 * random_joints(11), seed=12).astype(np.float32)
    visible = np.arange(14) < 9
    wild = pred.copy()
    wild[~visible] += 10.0  # invisible joints far off: they must not pull the fit
    got = procrustes_align(wild, target, visible)
    s, r, t = numpy_procrustes(pred[visible].astype(np.float64), target[visible])
    assert_close(got[visible], s * pred[visible] @ r.T + t, scale=5.0, ulps=256)
    # every joint is moved by the fitted transform, the invisible ones too
    assert_close(got[~visible], s * wild[~visible] @ r.T + t, scale=20.0, ulps=256)
    # and PA-MPJPE scores the visible ones only
    want = 1000 * np.linalg.norm(s * pred[visible] @ r.T + t - target[visible], axis=-1).mean()
    assert_close(pa_mpjpe(wild, target, visible), want, scale=5000.0, ulps=256)


def test_procrustes_degenerate_frames():
    target = random_joints(13)
    no_weights = procrustes_transform(target, target, np.zeros(14, bool))
    assert all(np.all(np.isnan(np.asarray(a))) for a in no_weights)
    point = np.zeros((14, 3), np.float32)  # a prediction collapsed to one point
    scale, rot, trans = procrustes_transform(point, target)
    assert float(scale) == 0.0
    assert_close(trans, target.mean(0), scale=1.0)


# --- the visibility rule and MPJPE -----------------------------------------------------


@pytest.mark.parametrize("metric", [mpjpe, pa_mpjpe])
def test_more_than_six_visible_joints_count(metric):
    target = random_joints(14, (2,))
    pred = target + 0.05 * random_joints(15, (2,))
    visible = np.zeros((2, 14), bool)
    visible[0, :7] = True  # 7 visible: counts
    visible[1, :6] = True  # 6 visible: does not
    err = np.asarray(metric(pred, target, visible))
    assert np.isfinite(err[0]) and np.isnan(err[1])
    assert_close(mean_error(err), err[0], scale=err[0])
    # the error averages the visible joints only
    wild = pred.copy()
    wild[0, 7:] += 5.0  # invisible joints only (the hips, 2 and 3, stay: so does the pelvis)
    assert_close(metric(wild, target, visible)[0], err[0], scale=5000.0)


def test_mpjpe_aligns_the_pelvis():
    target = random_joints(16, (2, 3))
    shifted = target + np.array([0.3, -1.0, 2.0], np.float32)
    assert_close(mpjpe(shifted, target), np.zeros((2, 3)), scale=3000.0)
    moved = target.copy()
    moved[..., 0, :] += np.array([0.14, 0.0, 0.0], np.float32)  # right ankle 14 cm off
    assert_close(mpjpe(moved, target), np.full((2, 3), 140.0 / 14), scale=1000.0)
    # a hip moved by d moves the pelvis by d / 2: every joint then errs by d / 2,
    # but the two hips by d / 2 as well -> mean d / 2
    hip = target.copy()
    hip[..., 2, :] += np.array([0.0, 0.1, 0.0], np.float32)
    assert_close(mpjpe(hip, target), np.full((2, 3), 50.0), scale=1000.0)
    # not rotation invariant: a rotated body errs, PA-MPJPE forgives it
    turned = np.einsum("ab,...jb->...ja", Rotation.from_euler("y", 90, degrees=True).as_matrix(),
                       target).astype(np.float32)  # fmt: skip
    assert np.all(np.asarray(mpjpe(turned, target)) > 10.0)
    assert_close(pa_mpjpe(turned, target), np.zeros((2, 3)), scale=1000.0)


@pytest.mark.parametrize("metric", [mpjpe, pa_mpjpe])
def test_jit_matches_eager(metric):
    target = random_joints(17, (2, 3))
    pred = target + 0.05 * random_joints(18, (2, 3))
    visible = np.random.default_rng(0).random((2, 3, 14)) < 0.8
    assert_close(jax.jit(metric)(pred, target, visible), metric(pred, target, visible),
                 scale=1000.0)  # fmt: skip


def test_metric_errors_name_the_argument():
    j14 = np.zeros((2, 14, 3), np.float32)
    with pytest.raises(
        ValueError, match=r"pred: expected shape \[\.\.\., J, 3\], got \(2, 14, 2\)"
    ):
        pa_mpjpe(j14[..., :2], j14)
    with pytest.raises(
        ValueError, match=r"target: expected shape \[\.\.\., 14, 3\], got \(2, 13, 3\)"
    ):
        mpjpe(j14, j14[:, :13])
    with pytest.raises(ValueError, match=r"visible: expected shape \[\.\.\., 14\], got \(2, 13\)"):
        pa_mpjpe(j14, j14, np.ones((2, 13), bool))
    with pytest.raises(ValueError, match=r"weights: expected shape \[\.\.\., 14\], got \(13,\)"):
        procrustes_align(j14, j14, np.ones(13))
    with pytest.raises(ValueError, match=r"leading dims must broadcast"):
        pa_mpjpe(j14, np.zeros((3, 14, 3)))
    with pytest.raises(ValueError, match=r"pelvis: expected joint indices in \[0, 14\)"):
        mpjpe(j14, j14, pelvis=(2, 14))
    with pytest.raises(TypeError, match=r"pred: expected a real numeric array"):
        pa_mpjpe(np.zeros((14, 3), complex), j14[0])  # fmt: skip


# --- PCK ---------------------------------------------------------------------------------


def symmetric_keypoints(seed, lead=()):
    """14 keypoints in [-1, 1] as 7 pairs mirrored about their centroid, with each
    pair's offset at least 0.4 (45 px at 224): ``(target [..., 14, 2], halves)``."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi, lead + (7,))
    radius = rng.uniform(0.4, 0.6, lead + (7,))
    half = radius[..., None] * np.stack([np.cos(angle), np.sin(angle)], -1)  # [..., 7, 2]
    centre = rng.uniform(-0.2, 0.2, lead + (1, 2))
    return np.concatenate([centre + half, centre - half], axis=-2), half


@pytest.mark.parametrize("lead", LEADS)
@pytest.mark.parametrize("num_pairs_moved", [0, 1, 3])
def test_pck_counts_the_keypoints_moved_beyond_the_threshold(lead, num_pairs_moved):
    target, half = symmetric_keypoints(20, lead)
    # move pair k by -d and +d with d = -y/2 + |y|/2 n (n perpendicular to y): the
    # means and the least-squares scale stay exactly those of the target (s = 1,
    # t = 0), and each moved keypoint lands |y| / sqrt(2) >= 0.28 (31 px) away
    normal = np.stack([-half[..., 1], half[..., 0]], -1)
    delta = -0.5 * half + 0.5 * normal
    pred = target.copy()
    pred[..., :num_pairs_moved, :] += delta[..., :num_pairs_moved, :]
    pred[..., 7 : 7 + num_pairs_moved, :] -= delta[..., :num_pairs_moved, :]
    got = pck(pred.astype(np.float32), target.astype(np.float32))
    assert got.shape == lead
    assert_close(got, np.full(lead, 1 - 2 * num_pairs_moved / 14), scale=1.0)


def test_pck_forgives_scale_and_translation_not_rotation():
    target, _ = symmetric_keypoints(21, (5,))
    copy = 0.5 * target + np.array([0.3, -0.2])
    assert_close(pck(copy, target), np.ones(5), scale=1.0)
    turned = target @ Rotation.from_euler("z", 90, degrees=True).as_matrix()[:2, :2].T
    assert np.all(np.asarray(pck(turned, target)) < 0.5)
    # the threshold is alpha * img_size pixels: one keypoint 10 px off (about 9 px after
    # the fit) passes at alpha = 0.05 (11.2 px) and fails at alpha = 0.0125 (2.8 px)
    off = target.copy()
    off[..., 0, 0] += 10.0 / 112  # 112 px per unit of [-1, 1] at img_size 224
    assert_close(pck(off, target), np.ones(5), scale=1.0)
    assert_close(pck(off, target, alpha=0.0125), np.full(5, 13 / 14), scale=1.0)
    assert_close(pck(off / 2 - 0.5, target / 2 - 0.5, img_size=448), np.ones(5), scale=1.0)


def test_pck_needs_six_visible():
    target, _ = symmetric_keypoints(22, (2,))
    visible = np.zeros((2, 14), bool)
    visible[0, :6] = True  # 6 visible: counts
    visible[1, :5] = True  # 5: NaN
    got = np.asarray(pck(target, target, visible))
    assert got[0] == 1.0 and np.isnan(got[1])
    with pytest.raises(ValueError, match=r"pred2d: expected shape \[\.\.\., J, 2\]"):
        pck(np.zeros((14, 3)), np.zeros((14, 3)))
    with pytest.raises(ValueError, match=r"alpha: expected a positive fraction"):
        pck(target, target, alpha=0.0)


# --- reductions ----------------------------------------------------------------------


def test_per_frame_and_at_frames():
    errors = np.arange(2 * 30, dtype=np.float32).reshape(2, 30)
    errors[1, 4] = np.nan  # a frame that did not count
    curve = per_frame(errors)
    assert curve.shape == (30,)
    assert float(curve[4]) == errors[0, 4]
    table = at_frames(curve)
    assert list(table) == [1, 5, 10, 20, 30]
    assert table[1] == 15.0 and table[5] == 4.0 and table[30] == 44.0
    assert at_frames(curve, frames=(2,)) == {2: 16.0}
    with pytest.raises(
        ValueError, match=r"frames: expected 1-based frames in \[1, 30\].*\[0, 31\]"
    ):
        at_frames(curve, frames=(0, 5, 31))
    with pytest.raises(ValueError, match=r"errors_per_frame: expected shape \[T\]"):
        at_frames(errors)
    assert np.isnan(float(mean_error(np.full(3, np.nan))))


# --- DTW ---------------------------------------------------------------------------------


def all_paths(num_t, num_s):
    """Every monotone path from (0, 0) to (T-1, S-1) with steps (1,0), (0,1), (1,1)."""

    def extend(path):
        i, j = path[-1]
        if (i, j) == (num_t - 1, num_s - 1):
            yield path
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < num_t and j + dj < num_s:
                yield from extend(path + [(i + di, j + dj)])

    return list(extend([(0, 0)]))


@pytest.mark.parametrize("shape", [(4, 5), (5, 4), (1, 4), (3, 3)])
def test_dtw_equals_brute_force(shape):
    cost = np.random.default_rng(sum(shape)).random(shape).astype(np.float32)
    paths = all_paths(*shape)
    best = min(sum(float(cost[p]) for p in path) for path in paths)  # in float64
    total = float(accumulated_cost(cost)[-1, -1])
    # a handful of float32 additions of values <= 1, as prefix sums up to ~T + S
    assert_close(total, best, scale=float(sum(shape)), dtype=np.float32)
    i, j = dtw_path(cost)
    assert (i[0], j[0]) == (0, 0) and (i[-1], j[-1]) == (shape[0] - 1, shape[1] - 1)
    steps = set(zip(np.diff(i).tolist(), np.diff(j).tolist()))
    assert steps <= {(1, 0), (0, 1), (1, 1)}
    assert list(zip(i.tolist(), j.tolist())) in paths
    assert_close(cost[i, j].sum(), best, scale=float(sum(shape)), dtype=np.float32)


def test_dtw_never_worse_than_no_warping():
    rng = np.random.default_rng(30)
    for trial in range(20):
        num = (2, 5, 11)[trial % 3]  # three shapes: one compile each
        pred, target = rng.standard_normal((2, num, 14, 3)).astype(np.float32)
        pa, ta = dtw_align(pred, target)
        warped = float(np.linalg.norm(pa - ta, axis=-1).mean(-1).sum())
        straight = float(np.linalg.norm(pred - target, axis=-1).mean(-1).sum())
        assert warped <= straight + 1e-4 * straight, trial


def test_dtw_undoes_a_change_of_speed():
    target = random_joints(31, (10,))
    pred = np.repeat(target, 2, axis=0)[::3]  # the same motion, faster: 7 frames for 10
    pred_aligned, target_aligned = dtw_align(pred, target)
    assert len(pred_aligned) >= 10
    err = pa_mpjpe(pred_aligned, target_aligned)
    i, j = dtw_path(jnp.mean(jnp.linalg.norm(pred[:, None] - target[None], axis=-1), -1))
    assert_close(dtw_align(pred, target)[1], target[j], scale=1.0)
    curve = per_target_frame(err, j, 10)
    assert curve.shape == (10,)
    # every frame of the faster copy is a frame of the target, so most pair exactly
    assert float(np.median(np.asarray(curve))) < 1e-2
    # a custom frame cost
    l1 = lambda a, b: jnp.abs(a - b).sum()  # noqa: E731
    assert dtw_align(pred, target, frame_cost=l1)[0].shape[1:] == (14, 3)


def test_dtw_errors_name_the_argument():
    with pytest.raises(ValueError, match=r"cost: expected shape \[T, S\].*got \(4,\)"):
        dtw_path(np.zeros(4))
    with pytest.raises(ValueError, match=r"cost: expected shape \[T, S\] with T, S >= 1"):
        accumulated_cost(np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match=r"cost: expected shape \[T, S\] with T, S >= 1"):
        accumulated_cost(np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"pred, target: expected shapes \[T, \.\.\.\]"):
        dtw_align(np.zeros((4, 14, 3)), np.zeros((5, 13, 3)))
    with pytest.raises(ValueError, match=r"frame_cost: expected a scalar per pair"):
        dtw_align(np.zeros((4, 14, 3)), np.zeros((5, 14, 3)), frame_cost=lambda a, b: a - b)


def test_all_paths_enumeration_is_complete():
    # Delannoy numbers: D(3, 4) = 129 monotone paths on a 4 x 5 grid
    assert len(all_paths(4, 5)) == 129
    assert len({tuple(p) for p in all_paths(4, 5)}) == 129
