"""SMPLify's pose prior: a Gaussian mixture over the 69 body-pose values, fitted by EM.

Bogo et al. 2016 (SMPLify) keep a fitted body plausible with a mixture of 8
full-covariance Gaussians over the body pose (axis-angle, ``pose[..., 3:72]``:
the root's 3 values say where the body faces, not how it bends, so they are
left out), fitted to CMU poses. This module fits the same mixture to a
dataset's training frames, in the order the code runs:

1. **Frames**: every frame of the training split (:func:`training_poses`),
   subsampled with the key to at most :attr:`PriorConfig.max_frames`.
2. **Initialisation**: k-means++ (Arthur & Vassilvitskii 2007) draws
   ``C`` centres with the key, each new one with probability proportional to its
   squared distance from the nearest centre so far; every frame is assigned to
   its nearest centre and one M-step turns those hard assignments into weights,
   means and covariances.
3. **E-step**: responsibilities ``r[n, c] = w_c N(x_n; μ_c, Σ_c) / p(x_n)``
   (log-sum-exp), and the mean log-likelihood ``mean_n log p(x_n)``.
4. **M-step**: ``w_c = Σ_n r[n, c] / N``, ``μ_c`` the responsibility-weighted mean,
   ``Σ_c`` the weighted covariance with its eigenvalues **floored** at
   :attr:`PriorConfig.reg` (``1e-4`` rad², a standard deviation of 0.01 rad ≈
   0.6°). The synthetic poses have 8 values that never move (the hinges'
   off-axes), so some floor is needed; a floor rather than scikit-learn's
   ``+ reg·I`` because the floored matrix is the *exact* maximiser of the
   M-step's objective over ``{Σ : Σ ⪰ reg·I}`` (same eigenvectors, each
   eigenvalue ``max(λ, reg)``), so every EM step provably keeps or raises the
   likelihood (what the tests check, iteration by iteration).
5. Steps 3-4 repeat in one jitted ``lax.while_loop``, at most
   :attr:`PriorConfig.iterations` times, stopping early when an iteration gains
   less than :attr:`PriorConfig.tol` nats per frame.

Evaluation (:meth:`PosePrior.nll`) is SMPLify's: the negative log of the *best*
weighted component, ``-max_c log(w_c N(x; μ_c, Σ_c))``, with every constant
kept, so it is a true negative log-density of that one component and lies
within ``log C`` above the mixture's ``-log p(x)``. Max rather than sum because
each component's term is a smooth quadratic in the pose, and its gradient pulls
a fitted pose towards the one mode it is closest to, never to a point between
two modes (the log-sum's gradient is a responsibility-weighted average of pulls,
which between two modes points at neither). :meth:`PosePrior.log_likelihood_mixture`
is the full log-sum-exp mixture, the quantity EM maximises.

A :class:`PosePrior` is a JAX pytree (``jax.jit`` takes it as an argument), and
saves to and loads from ``.npz`` (arrays plus a JSON header; no pickle), refusing
a file with a missing key or a wrong shape by name. Shapes: ``C`` components,
``D`` feature size (69 for a pose prior; any ``D`` for a general mixture),
``N`` frames; methods batch over leading ``...`` axes.

Taught in the 2D-to-3D chapter's notebook (coming).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._io import save_npz_with_header

POSE_SIZE = 72  # SMPL's 24 joints x 3 axis-angle values
ROOT_SIZE = 3  # the root (global orientation), left out of the prior
BODY_SIZE = POSE_SIZE - ROOT_SIZE  # 69 body-pose values
FORMAT = "actionkit-pose-prior-v1"
# readers and writers of this module's files: out of every fingerprint (actionkit.cache)
FILE_IO = ("PriorFormatError", "PriorConfig.from_json", "FitInfo.from_json",
           "PosePrior.to_arrays", "PosePrior.from_arrays", "PosePrior.save", "_checked",
           "_header_spec", "_check_header", "load_prior")
PRIOR_SEED = 0  # the key of the cached priors' subsampling and initialisation
_LOG_2PI = math.log(2.0 * math.pi)


class PriorFormatError(ValueError):
    """A file is not a pose prior, or has a wrong shape or a missing key (names them)."""


@dataclasses.dataclass(frozen=True)
class PriorConfig:
    """Everything that decides a fitted prior (besides the frames and the key).

    Attributes:
      components: ``C``, Gaussians in the mixture (SMPLify: 8).
      iterations: EM steps at most (each an M-step then an E-step).
      reg: floor on every covariance eigenvalue, in squared feature units (rad² for
        poses): ``1e-4`` = a 0.01 rad (0.6°) standard deviation, below the synthetic
        trial noise (≈ 0.035 rad) and above float32's reach on a 1 rad² spread.
      tol: stop when an iteration raises the mean log-likelihood by less than this
        (nats per frame); ``0`` runs every iteration.
      max_frames: frames EM sees at most, drawn with the key without replacement
        (``None``: all). 8192 of the synthetic split's 17,280 keep a fit to a few
        seconds on two CPU cores; 8 components x 2,484 parameters each still see
        over 400 frames per parameter block.
    """

    components: int = 8
    iterations: int = 100
    reg: float = 1e-4
    tol: float = 1e-3
    max_frames: int | None = 8192

    def __post_init__(self):
        for name, low in (("components", 1), ("iterations", 0)):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < low:
                raise ValueError(f"{name}: expected an int >= {low}, got {value!r}")
        if not (isinstance(self.reg, int | float) and 0 < self.reg < math.inf):
            raise ValueError(f"reg: expected a finite float > 0, got {self.reg!r}")
        if not (isinstance(self.tol, int | float) and 0 <= self.tol < math.inf):
            raise ValueError(f"tol: expected a finite float >= 0, got {self.tol!r}")
        if self.max_frames is not None and (
            not isinstance(self.max_frames, int | np.integer) or self.max_frames < self.components
        ):
            raise ValueError(f"max_frames: expected None or an int >= components "
                             f"({self.components}), got {self.max_frames!r}")  # fmt: skip

    @classmethod
    def tiny(cls) -> PriorConfig:
        """A preset for tests and quick notebook runs: 3 components, 2,000 frames."""
        return cls(components=3, iterations=30, max_frames=2000)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping) -> PriorConfig:
        return cls(**dict(data))


@dataclasses.dataclass(frozen=True)
class FitInfo:
    """How a prior was fitted (JSON in the file header).

    Attributes:
      name: what it was fitted to (``"synthetic"``, ``"cmu"``, or ``""``).
      frames: frames EM saw (after subsampling); total_frames: frames given.
      iterations: EM steps run; converged: whether ``tol`` stopped it early.
      log_likelihood: the final mean log-likelihood (nats per frame) of the frames seen.
      config: the :class:`PriorConfig`.
    """

    name: str
    frames: int
    total_frames: int
    iterations: int
    converged: bool
    log_likelihood: float
    config: PriorConfig

    def to_json(self) -> dict:
        out = dataclasses.asdict(self)
        out["config"] = self.config.to_json()
        return out

    @classmethod
    def from_json(cls, data: Mapping) -> FitInfo:
        data = dict(data)
        data["config"] = PriorConfig.from_json(data["config"])
        return cls(**data)


def _features(pose, dim: int) -> jax.Array:
    """``pose [..., 72]`` -> body pose ``[..., 69]`` for a pose prior (``dim`` 69); a
    ``[..., dim]`` input passes as is."""
    pose = jnp.asarray(pose)
    if pose.ndim >= 1 and dim == BODY_SIZE and pose.shape[-1] == POSE_SIZE:
        return pose[..., ROOT_SIZE:]
    if pose.ndim == 0 or pose.shape[-1] != dim:
        want = f"[..., {POSE_SIZE}] or [..., {BODY_SIZE}]" if dim == BODY_SIZE else f"[..., {dim}]"
        raise ValueError(f"pose: expected shape {want}, got {tuple(pose.shape)}")
    return pose


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PosePrior:
    """A Gaussian mixture over ``D`` features; a JAX pytree (``info`` is static).

    For a pose prior ``D = 69`` and every method takes poses ``[..., 72]`` (the
    root is dropped) or body poses ``[..., 69]``; a mixture of any other ``D``
    takes ``[..., D]``.

    Attributes:
      weights: ``[C]`` mixture weights, summing to 1.
      means: ``[C, D]`` component means.
      covariances: ``[C, D, D]`` full covariances (symmetric, eigenvalues >= reg).
      info: how it was fitted (:class:`FitInfo`), or ``None`` for a hand-made one.
    """

    weights: jax.Array
    means: jax.Array
    covariances: jax.Array
    info: FitInfo | None = dataclasses.field(default=None, metadata=dict(static=True))

    @property
    def components(self) -> int:
        return int(self.weights.shape[0])

    @property
    def dim(self) -> int:
        return int(self.means.shape[-1])

    @property
    def precisions_chol(self) -> jax.Array:
        """``[C, D, D]`` upper-triangular ``P_c`` with ``Σ_c⁻¹ = P_c P_cᵀ`` (scikit-learn's
        ``precisions_cholesky_``): ``P_c = L_c⁻ᵀ`` for the Cholesky factor ``Σ_c = L_c L_cᵀ``."""
        return jnp.swapaxes(self._inv_chol()[0], -1, -2)

    def _inv_chol(self):
        """``L⁻¹ [C, D, D]`` and ``log det Σ / 2 [C]`` from the Cholesky factors."""
        chol = jnp.linalg.cholesky(self.covariances)  # [C, D, D], Σ_c = L_c L_cᵀ
        eye = jnp.broadcast_to(jnp.eye(self.dim, dtype=chol.dtype), chol.shape)
        inv = jax.scipy.linalg.solve_triangular(chol, eye, lower=True)  # [C, D, D]
        half_logdet = jnp.sum(jnp.log(jnp.diagonal(chol, axis1=-2, axis2=-1)), -1)  # [C]
        return inv, half_logdet

    def features(self, pose) -> jax.Array:
        """``pose [..., 72]`` -> body pose ``[..., 69]`` (a ``[..., D]`` input passes as is)."""
        return _features(pose, self.dim)

    def component_log_density(self, pose) -> jax.Array:
        """``[..., C]``: ``log w_c + log N(x; μ_c, Σ_c)`` of each component, constants kept."""
        return self.factored().component_log_density(pose)

    def factored(self) -> FactoredPrior:
        """The same mixture with its Cholesky factors computed: what a loop that evaluates
        it many times (a training step) should hold, so they are computed once."""
        inv, half_logdet = self._inv_chol()
        return FactoredPrior(self.weights, self.means, inv, half_logdet)

    def nll(self, pose) -> jax.Array:
        """``[...]``: SMPLify's prior, ``-max_c log(w_c N(x; μ_c, Σ_c))`` (module docstring).

        Jit-able and differentiable in ``pose``; it exceeds the mixture's ``-log p(x)``
        by at most ``log C``.
        """
        return -jnp.max(self.component_log_density(pose), axis=-1)

    def log_likelihood_mixture(self, pose) -> jax.Array:
        """``[...]``: the mixture's ``log p(x) = log Σ_c w_c N(x; μ_c, Σ_c)`` (what EM raises)."""
        return jax.scipy.special.logsumexp(self.component_log_density(pose), axis=-1)

    def sample(self, key, n: int) -> jax.Array:
        """``n`` poses ``[n, 72]`` drawn from the mixture, root zero (``[n, D]`` if ``D != 69``).

        Deterministic in ``key``: a component per pose, then ``μ_c + L_c z``.
        """
        _check_key(key)
        if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 0:
            raise ValueError(f"n: expected an int >= 0, got {n!r}")
        k_comp, k_z = jax.random.split(key)
        comp = jax.random.categorical(k_comp, jnp.log(self.weights), shape=(int(n),))  # [n]
        z = jax.random.normal(k_z, (int(n), self.dim), self.means.dtype)  # [n, D]
        chol = jnp.linalg.cholesky(self.covariances)  # [C, D, D]
        x = self.means[comp] + jnp.einsum("nde,ne->nd", chol[comp], z)  # [n, D]
        if self.dim == BODY_SIZE:
            x = jnp.concatenate([jnp.zeros((int(n), ROOT_SIZE), x.dtype), x], -1)  # [n, 72]
        return x

    # --- arrays and files ----------------------------------------------------------------

    def to_arrays(self) -> dict:
        """Arrays plus a JSON-able header: what :meth:`save` writes and the cache stores."""
        return {
            "weights": np.asarray(self.weights, np.float32),
            "means": np.asarray(self.means, np.float32),
            "covariances": np.asarray(self.covariances, np.float32),
            "header": {"format": FORMAT, "components": self.components, "dim": self.dim,
                       "info": None if self.info is None else self.info.to_json()},
        }  # fmt: skip

    @classmethod
    def from_arrays(cls, arrays: Mapping, where: str = "prior") -> PosePrior:
        """The inverse of :meth:`to_arrays`; checks every key, shape and value first."""
        header = arrays.get("header")
        _check_header(header, where)
        c, d = header["components"], header["dim"]
        try:
            info = None if header.get("info") is None else FitInfo.from_json(header["info"])
        except (KeyError, TypeError, ValueError) as err:
            raise PriorFormatError(f"{where}: header.info: malformed ({err})") from None
        weights = _checked(arrays, "weights", (c,), where)
        means = _checked(arrays, "means", (c, d), where)
        cov = _checked(arrays, "covariances", (c, d, d), where)
        if weights.min() < 0 or abs(float(weights.astype(np.float64).sum()) - 1.0) > 1e-4:
            raise PriorFormatError(f"{where}: weights: expected values >= 0 summing to 1, "
                                   f"got sum {float(weights.sum()):.6g}")  # fmt: skip
        asym = np.abs(cov - np.swapaxes(cov, -1, -2)).max()
        if asym > 1e-5 * max(float(np.abs(cov).max()), 1e-30):
            raise PriorFormatError(f"{where}: covariances: expected symmetric matrices, "
                                   f"got an asymmetry of {asym:.3g}")  # fmt: skip
        try:
            np.linalg.cholesky(cov.astype(np.float64))
        except np.linalg.LinAlgError:
            raise PriorFormatError(f"{where}: covariances: expected positive-definite "
                                   f"matrices") from None  # fmt: skip
        return cls(jnp.asarray(weights), jnp.asarray(means), jnp.asarray(cov), info)

    def save(self, path) -> Path:
        """Write the prior as ``.npz`` (arrays + a JSON header as bytes), atomically."""
        return save_npz_with_header(path, self.to_arrays())


