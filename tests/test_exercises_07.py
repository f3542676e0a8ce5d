"""Notebooks 07-08's exercise checks: right answers in any spelling pass, stubs say what to
do, each usual mistake is named, and the kit's answers are the library's."""

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

from actionkit.actor import evaluate, model
from actionkit.actor import exercises as ex
from actionkit.checks import NOT_DONE, RIGHT, WRONG


def _stub(*args):
    raise NotImplementedError("your code here")


def test_kit_kl_is_the_models():
    mu, logvar = ex._kl_case()
    want = np.asarray(
        model.kl_divergence(jnp.asarray(mu, jnp.float32), jnp.asarray(logvar, jnp.float32))
    )
    np.testing.assert_allclose(ex.kit_kl(mu, logvar), want, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("fn", [
    ex.kit_kl,
    lambda m, lv: -0.5 * np.sum(1 + lv - m**2 - np.exp(lv), axis=1),  # the VAE paper's form
    lambda m, lv: [0.5 * sum(np.exp(b) + a * a - 1 - b for a, b in zip(r, s))
                   for r, s in zip(m, lv)],
])  # fmt: skip
def test_kl_right_in_any_spelling(fn):
    assert ex.check_kl(fn).status == RIGHT


def test_kl_stubs_and_slips():
    assert ex.check_kl(_stub).status == NOT_DONE
    assert ex.check_kl(lambda m, lv: None).status == NOT_DONE
    slips = {
        "factor ½": lambda m, lv: np.sum(np.exp(lv) + m**2 - 1 - lv, axis=1),
        "not σ": lambda m, lv: 0.5 * np.sum(np.exp(0.5 * lv) + m**2 - 1 - lv, axis=1),
        "sum over dimensions": lambda m, lv: 0.5 * np.mean(np.exp(lv) + m**2 - 1 - lv, axis=1),
        "one KL per posterior": lambda m, lv: 0.5 * np.sum(np.exp(lv) + m**2 - 1 - lv),
        "must be 0": lambda m, lv: 0.5 * np.sum(np.exp(lv) + m**2 - lv, axis=1),
    }
    for words, fn in slips.items():
        v = ex.check_kl(fn)
        assert v.status == WRONG and words in v.message, (words, v.message)


def test_kit_fid_is_the_evaluators():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(80, 4)), rng.normal(size=(60, 4)) + 0.3
    assert ex.kit_fid(a, b) == pytest.approx(evaluate.fid(a, b), rel=1e-9)


def _fid_eig(a, b):
    # the same distance through the eigenvalues of Σ_a^½ Σ_b Σ_a^½
    ca, cb = np.cov(a.T), np.cov(b.T)
    r = scipy.linalg.sqrtm(ca)
    ev = np.linalg.eigvalsh(r @ cb @ r)
    d = a.mean(0) - b.mean(0)
    return d @ d + np.trace(ca) + np.trace(cb) - 2 * np.sqrt(np.clip(ev, 0, None)).sum()


@pytest.mark.parametrize("fn", [ex.kit_fid, evaluate.fid, _fid_eig])
def test_fid_right_in_any_spelling(fn):
    assert ex.check_fid(fn).status == RIGHT


def test_fid_stubs_and_slips():
    assert ex.check_fid(_stub).status == NOT_DONE
    slips = {
        "trace term": lambda a, b: ex._fid(a, b, trace=False),
        "squared distance": lambda a, b: ex._fid(a, b, squared=False),
        "2 (Σ_a Σ_b)": lambda a, b: ex._fid(a, b, two=False),
        "sample covariance": lambda a, b: ex._fid(a, b, ddof=0),
        "must give 0": lambda a, b: ex.kit_fid(a, b) + 1.0,
    }
    for words, fn in slips.items():
        v = ex.check_fid(fn)
        assert v.status == WRONG and words in v.message, (words, v.message)


def test_rank():
    values = {"a": 1.0, "b": 3.0, "c": 2.5}
    assert ex.kit_rank(values, 2.8, "↓") == ["a", "c", "b"]
    assert ex.kit_rank(values, 2.8, "↑") == ["b", "c", "a"]
    assert ex.kit_rank(values, 2.4, "→") == ["c", "b", "a"]
    with pytest.raises(ValueError, match="arrow"):
        ex.kit_rank(values, 0.0, "up")
    assert ex.check_rank(ex.kit_rank).status == RIGHT
    assert ex.check_rank(_stub).status == NOT_DONE
    naive = lambda v, real, arrow: sorted(v, key=v.get, reverse=arrow != "↓")  # noqa: E731
    assert "nearest the Real row" in ex.check_rank(naive).message
    backwards = lambda v, real, arrow: ex.kit_rank(v, real, {"↓": "↑", "↑": "↓"}.get(arrow, arrow))  # noqa: E731
    assert "reversed" in ex.check_rank(backwards).message
    assert ex.check_rank(lambda v, real, arrow: list(v)[:2]).status == WRONG
