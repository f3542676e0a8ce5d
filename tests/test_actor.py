"""ACTOR's model, losses, data and files (``actionkit.actor``)."""

from __future__ import annotations

import actor_toys
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from actionkit.actor import body as B
from actionkit.actor import data as D
from actionkit.actor import model as M
from actionkit.actor import rows as R
from actionkit.actor import train as T

C = actor_toys.C


@pytest.fixture(scope="module")
def config():
    return actor_toys.config()


@pytest.fixture(scope="module")
def actor(config):
    return T.init_actor(config, jax.random.key(0))


@pytest.fixture(scope="module")
def body():
    return actor_toys.body()


@pytest.fixture(scope="module")
def motions():
    return actor_toys.motions()


def _batch(n=4, t=24, seed=1):
    rng = np.random.default_rng(seed)
    pose = 0.3 * rng.standard_normal((n * t, 72)).astype(np.float32)
    x = R.motion_rows(pose, np.zeros((n * t, 3), np.float32)).reshape(n, t, 25, 6)
    return jnp.asarray(x), jnp.asarray(np.arange(n) % C, jnp.int32)


# --- rows and geometry ---------------------------------------------------------------------


def test_rows_round_trip():
    rng = np.random.default_rng(2)
    pose = 0.5 * rng.standard_normal((7, 72)).astype(np.float32)
    transl = rng.standard_normal((7, 3)).astype(np.float32)
    p, t = R.rows_to_pose(R.motion_rows(pose, transl))
    np.testing.assert_allclose(p, pose, atol=1e-4)
    np.testing.assert_array_equal(t, transl)


def test_vertices_match_the_body_model(body):
    """The subset's vertices are the full model's (β = 0) at the subset's indices."""
    from actionkit.body.makehuman.build import load_body
    from actionkit.body.smpl import smpl_forward

    model = load_body()
    rng = np.random.default_rng(3)
    pose = 0.4 * rng.standard_normal((5, 72)).astype(np.float32)
    transl = rng.standard_normal((5, 3)).astype(np.float32)
    x = jnp.asarray(R.motion_rows(pose, transl))
    full = smpl_forward(model, jnp.asarray(pose), transl=jnp.asarray(transl))
    ours = B.to_vertices(body, x)
    scale = float(jnp.abs(full.vertices).max())
    np.testing.assert_allclose(
        ours, full.vertices[:, np.asarray(body.index)], atol=2e-6 * scale * 10
    )
    np.testing.assert_allclose(B.to_joints(body, x), full.joints, atol=2e-6 * scale * 10)
    about_root = B.to_vertices(body, x, translate=False)
    np.testing.assert_allclose(about_root + transl[:, None], ours, atol=1e-5 * scale)


def test_vertex_loss_gradient_is_the_body_models(body):
    """L_V's gradient through the frame-minor geometry equals the one through the body
    model's own forward pass (the subset's vertices of ``smpl_forward``, no translation)."""
    from actionkit.body.makehuman.build import load_body
    from actionkit.body.rotations import matrix_to_axis_angle, rotation_6d_to_matrix
    from actionkit.body.smpl import smpl_forward

    model = load_body()
    x, _ = _batch(n=2, t=6)
    target = jnp.asarray(B.to_vertices(body, _batch(n=2, t=6, seed=5)[0], translate=False))
    idx = np.asarray(body.index)

    def textbook(x):
        rot = rotation_6d_to_matrix(x[..., :24, :]).reshape(-1, 24, 3, 3)
        out = smpl_forward(model, matrix_to_axis_angle(rot).reshape(-1, 72))
        return out.vertices[:, idx].reshape(x.shape[:-2] + (len(idx), 3))

    def loss(vertices):
        return lambda x: jnp.sum((vertices(x) - target) ** 2)

    ours = jax.jit(jax.grad(loss(lambda x: B.to_vertices(body, x, translate=False))))(x)
    theirs = jax.jit(jax.grad(loss(textbook)))(x)
    np.testing.assert_allclose(ours, theirs, atol=2e-4 * float(jnp.abs(theirs).max()))