class FactoredPrior(NamedTuple):
    """A :class:`PosePrior` with its Cholesky factors precomputed (:meth:`PosePrior.factored`;
    a pytree of arrays): the same densities without a factorisation per call.

    Attributes:
      weights: ``[C]``; means: ``[C, D]``; inv_chol: ``[C, D, D]`` ``L_c⁻¹`` of
      ``Σ_c = L_c L_cᵀ``; half_logdet: ``[C]`` ``log det Σ_c / 2``.
    """

    weights: jax.Array
    means: jax.Array
    inv_chol: jax.Array
    half_logdet: jax.Array

    def component_log_density(self, pose) -> jax.Array:
        """``[..., C]``: ``log w_c + log N(x; μ_c, Σ_c)`` (as :class:`PosePrior`)."""
        dim = self.means.shape[-1]
        x = _features(pose, dim)
        batch = x.shape[:-1]
        x = x.reshape(-1, dim).astype(self.means.dtype)  # [M, D]

        def maha(mu, linv):  # [D], [D, D] -> [M]: |L⁻¹ (x_m - mu)|², squared Mahalanobis
            y = (x - mu[None]) @ linv.T  # [M, D], one matmul per component
            return jnp.sum(y * y, -1)

        maha = jax.vmap(maha, out_axes=1)(self.means, self.inv_chol)  # [M, C]
        log_norm = -0.5 * dim * _LOG_2PI - self.half_logdet  # [C]
        out = jnp.log(self.weights)[None] + log_norm[None] - 0.5 * maha
        return out.reshape(batch + (self.weights.shape[0],))

    def nll(self, pose) -> jax.Array:
        """``[...]``: SMPLify's prior, as :meth:`PosePrior.nll`."""
        return -jnp.max(self.component_log_density(pose), axis=-1)


