"""The memory-guided predictor: shapes, the query-read, the training stages, files, and the
data-parallel step (``actionkit.predict.model`` and ``.train``)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from actionkit.estimate.prior import PriorConfig, fit_prior
from actionkit.estimate.train import joint_basis
from actionkit.predict import losses as L
from actionkit.predict import model as M
from actionkit.predict import train as T
from actionkit.predict.data import FUTURE, LENGTH, OBSERVED, Windows

TINY = M.PRESETS["tiny"]
CLASSES = ("a", "b", "c")


def fake_windows(key, n: int, basis=None) -> Windows:
    """``n`` windows of smooth random motion, estimates = truth + noise, all visible; the
    2D keypoints are the true joints (of ``basis``) seen by the true camera."""
    k = jax.random.split(key, 4)
    base = 0.3 * jax.random.normal(k[0], (n, 1, 72))
    speed = 0.02 * jax.random.normal(k[1], (n, 1, 72))
    pose = np.asarray(base + speed * jnp.arange(LENGTH)[None, :, None], np.float32)
    est = pose + np.asarray(0.01 * jax.random.normal(k[2], pose.shape), np.float32)
    betas = np.asarray(0.5 * jax.random.normal(k[3], (n, 10)), np.float32)
    # cameras vary (a constant input would leave BatchNorm dividing by sqrt(eps))
    camera = np.array([0.5, 0.0, 0.1], np.float32) + np.asarray(
        0.05 * jax.random.normal(jax.random.fold_in(key, 9), (n, 1, 3)), np.float32
    )
    camera = np.repeat(camera, LENGTH, 1)
    keypoints = np.zeros((n, LENGTH, 24, 2), np.float32)
    if basis is not None:
        joints = L._joints(
            basis, jnp.asarray(pose), jnp.broadcast_to(betas[:, None], (n, LENGTH, 10))
        )
        keypoints = np.asarray(L._project(joints, jnp.asarray(camera)), np.float32)
    arrays = dict(
        obs_pose=est[:, :OBSERVED],
        obs_betas=np.repeat(betas[:, None], OBSERVED, 1),
        obs_camera=camera[:, :OBSERVED],
        est_pose=est,
        est_betas=np.repeat(betas[:, None], LENGTH, 1),
        est_camera=camera,
        pose=pose,
        betas=betas,
        camera=camera,
        keypoints2d=keypoints,
        visibility=np.ones((n, LENGTH, 24), bool),
        label=(np.arange(n) % 3).astype(np.int32),
        clip=np.zeros(n, np.int32),
        start=np.zeros(n, np.int32),
    )
    return Windows(**arrays, classes=CLASSES, clip_names=("clip",))


def fake_bank(key, n_items=(4, 6, 5)) -> T.BankArrays:
    k1, k2 = jax.random.split(key)
    c, n = len(n_items), max(n_items)
    mask = np.arange(n)[None] < np.asarray(n_items)[:, None]
    items = lambda k: np.asarray(0.3 * jax.random.normal(k, (c, n, 8, 72)), np.float32)  # noqa: E731
    return T.BankArrays(
        items(k1) * mask[..., None, None], mask, items(k2) * mask[..., None, None], mask
    )


@pytest.fixture(scope="module")
def frozen(toy_model):
    poses = np.asarray(0.3 * jax.random.normal(jax.random.key(3), (400, 72)), np.float32)
    prior, _ = fit_prior(poses, jax.random.key(4), PriorConfig.tiny())
    return T.Frozen(joint_basis(toy_model), fake_bank(jax.random.key(5)), prior, None)


@pytest.fixture(scope="module")
def windows(frozen):
    return fake_windows(jax.random.key(1), 32, frozen.basis)


def _memory(bank, labels):
    return T.gather_memory(bank, np.asarray(labels))


VARIANTS = {
    "full": TINY,
    "no_bank": dataclasses.replace(TINY, bank_predict=False, bank_decode=False),
    "predict_only": dataclasses.replace(TINY, bank_decode=False),
    "short_only": dataclasses.replace(TINY, long_term=False),
    "onehot": dataclasses.replace(
        TINY, bank_predict=False, bank_decode=False, onehot=True, num_classes=3
    ),
    "conv": dataclasses.replace(TINY, bank_predict=False, bank_decode=False, temporal="conv"),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_shapes_through_every_stage(name, windows, frozen):
    config = VARIANTS[name]
    model = M.init_predictor(config, jax.random.key(0))
    w = windows.subset(np.arange(4))
    mem = _memory(frozen.bank, w.label)
    b_theta, b_beta, b_cam = model.encode(w.obs_pose, w.obs_betas, w.obs_camera)
    assert b_theta.shape == (4, OBSERVED, config.theta_width)
    assert b_beta.shape == (4, OBSERVED, config.beta_width)
    assert b_cam.shape == (4, OBSERVED, config.camera_width)
    pose, betas, camera = model.autoencode(w.est_pose, w.est_betas, w.est_camera, mem, w.label)
    assert (pose.shape, betas.shape, camera.shape) == (
        (4, LENGTH, 72),
        (4, LENGTH, 10),
        (4, LENGTH, 3),
    )
    out = model(w.obs_pose, w.obs_betas, w.obs_camera, mem, w.label, future=FUTURE)
    steps = LENGTH - 1
    assert out.pose.shape == (4, steps, 72)
    assert out.betas.shape == (4, steps, 10) and out.camera.shape == (4, steps, 3)
    assert [x.shape[-1] for x in out.latents] == [
        config.theta_width,
        config.beta_width,
        config.camera_width,
    ]
    expected = set()
    if config.bank_predict:
        expected |= set(config.kinds)
    if config.bank_decode:
        expected |= {f"{k}_dec" for k in config.kinds}
    assert set(out.read) == expected
    for weights in out.read.values():
        assert weights.shape == (4, steps, frozen.bank.short.shape[1])
        np.testing.assert_allclose(np.sum(weights, -1), 1.0, rtol=1e-5)
        # padded items (beyond a class's count) are never read
        assert np.all(
            np.asarray(weights)[~np.asarray(mem.short_mask)[:, None].repeat(steps, 1)] == 0
        )
    assert np.isfinite(np.asarray(out.pose)).all()


def test_prediction_needs_the_bank_and_the_label(windows):
    w = windows.subset(np.arange(2))
    with pytest.raises(ValueError, match="memory"):
        M.init_predictor(TINY, jax.random.key(0))(w.obs_pose, w.obs_betas, w.obs_camera)
    onehot = M.init_predictor(VARIANTS["onehot"], jax.random.key(0))
    with pytest.raises(ValueError, match="label"):
        onehot(w.obs_pose, w.obs_betas, w.obs_camera)
    with pytest.raises(ValueError, match="onehot"):
        dataclasses.replace(TINY, onehot=True, num_classes=3)
    with pytest.raises(ValueError, match="temporal"):
        dataclasses.replace(TINY, temporal="gru")


def test_read_attends_to_the_planted_item():
    """With W_q = W_k = a scaled identity, the item whose former half equals the query
    window wins the softmax; masked items get no weight."""
    read = M.MemoryRead(72, 4, 288, whole=False, rngs=nnx.Rngs(0))
    scale = 3.0
    read.w_q.kernel[...] = scale * jnp.eye(288)
    read.w_k.kernel[...] = scale * jnp.eye(288)
    items = np.array(jax.random.normal(jax.random.key(7), (1, 6, 8, 72)), np.float32)
    items /= np.linalg.norm(items[:, :, :4].reshape(1, 6, -1), axis=-1)[..., None, None]
    window = jnp.asarray(items[:, 2, :4])  # [1, 4, 72]: item 2's former half
    keys, values = read.keys_values(jnp.asarray(items))
    mask = jnp.asarray([[True, True, True, True, False, True]])
    o, weights = read.read(window, keys, values, mask)
    weights = np.asarray(weights[0])
    assert weights.argmax() == 2 and weights[2] > 0.99
    assert weights[4] == 0.0
    np.testing.assert_allclose(weights.sum(), 1.0, rtol=1e-6)
    np.testing.assert_allclose(
        np.asarray(o[0]), np.asarray(weights @ values[0]), rtol=1e-5, atol=1e-5
    )


def test_sliding_window_pads_with_the_first_latent():
    seq = jnp.arange(5.0)[None, :, None]  # [1, 5, 1]
    w = np.asarray(M.sliding(seq, 3))[0, :, :, 0]
    np.testing.assert_array_equal(w, [[0, 0, 0], [0, 0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4]])


def _losses(config, train_cfg, windows, frozen, stage, steps=2, **kw):
    """Training-mode losses of one batch at the start of each of ``steps`` SGD steps
    (``train_step`` reports the loss of the parameters it starts from)."""
    model = M.init_predictor(config, jax.random.key(0), batch_axis=T.AXIS)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    tx = T.make_optimizer(train_cfg, stage, 10)
    state = T.TrainState(params, rest, tx.init(params))
    batch = jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(16)))
    weights = tuple(sorted(train_cfg.weight.items()))
    out = []
    for _ in range(steps):
        state, terms = T.train_step(
            state, batch, frozen, graphdef=graphdef, tx=tx, weights=weights, stage=stage, **kw
        )
        out.append(float(terms["loss"]))
    return out


@pytest.mark.parametrize("stage", [1, 2])
def test_one_stage_of_optimisation_lowers_the_loss(stage, windows, frozen):
    train_cfg = dataclasses.replace(T.TRAIN_PRESETS["tiny"], action_loss=False)
    before, after = _losses(TINY, train_cfg, windows, frozen, stage)
    assert np.isfinite(before) and after < before


def test_stage_one_trains_no_temporal_model(windows, frozen):
    """Stage 1 has no LSTM in its loss: their gradients are zero, so SGD leaves them."""
    model = M.init_predictor(TINY, jax.random.key(0))
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    batch = jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(8)))

    def loss(p):
        m = nnx.merge(graphdef, p, rest, copy=True)
        return T.loss_terms(m, batch, frozen, stage=1)["parameter"]

    grads = nnx.State(jax.grad(loss)(params))
    lstm = [
        np.abs(np.asarray(v)).max()
        for path, v in jax.tree_util.tree_leaves_with_path(grads)
        if "temporal" in jax.tree_util.keystr(path)
    ]
    assert lstm and max(lstm) == 0.0
    enc = [
        np.abs(np.asarray(v)).max()
        for path, v in jax.tree_util.tree_leaves_with_path(grads)
        if "encoder" in jax.tree_util.keystr(path)
    ]
    assert max(enc) > 0


def test_train_predictor_is_deterministic_and_reloads(tmp_path, windows, frozen):
    train_cfg = dataclasses.replace(
        T.TRAIN_PRESETS["tiny"], action_loss=False, stage1_epochs=0.6, max_epochs=3.0,
        drop_epoch=1.2,
    )
    runs = [
        T.train_predictor(
            windows,
            jax.random.key(2),
            TINY,
            train_cfg,
            frozen,
            validation=windows.subset(np.arange(8)),
        )
        for _ in range(2)
    ]
    assert runs[0].history == runs[1].history
    assert runs[0].curves == runs[1].curves
    stage2 = np.asarray(runs[0].curves["stage"]) == 2
    assert np.isfinite(np.asarray(runs[0].curves["validation_pa_mpjpe"])[stage2]).all()
    assert runs[0].best_epoch is not None and runs[0].converged is None  # fixed epochs
    pred = T.predict(runs[0].model, windows, frozen.bank, chunk=16)
    again = T.predict(runs[1].model, windows, frozen.bank, chunk=16)
    for a, b in zip(pred, again):
        np.testing.assert_array_equal(a, b)
    assert pred[0].shape == (len(windows), FUTURE, 72)
    path = T.save_predictor(runs[0].model, tmp_path / "p.npz", info={"seed": 2})
    loaded = T.load_predictor(path)
    for a, b in zip(pred, T.predict(loaded, windows, frozen.bank, chunk=16)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)


def test_bad_predictor_files_are_refused(tmp_path):
    arrays = T.predictor_to_arrays(M.init_predictor(TINY, jax.random.key(0)))
    with pytest.raises(T.PredictorFormatError, match="header"):
        T.predictor_from_arrays({k: v for k, v in arrays.items() if k != "header"})
    key = next(k for k in arrays if k != "header")
    bad = dict(arrays)
    bad[key] = np.zeros((1, 2, 3), np.float32)
    with pytest.raises(T.PredictorFormatError, match="expected finite"):
        T.predictor_from_arrays(bad)
    missing = dict(arrays)
    missing.pop(key)
    with pytest.raises(T.PredictorFormatError, match="missing"):
        T.predictor_from_arrays(missing)
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(T.PredictorFormatError):
        T.load_predictor(tmp_path / "x.npz")


def test_key_and_action_loss_arguments_are_checked(windows, frozen):
    cfg = T.TRAIN_PRESETS["tiny"]
    with pytest.raises(ValueError, match="key"):
        T.train_predictor(windows, 0, TINY, cfg, frozen)
    with pytest.raises(ValueError, match="classifier_def"):
        T.train_predictor(windows, jax.random.key(0), TINY, cfg, frozen)


def test_bank_arrays_pad_and_pick_rows():
    from types import SimpleNamespace

    mem = lambda n: SimpleNamespace(items=np.ones((n, 8, 72), np.float32))  # noqa: E731
    bank = SimpleNamespace(
        classes=("a", "b"), agnostic=False, memory=lambda c, kind: mem(2 if c == "a" else 3)
    )
    arrays = T.bank_arrays(bank, ("a", "b"))
    assert arrays.short.shape == (2, 3, 8, 72)
    np.testing.assert_array_equal(arrays.short_mask, [[True, True, False], [True, True, True]])
    np.testing.assert_array_equal(T.memory_index(arrays, [1, 0, 1]), [1, 0, 1])
    with pytest.raises(ValueError, match="classes"):
        T.bank_arrays(bank, ("a", "z"))


def test_data_parallel_step_equals_one_device(windows, frozen):
    """The step's per-device program (BatchNorm statistics and gradients averaged over the
    mesh axis) on two halves of a batch gives the one-device loss and update.

    The two halves run under ``vmap`` with the mesh axis's name: XLA's CPU collectives
    with two forced host devices deadlock on a two-core machine (a rendezvous timeout
    in the LSTM's step), so the multi-device run itself is left to a machine with
    accelerators; the program is the same.
    """
    import functools

    cfg = dataclasses.replace(T.TRAIN_PRESETS["tiny"], action_loss=False)
    model = M.init_predictor(TINY, jax.random.key(0), batch_axis=T.AXIS)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    tx = T.make_optimizer(cfg, 2, 10)
    state = T.TrainState(params, rest, tx.init(params))
    batch = jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(16)))
    step = functools.partial(
        T.local_step, graphdef=graphdef, tx=tx, weights=tuple(sorted(cfg.weight.items())), stage=2
    )
    one = jax.jit(jax.vmap(step, in_axes=(None, 0, None), axis_name=T.AXIS))(
        state, jax.tree.map(lambda x: x[None], batch), frozen
    )
    halves = jax.tree.map(lambda x: x.reshape((2, -1) + x.shape[1:]), batch)
    two = jax.jit(jax.vmap(step, in_axes=(None, 0, None), axis_name=T.AXIS))(state, halves, frozen)
    np.testing.assert_allclose(two[1]["loss"], one[1]["loss"][0], rtol=1e-4)
    for a, b in zip(jax.tree.leaves(two[0].params), jax.tree.leaves(one[0].params)):
        np.testing.assert_allclose(a[0], b[0], rtol=1e-3, atol=1e-5)
        np.testing.assert_allclose(a[1], a[0], rtol=1e-6, atol=1e-7)  # both devices agree


def test_train_step_runs_on_the_mesh(windows, frozen):
    """The jitted step itself, on this machine's mesh (one CPU device here)."""
    cfg = dataclasses.replace(T.TRAIN_PRESETS["tiny"], action_loss=False)
    before, after = _losses(TINY, cfg, windows, frozen, 2)
    assert np.isfinite(after)
    batch = T.make_batch(windows, np.arange(3))
    if T.mesh().size > 1:
        with pytest.raises(ValueError, match="batch_size"):
            T.shard_batch(batch)
    else:
        assert T.shard_batch(jax.tree.map(jnp.asarray, batch)).pose.shape[0] == 3


def test_action_loss_reads_mean_shape_joints(windows, frozen):
    """The skeleton classifier sees β = 0 joints: the true shape moves the parameter term
    but not the action term (with one subject per class, bones would name the class)."""
    from actionkit.predict import classifiers as C

    skel = C.SkeletonClassifier(C.CLASSIFIER_PRESETS["tiny"], len(CLASSES), rngs=nnx.Rngs(0))
    skel.eval()
    graphdef, state = nnx.split(skel)
    with_skel = T.Frozen(frozen.basis, frozen.bank, frozen.prior, state)
    model = M.init_predictor(TINY, jax.random.key(2))
    model.eval()
    batch = jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(8)))
    other = batch._replace(betas=batch.betas + 1.5)
    a = T.loss_terms(model, batch, with_skel, classifier_def=graphdef)
    b = T.loss_terms(model, other, with_skel, classifier_def=graphdef)
    assert float(a["action"]) >= 0 and np.isfinite(float(a["action"]))
    np.testing.assert_allclose(float(b["action"]), float(a["action"]), rtol=1e-5, atol=1e-7)
    assert abs(float(b["parameter"]) - float(a["parameter"])) > 1e-3 * float(a["parameter"])


