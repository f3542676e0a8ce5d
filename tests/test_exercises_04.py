"""Notebook 04's exercise checks: right answers in any spelling pass, stubs say what to do,
each usual mistake is named, and the kit's NumPy answers are the library's."""

import numpy as np
import pytest
from numerics import assert_close

from actionkit import metrics
from actionkit.checks import NOT_DONE, RIGHT, WRONG
from actionkit.estimate import exercises as ex


def _stub(*args):
    raise NotImplementedError("your code here")


def test_kit_procrustes_is_the_librarys():
    for pred, target in ex._procrustes_cases():
        want = np.asarray(
            metrics.procrustes_align(pred.astype(np.float32), target.astype(np.float32))
        )
        assert_close(ex.kit_procrustes(pred, target), want, scale=1.0, ulps=256)


def test_kit_dtw_cost_is_the_librarys():
    for C in ex._dtw_cases():
        want = np.asarray(metrics.accumulated_cost(C.astype(np.float32)))[-1, -1]
        assert_close(ex.kit_dtw_cost(C), want, scale=float(C.sum()), ulps=64)
        i, j = metrics.dtw_path(C)
        assert_close(C[i, j].sum(), ex.kit_dtw_cost(C), scale=float(C.sum()), ulps=64)


def _umeyama(pred, target):
    # the same answer, spelled through a 4 x 4 homogeneous transform
    X, Y = np.asarray(pred, float), np.asarray(target, float)
    mx, my = X.mean(0), Y.mean(0)
    U, s, Vt = np.linalg.svd((Y - my).T @ (X - mx) / len(X))
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ S @ Vt
    c = np.trace(np.diag(s) @ S) / ((X - mx) ** 2).sum(1).mean()
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = c * R, my - c * R @ mx
    return (np.c_[X, np.ones(len(X))] @ M.T)[:, :3]


def _library_procrustes(pred, target):
    return np.asarray(metrics.procrustes_align(pred, target))


@pytest.mark.parametrize("fn", [ex.kit_procrustes, _umeyama, _library_procrustes])
def test_procrustes_right_in_any_spelling(fn):
    verdict = ex.check_procrustes(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(None) is fn


def test_procrustes_stubs_and_slips():
    assert ex.check_procrustes(_stub).status == NOT_DONE
    assert ex.check_procrustes(lambda p, t: None).status == NOT_DONE
    for switches, why in ex._procrustes_slips():
        verdict = ex.check_procrustes(lambda p, t, s=switches: ex._procrustes(p, t, **s))
        assert verdict.status == WRONG and verdict.message == why
        assert "svd" not in why.lower() and "np." not in why
    assert "shape" in ex.check_procrustes(lambda p, t: p[:3]).message
    assert ex.check_procrustes(lambda p, t: t * 0).status == WRONG


def test_the_mirrored_case_is_one_a_reflection_would_fit_better():
    pred, target = ex._procrustes_cases()[1]
    proper = np.abs(ex.kit_procrustes(pred, target) - target).mean()
    mirror = np.abs(ex._procrustes(pred, target, reflection_fix=False) - target).mean()
    assert mirror < 0.2 * proper


def _dtw_recursive(C):
    import functools

    @functools.lru_cache(None)
    def best(i, j):
        if i == 0 and j == 0:
            return C[0, 0]
        options = [best(i - a, j - b) for a, b in ((1, 0), (0, 1), (1, 1)) if i >= a and j >= b]
        return C[i, j] + min(options)

    return best(C.shape[0] - 1, C.shape[1] - 1)


def _library_dtw(C):
    return float(np.asarray(metrics.accumulated_cost(C))[-1, -1])


@pytest.mark.parametrize("fn", [ex.kit_dtw_cost, _dtw_recursive, _library_dtw])
def test_dtw_right_in_any_spelling(fn):
    verdict = ex.check_dtw(fn)
    assert verdict.status == RIGHT, verdict


def test_dtw_stubs_and_slips():
    assert ex.check_dtw(_stub).status == NOT_DONE
    n = len(ex._dtw_slips(ex._dtw_cases()[0]))
    for k in range(n):

        def slip(C, k=k):
            value = ex._dtw_slips(C)[k][0]
            return np.trace(C) if value is None else value

        verdict = ex.check_dtw(slip)
        assert verdict.status == WRONG, (k, verdict)
        assert verdict.message == ex._dtw_slips(ex._dtw_cases()[0])[k][1]
    assert ex.check_dtw(lambda C: C).status == WRONG  # an array, not one number
