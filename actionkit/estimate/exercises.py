"""The exercises of ``notebooks/04_from_2d_to_3d.ipynb``: checks, and what the notebook uses.

Each check runs the student's function on fixed inputs, compares it with the kit's answer
and returns a :class:`~actionkit.checks.Verdict` (right, not done, or wrong with the
mistake named but never the answer); right answers are used afterwards
(:meth:`~actionkit.checks.Verdict.use`):

- :func:`check_procrustes`: ``my_procrustes(pred [J, 3], target [J, 3]) -> [J, 3]``,
  ``pred`` moved onto ``target`` by the best scale, rotation and translation. The
  notebook then computes PA-MPJPE with it and compares with the library's.
- :func:`check_dtw`: ``my_dtw_cost(cost [T, S]) -> float``, the cheapest total cost of
  a monotone alignment of two sequences. The notebook then warps a prediction with it.

The NumPy answers (:func:`kit_procrustes`, :func:`kit_dtw_cost`) are independent of the
library's jitted ones in :mod:`actionkit.metrics`, which the tests compare them with.
"""

from __future__ import annotations

import numpy as np

from ..checks import Verdict, not_done, right, run_student, wrong

__all__ = ["check_dtw", "check_procrustes", "kit_dtw_cost", "kit_procrustes"]


# --- the kit's answers --------------------------------------------------------------------


def _procrustes(pred, target, *, scale=True, reflection_fix=True, centre=True, transpose=False,
                norm_scale=False):  # fmt: skip
    """Similarity Procrustes with switches for the usual slips (all on: the right answer)."""
    X, Y = np.asarray(pred, np.float64), np.asarray(target, np.float64)
    mx, my = (X.mean(0), Y.mean(0)) if centre else (np.zeros(3), np.zeros(3))
    X0, Y0 = X - mx, Y - my
    U, sv, Vt = np.linalg.svd(X0.T @ Y0)  # [3, 3]: X0^T Y0 = U diag(sv) Vt
    d = np.ones(3)
    if reflection_fix and np.linalg.det(U @ Vt) < 0:
        d[-1] = -1.0
    R = (U * d) @ Vt  # x -> x @ R maps pred onto target
    if transpose:
        R = R.T
    if not scale:
        s = 1.0
    elif norm_scale:
        s = np.linalg.norm(Y0) / np.linalg.norm(X0)
    else:
        s = float(np.sum(sv * d) / np.sum(X0**2))
    return s * X0 @ R + my


def kit_procrustes(pred, target) -> np.ndarray:
    """``pred [J, 3]`` aligned onto ``target [J, 3]``: the scale ``s``, rotation ``R``
    (``det R = +1``) and translation ``t`` minimising ``sum_j |s R x_j + t - y_j|^2``."""
    return _procrustes(pred, target)


def kit_dtw_cost(cost) -> float:
    """The cheapest total of ``cost [T, S]`` along a path from ``(0, 0)`` to ``(T-1, S-1)``
    with steps ``(1, 0)``, ``(0, 1)`` and ``(1, 1)``."""
    return float(_dtw_table(cost)[-1, -1])


def _dtw_table(cost, steps=((1, 0), (0, 1), (1, 1)), pick=np.min) -> np.ndarray:
    C = np.asarray(cost, np.float64)
    T, S = C.shape
    D = np.full((T, S), np.inf if pick is np.min else -np.inf)
    for i in range(T):
        for j in range(S):
            if i == 0 and j == 0:
                D[i, j] = C[0, 0]
                continue
            before = [D[i - a, j - b] for a, b in steps if i - a >= 0 and j - b >= 0]
            if before:
                D[i, j] = C[i, j] + pick(before)
    return D


# --- exercise 1: Procrustes ------------------------------------------------------------------


def _rotation(axis, degrees) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float)).as_matrix()


def _procrustes_cases():
    """Two fixed cases: a scaled, turned, shifted, noisy copy; and a mirrored one, where a
    reflection would fit better than any rotation."""
    rng = np.random.default_rng(11)
    target = rng.normal(0.0, 0.3, (14, 3))
    R = _rotation([0.3, 1.0, 0.2], 40.0)
    copy = 0.8 * target @ R.T + np.array([0.5, -0.2, 1.0]) + rng.normal(0, 0.01, (14, 3))
    mirrored = target * np.array([-1.0, 1.0, 1.0]) + rng.normal(0, 0.01, (14, 3))
    return [(copy, target), (mirrored, target)]


def _procrustes_slips():
    return [
        (
            dict(reflection_fix=False),
            "on the mirrored case your rotation is a reflection "
            "(its determinant is -1), which no body can do: find "
            "the best PROPER rotation (determinant +1) instead",
        ),
        (
            dict(scale=False),
            "the prediction is not scaled: PA-MPJPE also solves for the scale, "
            "which forgives a body that is right but too large or small",
        ),
        (
            dict(norm_scale=True),
            "the scale is not the ratio of the two sizes: the best scale "
            "also depends on how well the shapes agree once rotated",
        ),
        (
            dict(centre=False),
            "centre both sets of points first: the rotation is found about "
            "their centroids, and the translation then moves one centroid "
            "onto the other",
        ),
        (
            dict(transpose=True),
            "the rotation is turned the wrong way (transposed): check that it "
            "maps the prediction onto the target, not the reverse",
        ),
    ]


