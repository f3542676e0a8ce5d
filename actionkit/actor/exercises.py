"""The exercises of notebooks 07 and 08: checks, and what the notebooks use.

- :func:`check_kl`: ``my_kl(mu [B, d], logvar [B, d]) -> [B]``, the KL divergence of each
  posterior ``N(μ, σ²)`` from the prior ``N(0, I)`` (notebook 07).
- :func:`check_fid`: ``my_fid(a [N, F], b [M, F]) -> float``, the Fréchet distance between
  Gaussians fitted to two feature sets (notebook 07).
- :func:`check_rank`: ``my_rank(values {method: x}, real, arrow) -> [method, ...]``, best
  first, for a "lower", "higher" or "closer to Real" metric (notebook 08).

Each check runs the student's function on fixed inputs, compares with the kit's answer and
names the mistake it recognises, never the answer (:class:`~actionkit.checks.Verdict`).
"""

from __future__ import annotations

import numpy as np

from ..checks import Verdict, not_done, right, run_student, wrong

__all__ = ["check_fid", "check_kl", "check_rank", "kit_fid", "kit_kl", "kit_rank"]


def _close(a, b, rtol: float = 1e-4) -> bool:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=rtol)


# --- the KL term ----------------------------------------------------------------------------


def _kl(mu, logvar, *, half=True, var="exp", minus_one=True, reduce="sum"):
    """The KL with switches for the usual slips (defaults: the right answer)."""
    mu, logvar = np.asarray(mu, np.float64), np.asarray(logvar, np.float64)
    v = {"exp": np.exp(logvar), "std": np.exp(0.5 * logvar), "raw": logvar}[var]
    terms = v + mu**2 - logvar - (1.0 if minus_one else 0.0)
    out = terms.sum(-1) if reduce == "sum" else terms.mean(-1)
    return 0.5 * out if half else out


def kit_kl(mu, logvar):
    """``KL(N(μ, diag σ²) || N(0, I)) = ½ Σ_d (σ² + μ² − 1 − log σ²)`` per row: ``[B]``."""
    return _kl(mu, logvar)


def _kl_case():
    rng = np.random.default_rng(3)
    mu = rng.normal(size=(4, 6))
    logvar = rng.normal(scale=0.7, size=(4, 6))
    mu[0], logvar[0] = 0.0, 0.0  # the prior itself: KL 0
    return mu, logvar


def check_kl(fn) -> Verdict:
    """Check ``my_kl(mu, logvar) -> [B]``."""
    mu, logvar = _kl_case()
    value, verdict = run_student(fn, mu.copy(), logvar.copy(), name="my_kl")
    if verdict is not None:
        return verdict
    if value is None or value is Ellipsis:
        return not_done("my_kl returned nothing; return one KL per row")
    try:
        got = np.asarray(value, np.float64)
    except (TypeError, ValueError):
        return wrong("my_kl should return an array of numbers")
    if got.shape != (4,):
        return wrong(f"expected one KL per posterior, shape (4,) for 4 rows of 6 dimensions; "
                     f"got shape {got.shape} (sum over the latent dimensions only)")  # fmt: skip
    if _close(got, kit_kl(mu, logvar)):
        return right("½ Σ (σ² + μ² − 1 − log σ²) per posterior: zero for the prior itself, "
                     "positive otherwise", fn)  # fmt: skip
    slips = [
        (dict(half=False), "every term carries a factor ½"),
        (dict(var="std"), "the first term is the variance σ² = exp(log σ²), not σ"),
        (dict(var="raw"), "the network gives log σ²: the variance is its exponential"),
        (dict(reduce="mean"), "the KL of a diagonal Gaussian is a sum over dimensions, not a "
                              "mean"),
    ]  # fmt: skip
    for kwargs, message in slips:
        if _close(got, _kl(mu, logvar, **kwargs)):
            return wrong(message)
    if abs(got[0]) > 1e-6:
        return wrong(f"row 0 is the prior itself (μ = 0, log σ² = 0): its KL must be 0, "
                     f"yours is {got[0]:.3g}")  # fmt: skip
    if (got < -1e-9).any():
        return wrong("a KL divergence is never negative: check the sign of each term")
    return wrong("write out the KL of N(μ, σ²) from N(0, 1) for one dimension, then sum")


# --- FID ------------------------------------------------------------------------------------


def _fid(a, b, *, trace=True, squared=True, two=True, ddof=1):
    import scipy.linalg

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    diff = a.mean(0) - b.mean(0)
    mean_term = diff @ diff if squared else np.sqrt(diff @ diff)
    if not trace:
        return float(mean_term)
    ca, cb = np.cov(a, rowvar=False, ddof=ddof), np.cov(b, rowvar=False, ddof=ddof)
    cross = np.real(scipy.linalg.sqrtm(ca @ cb))
    return float(mean_term + np.trace(ca) + np.trace(cb) - (2.0 if two else 1.0) * np.trace(cross))


