"""The suite's one rule for comparing floating-point results.

Two computations of the same value in float32 differ by rounding, and rounding
error is relative to the *magnitudes involved*, not to the value compared: a
0.3 m coordinate computed from 1.7 m intermediates carries the 1.7 m rounding.
XLA also fuses and reorders differently per CPU (an Intel Xeon and an AMD EPYC
give different last bits for the same jitted function), so a fixed ``atol=1e-6``
that passes on one machine can fail on the other.

So every comparison here is one of two kinds:

- :func:`assert_close` -- the same quantity computed two ways; they may differ
  only by rounding. Tolerance = ``ulps * eps(dtype) * scale``, where ``eps`` is
  the machine epsilon of the lowest precision involved (float32: 1.19e-7) and
  ``scale`` is the largest magnitude involved (by default the largest absolute
  value of either operand, or pass the size of the intermediates). ``ulps``
  says how many roundings the computation may accumulate; the default suits a
  few dozen operations, long chains pass more and say why.
- :func:`assert_near` -- a result that is *modelled* to lie within a stated
  error of another (a fit, an approximation, a perceptual palette target). The
  tolerance is the model's, not rounding's, and the call must say why.
"""

from __future__ import annotations

import numpy as np

DEFAULT_ULPS = 32


def _precision(*arrays) -> np.dtype:
    """The lowest float precision among ``arrays`` (ints and bools count as float64)."""
    kinds = [np.asarray(a).dtype for a in arrays]
    floats = [d for d in kinds if np.issubdtype(d, np.floating)]
    if not floats:
        return np.dtype(np.float64)
    return max(floats, key=lambda d: np.finfo(d).eps)


def rounding_tolerance(*arrays, scale=None, ulps: float = DEFAULT_ULPS, dtype=None) -> float:
    """``ulps * eps * scale`` for comparing ``arrays`` (see the module docstring)."""
    dtype = np.dtype(dtype) if dtype is not None else _precision(*arrays)
    if scale is None:
        scale = max(float(np.max(np.abs(np.asarray(a, np.float64)), initial=0.0)) for a in arrays)
    return float(ulps) * float(np.finfo(dtype).eps) * max(float(scale), np.finfo(dtype).tiny)


def assert_close(actual, desired, *, scale=None, ulps: float = DEFAULT_ULPS, dtype=None,
                 err_msg: str = "") -> None:  # fmt: skip
    """Assert ``actual`` equals ``desired`` up to floating-point rounding.

    Args:
      actual, desired: arrays (NumPy, JAX or nested lists) of the same shape.
      scale: the magnitude of the values involved in computing them; default
        the largest ``|x|`` of either operand.
      ulps: how many units of rounding at ``scale`` the computation may accumulate.
      dtype: the precision to assume; default the lowest float precision of the
        operands (float32 if either is float32).
    """
    a = np.asarray(actual)
    d = np.asarray(desired)
    tol = rounding_tolerance(a, d, scale=scale, ulps=ulps, dtype=dtype)
    prec = np.dtype(dtype) if dtype is not None else _precision(a, d)
    note = f"rounding tolerance {ulps} ulps of {prec.name} at scale {tol / ulps / np.finfo(prec).eps:.3g} = {tol:.3g}"  # noqa: E501
    np.testing.assert_allclose(
        np.asarray(a, np.float64), np.asarray(d, np.float64), rtol=0, atol=tol,
        err_msg=f"{err_msg} ({note})" if err_msg else note,
    )  # fmt: skip


def assert_near(actual, desired, *, atol: float, why: str, err_msg: str = "") -> None:
    """Assert ``|actual - desired| <= atol``, a modelled error bound (not rounding).

    ``why`` states where the bound comes from (e.g. "regressor fit error",
    "Oklch gamut mapping moves lightness by < 2e-3"), so a reader never has to
    guess whether a tolerance is rounding or slack.
    """
    if not why:
        raise ValueError("why: say where this error bound comes from")
    np.testing.assert_allclose(
        np.asarray(actual, np.float64), np.asarray(desired, np.float64), rtol=0, atol=atol,
        err_msg=f"{err_msg} (modelled bound {atol:.3g}: {why})",
    )  # fmt: skip


def is_close(actual, desired, *, scale=None, ulps: float = DEFAULT_ULPS, dtype=None) -> bool:
    """Boolean form of :func:`assert_close` (for ``assert not is_close(...)``)."""
    a, d = np.asarray(actual), np.asarray(desired)
    if a.shape != d.shape:
        return False
    tol = rounding_tolerance(a, d, scale=scale, ulps=ulps, dtype=dtype)
    return bool(np.all(np.abs(np.asarray(a, np.float64) - np.asarray(d, np.float64)) <= tol))