def check_procrustes(fn) -> Verdict:
    """Check ``my_procrustes(pred [J, 3], target [J, 3]) -> [J, 3]``."""
    cases = _procrustes_cases()
    outputs = []
    for pred, target in cases:
        value, verdict = run_student(fn, pred.copy(), target.copy(), name="my_procrustes")
        if verdict is not None:
            return verdict
        if value is None or value is Ellipsis:
            return not_done("my_procrustes returned nothing; return the aligned [J, 3] points")
        try:
            value = np.asarray(value, np.float64)
        except (TypeError, ValueError):
            return wrong(f"my_procrustes should return an array, got {type(value).__name__}")
        if value.shape != pred.shape:
            return wrong(f"my_procrustes should return the aligned prediction, shape "
                         f"{pred.shape}, got {value.shape}")  # fmt: skip
        outputs.append(value)

    def same(a, b):
        return np.allclose(a, b, rtol=0, atol=1e-6)

    if all(same(o, kit_procrustes(p, t)) for o, (p, t) in zip(outputs, cases)):
        return right("scale, proper rotation and translation: on the copy the error drops to "
                     "the noise, and the mirrored body stays mirrored", fn)  # fmt: skip
    for switches, why in _procrustes_slips():
        if all(same(o, _procrustes(p, t, **switches)) for o, (p, t) in zip(outputs, cases)):
            return wrong(why)
    if all(same(o, kit_procrustes(p, t)) for o, (p, t) in zip(outputs[:1], cases[:1])):
        return wrong("right on a turned copy; look at what your rotation does to a mirrored "
                     "body")  # fmt: skip
    return wrong("centre both, take the SVD of the 3 x 3 cross-covariance, build the "
                 "rotation, then the scale and the translation")  # fmt: skip


# --- exercise 2: dynamic time warping ----------------------------------------------------------


_DTW_RTOL = 1e-6  # a float32 answer passes: totals of at most ~20 costs of order 1


def _dtw_cases():
    rng = np.random.default_rng(7)
    return [rng.uniform(0, 1, (6, 9)), rng.uniform(0, 1, (8, 5)), rng.uniform(0, 1, (5, 5))]


def _dtw_slips(C):
    T, S = C.shape
    diagonal = float(np.trace(C)) if T == S else None
    return [
        (
            _dtw_table(C, steps=((1, 0), (0, 1)))[-1, -1],
            "your path never takes a diagonal "
            "step: moving on in both sequences "
            "at once is allowed, and usually "
            "cheapest",
        ),
        (
            _dtw_table(C, pick=np.max)[-1, -1],
            "that is the most expensive alignment; DTW looks for the cheapest",
        ),
        (
            _dtw_table(C)[-1, -1] - C[0, 0],
            "the first pair (0, 0) is part of every path: count its cost too",
        ),
        (
            _dtw_table(C)[-1, -1] - C[-1, -1],
            "the last pair (T-1, S-1) is part of every path: count its cost too",
        ),
        (
            float(_dtw_table(C)[-1].min()),
            "the path must end at the last frame of BOTH sequences, not wherever it is cheapest",
        ),
        (
            diagonal,
            "that is the un-warped total (frame i against frame i); let the path "
            "stay on a frame of one sequence while the other moves on",
        ),
    ]


def check_dtw(fn) -> Verdict:
    """Check ``my_dtw_cost(cost [T, S]) -> float``."""
    results = []
    for C in _dtw_cases():
        value, verdict = run_student(fn, C.copy(), name="my_dtw_cost")
        if verdict is not None:
            return verdict
        if value is None or value is Ellipsis:
            return not_done("my_dtw_cost returned nothing; return the total cost, one number")
        try:
            results.append(float(np.asarray(value).reshape(())))
        except (TypeError, ValueError):
            return wrong(f"my_dtw_cost should return one number, got {np.shape(value)}")
    cases = _dtw_cases()
    if all(
        abs(r - kit_dtw_cost(C)) <= _DTW_RTOL * max(1.0, abs(r)) for r, C in zip(results, cases)
    ):
        return right("the cheapest monotone path from the first pair to the last, one step "
                     "at a time in either sequence or both", fn)  # fmt: skip
    for k in range(len(_dtw_slips(cases[0]))):
        slips = [_dtw_slips(C)[k] for C in cases]
        close = [s is None or abs(r - s) <= _DTW_RTOL * max(1.0, abs(s))
                 for r, (s, _) in zip(results, slips)]  # fmt: skip
        if all(close) and any(s is not None for s, _ in slips):
            return wrong(slips[0][1])
    return wrong("build a table D[i, j], the cheapest cost of aligning the first i+1 frames "
                 "with the first j+1, from its three neighbours before it")  # fmt: skip