def _checked(arrays, key, shape, where) -> np.ndarray:
    """``arrays[key]`` as float32, or :class:`PriorFormatError` naming the key."""
    from .._io import as_float32

    if key not in arrays:
        raise PriorFormatError(f"{where}: {key}: missing")
    a = np.asarray(arrays[key])
    if a.shape != tuple(shape):
        raise PriorFormatError(f"{where}: {key}: expected shape {list(shape)}, got {list(a.shape)}")
    return as_float32(a, f"{where}: {key}", PriorFormatError)


def _header_spec():
    """The layout of a prior file's header (:mod:`actionkit.schema`): sizes bounded well
    above any fit the kit makes (8 components of 69 or 72 values)."""
    from .. import schema as S

    config = S.dataclass_spec(PriorConfig, {
        "components": S.Int(1, 1000), "iterations": S.Int(0, 10**6), "reg": S.Num(0, 1e6),
        "tol": S.Num(0, 1e6), "max_frames": S.Opt(S.Int(1, 10**9))})  # fmt: skip
    info = S.dataclass_spec(FitInfo, {
        "frames": S.Int(0, 10**9), "total_frames": S.Int(0, 10**9),
        "iterations": S.Int(0, 10**6), "name": S.Str(200), "config": config})  # fmt: skip
    return S.Obj({"format": S.Str(choices=(FORMAT,)), "components": S.Int(1, 1000),
                  "dim": S.Int(1, 10_000), "info": S.Opt(info)})  # fmt: skip


