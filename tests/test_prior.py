"""The pose prior: EM's monotone likelihood, a known mixture recovered, SMPLify's
max-component nll against scipy, determinism, files and errors."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from actionkit.cache import Cache
from actionkit.estimate import prior as P

# one small fit of the real data, shared: 4 components, every iteration run (tol 0)
CONFIG = P.PriorConfig(components=4, iterations=30, tol=0.0, max_frames=1500)


@pytest.fixture(scope="module")
def poses():
    return P.training_poses("cmu")  # [N, 72], N ~ 14,000 frames; loads in a fraction of a second


@pytest.fixture(scope="module")
def fitted(poses):
    return P.fit_prior(poses, jax.random.key(0), CONFIG, name="cmu")


# --- a known mixture in 2-D -------------------------------------------------------------

TRUE_MEANS = np.array([[-3.0, 0.0], [3.0, 1.0], [0.0, 4.0]])
TRUE_STDS = np.array([[0.5, 0.5], [1.0, 0.3], [0.7, 0.7]])
TRUE_COUNTS = np.array([300, 600, 300])


@pytest.fixture(scope="module")
def known():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(m, s, (n, 2)) for m, s, n in
                        zip(TRUE_MEANS, TRUE_STDS, TRUE_COUNTS)])  # fmt: skip
    config = P.PriorConfig(components=3, iterations=200, tol=0.0, reg=1e-6)
    return x, *P.fit_prior(x, jax.random.key(0), config)


def _assert_monotone(history):
    # each entry is a float32 mean of N log-densities of magnitude up to |history|: a
    # few dozen roundings at that scale may separate two equal likelihoods
    assert np.isfinite(history).all()
    tol = 32 * np.finfo(np.float32).eps * np.abs(history).max()
    drops = np.diff(history)
    assert drops.min() >= -tol, (drops.min(), tol, np.argmin(drops))


def test_em_never_lowers_the_likelihood(fitted, known, poses):
    prior, history = fitted
    _assert_monotone(history)
    assert len(history) >= 10 and history[-1] > history[0] + 1.0  # it does learn
    _assert_monotone(known[2])
    # history's last entry is the returned prior's likelihood of the frames it saw
    assert prior.info.iterations == len(history) - 1
    assert prior.info.frames == 1500 and prior.info.total_frames == len(poses)


def test_history_matches_the_prior_on_the_frames_seen(known):
    x, prior, history = known
    ll = np.asarray(prior.log_likelihood_mixture(x), np.float64).mean()
    # the same likelihood two ways (EM's eigen-form, the prior's Cholesky form), float32
    # terms up to ~10 nats averaged over 1,200 points
    assert_close(ll, history[-1], scale=np.abs(history).max() + 10, ulps=64, dtype=np.float32)


def test_recovers_a_known_mixture(known):
    x, prior, _ = known
    means = np.asarray(prior.means, np.float64)
    match = np.argmin(((means[:, None] - TRUE_MEANS[None]) ** 2).sum(-1), 0)  # true -> fitted
    assert sorted(match) == [0, 1, 2]
    se = TRUE_STDS / np.sqrt(TRUE_COUNTS)[:, None]  # standard error of a sample mean
    assert_near(means[match], TRUE_MEANS, atol=5 * se.max(),
                why="5 standard errors σ/√n of the sample means")  # fmt: skip
    stds = np.sqrt(np.diagonal(np.asarray(prior.covariances, np.float64), axis1=1, axis2=2))
    se_std = TRUE_STDS / np.sqrt(2 * TRUE_COUNTS)[:, None]  # standard error of a sample std
    assert_near(stds[match], TRUE_STDS, atol=5 * se_std.max(),
                why="5 standard errors σ/√(2n) of the sample standard deviations")  # fmt: skip
    weights = np.asarray(prior.weights, np.float64)[match]
    assert_near(weights, TRUE_COUNTS / TRUE_COUNTS.sum(), atol=0.01,
                why="the counts are fixed; only the few points in the clusters' overlap "
                    "(beyond 4 σ) can be shared")  # fmt: skip


def test_nll_is_the_best_weighted_component_as_scipy_computes_it(fitted, poses):
    prior, _ = fitted
    w = np.asarray(prior.weights, np.float64)
    mu = np.asarray(prior.means, np.float64)
    cov = np.asarray(prior.covariances, np.float64)
    rng = np.random.default_rng(1)
    x = np.concatenate([poses[::300], rng.uniform(-1.0, 1.0, (5, 72)).astype(np.float32)])
    terms = np.stack([np.log(w[c]) + multivariate_normal(mu[c], cov[c]).logpdf(x[:, 3:])
                      for c in range(prior.components)], -1)  # [N, C] in float64  # fmt: skip
    got = np.asarray(prior.nll(x))
    # float32 sums of terms as large as the biggest |log w + log N| (several hundred
    # nats for a pose far from every mean)
    assert_close(got, -terms.max(-1), scale=np.abs(terms).max())
    assert_close(np.asarray(prior.log_likelihood_mixture(x)), logsumexp(terms, -1),
                 scale=np.abs(terms).max())  # fmt: skip
    # the body pose alone gives the same; the root never counts
    assert np.asarray(prior.nll(x[:, 3:])).tobytes() == got.tobytes()
    turned = x.copy()
    turned[:, :3] = 1.0
    assert np.asarray(prior.nll(turned)).tobytes() == got.tobytes()
    # max vs sum: the max component's -log lies within log C above the mixture's
    gap = got + np.asarray(prior.log_likelihood_mixture(x))
    tol = 32 * np.finfo(np.float32).eps * np.abs(terms).max()
    assert gap.min() >= -tol and gap.max() <= np.log(prior.components) + tol


def test_nll_is_jittable_differentiable_and_batched(fitted, poses):
    prior, _ = fitted
    x = jnp.asarray(poses[:6].reshape(2, 3, 72))
    got = jax.jit(lambda p, q: p.nll(q))(prior, x)
    assert got.shape == (2, 3)
    assert_close(got, prior.nll(x), ulps=64)
    g = jax.grad(lambda q: prior.nll(q).sum())(x)
    assert g.shape == x.shape and np.isfinite(np.asarray(g)).all()
    assert np.all(np.asarray(g)[..., :3] == 0)  # the root does not enter
    assert prior.component_log_density(x).shape == (2, 3, 4)
    assert prior.precisions_chol.shape == (4, 69, 69)


def test_training_poses_are_more_plausible_than_implausible_ones(fitted, poses):
    prior, _ = fitted
    rng = np.random.default_rng(2)
    train = np.asarray(prior.nll(poses[::10]))
    random = np.asarray(prior.nll(rng.uniform(-np.pi, np.pi, (200, 72)).astype(np.float32)))
    assert np.max(train) < np.min(random)
    # each training pose with both knees bent 1 rad backwards (knees flex about +x, joints
    # 4 and 5; CMU's knees reach -0.42 rad at the most): every one becomes less plausible
    wrong = poses[::10].copy()
    wrong[:, [3 * 4, 3 * 5]] = -1.0
    assert np.all(np.asarray(prior.nll(wrong)) > train)


def test_samples(fitted, known):
    prior, _ = fitted
    s = prior.sample(jax.random.key(5), 64)
    assert s.shape == (64, 72) and s.dtype == jnp.float32
    assert np.all(np.asarray(s)[:, :3] == 0)
    assert np.asarray(prior.sample(jax.random.key(5), 64)).tobytes() == np.asarray(s).tobytes()
    # the 2-D mixture: sample mean and covariance match the mixture's
    _, small, _ = known
    n = 20000
    z = np.asarray(small.sample(jax.random.key(6), n), np.float64)
    assert z.shape == (n, 2)
    w, mu = np.asarray(small.weights, np.float64), np.asarray(small.means, np.float64)
    cov = np.asarray(small.covariances, np.float64)
    mean = w @ mu
    total = np.einsum("c,cde->de", w, cov) + np.einsum("c,cd,ce->de", w, mu - mean, mu - mean)
    assert_near(z.mean(0), mean, atol=5 * np.sqrt(np.diag(total).max() / n),
                why="5 standard errors of a mean of 20,000 draws")  # fmt: skip


def test_same_key_same_bytes(poses):
    config = P.PriorConfig(components=3, iterations=5, tol=0.0, max_frames=400)
    a, ha = P.fit_prior(poses, jax.random.key(1), config)
    b, hb = P.fit_prior(poses, jax.random.key(1), config)
    c, _ = P.fit_prior(poses, jax.random.key(2), config)
    for k in ("weights", "means", "covariances"):
        assert a.to_arrays()[k].tobytes() == b.to_arrays()[k].tobytes()
    assert ha.tobytes() == hb.tobytes() and a.info == b.info
    assert a.to_arrays()["means"].tobytes() != c.to_arrays()["means"].tobytes()


def test_save_load_identical(fitted, tmp_path, poses):
    prior, _ = fitted
    back = P.load_prior(prior.save(tmp_path / "prior.npz"))
    for k in ("weights", "means", "covariances"):
        assert back.to_arrays()[k].tobytes() == prior.to_arrays()[k].tobytes()
    assert back.info == prior.info and back.info.name == "cmu"
    assert np.asarray(back.nll(poses[:5])).tobytes() == np.asarray(prior.nll(poses[:5])).tobytes()
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically, nothing left over


def _write(path, arrays, header):
    arrays = dict(arrays)
    if header is not None:
        arrays["header_json"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    np.savez(path, **arrays)
    return path


def test_bad_files_are_refused_by_key(fitted, tmp_path):
    prior, _ = fitted
    good = prior.to_arrays()
    header = good.pop("header")
    cases = {
        "means: missing": ({k: v for k, v in good.items() if k != "means"}, header),
        r"covariances: expected shape \[4, 69, 69\], got \[4, 69, 68\]":
            ({**good, "covariances": good["covariances"][..., :68]}, header),
        "weights: expected floats": ({**good, "weights": np.arange(4)}, header),
        "means: expected finite": ({**good, "means": good["means"] * np.nan}, header),
        "weights: expected values >= 0 summing to 1": ({**good, "weights": good["weights"] * 2},
                                                       header),
        "covariances: expected positive-definite": ({**good, "covariances": -good["covariances"]},
                                                    header),
        "covariances: expected symmetric": (
            {**good, "covariances": good["covariances"] + np.triu(np.ones((69, 69)), 1)}, header),
        "header: not a pose prior": (good, {**header, "format": "actionkit-memory-bank-v1"}),
        r"header.dim: expected an integer in \[1, 10000\], got .69.":
            (good, {**header, "dim": "69"}),
        "header_json: missing": (good, None),
    }  # fmt: skip
    for i, (message, (arrays, head)) in enumerate(cases.items()):
        path = _write(tmp_path / f"bad{i}.npz", arrays, head)
        with pytest.raises(P.PriorFormatError, match=message):
            P.load_prior(path)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(P.PriorFormatError, match="expected an .npz archive"):
        P.load_prior(junk)
    text = tmp_path / "text.npz"
    np.savez(text, **good, header_json=np.frombuffer(b"{not json", np.uint8))
    with pytest.raises(P.PriorFormatError, match="header_json: not JSON"):
        P.load_prior(text)
    with pytest.raises(FileNotFoundError):
        P.load_prior(tmp_path / "absent.npz")


def test_bad_inputs_name_the_argument(fitted, poses):
    prior, _ = fitted
    key = jax.random.key(0)
    shape = rf"\[{len(poses)}, 72, 1\]"
    with pytest.raises(ValueError, match=rf"poses: expected a real array .*{shape}"):
        P.fit_prior(poses[..., None], key)
    with pytest.raises(ValueError, match="poses: expected finite"):
        P.fit_prior(np.full((50, 72), np.nan, np.float32), key)
    with pytest.raises(ValueError, match="poses: expected at least components = 8 frames, got 5"):
        P.fit_prior(poses[:5], key)
    with pytest.raises(TypeError, match="key: expected a jax.random key"):
        P.fit_prior(poses, 0)
    with pytest.raises(TypeError, match="config: expected a PriorConfig"):
        P.fit_prior(poses, key, {"components": 8})
    for field, value in (("components", 0), ("iterations", -1), ("reg", 0.0), ("tol", -1.0),
                         ("max_frames", 2)):  # fmt: skip
        with pytest.raises(ValueError, match=f"{field}: expected"):
            P.PriorConfig(**{field: value})
    shape = r"pose: expected shape \[..., 72\] or \[..., 69\], got \(3, 70\)"
    with pytest.raises(ValueError, match=shape):
        prior.nll(np.zeros((3, 70)))
    with pytest.raises(ValueError, match="n: expected an int >= 0"):
        prior.sample(key, -1)
    with pytest.raises(TypeError, match="key: expected a jax.random key"):
        prior.sample(3, 4)
    with pytest.raises(ValueError, match="dataset: expected one of"):
        P.cached_prior("h36m")


def test_cached_prior(tmp_path):
    cache = Cache(tmp_path)
    config = P.PriorConfig(components=2, iterations=5, max_frames=300)
    first = P.cached_prior("cmu", cache, config)
    again = P.cached_prior("cmu", cache=cache, config=config)
    assert [e["hit"] for e in cache.events] == [False, True]
    direct, _ = P.fit_prior(P.training_poses("cmu"), jax.random.key(P.PRIOR_SEED), config,
                            name="cmu")  # fmt: skip
    for k in ("weights", "means", "covariances"):
        assert again.to_arrays()[k].tobytes() == first.to_arrays()[k].tobytes()
        assert direct.to_arrays()[k].tobytes() == first.to_arrays()[k].tobytes()
    assert first.info == direct.info


def test_factored_prior_is_the_same_density(fitted, poses):
    """The precomputed-Cholesky form a training step holds gives the prior's numbers."""
    x = jnp.asarray(poses[:9])
    fitted = fitted[0]
    factored = fitted.factored()
    np.testing.assert_array_equal(np.asarray(factored.nll(x)), np.asarray(fitted.nll(x)))
    grad = jax.grad(lambda p, q: jnp.sum(p.nll(q)), argnums=1)
    np.testing.assert_allclose(grad(factored, x), grad(fitted, x), rtol=1e-6, atol=1e-6)
