"""The predictor's scoring, its non-learned baselines and its results tables, on small
hand-built windows (a toy body model, so every test stays fast)."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.figure import Figure

from actionkit.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from actionkit.estimate.train import body_joints, joint_basis
from actionkit.predict import baselines, evaluate, tables
from actionkit.predict.data import FUTURE, LENGTH, OBSERVED, Windows

T_975_2 = 4.302652729749464  # scipy.stats.t.ppf(0.975, 2), by hand from a t table


@pytest.fixture(scope="module")
def basis(toy_model):
    return joint_basis(toy_model)


MAX_WINDOWS = 8  # fake windows are drawn 8 at a time (one compiled shape), then cut


@jax.jit
def _fake_arrays(key, basis, pose_scale, est_noise):
    n = MAX_WINDOWS
    k_pose, k_betas, k_cam, k_noise = jax.random.split(key, 4)
    pose = pose_scale * jax.random.normal(k_pose, (n, LENGTH, 72))
    betas = 0.5 * jax.random.normal(k_betas, (n, 10))
    u = jax.random.uniform(k_cam, (n, LENGTH, 3), minval=-1.0, maxval=1.0)
    camera = jnp.concatenate([0.9 + 0.1 * u[..., :1], 0.1 * u[..., 1:]], axis=-1)
    rotations = axis_angle_to_matrix(pose.reshape(n, LENGTH, 24, 3))
    joints = body_joints(basis, rotations, jnp.repeat(betas[:, None], LENGTH, axis=1))
    est_pose = pose + est_noise * jax.random.normal(k_noise, pose.shape)
    return pose, betas, camera, evaluate.project(joints, camera), est_pose


def fake_windows(key, n, basis, *, pose_scale=0.4, est_noise=0.0) -> Windows:
    """``n`` windows of random poses (each frame independent), random shapes and cameras;
    every joint visible; keypoints = the true joints seen by the true camera; the
    regressor's estimate is the truth plus ``est_noise`` (radians) on θ."""
    arrays = _fake_arrays(key, basis, pose_scale, est_noise)
    pose, betas, camera, keypoints, est_pose = (np.asarray(a[:n], np.float32) for a in arrays)
    est_betas = np.repeat(betas[:, None], LENGTH, axis=1)
    return Windows(
        obs_pose=est_pose[:, :OBSERVED], obs_betas=est_betas[:, :OBSERVED],
        obs_camera=camera[:, :OBSERVED], est_pose=est_pose, est_betas=est_betas,
        est_camera=camera, pose=pose, betas=betas, camera=camera,
        keypoints2d=keypoints, visibility=np.ones((n, LENGTH, 24), bool),
        label=np.zeros(n, np.int32), clip=np.arange(n, dtype=np.int32),
        start=np.zeros(n, np.int32), classes=("walk",), clip_names=tuple(f"c{k}" for k in range(n)),
    )  # fmt: skip


def truth(windows) -> baselines.Prediction:
    fut = slice(OBSERVED, LENGTH)
    return baselines.Prediction(windows.pose[:, fut],
                                np.repeat(windows.betas[:, None], FUTURE, axis=1),
                                windows.camera[:, fut])  # fmt: skip


# --- baselines -----------------------------------------------------------------------------


def test_constant_holds_the_last_observed_estimate(basis):
    w = fake_windows(jax.random.key(0), 3, basis, est_noise=0.05)
    pred = baselines.constant(w)
    assert pred.pose.shape == (3, FUTURE, 72) and pred.betas.shape == (3, FUTURE, 10)
    assert pred.camera.shape == (3, FUTURE, 3)
    for t in (0, 17, FUTURE - 1):
        np.testing.assert_array_equal(pred.pose[:, t], w.obs_pose[:, -1])
        np.testing.assert_array_equal(pred.betas[:, t], w.obs_betas[:, -1])
        np.testing.assert_array_equal(pred.camera[:, t], w.obs_camera[:, -1])