def load_prior(path) -> PosePrior:
    """Read a prior written by :meth:`PosePrior.save`; :class:`PriorFormatError` otherwise."""
    from .._io import load_npz_with_header

    def keys(header):  # the header is checked before any array is read
        _check_header(header, str(path))
        return ("weights", "means", "covariances")

    arrays = load_npz_with_header(path, error=PriorFormatError, what="pose prior", keys=keys)
    return PosePrior.from_arrays(arrays, where=str(path))


def _check_header(header, where: str) -> None:
    from ..schema import check

    if not isinstance(header, Mapping) or header.get("format") != FORMAT:
        raise PriorFormatError(f"{where}: header: not a pose prior (no {FORMAT!r} format)")
    check(dict(header), _header_spec(), where=where, error=PriorFormatError, path="header")


# --- fitting: k-means++ and EM ------------------------------------------------------------


def _check_key(key) -> None:
    if isinstance(key, jax.Array) and (
        jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)
        or (key.dtype == jnp.uint32 and key.shape == (2,))
    ):
        return
    got = type(key).__name__ if not hasattr(key, "dtype") else f"{key.dtype} {key.shape}"
    raise TypeError(f"key: expected a jax.random key (e.g. jax.random.key(0)), got {got}")


def _kmeans_pp(key, x, components: int):
    """k-means++ centres ``[C, D]`` of ``x [N, D]``: the first uniform, each next one
    with probability proportional to its squared distance to the nearest centre so far."""
    k_first, k_next = jax.random.split(key)
    first = x[jax.random.randint(k_first, (), 0, x.shape[0])]
    centres = jnp.zeros((components, x.shape[1]), x.dtype).at[0].set(first)
    d2 = jnp.sum((x - first[None]) ** 2, -1)  # [N] to the nearest centre so far

    def add(c, carry):
        centres, d2 = carry
        pick = x[jax.random.categorical(jax.random.fold_in(k_next, c), jnp.log(d2))]
        return centres.at[c].set(pick), jnp.minimum(d2, jnp.sum((x - pick[None]) ** 2, -1))

    centres, _ = lax.fori_loop(1, components, add, (centres, d2))
    return centres