def test_row_memory_reads_as_the_gathered_items(windows, frozen):
    """Reading the bank by row index (keys and values mapped once per class) gives the
    per-window gathered items' prediction and read weights."""
    model = M.init_predictor(TINY, jax.random.key(3))
    model.eval()
    w = windows.subset(np.arange(6))
    gathered = model(w.obs_pose, w.obs_betas, w.obs_camera, _memory(frozen.bank, w.label))
    by_row = model(w.obs_pose, w.obs_betas, w.obs_camera,
                   T.row_memory(frozen.bank, w.label))  # fmt: skip
    np.testing.assert_allclose(by_row.pose, gathered.pose, rtol=1e-5, atol=1e-6)
    for k in gathered.read:
        np.testing.assert_allclose(by_row.read[k], gathered.read[k], rtol=1e-5, atol=1e-7)


def test_chunked_steps_are_the_steps_one_by_one(windows, frozen):
    """A chunk of steps in one scan gives the state and losses of the same steps taken one
    call at a time; its inactive tail changes nothing."""
    model = M.init_predictor(TINY, jax.random.key(4), batch_axis=T.AXIS)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    cfg = dataclasses.replace(T.TRAIN_PRESETS["tiny"], action_loss=False)
    tx = T.make_optimizer(cfg, 2, 10)
    kw = dict(graphdef=graphdef, tx=tx, weights=tuple(sorted(cfg.weight.items())), stage=2)
    rows = np.arange(24).reshape(3, 8)

    def fresh():  # the steps donate their state: a copy each time
        return T.replicate(jax.tree.map(jnp.copy, T.TrainState(params, rest, tx.init(params))))

    state, losses = fresh(), []
    for r in rows[:2]:
        batch = T.shard_batch(jax.tree.map(jnp.asarray, T.make_batch(windows, r)))
        state, terms = T.train_step(state, batch, T.replicate(frozen), **kw)
        losses.append(float(terms["loss"]))
    active = np.array([True, True, False])
    batches = T.stack_batches(windows, rows)
    chunked, terms = T.train_steps(fresh(), batches, active, T.replicate(frozen), **kw)
    np.testing.assert_allclose(np.asarray(terms["loss"])[:2], losses, rtol=1e-5)
    for a, b in zip(jax.tree.leaves(chunked.params), jax.tree.leaves(state.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
    assert T.chunk_size(78) == 20 and T.chunk_size(25) == 25 and T.chunk_size(3) == 3


def _turned_windows(w: Windows, turn) -> Windows:
    """``w`` with every θ's root turned by ``turn [3, 3]`` (the whole window, seen from
    another side)."""
    t = jnp.broadcast_to(jnp.asarray(turn), (len(w), 3, 3))
    turned = {k: np.asarray(L.turn_roots(jnp.asarray(getattr(w, k)), t))
              for k in ("obs_pose", "est_pose", "pose")}  # fmt: skip
    return dataclasses.replace(w, **turned)


def _yaw(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], np.float32)


def test_heading_frame_faces_the_last_observed_frame_forward(windows, frozen):
    batch = jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(8)))
    turned, turn = L.in_heading_frame(batch)
    again = np.asarray(L.heading_turns(turned.obs_pose))
    np.testing.assert_allclose(again, np.broadcast_to(np.eye(3), again.shape), atol=1e-5)
    # the joints of the turned truth, turned back, are the truth's (what the 2D term reads)
    betas = jnp.broadcast_to(batch.betas[:, None], batch.pose.shape[:2] + (10,))
    world = np.asarray(L._joints(frozen.basis, batch.pose, betas))
    back = np.asarray(L.unturn_joints(L._joints(frozen.basis, turned.pose, betas), turn))
    np.testing.assert_allclose(back, world, atol=1e-5 * max(1.0, np.abs(world).max()))


