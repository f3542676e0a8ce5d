"""Affinity Propagation against scikit-learn's, its float32 path, determinism and errors.

scikit-learn is the reference: given the same float64 matrix and seed, the kit's
float64 path must find the same exemplars and labels in the same number of
iterations, converged or not. Sizes are small (N <= 300) so the file runs in seconds.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close
from scipy.spatial.distance import cdist
from sklearn.cluster import AffinityPropagation
from sklearn.exceptions import ConvergenceWarning
from sklearn.metrics import adjusted_rand_score

from actionkit.memory import affinity
from actionkit.memory.affinity import (
    APConfig,
    APConvergenceWarning,
    APWarning,
    affinity_propagation,
    l1_similarity,
    pairwise_l1,
)
from actionkit.memory.dynamics import random_walk_items

MAX_ITER = 300  # one compiled loop per size and dtype


# --- data --------------------------------------------------------------------------


def motion_windows(n: int, seed: int) -> np.ndarray:
    """``[n, 576]`` windows of 8 frames x 72 angles along a smooth random walk."""
    return random_walk_items(jax.random.key(seed), n)


def blobs(n: int, seed: int, centres: int = 6, spread: float = 1.0) -> np.ndarray:
    """``[n, 10]`` points around ``centres`` Gaussian centres 5 apart on average."""
    rng = np.random.default_rng(seed)
    c = rng.standard_normal((centres, 10)) * 5
    return c[rng.integers(0, centres, n)] + spread * rng.standard_normal((n, 10))


def with_duplicates(n: int, seed: int) -> np.ndarray:
    """Motion windows, 60 of them repeated, rounded to 0.1: many exactly tied
    similarities, which only the last bits of the messages tell apart."""
    X = motion_windows(n - 60, seed)
    X = np.concatenate([X, X[np.random.default_rng(seed).integers(0, n - 60, 60)]])
    return np.round(X, 1)


def similarity(kind: str, seed: int) -> np.ndarray:
    if kind == "random":
        return np.random.default_rng(seed).standard_normal((120, 120))
    X = {"blobs": lambda: blobs(200, seed), "motion": lambda: motion_windows(300, seed),
         "duplicates": lambda: with_duplicates(260, seed)}[kind]()  # fmt: skip
    return -cdist(X, X, "cityblock")


def sklearn_ap(S, *, damping, preference=None, seed=0, max_iter=MAX_ITER):
    model = AffinityPropagation(affinity="precomputed", damping=damping, max_iter=max_iter,
                                preference=preference, random_state=seed)  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.fit(S)
    converged = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
    return model.cluster_centers_indices_, model.labels_, model.n_iter_, converged


def kit_ap(S, *, damping, preference=None, seed=0, dtype="float64", max_iter=MAX_ITER):
    config = APConfig(damping=damping, max_iter=max_iter, preference=preference, dtype=dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", APConvergenceWarning)
        return affinity_propagation(S, config, seed=seed)


def assert_same_as_sklearn(S, **kw):
    exemplars, labels, n_iter, converged = sklearn_ap(S, **kw)
    result = kit_ap(S, **kw)
    np.testing.assert_array_equal(result.exemplars, exemplars, err_msg=f"exemplars ({kw})")
    np.testing.assert_array_equal(result.labels, labels, err_msg=f"labels ({kw})")
    assert (result.n_iter, result.converged) == (n_iter, converged), kw
    return result


# --- float64: scikit-learn's results exactly ------------------------------------------


@pytest.mark.parametrize("kind", ["random", "blobs", "motion", "duplicates"])
@pytest.mark.parametrize("damping", [0.5, 0.7, 0.9])
def test_float64_matches_sklearn(kind, damping):
    for data_seed, seed, preference in [(0, 0, None), (1, 3, None), (0, 1, "low")]:
        S = similarity(kind, data_seed)
        pref = None if preference is None else float(np.quantile(S, 0.01))
        assert_same_as_sklearn(S, damping=damping, preference=pref, seed=seed)


def test_float64_matches_sklearn_when_it_does_not_converge():
    """Damping 0.5 oscillates on motion windows: both stop at max_iter and say so."""
    S = similarity("motion", 2)
    exemplars, labels, n_iter, converged = sklearn_ap(S, damping=0.5)
    assert not converged and n_iter == MAX_ITER
    with pytest.warns(APConvergenceWarning, match="did not converge"):
        result = affinity_propagation(S, APConfig(damping=0.5, max_iter=MAX_ITER,
                                                  dtype="float64"), seed=0)  # fmt: skip
    assert not result.converged and result.n_iter == MAX_ITER
    np.testing.assert_array_equal(result.exemplars, exemplars)
    np.testing.assert_array_equal(result.labels, labels)
    # at damping 0.9 the same data converges
    assert kit_ap(S, damping=0.9).converged


def test_no_exemplars_at_all():
    """Stopped before any exemplar emerged: labels all -1, like scikit-learn's."""
    S = similarity("motion", 0)
    with pytest.warns(APConvergenceWarning):
        result = affinity_propagation(S, APConfig(max_iter=2, dtype="float64"), seed=0)
    model = AffinityPropagation(affinity="precomputed", damping=0.9, max_iter=2, random_state=0)
    with pytest.warns(ConvergenceWarning):
        model.fit(S)
    assert result.exemplars.size == 0 and len(model.cluster_centers_indices_) == 0
    np.testing.assert_array_equal(result.labels, np.full(300, -1))
    np.testing.assert_array_equal(model.labels_, result.labels)


