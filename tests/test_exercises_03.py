"""Notebook 03's exercise checks: right answers in any spelling pass, stubs say what to do,
each usual mistake is named, and no message for a wrong answer gives the answer away."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close

from actionkit.checks import NOT_DONE, RIGHT, WRONG
from actionkit.memory import affinity
from actionkit.memory import exercises as ex
from actionkit.memory.affinity import l1_similarity


def _stub(*args):
    raise NotImplementedError("your code here")


# --- the kit's answers agree with the library's jitted messages ------------------------------


def test_kit_similarity_is_the_librarys():
    items = ex._inputs_similarity()
    with affinity._x64(True):
        want = np.asarray(l1_similarity(items.reshape(len(items), -1), dtype="float64"))
    assert_close(ex.kit_similarity(items), want, scale=np.abs(want).max(), ulps=64)


def test_kit_messages_are_the_librarys_undamped():
    rng = np.random.default_rng(0)
    S, A = rng.normal(size=(2, 9, 9))
    R = ex._inputs_responsibility()
    with affinity._x64(True):
        zero = jnp.zeros((), jnp.int64)
        r = np.asarray(affinity._responsibility(jnp.asarray(S), jnp.asarray(A),
                                                jnp.zeros((9, 9)), 0.0, zero))  # fmt: skip
        a = np.asarray(affinity._availability(jnp.zeros((6, 6)), jnp.asarray(R), 0.0, zero))
    assert_close(ex.kit_responsibility(S, A), r, scale=4.0)
    assert_close(ex.kit_availability(R), a, scale=np.abs(R).sum())


# --- exercise 1: the similarity --------------------------------------------------------------


def _flat(items):
    return np.asarray(items, np.float64).reshape(len(items), -1)


SIMILARITY_SPELLINGS = [
    ex.kit_similarity,
    lambda x: -np.abs(_flat(x)[:, None] - _flat(x)[None]).sum(-1),
    lambda x: -np.array([[np.abs(a - b).sum() for b in x] for a in x]),
    lambda x: -np.asarray(jnp.abs(jnp.asarray(x)[:, None] - jnp.asarray(x)[None]).sum((2, 3))),
    lambda x: -np.linalg.norm(_flat(x)[:, None] - _flat(x)[None], ord=1, axis=-1),
]


@pytest.mark.parametrize("fn", SIMILARITY_SPELLINGS)
def test_similarity_right_in_any_spelling(fn):
    verdict = ex.check_similarity(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(None) is fn


def test_similarity_stub_is_not_done():
    assert ex.check_similarity(_stub).status == NOT_DONE
    assert ex.check_similarity(lambda x: None).status == NOT_DONE
    assert ex.check_similarity(None).status == NOT_DONE


SIMILARITY_SLIPS = {
    "sign": (lambda x: -ex.kit_similarity(x), "LARGER similarity"),
    "euclid": (lambda x: -np.linalg.norm(_flat(x)[:, None] - _flat(x)[None], axis=-1), "L2"),
    "squared": (lambda x: -((_flat(x)[:, None] - _flat(x)[None]) ** 2).sum(-1), "squares"),
    "mean": (lambda x: ex.kit_similarity(x) / 576, "averages the absolute differences"),
    "frames": (lambda x: ex.kit_similarity(x) / 8, "averages over the frames"),
    "shape": (lambda x: -np.abs(x[:, None] - x[None]).sum(-1), "shape"),
    "asymmetric": (lambda x: np.triu(ex.kit_similarity(x)), "symmetric"),
}


@pytest.mark.parametrize("name", SIMILARITY_SLIPS)
def test_similarity_slips_are_named_without_the_answer(name):
    fn, phrase = SIMILARITY_SLIPS[name]
    verdict = ex.check_similarity(fn)
    assert verdict.status == WRONG, verdict
    assert phrase in verdict.message, verdict
    assert "-np." not in verdict.message and "abs(" not in verdict.message


def test_similarity_that_raises_is_reported():
    verdict = ex.check_similarity(lambda x: x.nonexistent)
    assert verdict.status == WRONG and "AttributeError" in verdict.message


# --- exercise 2: the availability ------------------------------------------------------------


def _loops(R):
    n = len(R)
    A = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            others = sum(max(0.0, R[j, k]) for j in range(n) if j not in (i, k))
            A[i, k] = others if i == k else min(0.0, R[k, k] + others)
    return A


def _column_trick(R):
    Rp = np.maximum(R, 0)
    np.fill_diagonal(Rp, np.diagonal(R))
    A = Rp.sum(0)[None, :] - Rp
    d = np.diagonal(A).copy()
    A = np.minimum(A, 0)
    np.fill_diagonal(A, d)
    return A


def _in_float32(R):
    return _column_trick(np.asarray(R, np.float32))


AVAILABILITY_SPELLINGS = [ex.kit_availability, _loops, _column_trick, _in_float32]


@pytest.mark.parametrize("fn", AVAILABILITY_SPELLINGS)
def test_availability_right_in_any_spelling(fn):
    verdict = ex.check_availability(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(None) is fn


def test_availability_stub_is_not_done():
    assert ex.check_availability(_stub).status == NOT_DONE
    assert ex.check_availability(lambda R: ...).status == NOT_DONE


def _capped_diagonal(R):
    A = ex.kit_availability(R)
    np.fill_diagonal(A, np.minimum(np.diagonal(A), 0))
    return A


def _rows(R):
    return ex.kit_availability(np.asarray(R).T).T


def _all_in(R):
    A = _column_trick(R)
    np.fill_diagonal(A, np.diagonal(R) + np.diagonal(A))
    return A


AVAILABILITY_SLIPS = {
    "capped diagonal": (_capped_diagonal, "not capped at 0"),
    "rows": (_rows, "row"),
    "with r(k, k)": (_all_in, "leaves out k's own"),
}


@pytest.mark.parametrize("name", AVAILABILITY_SLIPS)
def test_availability_slips_are_named_without_the_answer(name):
    fn, phrase = AVAILABILITY_SLIPS[name]
    verdict = ex.check_availability(fn)
    assert verdict.status == WRONG, verdict
    assert phrase in verdict.message, verdict
    assert "np." not in verdict.message


def test_every_listed_availability_slip_is_recognised_and_distinct():
    R = ex._inputs_responsibility()
    slips = ex._availability_slips(R)
    ref = ex.kit_availability(R)
    for k, (value, why) in enumerate(slips):
        assert not np.allclose(value, ref), why
        for other, _ in slips[:k]:
            assert not np.allclose(value, other), why
        verdict = ex.check_availability(lambda R, value=value: value)
        assert verdict.status == WRONG and verdict.message == why


def test_availability_wrong_shape_and_nan():
    assert "shape" in ex.check_availability(lambda R: R[:3]).message
    assert "NaN" in ex.check_availability(lambda R: np.full_like(R, np.nan)).message


def test_availability_on_the_diagonal_alone_is_pointed_at():
    def off_only(R):
        A = ex.kit_availability(R)
        np.fill_diagonal(A, 7.0)
        return A

    verdict = ex.check_availability(off_only)
    assert verdict.status == WRONG and "a(k, k)" in verdict.message


def test_checks_do_not_use_the_global_random_state():
    state = np.random.get_state()[1].copy()
    jax.random.key(0)
    ex.check_similarity(ex.kit_similarity)
    ex.check_availability(ex.kit_availability)
    assert np.array_equal(np.random.get_state()[1], state)