def _m_step(x, resp, reg):
    """Responsibilities ``resp [N, C]`` -> weights ``[C]``, means ``[C, D]`` and the floored
    covariances' eigenvalues ``[C, D]`` and eigenvectors ``[C, D, D]`` (columns)."""
    nk = jnp.sum(resp, 0)  # [C] effective frames per component
    safe = jnp.maximum(nk, 1e-12)  # an empty component keeps finite (unused) values
    means = (resp.T @ x) / safe[:, None]  # [C, D]

    def scatter(r, mu, n):  # [N], [D], [] -> [D, D]: sum_n r[n] (x_n - mu)(x_n - mu)ᵀ / n
        diff = x - mu[None]  # [N, D]
        return (diff * r[:, None]).T @ diff / n

    cov = jax.vmap(scatter)(resp.T, means, safe)  # [C, D, D], one matmul per component
    cov = 0.5 * (cov + jnp.swapaxes(cov, -1, -2))
    evals, evecs = jnp.linalg.eigh(cov)
    # the exact maximiser over {Σ ⪰ reg·I}: same eigenvectors, eigenvalues max(λ, reg)
    return nk / x.shape[0], means, jnp.maximum(evals, reg), evecs


def _e_step(x, params):
    """Mean log-likelihood (scalar) and responsibilities ``[N, C]`` of ``x [N, D]``."""
    weights, means, evals, evecs = params
    whiten = evecs * jax.lax.rsqrt(evals)[:, None, :]  # [C, D, D]: Σ⁻¹ = W Wᵀ

    def maha(mu, w):  # [D], [D, D] -> [N]: |(x_n - mu)ᵀ W|², the squared Mahalanobis distance
        y = (x - mu[None]) @ w  # [N, D]
        return jnp.sum(y * y, -1)

    dist = jax.vmap(maha, out_axes=1)(means, whiten)  # [N, C]
    log_norm = -0.5 * x.shape[1] * _LOG_2PI - 0.5 * jnp.sum(jnp.log(evals), -1)  # [C]
    log_joint = jnp.log(weights)[None] + log_norm[None] - 0.5 * dist  # [N, C]
    log_p = jax.scipy.special.logsumexp(log_joint, axis=1)  # [N]
    return jnp.mean(log_p), jnp.exp(log_joint - log_p[:, None])