def test_noise_is_sklearns():
    """Steps 2-3 give scikit-learn's matrix bit for bit (its formula, NumPy's draws)."""
    S = similarity("motion", 0)
    preference = np.median(S)
    expected = S.copy()
    np.fill_diagonal(expected, preference)
    noise = np.random.RandomState(5).standard_normal(S.shape)
    expected += (np.finfo(float).eps * expected + np.finfo(float).tiny * 100) * noise
    with affinity._x64(True):
        got = affinity._with_preference_and_noise(S, jnp.float64(preference), noise,
                                                  jnp.zeros((), jnp.int64))  # fmt: skip
        got = np.asarray(got)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, expected)


# --- float32: the fast path -----------------------------------------------------------


def test_float32_matches_sklearn_on_separated_clusters():
    X = blobs(200, 0, spread=0.5)
    S = -cdist(X, X, "cityblock")
    exemplars, labels, _, _ = sklearn_ap(S, damping=0.9)
    result = kit_ap(S, damping=0.9, dtype="float32")
    np.testing.assert_array_equal(result.exemplars, exemplars)
    np.testing.assert_array_equal(result.labels, labels)


def test_float32_agrees_with_sklearn_on_motion():
    """Rounding to float32 may move an exemplar to a neighbouring window; the
    clusters stay the same. Measured here: Jaccard 1.0 and ARI 1.0 on all three."""
    for seed in range(3):
        S = similarity("motion", seed)
        exemplars, labels, _, converged = sklearn_ap(S, damping=0.9)
        result = kit_ap(S, damping=0.9, dtype="float32")
        shared = np.intersect1d(exemplars, result.exemplars).size
        jaccard = shared / np.union1d(exemplars, result.exemplars).size
        ari = adjusted_rand_score(labels, result.labels)
        print(f"motion seed {seed}: Jaccard {jaccard:.3f}, ARI {ari:.4f}, "
              f"K {result.exemplars.size} vs {len(exemplars)}")  # fmt: skip
        assert result.converged and converged
        assert jaccard >= 0.8 and ari >= 0.95, (seed, jaccard, ari)


def test_key_noise():
    """``key=`` draws the noise with JAX: the same clusters as scikit-learn's here."""
    X = blobs(200, 1, spread=0.5)
    S = -cdist(X, X, "cityblock")
    _, labels, _, _ = sklearn_ap(S, damping=0.9)
    for dtype in ("float32", "float64"):
        result = affinity_propagation(S, APConfig(dtype=dtype), key=jax.random.key(0))
        assert result.converged
        assert adjusted_rand_score(labels, result.labels) == 1.0
    raw = affinity_propagation(S, APConfig(), key=jax.random.PRNGKey(0))
    np.testing.assert_array_equal(raw.labels, result.labels)


