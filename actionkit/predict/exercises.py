"""The exercises of notebooks 05 and 06: checks, and what the notebooks use.

- :func:`check_read`: ``my_read(q [C], keys [N, C], values [N, C], mask [N]) -> (o [C],
  weights [N])``, the query-read of Sun et al.'s Eq. 3-4 over one class's items (notebook 05).
- :func:`check_interval`: ``my_interval(values [n]) -> (mean, half_width)``, the 95 %
  Student-t interval over seeds every table reports (notebook 06).

Each check runs the student's function on fixed inputs, compares with the kit's NumPy
answer and names the mistake it recognises, never the answer
(:class:`~actionkit.checks.Verdict`).
"""

from __future__ import annotations

import numpy as np

from ..checks import Verdict, not_done, right, run_student, wrong

__all__ = ["check_interval", "check_read", "kit_interval", "kit_read"]

_RTOL = 1e-5  # float32 answers of order 1 pass


def _softmax(x):
    x = x - np.max(x)
    e = np.exp(x)
    return e / e.sum()


def _read(q, keys, values, mask, *, use_mask=True, softmax=True, scale=False, out="values"):
    """The read with switches for the usual slips (defaults: the right answer)."""
    q, keys, values = (np.asarray(a, np.float64) for a in (q, keys, values))
    sim = keys @ q
    if scale:
        sim = sim / np.sqrt(len(q))
    if use_mask:
        sim = np.where(mask, sim, -np.inf)
    w = _softmax(sim) if softmax else np.where(mask, sim, 0.0)
    return (keys if out == "keys" else values).T @ w, w


def kit_read(q, keys, values, mask):
    """``o = Vᵀ softmax(K q)`` over the items where ``mask`` is True; ``(o [C], w [N])``."""
    return _read(q, keys, values, mask)


def _read_case():
    rng = np.random.default_rng(5)
    keys = rng.normal(size=(6, 4))
    values = rng.normal(size=(6, 4))
    q = rng.normal(size=4)
    mask = np.array([True, True, True, True, False, False])
    keys[4] = 3 * q  # a padded item that would win if the mask were ignored
    return q, keys, values, mask


def _close(a, b) -> bool:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and np.allclose(a, b, rtol=_RTOL, atol=_RTOL)


def check_read(fn) -> Verdict:
    """Check ``my_read(q, keys, values, mask) -> (o, weights)``."""
    q, keys, values, mask = _read_case()
    value, verdict = run_student(fn, q.copy(), keys.copy(), values.copy(), mask.copy(),
                                 name="my_read")  # fmt: skip
    if verdict is not None:
        return verdict
    if value is None or value is Ellipsis:
        return not_done("my_read returned nothing; return (o, weights)")
    try:
        o, w = value
        o, w = np.asarray(o, np.float64), np.asarray(w, np.float64)
    except (TypeError, ValueError):
        return wrong("my_read should return two arrays, (o [C], weights [N])")
    if o.shape != (4,) or w.shape != (6,):
        return wrong(f"expected o of shape (4,) and weights of shape (6,), got {o.shape} and "
                     f"{w.shape}")  # fmt: skip
    good_o, good_w = kit_read(q, keys, values, mask)
    if _close(o, good_o) and _close(w, good_w):
        return right("weights from a softmax over the real items' similarities, and the "
                     "read-out their mix of the values", fn)  # fmt: skip
    slips = [
        (dict(use_mask=False), "the padded items get weight: leave them out of the softmax "
                               "(their similarity should count as minus infinity)"),
        (dict(softmax=False), "the weights should be positive and sum to one: a softmax of "
                              "the similarities"),
        (dict(scale=True), "Eq. 3 is the plain dot product Kᵀq: the paper does not divide "
                           "it by the square root of the width"),
        (dict(out="keys"), "the read-out mixes the values V, not the keys"),
    ]  # fmt: skip
    for kwargs, message in slips:
        so, sw = _read(q, keys, values, mask, **kwargs)
        if _close(o, so) and _close(w, sw):
            return wrong(message)
    if _close(w, good_w):
        return wrong("the weights are right; the read-out should be Σ_n w_n V_n")
    if not np.isclose(w.sum(), 1.0, atol=1e-4):
        return wrong(f"the weights sum to {w.sum():.3f}, not to one")
    return wrong("each item's similarity is its key's dot product with the query")


# --- the interval over seeds ------------------------------------------------------------


def _interval(values, *, ddof=1, z=False, root=True):
    from scipy import stats

    x = np.asarray(values, np.float64)
    n = len(x)
    sd = np.std(x, ddof=ddof)
    crit = 1.959963984540054 if z else stats.t.ppf(0.975, n - 1)
    return float(x.mean()), float(crit * sd / (np.sqrt(n) if root else n))


def kit_interval(values) -> tuple[float, float]:
    """``(mean, half-width)`` of the 95 % Student-t interval: ``t(0.975, n-1) s / √n`` with
    ``s`` the sample standard deviation (``n - 1`` in its denominator)."""
    return _interval(values)


def check_interval(fn) -> Verdict:
    """Check ``my_interval(values) -> (mean, half_width)``."""
    cases = [np.array([61.2, 63.0, 60.1]), np.array([70.0, 74.5, 71.2, 73.3, 69.9])]
    got = []
    for x in cases:
        value, verdict = run_student(fn, x.copy(), name="my_interval")
        if verdict is not None:
            return verdict
        if value is None or value is Ellipsis:
            return not_done("my_interval returned nothing; return (mean, half_width)")
        try:
            m, h = (float(np.asarray(v).reshape(())) for v in value)
        except (TypeError, ValueError):
            return wrong("my_interval should return two numbers, (mean, half_width)")
        got.append((m, h))
    near = lambda a, b: all(abs(x - y) <= 1e-6 * max(1.0, abs(y)) for x, y in zip(a, b))  # noqa: E731
    if all(near(g, kit_interval(x)) for g, x in zip(got, cases)):
        return right("the mean, and t(0.975, n-1) times the standard error", fn)
    if not all(abs(g[0] - x.mean()) < 1e-6 for g, x in zip(got, cases)):
        return wrong("the first number is the mean of the values")
    slips = [
        (dict(ddof=0), "with three seeds the spread must be the sample standard deviation, "
                       "dividing by n - 1 (the population one is too small)"),
        (dict(z=True), "1.96 is the normal distribution's quantile; with n seeds the "
                       "Student t with n - 1 degrees of freedom is the one to use"),
        (dict(root=False), "the standard error divides the spread by the square root of n"),
    ]  # fmt: skip
    for kwargs, message in slips:
        if all(near(g, _interval(x, **kwargs)) for g, x in zip(got, cases)):
            return wrong(message)
    return wrong("half-width = t quantile × sample standard deviation / √n")
