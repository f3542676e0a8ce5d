"""The exercises of ``notebooks/03_memory_bank.ipynb``: checks, and what the notebook uses.

Each check runs the student's function on fixed random inputs, compares it with the
kit's answer and returns a :class:`~actionkit.checks.Verdict` (right, not done, or
wrong with the mistake named but never the answer). Right answers are used
afterwards (:meth:`~actionkit.checks.Verdict.use`):

- :func:`check_similarity`: ``my_similarity(items)``, Affinity Propagation's
  similarity of memory items ``[N, Δt, 72] -> [N, N]``. The notebook's step-by-step
  run of AP then clusters with it.
- :func:`check_availability`: ``my_availability(R)``, the availability message
  (undamped) from the responsibilities ``[N, N] -> [N, N]``. The step-by-step run
  then passes its messages with it.

The NumPy versions the notebook's step-by-step loop uses are here too
(:func:`kit_similarity`, :func:`kit_responsibility`, :func:`kit_availability`);
the library's jitted ones are in :mod:`actionkit.memory.affinity`.
"""

from __future__ import annotations

import numpy as np

from ..checks import Verdict, not_done, right, run_student, wrong

__all__ = [
    "check_availability",
    "check_similarity",
    "kit_availability",
    "kit_responsibility",
    "kit_similarity",
]

_RTOL = 1e-9  # the checks run in float64; a float32 answer passes by the rule below


# --- the kit's answers --------------------------------------------------------------------


def kit_similarity(items) -> np.ndarray:
    """``[N, Δt, 72]`` (or ``[N, D]``) items -> ``[N, N]`` similarities ``-||x_i - x_k||_1``."""
    flat = np.asarray(items, np.float64).reshape(len(items), -1)
    return -np.abs(flat[:, None, :] - flat[None, :, :]).sum(-1)


def kit_responsibility(S, A) -> np.ndarray:
    """Undamped responsibilities ``r(i, k) = s(i, k) - max_{k' != k} [a(i, k') + s(i, k')]``.

    ``S``, ``A``: ``[N, N]`` -> ``[N, N]``.
    """
    S, A = np.asarray(S, np.float64), np.asarray(A, np.float64)
    total = A + S
    n = len(S)
    best = np.argmax(total, axis=1)  # [N]
    first = total[np.arange(n), best]
    masked = total.copy()
    masked[np.arange(n), best] = -np.inf
    second = masked.max(axis=1)
    competitor = np.where(np.arange(n)[None, :] == best[:, None], second[:, None], first[:, None])
    return S - competitor


def kit_availability(R) -> np.ndarray:
    """Undamped availabilities from ``[N, N]`` responsibilities ``R`` -> ``[N, N]``.

    Off the diagonal ``a(i, k) = min(0, r(k, k) + sum_{i' not in {i, k}} max(0, r(i', k)))``;
    on it ``a(k, k) = sum_{i' != k} max(0, r(i', k))``.
    """
    R = np.asarray(R, np.float64)
    eye = np.eye(len(R), dtype=bool)
    positive = np.where(eye, 0.0, np.maximum(R, 0.0))  # max(0, r(i', k)), i' != k
    column = positive.sum(axis=0)  # [N]: sum over i' != k
    A = np.minimum(0.0, np.diagonal(R)[None, :] + column[None, :] - positive)
    A[eye] = column
    return A


# --- helpers --------------------------------------------------------------------------------


def _as_matrix(value, n: int, label: str):
    """``(float64 [n, n] array, None)`` or ``(None, verdict)`` explaining what is off."""
    if value is None or value is Ellipsis:
        return None, not_done(f"{label} returned {value!r}; return the [N, N] matrix")
    try:
        array = np.asarray(value, np.float64)
    except (TypeError, ValueError):
        return None, wrong(f"{label} should return an array of numbers, got "
                           f"{type(value).__name__}")  # fmt: skip
    if array.shape != (n, n):
        return None, wrong(f"{label} should return an [N, N] matrix, one entry per pair of items "
                           f"(here N = {n}), got shape {array.shape}")  # fmt: skip
    if not np.all(np.isfinite(array)):
        return None, wrong(f"{label} returned NaN or infinite values")
    return array, None


def _same(a, b) -> bool:
    scale = max(1.0, float(np.max(np.abs(b))))
    # float32 arithmetic in the student's code is fine: 1e-5 of the magnitudes involved
    return bool(np.all(np.abs(a - b) <= max(_RTOL, 1e-5) * scale))


def _inputs_similarity() -> np.ndarray:
    rng = np.random.default_rng(3)
    return rng.normal(0.0, 0.4, (7, 8, 72)).astype(np.float32)  # [N, Δt, 72]


def _inputs_responsibility() -> np.ndarray:
    rng = np.random.default_rng(5)
    R = rng.normal(0.0, 1.0, (6, 6))
    R[np.diag_indices(6)] = [-1.5, 0.7, -0.3, 1.2, -2.0, 0.4]  # some r(k, k) below 0
    return R


# --- exercise 1: the similarity -------------------------------------------------------------