# --- history, determinism, the special cases ------------------------------------------


def test_history():
    S = similarity("blobs", 0)
    result = kit_ap(S, damping=0.9)
    count, net = result.history["exemplars"], result.history["net_similarity"]
    assert count.shape == net.shape == (result.n_iter,)
    assert count[-1] == result.exemplars.size
    assert np.all(np.isnan(net[count == 0])) and np.all(np.isfinite(net[count > 0]))
    # the objective rises while the exemplars settle
    assert net[-1] >= np.nanmax(net[: result.n_iter // 2])
    assert result.preference == np.median(S)


def test_net_similarity_definition():
    """Exemplars count s(k, k); every other item its best exemplar's similarity."""
    S = np.random.default_rng(0).standard_normal((7, 7))
    is_exemplar = np.array([0, 1, 0, 0, 1, 0, 0], bool)
    k = np.flatnonzero(is_exemplar)
    expected = S[k, k].sum() + S[~is_exemplar][:, k].max(axis=1).sum()
    with affinity._x64(True):
        got = float(affinity._net_similarity(jnp.asarray(S), jnp.asarray(is_exemplar)))
        empty = float(affinity._net_similarity(jnp.asarray(S), jnp.zeros(7, bool)))
    assert_close(got, expected, scale=np.abs(S).sum())
    assert np.isnan(empty)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_deterministic(dtype):
    S = similarity("motion", 1)

    def run():
        r = affinity_propagation(S, APConfig(dtype=dtype), seed=4)
        k = affinity_propagation(S, APConfig(dtype=dtype), key=jax.random.key(4))
        return [a.tobytes() for r_ in (r, k) for a in (r_.exemplars, r_.labels,
                *r_.history.values())] + [r.n_iter, k.n_iter]  # fmt: skip

    assert run() == run()


def test_one_while_loop():
    """Steps 4-6 are one jitted while_loop, not a Python loop over iterations."""
    S = jnp.zeros((16, 16))
    jaxpr = jax.make_jaxpr(
        lambda S: affinity._iterate(
            S, jnp.float32(0.9), jnp.int32(0), max_iter=50, convergence_iter=15
        )  # fmt: skip
    )(S)
    inner = jaxpr.eqns[0].params["jaxpr"].jaxpr  # the jitted function
    assert [e.primitive.name for e in inner.eqns].count("while") == 1


def test_float64_leaves_x64_off():
    S = similarity("random", 0)
    affinity_propagation(S, APConfig(dtype="float64"), seed=0)
    l1_similarity(np.ones((3, 2)), dtype="float64")
    assert not jax.config.jax_enable_x64
    assert jnp.zeros(1).dtype == jnp.float32


@pytest.mark.parametrize("above", [True, False])
def test_all_similarities_equal(above):
    """scikit-learn's special case: no iterations; every item an exemplar when the
    preference exceeds the similarities, else item 0 alone."""
    S = np.full((5, 5), -2.0)
    preference = -1.0 if above else -3.0
    with pytest.warns(UserWarning, match="equal"):
        model = AffinityPropagation(affinity="precomputed", preference=preference,
                                    random_state=0).fit(S)  # fmt: skip
    with pytest.warns(APWarning, match="equal"):
        result = affinity_propagation(S, APConfig(preference=preference), seed=0)
    np.testing.assert_array_equal(result.exemplars, model.cluster_centers_indices_)
    np.testing.assert_array_equal(result.labels, model.labels_)
    assert result.n_iter == model.n_iter_ == 0 and result.converged
    assert result.exemplars.size == (5 if above else 1)


def test_one_item():
    result = affinity_propagation(np.zeros((1, 1)), seed=0)
    np.testing.assert_array_equal(result.exemplars, [0])
    np.testing.assert_array_equal(result.labels, [0])


# --- errors -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "S, error, match",
    [
        (np.zeros((3, 4)), ValueError, r"S: expected a square \[N, N\].*\(3, 4\)"),
        (np.zeros(3), ValueError, r"S: expected a square.*\(3,\)"),
        (np.zeros((0, 0)), ValueError, r"S: .*N >= 1.*\(0, 0\)"),
        (np.array([[0.0, np.nan], [1, 0]]), ValueError, r"S: expected finite.*nan at \(0, 1\)"),
        (np.array([[0.0, 1], [-np.inf, 0]]), ValueError, r"S: expected finite.*inf at \(1, 0\)"),
        (np.array([["a", "b"], ["c", "d"]]), TypeError, r"S: expected real numbers"),
    ],
)
def test_bad_similarities(S, error, match):
    with pytest.raises(error, match=match):
        affinity_propagation(S, seed=0)


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("damping", 0.4, r"APConfig.damping: expected a float in \[0.5, 1\), got 0.4"),
        ("damping", 1.0, r"APConfig.damping: .*got 1.0"),
        ("damping", "0.9", r"APConfig.damping: .*got '0.9'"),
        ("max_iter", 0, r"APConfig.max_iter: expected an int >= 1, got 0"),
        ("max_iter", 10.0, r"APConfig.max_iter: .*got 10.0"),
        ("convergence_iter", True, r"APConfig.convergence_iter: .*got True"),
        ("preference", float("nan"), r"APConfig.preference: expected None or a finite"),
        ("dtype", "float16", r"APConfig.dtype: expected one of \('float32', 'float64'\), got 'f"),
    ],
)
def test_bad_config(field, value, match):
    with pytest.raises(ValueError, match=match):
        APConfig(**{field: value})