def test_face_forward_turns_heading_only():
    rng = np.random.default_rng(4)
    pose = 0.3 * rng.standard_normal((10, 72)).astype(np.float32)
    pose[:, 1] += 1.3  # a heading about Y
    transl = np.cumsum(rng.standard_normal((10, 3)), 0).astype(np.float32)
    x = jnp.asarray(R.motion_rows(pose, transl - transl[0]))[None]
    y = D.face_forward(x)
    from actionkit.body.rotations import rotation_6d_to_matrix

    r0 = rotation_6d_to_matrix(y[0, 0, 0])
    assert abs(float(jnp.arctan2(r0[0, 2], r0[2, 2]))) < 1e-5
    np.testing.assert_array_equal(y[..., 1:24, :], x[..., 1:24, :])  # only the root turns
    np.testing.assert_allclose(
        jnp.linalg.norm(y[0, :, 24, :3], axis=-1),
        jnp.linalg.norm(x[0, :, 24, :3], axis=-1),
        rtol=1e-5,
        atol=1e-5,
    )
    np.testing.assert_allclose(y[0, :, 24, 1], x[0, :, 24, 1], atol=1e-5)  # height kept


# --- the model -------------------------------------------------------------------------------


def test_padded_frames_change_nothing(actor):
    """Whatever sits in the padded frames, μ, log σ² and the real frames' output agree."""
    x, y = _batch()
    mask = M.lengths_mask(jnp.array([24, 17, 9, 1]), 24)
    noise = jax.random.normal(jax.random.key(5), x.shape)
    x2 = jnp.where(mask[:, :, None, None], x, noise)
    a = actor(x, mask, y, None)
    b = actor(x2, mask, y, None)
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, atol=1e-5)
    assert bool(jnp.all(a[0][~mask] == 0))  # padded output frames are zeros


def test_variable_lengths_are_independent_of_padding_length(actor, config):
    """A motion of 9 frames encodes and decodes the same padded to 12 or to 24 frames."""
    x, y = _batch(t=24)
    short = x[:, :9]
    outs = []
    for t in (12, 24):
        xt = jnp.zeros((4, t, 25, 6)).at[:, :9].set(short)
        mask = M.lengths_mask(jnp.full((4,), 9), t)
        outs.append(actor(xt, mask, y, None))
    np.testing.assert_allclose(outs[0][1], outs[1][1], atol=1e-5)
    np.testing.assert_allclose(outs[0][0][:, :9], outs[1][0][:, :9], atol=1e-5)


def test_kl_closed_form():
    mu = jnp.array([[0.0, 0.0], [1.0, -2.0]])
    logvar = jnp.array([[0.0, 0.0], [np.log(4.0), np.log(0.25)]])
    # KL(N(m, s²) || N(0, 1)) = (s² + m² - 1 - ln s²) / 2 per dimension
    want = [0.0, 0.5 * (4 + 1 - 1 - np.log(4)) + 0.5 * (0.25 + 4 - 1 - np.log(0.25))]
    np.testing.assert_allclose(M.kl_divergence(mu, logvar), want, rtol=1e-6)


def test_reparameterisation_moments_and_gradient():
    mu = jnp.array([0.5, -1.0, 2.0])
    logvar = jnp.log(jnp.array([0.25, 1.0, 4.0]))
    keys = jax.random.split(jax.random.key(6), 20_000)
    z = jax.vmap(lambda k: M.reparameterise(mu, logvar, k))(keys)
    np.testing.assert_allclose(z.mean(0), mu, atol=0.05)
    np.testing.assert_allclose(z.std(0), jnp.exp(0.5 * logvar), rtol=0.03)
    # dz/dμ = 1; dz/dlogvar = ε σ / 2
    k = jax.random.key(7)
    eps = jax.random.normal(k, mu.shape)
    g = jax.grad(lambda lv: M.reparameterise(mu, lv, k).sum())(logvar)
    np.testing.assert_allclose(g, 0.5 * eps * jnp.exp(0.5 * logvar), rtol=1e-5)


def test_config_rejects_bad_sizes():
    with pytest.raises(ValueError, match="heads"):
        M.ActorConfig(num_classes=3, latent=30, heads=4)
    with pytest.raises(ValueError, match="num_classes"):
        M.ActorConfig(num_classes=0)


# --- data --------------------------------------------------------------------------------------


def test_sample_batch_crops(motions):
    x, mask, y = jax.jit(D.sample_batch, static_argnums=(2, 3, 4, 5))(
        motions, jax.random.key(8), 16, 24, 10, C)  # fmt: skip
    n = np.asarray(mask).sum(1)
    lengths = np.asarray(motions.lengths)
    assert len(set(n.tolist()) - set(lengths.tolist())) <= 1  # one duration (or a short clip's)
    assert np.all(np.asarray(x)[~np.asarray(mask)] == 0)
    np.testing.assert_allclose(np.asarray(x)[:, 0, 24], 0.0, atol=1e-6)  # relative to frame 0
    assert set(np.asarray(y).tolist()) <= set(range(C))