def kit_fid(a, b) -> float:
    """``||μ_a − μ_b||² + tr(Σ_a + Σ_b − 2 (Σ_a Σ_b)^½)`` with sample covariances."""
    return _fid(a, b)


def check_fid(fn) -> Verdict:
    """Check ``my_fid(a, b) -> float``."""
    rng = np.random.default_rng(11)
    a = rng.normal(size=(300, 3)) @ np.diag([1.0, 0.5, 2.0])
    b = rng.normal(size=(200, 3)) * 1.5 + np.array([1.0, -0.5, 0.2])
    got = []
    for x, y in ((a, b), (a, a)):
        value, verdict = run_student(fn, x.copy(), y.copy(), name="my_fid")
        if verdict is not None:
            return verdict
        if value is None or value is Ellipsis:
            return not_done("my_fid returned nothing; return one number")
        try:
            got.append(float(np.asarray(value).reshape(())))
        except (TypeError, ValueError):
            return wrong("my_fid should return one number")
    if abs(got[0] - kit_fid(a, b)) <= 1e-4 * max(1.0, kit_fid(a, b)):
        return right("the squared distance of the means plus the covariances' trace term", fn)
    slips = [
        (dict(trace=False), "the means differ, and so do the spreads: FID adds the trace term "
                            "tr(Σ_a + Σ_b − 2 (Σ_a Σ_b)^½)"),
        (dict(squared=False), "the mean term is the squared distance ||μ_a − μ_b||²"),
        (dict(two=False), "the cross term is 2 (Σ_a Σ_b)^½, as in (σ_a − σ_b)² in one dimension"),
        (dict(ddof=0), "use the sample covariance (N − 1 in the denominator), as np.cov does"),
    ]  # fmt: skip
    for kwargs, message in slips:
        if abs(got[0] - _fid(a, b, **kwargs)) <= 1e-4 * max(1.0, abs(_fid(a, b, **kwargs))):
            return wrong(message)
    if abs(got[1]) > 1e-6:
        return wrong(f"a set against itself must give 0; yours gives {got[1]:.3g}")
    return wrong("fit a Gaussian (mean, covariance of the rows) to each set, then take the "
                 "Fréchet distance between the two")  # fmt: skip


# --- ranking a row of a table ------------------------------------------------------------------


def kit_rank(values, real: float, arrow: str) -> list:
    """Methods best first: ``arrow`` "↓" lowest first, "↑" highest first, "→" closest to
    ``real`` first (ties keep the given order)."""
    if arrow not in ("↓", "↑", "→"):
        raise ValueError(f"arrow: expected '↓', '↑' or '→', got {arrow!r}")
    key = {"↓": lambda m: values[m], "↑": lambda m: -values[m],
           "→": lambda m: abs(values[m] - real)}[arrow]  # fmt: skip
    return sorted(values, key=key)


def check_rank(fn) -> Verdict:
    """Check ``my_rank(values, real, arrow) -> [method, ...]``, best first."""
    values = {"(0.5, 1)": 5.1, "(1, 1)": 6.9, "(2, 2)": 8.4, "(2, 0.5)": 7.6}
    real = 7.0
    for arrow in ("↓", "↑", "→"):
        value, verdict = run_student(fn, dict(values), real, arrow, name="my_rank")
        if verdict is not None:
            return verdict
        if value is None or value is Ellipsis:
            return not_done("my_rank returned nothing; return the methods, best first")
        try:
            got = [str(m) for m in value]
        except TypeError:
            return wrong("my_rank should return a list of the methods' names")
        if sorted(got) != sorted(values):
            return wrong(f"return every method once, best first; got {got}")
        if got == kit_rank(values, real, arrow):
            continue
        word = {"↓": "lower", "↑": "higher", "→": "closer to Real"}[arrow]
        if arrow == "→" and got in (kit_rank(values, real, "↑"), kit_rank(values, real, "↓")):
            return wrong("for a → metric (diversity, multimodality) more is not better: the "
                         "best is the one nearest the Real row, above or below it")  # fmt: skip
        if arrow != "→" and got == kit_rank(values, real, "↓" if arrow == "↑" else "↑"):
            return wrong(f"for a {arrow} metric {word} is better: your order is reversed")
        return wrong(f"for a {arrow} metric the best is the {word} value")
    return right("lower first for FID, higher first for accuracy, nearest Real first for "
                 "diversity and multimodality", fn)  # fmt: skip