def _similarity_slips(items) -> list[tuple[np.ndarray, str]]:
    flat = np.asarray(items, np.float64).reshape(len(items), -1)
    diff = flat[:, None, :] - flat[None, :, :]
    ref = kit_similarity(items)
    median_diagonal = ref.copy()
    median_diagonal[np.diag_indices(len(ref))] = np.median(ref)
    return [
        (
            -ref,
            "these are distances: large for items far apart. Affinity Propagation treats a "
            "LARGER similarity as MORE similar, so far-apart items must get the smaller "
            "values",
        ),
        (
            -np.sqrt((diff**2).sum(-1)),
            "that is the Euclidean (L2) distance; the memory bank "
            "compares items by the sum of absolute differences",
        ),
        (
            -(diff**2).sum(-1),
            "that squares the differences (sklearn's default similarity); "
            "this chapter compares items by absolute differences, which a "
            "few large joint errors do not dominate",
        ),
        (
            ref / flat.shape[1],
            "that averages the absolute differences over the values of an "
            "item; the L1 distance adds them up",
        ),
        (
            ref / np.shape(items)[1],
            "that averages over the frames of an item; add every frame's differences",
        ),
        (
            median_diagonal,
            "leave the diagonal as each item's similarity with itself: "
            "Affinity Propagation puts the preference there itself, later",
        ),
        (
            np.sqrt((diff**2).sum(-1)),
            "these are distances (and Euclidean ones): AP wants larger "
            "values for more similar items, and the L1 distance",
        ),
    ]


def check_similarity(fn) -> Verdict:
    """Check ``my_similarity(items [N, Δt, 72]) -> [N, N]`` against ``-||x_i - x_k||_1``."""
    items = _inputs_similarity()
    value, verdict = run_student(fn, items, name="my_similarity")
    if verdict is not None:
        return verdict
    got, verdict = _as_matrix(value, len(items), "my_similarity")
    if verdict is not None:
        return verdict
    if _same(got, kit_similarity(items)):
        return right("minus the L1 distance between the flattened items: 0 on the diagonal, "
                     "the larger the more alike, and symmetric", fn)  # fmt: skip
    for slip, why in _similarity_slips(items):
        if _same(got, slip):
            return wrong(why)
    if not np.allclose(got, got.T):
        return wrong("the similarity of items i and k should equal that of k and i: the "
                     "matrix should be symmetric")  # fmt: skip
    if np.any(got > 1e-6 * max(1.0, np.abs(got).max())):
        return wrong("some similarities are positive; with minus a distance, none can be, and "
                     "an item is most similar to itself")  # fmt: skip
    return wrong("compare every pair of items value by value, over all their frames "
                 "and joints")  # fmt: skip


# --- exercise 2: the availability ------------------------------------------------------------


def _availability_slips(R) -> list[tuple[np.ndarray, str]]:
    R = np.asarray(R, np.float64)
    n = len(R)
    eye = np.eye(n, dtype=bool)
    ref = kit_availability(R)
    positive = np.where(eye, 0.0, np.maximum(R, 0.0))
    column = positive.sum(axis=0)
    diag = np.diagonal(R)

    capped_diagonal = ref.copy()
    capped_diagonal[eye] = np.minimum(0.0, column)
    off_rule_everywhere = np.minimum(0.0, diag[None, :] + column[None, :] - positive)
    with_rkk = ref.copy()
    with_rkk[eye] = diag + column
    not_excluding_i = np.minimum(0.0, np.broadcast_to(diag + column, (n, n))).copy()
    not_excluding_i[eye] = column
    positive_rkk = np.minimum(0.0, np.maximum(diag, 0.0)[None, :] + column[None, :] - positive)
    positive_rkk[eye] = column
    uncapped = diag[None, :] + column[None, :] - positive
    uncapped[eye] = column
    return [
        (
            kit_availability(R.T).T,
            "you summed along a row: a(i, k) is about candidate exemplar k, so it gathers "
            "the responsibilities other items i' send TO k, down column k of R",
        ),
        (
            capped_diagonal,
            "the self-availability a(k, k) is not capped at 0: it is the "
            "evidence, from the other items only, that k is an exemplar, and "
            "it may be positive",
        ),
        (
            off_rule_everywhere,
            "the diagonal is not the off-diagonal rule: a(k, k) neither "
            "includes r(k, k) nor is capped at 0",
        ),
        (
            with_rkk,
            "a(k, k) leaves out k's own responsibility r(k, k): it collects the support "
            "of the other items only",
        ),
        (
            not_excluding_i,
            "off the diagonal, leave i itself out of the sum: a(i, k) tells i "
            "how much the OTHER items support k as an exemplar",
        ),
        (
            positive_rkk,
            "r(k, k) enters a(i, k) as it is, also when it is negative (k prefers "
            "another exemplar): only the other items' responsibilities are "
            "clipped at 0",
        ),
        (
            uncapped,
            "off the diagonal the availability is capped at 0, so that a few strong "
            "supporters cannot make k look better than it is",
        ),
    ]


def check_availability(fn) -> Verdict:
    """Check ``my_availability(R [N, N]) -> A [N, N]`` (undamped) against Frey & Dueck's rule."""
    R = _inputs_responsibility()
    value, verdict = run_student(fn, R.copy(), name="my_availability")
    if verdict is not None:
        return verdict
    got, verdict = _as_matrix(value, len(R), "my_availability")
    if verdict is not None:
        return verdict
    ref = kit_availability(R)
    if _same(got, ref):
        return right("a(i, k) = min(0, r(k, k) + the other items' positive responsibilities "
                     "for k), and a(k, k) = all other items' positive responsibilities for k, "
                     "uncapped", fn)  # fmt: skip
    for slip, why in _availability_slips(R):
        if _same(got, slip):
            return wrong(why)
    eye = np.eye(len(R), dtype=bool)
    if _same(got[~eye], ref[~eye]):
        return wrong("off the diagonal it is right; look again at a(k, k)")
    if _same(got[eye], ref[eye]):
        return wrong("the diagonal a(k, k) is right; look again at the entries off it")
    return wrong("for each candidate exemplar k (a column), add up the positive "
                 "responsibilities of the items other than k, then treat the diagonal and "
                 "the rest differently")  # fmt: skip