def test_oracle_reads_the_future_estimates(basis):
    w = fake_windows(jax.random.key(1), 2, basis, est_noise=0.05)
    pred = baselines.oracle(w)
    np.testing.assert_array_equal(pred.pose, w.est_pose[:, OBSERVED:])
    np.testing.assert_array_equal(pred.camera, w.est_camera[:, OBSERVED:])


def test_nearest_neighbour_finds_the_copy_and_returns_its_future(toy_model, basis):
    train = fake_windows(jax.random.key(2), 3, basis)
    query = train.subset([1])
    noise = 1e-4 * np.asarray(jax.random.normal(jax.random.key(3), query.obs_pose.shape))
    query = Windows(**{**query.__dict__, "obs_pose": query.obs_pose + noise.astype(np.float32),
                       "obs_camera": query.obs_camera + 0.5})  # fmt: skip
    assert baselines.nearest_indices(train, query, toy_model).tolist() == [1]
    # the basis path agrees, and a query that copies each training window finds itself
    assert baselines.nearest_indices(train, train, basis=basis).tolist() == [0, 1, 2]
    pred = baselines.nearest_neighbour(train, query, basis=basis)
    np.testing.assert_array_equal(pred.pose[0], train.pose[1, OBSERVED:])
    # shape and camera are the query's own last observed estimate, not the neighbour's
    np.testing.assert_array_equal(pred.betas[0], np.repeat(query.obs_betas[:, -1], FUTURE, 0))
    np.testing.assert_array_equal(pred.camera[0], np.repeat(query.obs_camera[:, -1], FUTURE, 0))


def test_nearest_neighbour_matches_brute_force_over_chunks(basis):
    train = fake_windows(jax.random.key(4), 7, basis)
    query = fake_windows(jax.random.key(5), 5, basis)
    got = baselines.nearest_indices(train, query, basis=basis, chunk=4)  # padded chunks
    ft = baselines.observed_features(train, basis).astype(np.float64)
    fq = baselines.observed_features(query, basis).astype(np.float64)
    want = ((fq[:, None] - ft[None]) ** 2).sum(-1).argmin(-1)
    np.testing.assert_array_equal(got, want)


# --- scoring --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def windows(basis):
    return fake_windows(jax.random.key(6), 4, basis)


def test_oracle_on_exact_estimates_scores_zero_and_full_pck(toy_model, basis, windows):
    scores = evaluate.score_windows(toy_model, *baselines.oracle(windows), windows, basis=basis)
    assert scores["pa_mpjpe"].shape == (4, FUTURE) and scores["pck"].shape == (4, FUTURE)
    assert scores["pa_mpjpe"].dtype == np.float64
    np.testing.assert_allclose(scores["pa_mpjpe"], 0.0, atol=0.05)  # mm, float32 Procrustes
    np.testing.assert_array_equal(scores["pck"], 1.0)


def test_global_rotation_is_free_and_a_wrong_pose_is_not(toy_model, basis, windows):
    pred = truth(windows)
    turn = axis_angle_to_matrix(jnp.array([0.3, -1.1, 0.4]))
    root = axis_angle_to_matrix(jnp.asarray(pred.pose[..., :3]))  # [N, 30, 3, 3]
    turned_root = np.asarray(matrix_to_axis_angle(jnp.einsum("ab,ntbc->ntac", turn, root)))
    turned = pred.pose.copy()
    turned[..., :3] = turned_root
    base = evaluate.score_windows(toy_model, *pred, windows, basis=basis)["pa_mpjpe"]
    rot = evaluate.score_windows(toy_model, turned, pred.betas, pred.camera, windows)["pa_mpjpe"]
    np.testing.assert_allclose(base, 0.0, atol=0.05)
    np.testing.assert_allclose(rot, 0.0, atol=0.05)
    wrong = pred.pose + 0.3 * np.asarray(jax.random.normal(jax.random.key(7), pred.pose.shape))
    bad = evaluate.score_windows(toy_model, wrong, pred.betas, pred.camera, windows, basis=basis)
    assert np.all(bad["pa_mpjpe"] > 1.0) and np.nanmean(bad["pck"]) < 1.0