def test_bad_arguments():
    S = np.zeros((3, 3))
    with pytest.raises(TypeError, match="exactly one of key= .* and seed="):
        affinity_propagation(S)
    with pytest.raises(TypeError, match="exactly one of key="):
        affinity_propagation(S, key=jax.random.key(0), seed=0)
    for seed in (-1, 2**32, 1.5, True):
        with pytest.raises(ValueError, match=r"seed: expected an int in \[0, 2\*\*32\)"):
            affinity_propagation(S, seed=seed)
    with pytest.raises(TypeError, match="key: expected one jax.random key"):
        affinity_propagation(S, key=0)
    with pytest.raises(TypeError, match="config: expected an APConfig, got dict"):
        affinity_propagation(S, {"damping": 0.9}, seed=0)


# --- similarities ---------------------------------------------------------------------


def test_l1_similarity_matches_cdist():
    X = motion_windows(70, 0)
    expected = -cdist(X, X, "cityblock")
    # float32: one rounding per input value and per term of the 576-term sum
    assert_close(l1_similarity(X), expected, ulps=2 * X.shape[1], scale=np.abs(X).sum(1).max())
    got = l1_similarity(X, dtype="float64")
    assert got.dtype == jnp.float64
    assert_close(got, expected)


def test_pairwise_l1_in_blocks(monkeypatch):
    """Blocks of rows give the same distances as one block, remainder included."""
    rng = np.random.default_rng(0)
    X, Y = rng.standard_normal((23, 5)), rng.standard_normal((9, 5))
    whole = np.asarray(pairwise_l1(X, Y, dtype="float64"))
    monkeypatch.setattr(affinity, "L1_BLOCK_BYTES", 4 * 9 * 5 * 8)  # 4 rows a block
    blocked = np.asarray(pairwise_l1(X, Y, dtype="float64"))
    assert blocked.shape == (23, 9)
    assert_close(blocked, whole)
    assert_close(blocked, cdist(X, Y, "cityblock"))


def test_l1_errors():
    with pytest.raises(ValueError, match=r"X, Y: expected the same number of values per item"):
        pairwise_l1(np.ones((3, 2)), np.ones((3, 4)))
    with pytest.raises(ValueError, match=r"X: expected \[N, D\] items.*\(3,\)"):
        l1_similarity(np.ones(3))
    with pytest.raises(ValueError, match=r"dtype: expected one of"):
        l1_similarity(np.ones((3, 2)), dtype="int8")
    with pytest.raises(ValueError, match=r"X: expected finite values"):
        l1_similarity(np.array([[0.0, np.inf]]))