def test_prediction_turns_with_the_window(windows, frozen):
    """θ is predicted in each window's heading frame: a window turned about the vertical
    gets the same prediction, turned the same way."""
    model = M.init_predictor(TINY, jax.random.key(5))
    w = windows.subset(np.arange(8))
    q = _yaw(0.7)
    a = T.predict(model, w, frozen.bank, chunk=8)
    b = T.predict(model, _turned_windows(w, q), frozen.bank, chunk=8)
    from actionkit.body.rotations import axis_angle_to_matrix

    root_a = np.asarray(axis_angle_to_matrix(jnp.asarray(a[0][..., :3])))
    root_b = np.asarray(axis_angle_to_matrix(jnp.asarray(b[0][..., :3])))
    np.testing.assert_allclose(root_b, q @ root_a, atol=1e-4)
    np.testing.assert_allclose(b[0][..., 3:], a[0][..., 3:], atol=1e-4)
    for x, y in zip(a[1:], b[1:]):
        np.testing.assert_allclose(y, x, atol=1e-4)


def test_losses_are_per_frame_averages(windows, frozen):
    """Eq. 7 summed, Eq. 8 averaged over its dimensions; both divided by windows x frames."""
    model = M.init_predictor(TINY, jax.random.key(6))
    model.eval()
    batch = jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(6)))
    terms = T.loss_terms(model, batch, frozen)
    turned, _ = L.in_heading_frame(batch)
    memory = T.row_memory(frozen.bank, batch.memory)
    out = model(turned.obs_pose, turned.obs_betas, turned.obs_camera, memory, future=FUTURE)
    sq = lambda a, b: np.sum(np.square(np.asarray(a) - np.asarray(b)), -1)  # noqa: E731
    param = (sq(out.pose, turned.pose[:, 1:]) + sq(out.betas, np.asarray(batch.betas)[:, None])
             + sq(out.camera, batch.camera[:, 1:]))  # fmt: skip
    np.testing.assert_allclose(float(terms["parameter"]), param.mean(), rtol=1e-5)
    targets = model.encode(turned.est_pose[:, 1:], turned.est_betas[:, 1:],
                           turned.est_camera[:, 1:])  # fmt: skip
    latent = sum(sq(p, t) / p.shape[-1] for p, t in zip(out.latents, targets))
    np.testing.assert_allclose(float(terms["latent"]), latent.mean(), rtol=1e-5)