def test_dtw_forgives_a_delay(toy_model, basis, windows):
    pred = truth(windows)
    late = np.maximum(np.arange(FUTURE) - 2, 0)  # frames 0, 0, 0, 1, 2, ...: 2 frames late
    delayed = baselines.Prediction(pred.pose[:, late], pred.betas, pred.camera[:, late])
    plain = evaluate.score_windows(toy_model, *delayed, windows, basis=basis)
    warped = evaluate.score_windows(toy_model, *delayed, windows, dtw=True, basis=basis)
    assert warped["pa_mpjpe"].shape == (4, FUTURE)
    assert np.nanmean(warped["pa_mpjpe"]) < 0.5 * np.nanmean(plain["pa_mpjpe"])
    assert np.nanmean(warped["pck"]) > np.nanmean(plain["pck"])
    # true frames 0..27 each have an exact partner (predicted frame j + 2) on the path
    np.testing.assert_allclose(warped["pa_mpjpe"][:, 2:28], 0.0, atol=0.05)
    # with DTW the truth itself still scores zero
    exact = evaluate.score_windows(toy_model, *pred, windows, dtw=True, basis=basis)
    np.testing.assert_allclose(exact["pa_mpjpe"], 0.0, atol=0.05)


def test_frames_with_too_few_visible_joints_are_nan(toy_model, basis, windows):
    from actionkit.estimate.regressor import lsp_visibility

    vis = windows.visibility.copy()
    vis[0, OBSERVED + 3] = False
    vis[0, OBSERVED + 3, :5] = True  # 5 of 24 SMPL joints: few LSP joints, under 6 in 2D
    np.testing.assert_array_equal(lsp_visibility(vis[0]), vis[0][:, evaluate.LSP_FROM_SMPL])
    hidden = Windows(**{**windows.__dict__, "visibility": vis})
    scores = evaluate.score_windows(toy_model, *truth(hidden), hidden, basis=basis)
    for metric in ("pa_mpjpe", "pck"):
        assert np.isnan(scores[metric][0, 3]) and np.isfinite(np.delete(scores[metric], 3, 1)).all()


def test_score_windows_names_the_bad_argument(toy_model, windows):
    pred = truth(windows)
    with pytest.raises(ValueError, match="pose"):
        evaluate.score_windows(toy_model, pred.pose[:, :29], pred.betas, pred.camera, windows)
    with pytest.raises(ValueError, match="betas"):
        evaluate.score_windows(toy_model, pred.pose, pred.betas[:, 0], pred.camera, windows)
    with pytest.raises(ValueError, match="camera"):
        evaluate.score_windows(toy_model, pred.pose, pred.betas, pred.camera[:3], windows)


def test_at_horizons_reads_the_table_frames():
    scores = np.tile(np.arange(1.0, FUTURE + 1), (3, 1))
    scores[0, 4] = np.nan
    assert evaluate.at_horizons(scores) == {1: 1.0, 5: 5.0, 10: 10.0, 20: 20.0, 30: 30.0}


# --- tables ---------------------------------------------------------------------------------


def _records(values, *, method="constant", metric="pa_mpjpe", horizons=(1, 30)):
    return [
        {"table": "table1", "method": method, "dataset": "synthetic", "seed": seed,
         "metric": metric, "horizon": h, "dtw": False, "value": v + h, "config_hash": "abc"}
        for seed, v in enumerate(values) for h in horizons
    ]  # fmt: skip