@functools.partial(jax.jit, static_argnames=("components", "iterations"))
def _em(x, key, reg, tol, *, components: int, iterations: int):
    """EM from k-means++; returns (params, history [I + 1], steps run, converged).

    ``history[i]`` is the mean log-likelihood after ``i`` steps (NaN past the last one).
    """
    centres = _kmeans_pp(key, x, components)
    d2 = jnp.sum((x[:, None, :] - centres[None]) ** 2, -1)  # [N, C]
    hard = jax.nn.one_hot(jnp.argmin(d2, 1), components, dtype=x.dtype)  # [N, C]
    params = _m_step(x, hard, reg)
    ll, resp = _e_step(x, params)
    history = jnp.full((iterations + 1,), jnp.nan, x.dtype).at[0].set(ll)

    def cond(state):
        i, _, _, _, _, done = state
        return (i < iterations) & ~done

    def step(state):
        i, _, resp, ll, history, _ = state
        params = _m_step(x, resp, reg)
        new_ll, resp = _e_step(x, params)
        return i + 1, params, resp, new_ll, history.at[i + 1].set(new_ll), new_ll - ll < tol

    state = (jnp.int32(0), params, resp, ll, history, jnp.bool_(False))
    i, params, _, _, history, done = lax.while_loop(cond, step, state)
    return params, history, i, done