# --- losses and training --------------------------------------------------------------------


def test_one_step_lowers_the_loss(motions, body, config):
    """Training from one key: the loss on a fixed batch falls after a few AdamW steps."""
    tc = T.TrainConfig(steps=1, batch_size=4, min_frames=10, max_frames=24)
    x, mask, y = D.sample_batch(motions, jax.random.key(9), 8, 24, 10, C)
    fixed = nnx.jit(lambda m: T.loss(m, body, x, mask, y, None)[0])
    model0 = T.init_actor(config, jax.random.split(jax.random.key(11))[0])
    before = float(fixed(model0))
    model1, hist = T.train_actor(motions, body, config, jax.random.key(11), config=tc)
    after = float(fixed(model1))
    assert hist["loss"].shape == (1,)
    assert after < before


def test_precomputed_targets_are_the_crops_own_vertices(motions, body):
    """L_V's targets gathered from per-frame vertices and turned like their crop equal the
    vertices posed from the crop itself (every real frame; padded ones are masked out)."""
    x, mask, _, index, turn = D.sample_crops(motions, jax.random.key(4), 8, 24, 10, C)
    assert not np.allclose(np.asarray(turn), np.eye(3))  # the crops were turned
    posed = B.to_vertices(body, R.safe_rows(x, mask), translate=False)
    per_frame = B.frame_vertices(body, motions.rows, chunk=16)  # F = 9 clips, not whole chunks
    assert per_frame.shape == (motions.rows.shape[0], body.vertices.shape[0], 3)
    gathered = T.crop_targets(body, per_frame, index, turn)
    m = np.asarray(mask)
    # vertices are ~1 m from the origin: float32 rounding of two routes is ~1e-7 m
    np.testing.assert_allclose(np.asarray(gathered)[m], np.asarray(posed)[m], atol=2e-6)


def test_precomputed_targets_keep_the_loss_and_gradient(motions, body, actor):
    """The same loss and gradient whether L_V's targets are posed per step or gathered."""
    from flax import nnx

    x, mask, y, index, turn = D.sample_crops(motions, jax.random.key(5), 6, 24, 10, C)
    v_true = T.crop_targets(body, B.frame_vertices(body, motions.rows), index, turn)
    graphdef, params, rest = nnx.split(actor, nnx.Param, ...)

    def value(p, v):
        return T.loss(nnx.merge(graphdef, p, rest, copy=True), body, x, mask, y, None,
                      v_true=v)[0]  # fmt: skip

    # jitted: eager, the frame-minor kinematics' many small ops took a minute
    grad = jax.jit(jax.value_and_grad(value))
    (a, ga), (b, gb) = (grad(params, v) for v in (None, v_true))
    np.testing.assert_allclose(float(b), float(a), rtol=1e-5)
    flat_a, flat_b = jax.tree.leaves(ga), jax.tree.leaves(gb)
    scale = max(float(jnp.max(jnp.abs(g))) for g in flat_a)
    for g, h in zip(flat_a, flat_b):
        np.testing.assert_allclose(np.asarray(h), np.asarray(g), atol=1e-4 * scale)
    # and one lockstep step both ways reports the same terms
    tc = T.TrainConfig(steps=1, batch_size=4, min_frames=10, max_frames=24)
    rows = jnp.broadcast_to(motions.rows, (2,) + motions.rows.shape)
    terms = []
    for targets in (None, T.stacked_targets(body, rows)):
        stacked = jax.tree.map(lambda a: jnp.stack([a, a]), params)
        tx = T.make_optimizer(tc)
        out = T.train_step(stacked, jax.vmap(tx.init)(stacked), rest, motions, rows, body,
                           jax.random.split(jax.random.key(6), 2), jnp.ones((2, 2)), targets,
                           graphdef=graphdef, tx=tx, config=tc, num_classes=C)  # fmt: skip
        terms.append({k: np.asarray(v) for k, v in out[2].items()})
    for k in terms[0]:
        np.testing.assert_allclose(terms[1][k], terms[0][k], rtol=1e-5, err_msg=k)