def test_aggregate_mean_and_student_t_interval():
    single = tables.make_records({1: 6.0, 30: 35.0}, table="table1", method="single",
                                 dataset="synthetic", seed=4, metric="pa_mpjpe", dtw=False,
                                 config_hash="abc")  # fmt: skip
    rows = tables.aggregate(_records([1.0, 2.0, 3.0]) + single)
    row = next(r for r in rows if r["method"] == "constant" and r["horizon"] == 1)
    assert row["n"] == 3 and row["seeds"] == [0, 1, 2]
    assert row["mean"] == pytest.approx(3.0)  # values 2, 3, 4
    assert row["ci95"] == pytest.approx(T_975_2 * 1.0 / math.sqrt(3))  # sd = 1
    single = next(r for r in rows if r["method"] == "single")
    assert single["n"] == 1 and single["mean"] == 6.0 and math.isnan(single["ci95"])
    with pytest.raises(ValueError, match="seed 0"):
        tables.aggregate(_records([1.0]) + _records([2.0]))


def test_markdown_table_cells():
    records = _records([1.0, 2.0, 3.0]) + _records([-0.5, -0.4, -0.3], metric="pck",
                                                   horizons=(1,))  # fmt: skip
    rows = tables.aggregate(records)
    md = tables.markdown_table(rows, metric="pa_mpjpe", dtw=False,
                               methods=["constant", "missing"], title="Table 1")  # fmt: skip
    ci = T_975_2 / math.sqrt(3)
    assert f"| constant | 3.0 ± {ci:.1f} | – | – | – | 32.0 ± {ci:.1f} |" in md
    assert "| missing | – | – | – | – | – |" in md
    assert "mean ± 95 % CI (Student t, n = 3 seeds)" in md and md.startswith("### Table 1")
    pck = tables.markdown_table(rows, metric="pck", dtw=False, methods=["constant"])
    # PCK in percent: values 0.5, 0.6, 0.7 (-0.5 + horizon 1, ...) -> 60.0 ± 24.8
    assert f"60.0 ± {100 * 0.1 * T_975_2 / math.sqrt(3):.1f}" in pck


def test_write_load_round_trip_and_bad_files(tmp_path):
    records = _records([1.0, float("nan")])
    records[0]["note"] = "kept"
    path = tables.write_results(tmp_path / "table1_synthetic.json", records, {"commit": "x"})
    meta, back = tables.load_results(path)
    assert meta == {"commit": "x"} and len(back) == len(records)
    assert back[0] == records[0] and math.isnan(back[-1]["value"])
    assert json.loads(path.read_text())["records"][-1]["value"] is None  # NaN as null
    assert [p.name for p in tmp_path.iterdir()] == ["table1_synthetic.json"]  # no temporaries

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "something-else", "meta": {}, "records": []}))
    with pytest.raises(ValueError, match="schema: expected 'actionkit-predictor-results-v1'"):
        tables.load_results(bad)
    doc = json.loads(path.read_text())
    doc["records"][1]["dtw"] = "no"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"records\[1\]: dtw: expected a bool"):
        tables.load_results(bad)
    del doc["records"][1]["dtw"], doc["records"][2]["seed"]
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"records\[1\]: missing the keys \['dtw'\]"):
        tables.load_results(bad)


def test_config_hash_is_canonical():
    a = tables.config_hash({"b": 1, "a": [1, 2]})
    assert a == tables.config_hash({"a": [1, 2], "b": 1}) and len(a) == 12
    assert a != tables.config_hash({"a": [1, 2], "b": 2})


def test_table_figure_has_one_line_per_method():
    rows = tables.aggregate(_records([1.0, 2.0, 3.0]) + _records([2.0, 2.5], method="nn"))
    fig = tables.table_figure(rows, metric="pa_mpjpe", dtw=False, methods=["constant", "nn"],
                              title="Table 1, synthetic")  # fmt: skip
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    labelled = [line.get_label() for line in ax.lines if not line.get_label().startswith("_")]
    assert labelled == ["constant", "nn"]
    assert len(ax.tables) == 0 and len(fig.axes[1].tables) == 1  # the numbers sit below