def fit_prior(poses, key, config: PriorConfig = PriorConfig(), *, name: str = ""):  # noqa: B008 - frozen
    """Fit a :class:`PosePrior` to poses by EM (module docstring, steps 1-5).

    Args:
      poses: ``[N, 72]`` poses (the root is dropped) or ``[N, D]`` features as they are
        (``[N, 69]`` body poses, or low-dimensional points in tests); finite.
      key: ``jax.random`` key for the subsampling and the k-means++ draws.
      config: the :class:`PriorConfig`.
      name: what the poses are (kept in :attr:`PosePrior.info`).

    Returns:
      ``(prior, history)``: the prior and ``history [I + 1]`` (float64), the mean
      log-likelihood per frame (nats) of the frames seen after ``i = 0 .. I`` EM steps
      (``history[0]`` is the initialisation); non-decreasing up to float32 rounding.
      Same poses, key and config give the same bytes.
    """
    _check_key(key)
    if not isinstance(config, PriorConfig):
        raise TypeError(f"config: expected a PriorConfig, got {type(config).__name__}")
    x = np.asarray(poses)
    if x.ndim != 2 or x.shape[1] < 1 or x.dtype.kind not in "iuf":
        raise ValueError(f"poses: expected a real array [N, {POSE_SIZE}] (or [N, D]), got "
                         f"{x.dtype} {list(x.shape)}")  # fmt: skip
    if x.shape[1] == POSE_SIZE:
        x = x[:, ROOT_SIZE:]
    if not np.isfinite(x).all():
        raise ValueError("poses: expected finite values, got NaN or inf")
    total = x.shape[0]
    if total < config.components:
        raise ValueError(f"poses: expected at least components = {config.components} frames, "
                         f"got {total}")  # fmt: skip
    k_sub, k_init = jax.random.split(key)
    if config.max_frames is not None and total > config.max_frames:
        pick = jax.random.choice(k_sub, total, (config.max_frames,), replace=False)
        x = x[np.sort(np.asarray(pick))]  # keep the frames' order
    params, history, steps, done = _em(
        jnp.asarray(x, jnp.float32), k_init, jnp.float32(config.reg), jnp.float32(config.tol),
        components=int(config.components), iterations=int(config.iterations),
    )  # fmt: skip
    weights, means, evals, evecs = params
    cov = jnp.einsum("cde,ce,cfe->cdf", evecs, evals, evecs)  # U diag(λ) Uᵀ
    cov = 0.5 * (cov + jnp.swapaxes(cov, -1, -2))
    steps = int(steps)
    history = np.asarray(history, np.float64)[: steps + 1]
    info = FitInfo(name=name, frames=int(x.shape[0]), total_frames=int(total),
                   iterations=steps, converged=bool(done), log_likelihood=float(history[-1]),
                   config=config)  # fmt: skip
    return PosePrior(weights, means, cov, info), history


# --- the kit's datasets -------------------------------------------------------------------


def training_poses(dataset: str) -> np.ndarray:
    """``[N, 72]`` float32: every frame of ``dataset``'s training split, clip after clip.

    ``dataset`` is ``"synthetic"`` (17,280 frames) or ``"cmu"``; the split is the one the
    memory bank uses (:func:`actionkit.memory.sources.training_clips`).
    """
    from ..memory.sources import training_clips

    clips = training_clips(dataset)
    return np.concatenate([np.asarray(c.pose, np.float32) for c in clips])


def cached_prior(dataset: str, cache=None, config: PriorConfig | None = None) -> PosePrior:
    """The pose prior of ``dataset``'s training frames, from the result cache.

    Args:
      dataset: ``"synthetic"`` or ``"cmu"``.
      cache: an :class:`actionkit.cache.Cache` (default: the default cache folder).
      config: the :class:`PriorConfig` (default: its defaults).

    Keyed by the config, :data:`PRIOR_SEED`, the data and the code (this module, the
    splits and the dataset's sources), like :func:`actionkit.memory.sources.cached_bank`.
    """
    from .. import cache as cache_module
    from ..memory import sources
    from ..motion import clip, cmu, splits, synthetic

    sources._check(dataset)
    config = config if config is not None else PriorConfig()
    if not isinstance(config, PriorConfig):
        raise TypeError(f"config: expected a PriorConfig, got {type(config).__name__}")
    cache = cache if cache is not None else cache_module.Cache()
    settings = {"dataset": dataset, "config": config.to_json(), "seed": PRIOR_SEED,
                "data": sources._data_version(dataset)}  # fmt: skip

    def compute():
        prior, _ = fit_prior(training_poses(dataset), jax.random.key(PRIOR_SEED), config,
                             name=dataset)  # fmt: skip
        return prior.to_arrays()

    data_code = [cmu, clip] if dataset == "cmu" else sources.synthetic_modules(synthetic)
    name = f"pose_prior_{dataset}"
    arrays = cache.get_or_compute(name, settings, compute, code=[sources, splits, *data_code])
    return PosePrior.from_arrays(arrays, where=f"cache entry {name}")