def test_train_actors_matches_one_model(motions, body, config):
    """K models trained together equal each trained alone (same keys)."""
    tc = T.TrainConfig(steps=3, batch_size=4, min_frames=10, max_frames=24)
    keys = [jax.random.key(12), jax.random.key(13)]
    both, hist = T.train_actors(motions, body, config, keys, config=tc,
                                weights=[(1.0, 1.0), (2.0, 0.5)])  # fmt: skip
    alone, h1 = T.train_actor(motions, body, config, keys[1], config=tc, weights=(2.0, 0.5))
    np.testing.assert_allclose(hist["loss"][1], h1["loss"], rtol=1e-4)
    y = jnp.arange(4) % C
    a = both[1].generate(y, M.lengths_mask(jnp.full((4,), 8), 8), jax.random.key(1))
    b = alone.generate(y, M.lengths_mask(jnp.full((4,), 8), 8), jax.random.key(1))
    np.testing.assert_allclose(a, b, atol=1e-4)


def test_a_run_does_not_depend_on_how_it_is_cut_into_calls(motions, body, config):
    """Steps run in chunks of one compiled scan: 4 steps (one chunk of 4) begin as 2 steps
    (one chunk of 2) does."""
    tc = T.TrainConfig(steps=4, batch_size=4, min_frames=10, max_frames=24)
    key = jax.random.key(21)
    _, whole = T.train_actor(motions, body, config, key, config=tc)
    _, half = T.train_actor(motions, body, config, key,
                            config=T.TrainConfig(steps=2, batch_size=4, min_frames=10,
                                                 max_frames=24))  # fmt: skip
    assert T._chunk(4) == 4 and T._chunk(2) == 2 and T._chunk(7) == 7 and T._chunk(60) == 20
    np.testing.assert_allclose(whole["loss"][:2], half["loss"], rtol=1e-5)


def test_loss_weights_scale_the_terms(actor, body):
    x, y = _batch()
    mask = M.lengths_mask(jnp.array([24, 20, 12, 6]), 24)
    l11, t = T.loss(actor, body, x, mask, y, None, (1.0, 1.0))
    l21, _ = T.loss(actor, body, x, mask, y, None, (2.0, 1.0))
    np.testing.assert_allclose(l21 - l11, t["reconstruction"], rtol=1e-4)
    np.testing.assert_allclose(l11, t["reconstruction"] + t["vertices"] + T.LAMBDA_KL * t["kl"],
                               rtol=1e-5)  # fmt: skip


def test_training_rejects_bad_input(motions, body, config):
    with pytest.raises(ValueError, match="weights"):
        T.train_actors(motions, body, config, [jax.random.key(0)], weights=[(1.0, -1.0)])
    with pytest.raises(TypeError, match="key"):
        T.train_actor(motions, body, config, 0)
    with pytest.raises(ValueError, match="max_frames"):
        T.train_actor(motions, body, config, jax.random.key(0), config=T.TrainConfig(max_frames=50))


# --- generation and files --------------------------------------------------------------------


def test_generation_respects_duration_and_label(actor):
    labels = np.array([0, 1, 2, 0], np.int32)
    lengths = np.array([5, 24, 13, 1])
    x = T.generate(actor, labels, lengths, jax.random.key(14))
    assert x.shape == (4, 24, 25, 6)
    for i, n in enumerate(lengths):
        assert np.all(x[i, n:] == 0) and np.all(np.abs(x[i, :n]).sum(axis=(1, 2)) > 0)
    # the label is the decoder's only other input: another label, another motion
    other = T.generate(actor, np.array([1, 2, 0, 1], np.int32), lengths, jax.random.key(14))
    assert np.abs(other - x).max() > 1e-3
    # sample i draws from fold_in(key, i): chunking does not change the samples
    same = T.generate(actor, labels, lengths, jax.random.key(14), chunk=2)
    np.testing.assert_allclose(same, x, atol=1e-6)
    with pytest.raises(ValueError, match="labels"):
        T.generate(actor, np.array([C]), 5, jax.random.key(0))
    with pytest.raises(ValueError, match="lengths"):
        T.generate(actor, np.array([0]), 25, jax.random.key(0))


def test_saved_model_reloads_to_the_same_samples(actor, tmp_path):
    path = T.save_actor(actor, tmp_path / "actor.npz")
    again = T.load_actor(path)
    labels = np.array([0, 1, 2], np.int32)
    a = T.generate(actor, labels, 10, jax.random.key(15))
    b = T.generate(again, labels, 10, jax.random.key(15))
    np.testing.assert_array_equal(a, b)
    assert again.config == actor.config


def test_load_rejects_a_foreign_file(tmp_path):
    from actionkit.nnx_files import ModuleFormatError

    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(ModuleFormatError):
        T.load_actor(bad)