def test_stopping_rule_waits_for_the_drop_and_the_patience():
    kw = dict(drop_epoch=3, patience=2, min_improvement=0.01)
    assert not T.should_stop([10, 9, 9, 9], **kw)  # no gain for 2 epochs, but before the drop
    assert T.should_stop([10, 9, 8, 7, 7, 7], **kw)
    assert not T.should_stop([10, 9, 8, 7, 7, 6.5], **kw)  # the last epoch gained
    assert T.should_stop([10, 9, 8, 7, 6.99, 6.98], **kw)  # gains under 1 % do not count
    with pytest.raises(ValueError, match="patience"):
        dataclasses.replace(T.TRAIN_PRESETS["default"], patience=0)
    with pytest.raises(ValueError, match="weights"):
        dataclasses.replace(T.TRAIN_PRESETS["default"], weights=(("latnet", 1.0),))


def test_a_residual_model_starts_from_the_last_observed_pose(windows, frozen):
    """With ``theta_residual`` θ is the last observed estimate plus the decoded change: a
    decoder that decodes nothing predicts the present for every future frame, in the
    world's frame."""
    config = dataclasses.replace(TINY, theta_residual=True)
    model = M.init_predictor(config, jax.random.key(7))
    out = model.theta.decoder.out
    out.kernel[...] = jnp.zeros_like(out.kernel[...])
    out.bias[...] = jnp.zeros_like(out.bias[...])
    w = windows.subset(np.arange(8))
    pose, _, _ = T.predict(model, w, frozen.bank, chunk=8)
    from actionkit.body.rotations import axis_angle_to_matrix

    last = np.asarray(w.obs_pose[:, -1:]).repeat(FUTURE, 1)
    rot = lambda p: np.asarray(axis_angle_to_matrix(jnp.asarray(p[..., :3])))  # noqa: E731
    np.testing.assert_allclose(rot(pose), rot(last), atol=1e-5)
    np.testing.assert_allclose(pose[..., 3:], last[..., 3:], atol=1e-6)
    # with any decoder, frame 15's one-step prediction is the observation itself
    fresh = M.init_predictor(config, jax.random.key(8))
    out = fresh(w.obs_pose, w.obs_betas, w.obs_camera, T.gather_memory(frozen.bank, w.label))
    np.testing.assert_allclose(out.pose[:, OBSERVED - 2], w.obs_pose[:, -1], atol=1e-6)


def test_bank_items_face_where_the_heading_frame_faces():
    """The bank's items come out of ``cut_items`` facing the way ``facing_turn`` turns to."""
    from actionkit.body.rotations import axis_angle_to_matrix
    from actionkit.memory.dynamics import cut_items

    pose = np.asarray(0.8 * jax.random.normal(jax.random.key(8), (40, 72)), np.float32)
    items, _ = cut_items(pose)
    turn = np.asarray(L.facing_turn(axis_angle_to_matrix(jnp.asarray(items[:, 0, :3]))))
    np.testing.assert_allclose(turn, np.broadcast_to(np.eye(3), turn.shape), atol=1e-5)
    raw = axis_angle_to_matrix(jnp.asarray(pose[:1, :3]))
    assert not np.allclose(np.asarray(L.facing_turn(raw)), np.eye(3), atol=1e-3)
