"""Affinity Propagation (Frey & Dueck 2007): exemplars of a set of items, in JAX.

Every item is a candidate exemplar; items exchange two kinds of messages until a
stable set of exemplars emerges. :func:`affinity_propagation` runs the steps of
the paper, and of scikit-learn's ``AffinityPropagation(affinity="precomputed")``,
in this order:

1. similarity          ``s(i, k) = -||x_i - x_k||_1`` (:func:`l1_similarity`)
2. preference          ``s(k, k) = p``, the median of ``S`` unless given
3. degeneracies        ``S += (eps S + 100 tiny) * noise``, noise ~ N(0, 1)
4. responsibility      ``r(i, k) = s(i, k) - max_{k' != k} [a(i, k') + s(i, k')]``
5. availability        ``a(i, k) = min(0, r(k, k) + sum_{i' not in {i, k}} max(0, r(i', k)))``
   self-availability   ``a(k, k) = sum_{i' != k} max(0, r(i', k))``
   (4 and 5 are damped, ``m = damping * m_old + (1 - damping) * m_new``, R first)
6. exemplars           ``k`` with ``a(k, k) + r(k, k) > 0``; converged once no item
   changed its exemplar status for ``convergence_iter`` iterations
7. refinement          every item joins its most similar exemplar; each cluster's
   exemplar becomes the member most similar to all others; items join again

Steps 4-6 are one jitted ``jax.lax.while_loop`` (on whatever device JAX uses);
2-3 are one jitted function and 7 is NumPy, in scikit-learn's order. Given the
same float64 matrix and ``seed``, the exemplars, labels and iteration count are
scikit-learn's (``tests/test_affinity.py`` checks this).

Shapes: ``N`` items, ``D`` values per item, ``K`` exemplars, ``T`` iterations run.
Memory: the loop holds ``S``, ``A`` and ``R`` (``3 N^2`` values, 4 bytes each in
float32: 48 MB at N = 2,000, 300 MB at N = 5,000), plus XLA's temporaries, which
are a few more ``N x N`` arrays.

Taught in ``notebooks/03_memory_bank.ipynb``: the similarity matrix of motion
windows, the two messages on a toy example, the preference as the knob for how
many exemplars, the convergence curve (``history``), and the exemplars as the
memory bank's entries.
"""

from __future__ import annotations

import dataclasses
import warnings
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

DTYPES = ("float32", "float64")
L1_BLOCK_BYTES = 32 * 2**20  # the most one block of |x_i - y_j| differences may take


def _is_real(value) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


class APWarning(UserWarning):
    """Affinity Propagation returned without iterating (all similarities equal)."""


class APConvergenceWarning(APWarning):
    """Affinity Propagation stopped at ``max_iter`` without converging."""


@dataclasses.dataclass(frozen=True)
class APConfig:
    """Settings of :func:`affinity_propagation` (validated on construction).

    Attributes:
      damping: weight of a message's old value in ``[0.5, 1)``. 0.9, not
        scikit-learn's 0.5: on smooth motion windows 0.5 oscillates and never
        converges (see ``SKLEARN`` for scikit-learn's settings).
      max_iter: most iterations of steps 4-6.
      convergence_iter: iterations the exemplar set must stay unchanged.
      preference: ``s(k, k)`` for every item (higher: more exemplars); ``None``
        for the median of all ``N^2`` entries of ``S`` as given (diagonal included).
      dtype: ``"float32"`` (fast) or ``"float64"`` (scikit-learn's results exactly).
    """

    damping: float = 0.9
    max_iter: int = 1000
    convergence_iter: int = 15
    preference: float | None = None
    dtype: str = "float32"

    def __post_init__(self):
        def fail(name, expected):
            raise ValueError(f"APConfig.{name}: expected {expected}, got {getattr(self, name)!r}")

        if not _is_real(self.damping) or not 0.5 <= self.damping < 1:
            fail("damping", "a float in [0.5, 1)")
        for name in ("max_iter", "convergence_iter"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
                fail(name, "an int >= 1")
        if self.preference is not None and (
            not _is_real(self.preference) or not np.isfinite(self.preference)
        ):
            fail("preference", "None or a finite float")
        if self.dtype not in DTYPES:
            fail("dtype", f"one of {DTYPES}")


SKLEARN = APConfig(damping=0.5, max_iter=200, convergence_iter=15, dtype="float64")


@dataclasses.dataclass(frozen=True)
class APResult:
    """What :func:`affinity_propagation` found (NumPy arrays).

    Attributes:
      exemplars: ``[K]`` int64 item indices of the exemplars, sorted.
      labels: ``[N]`` int64 cluster of every item, an index into ``exemplars``;
        all ``-1`` when there are no exemplars.
      n_iter: iterations run, ``T`` (0 when all similarities are equal).
      converged: whether the exemplar set was stable before ``max_iter``.
      preference: the ``s(k, k)`` used.
      history: per iteration, ``"exemplars"`` ``[T]`` int32, the number of items
        with ``a(k, k) + r(k, k) > 0``, and ``"net_similarity"`` ``[T]``, Frey &
        Dueck's objective for that exemplar set: ``sum_k s(k, k)`` over exemplars
        plus ``sum_i max_k s(i, k)`` over the other items and the exemplars ``k``
        (with the preference and noise of steps 2-3 in ``S``; NaN when ``K = 0``).
    """

    exemplars: np.ndarray
    labels: np.ndarray
    n_iter: int
    converged: bool
    preference: float
    history: dict[str, np.ndarray]


def affinity_propagation(S, config: APConfig = APConfig(), *, key=None, seed=None) -> APResult:
    """Exemplars and clusters of ``N`` items by Affinity Propagation (steps 2-7 above).

    Args:
      S: ``[N, N]`` similarities (NumPy or JAX; larger is more similar, e.g.
        :func:`l1_similarity`); its diagonal is replaced by the preference.
      config: see :class:`APConfig`.
      key: a ``jax.random`` key for the noise of step 3, or
      seed: an int: the noise is drawn as scikit-learn draws it with
        ``random_state=seed`` (``np.random.RandomState(seed).standard_normal``).
        Exactly one of ``key`` and ``seed``.

    Warns :class:`APConvergenceWarning` when it stops at ``max_iter``, and
    :class:`APWarning` when all off-diagonal similarities are equal (then every item
    is an exemplar if the preference exceeds them, else item 0 is the only one).
    """
    if not isinstance(config, APConfig):
        raise TypeError(f"config: expected an APConfig, got {type(config).__name__}")
    if (key is None) == (seed is None):
        raise TypeError("affinity_propagation: pass exactly one of key= (a jax.random key) "
                        f"and seed= (an int), got key={key!r:.40} and seed={seed!r}")  # fmt: skip
    S = _check_similarity(S, config.dtype)
    if seed is not None and (
        not isinstance(seed, int | np.integer) or isinstance(seed, bool) or not 0 <= seed < 2**32
    ):
        raise ValueError(f"seed: expected an int in [0, 2**32), got {seed!r}")
    if key is not None:
        key = _check_key(key)
    n = S.shape[0]
    preference = float(np.median(S)) if config.preference is None else float(config.preference)

    if n == 1 or _all_equal_off_diagonal(S):
        if n > 1:
            message = ("affinity_propagation: all similarities are equal; returning arbitrary "
                       "exemplars without iterating")  # fmt: skip
            warnings.warn(message, APWarning, stacklevel=2)
        every = preference > S.flat[n - 1]  # scikit-learn's rule
        exemplars = np.arange(n) if every else np.array([0])
        labels = np.arange(n) if every else np.zeros(n, np.int64)
        empty = {"exemplars": np.zeros(0, np.int32), "net_similarity": np.zeros(0, S.dtype)}
        return APResult(exemplars, labels, 0, True, preference, empty)

    with _x64(config.dtype == "float64"):
        if seed is not None:
            noise = np.random.RandomState(seed).standard_normal((n, n)).astype(S.dtype)
        else:
            noise = jax.random.normal(key, (n, n), S.dtype)
        zero = jnp.zeros((), _BITS[S.dtype.name])  # see _rounded
        S = _with_preference_and_noise(S, jnp.asarray(preference, S.dtype), noise, zero)
        state = _iterate(
            S, jnp.asarray(config.damping, S.dtype), zero,
            max_iter=config.max_iter, convergence_iter=config.convergence_iter,
        )  # fmt: skip
        n_iter, converged = int(state.it), bool(state.converged)
        is_exemplar = np.asarray(jnp.diagonal(state.A) + jnp.diagonal(state.R) > 0)
        history = {
            "exemplars": np.asarray(state.count)[:n_iter],
            "net_similarity": np.asarray(state.net)[:n_iter],
        }
        S = np.asarray(S)

    if not converged:
        warnings.warn(f"affinity_propagation: did not converge in max_iter={config.max_iter} "
                      f"iterations (damping={config.damping}); the {int(is_exemplar.sum())} "
                      "exemplars may be degenerate; raise damping or max_iter",
                      APConvergenceWarning, stacklevel=2)  # fmt: skip
    exemplars, labels = _refine(S, is_exemplar)
    return APResult(exemplars, labels, n_iter, converged, preference, history)


# --- steps 2-6 on the device --------------------------------------------------------


_BITS = {"float32": jnp.int32, "float64": jnp.int64}


def _rounded(x, zero):
    """``x`` unchanged, but opaque to the compiler: its bits pass through ``| zero``.

    XLA's CPU compiler fuses ``a * b + c`` into one fused multiply-add, which rounds
    once where NumPy, and so scikit-learn, rounds twice; the last bits differ, and on
    near ties (duplicate items) so does an exemplar. A product passed through here is
    rounded on its own. ``zero``: a 0 of ``_BITS[x.dtype]`` given at run time.
    """
    bits = jax.lax.bitcast_convert_type(x, zero.dtype) | zero
    return jax.lax.bitcast_convert_type(bits, x.dtype)


@jax.jit
def _with_preference_and_noise(S, preference, noise, zero):
    """Steps 2-3: ``[N, N]`` similarities with ``p`` on the diagonal, then tie-breaking noise."""
    eye = jnp.eye(S.shape[0], dtype=bool)
    S = jnp.where(eye, preference, S)
    finfo = jnp.finfo(S.dtype)
    return S + _rounded((_rounded(finfo.eps * S, zero) + finfo.tiny * 100) * noise, zero)


def _damped(old, new, damping, zero):
    """``damping * old + (1 - damping) * new``, rounded as NumPy rounds it."""
    return _rounded(damping * old, zero) + _rounded((1 - damping) * new, zero)


class _State(NamedTuple):
    A: jax.Array  # [N, N] availabilities a(i, k)
    R: jax.Array  # [N, N] responsibilities r(i, k)
    ring: jax.Array  # [convergence_iter, N] bool: exemplar status over the last iterations
    it: jax.Array  # iterations done
    converged: jax.Array  # bool
    count: jax.Array  # [max_iter] int32: exemplars after each iteration
    net: jax.Array  # [max_iter] net similarity after each iteration


def _responsibility(S, A, R, damping, zero):
    """Step 4, damped: ``r(i, k) = s(i, k) - max_{k' != k} [a(i, k') + s(i, k')]``.

    The max over ``k' != k`` is the row's largest ``a + s``, except in the column
    that holds it (its first occurrence), where it is the second largest.
    """
    best, first, second = _row_top2(A + S)  # [N] each
    holds_best = jnp.arange(S.shape[1])[None, :] == first[:, None]  # [N, N]
    R_new = S - jnp.where(holds_best, second[:, None], best[:, None])
    return _damped(R, R_new, damping, zero)


def _row_top2(X):
    """Per row of ``X [N, M]``: the largest value, the index of its first occurrence
    and the largest of the others (equal to the largest on a tie), all ``[N]``.

    In two levels, maxima of blocks of ``width`` columns first, then inside the
    block holding the best: on XLA's CPU backend this is about twice as fast as
    ``argmax`` and a masked ``max`` over whole rows. ``width`` divides ``M`` where it
    can, since padding costs a copy.
    """
    n, m = X.shape
    width = next((w for w in range(64, 15, -1) if m % w == 0), 64)
    nblocks = -(-m // width)
    pad = ((0, 0), (0, nblocks * width - m))
    blocks = jnp.pad(X, pad, constant_values=-jnp.inf).reshape(n, nblocks, width)
    block_max = jnp.max(blocks, axis=2)  # [N, nblocks]
    best = jnp.max(block_max, axis=1)  # [N]
    b = _first(block_max == best[:, None])  # [N]: the first block holding the best
    block = jnp.take_along_axis(blocks, b[:, None, None], axis=1)[:, 0]  # [N, width]
    j = _first(block == best[:, None])  # [N]: the best's column in it
    others_in = jnp.where(jnp.arange(width)[None, :] == j[:, None], -jnp.inf, block)
    others_out = jnp.where(jnp.arange(nblocks)[None, :] == b[:, None], -jnp.inf, block_max)
    second = jnp.maximum(jnp.max(others_in, axis=1), jnp.max(others_out, axis=1))
    return best, b * width + j, second


def _first(mask):
    """``[N, M]`` bool -> ``[N]`` int32 column of the first True per row (``argmax``,
    which XLA's CPU backend runs slowly, as a ``min``)."""
    column = jnp.arange(mask.shape[1], dtype=jnp.float32)  # exact below 2**24
    return jnp.min(jnp.where(mask, column[None, :], jnp.inf), axis=1).astype(jnp.int32)


def _availability(A, R, damping, zero):
    """Step 5, damped: availabilities, and self-availabilities on the diagonal."""
    eye = jnp.eye(R.shape[0], dtype=bool)
    Rp = jnp.where(eye, R, jnp.maximum(R, 0))  # r(k, k) on the diagonal, max(0, r) off it
    # [N]: r(k, k) + sum_{i' != k} max(0, r(i', k)), as a product with ones, which XLA's
    # CPU backend runs faster than a column sum (full precision: no TF32 on a GPU)
    total = jnp.matmul(jnp.ones(R.shape[0], R.dtype), Rp, precision="highest")
    A_new = total[None, :] - Rp  # a(k, k) on the diagonal, before min(0, .) off it
    A_new = jnp.where(eye, A_new, jnp.minimum(A_new, 0))
    return _damped(A, A_new, damping, zero)


def _net_similarity(S, is_exemplar):
    """Frey & Dueck's objective for an exemplar set ``[N]`` bool (NaN if it is empty)."""
    to_exemplar = jnp.max(jnp.where(is_exemplar[None, :], S, -jnp.inf), axis=1)  # [N]
    per_item = jnp.where(is_exemplar, jnp.diagonal(S), to_exemplar)
    return jnp.where(jnp.any(is_exemplar), jnp.sum(per_item), jnp.nan)


@partial(jax.jit, static_argnames=("max_iter", "convergence_iter"))
def _iterate(S, damping, zero, *, max_iter: int, convergence_iter: int) -> _State:
    """Steps 4-6 until converged or ``max_iter``: one ``while_loop`` on the device."""
    n = S.shape[0]

    def step(state: _State) -> _State:
        R = _responsibility(S, state.A, state.R, damping, zero)
        A = _availability(state.A, R, damping, zero)
        # step 6: exemplars now, and whether any item changed status in convergence_iter
        is_exemplar = jnp.diagonal(A) + jnp.diagonal(R) > 0  # [N]
        ring = state.ring.at[state.it % convergence_iter].set(is_exemplar)
        times = jnp.sum(ring, axis=0, dtype=jnp.int32)  # [N]
        stable = jnp.all((times == 0) | (times == convergence_iter))
        count = jnp.sum(is_exemplar, dtype=jnp.int32)
        converged = (state.it >= convergence_iter) & stable & (count > 0)
        # the net similarity depends on the exemplar set only: recomputed when it changed
        changed = jnp.any(is_exemplar != state.ring[(state.it - 1) % convergence_iter])
        net = jax.lax.cond(
            changed | (state.it == 0), _net_similarity, lambda S, _: state.net[state.it - 1],
            S, is_exemplar,
        )  # fmt: skip
        return _State(
            A, R, ring, state.it + 1, converged,
            state.count.at[state.it].set(count), state.net.at[state.it].set(net),
        )  # fmt: skip

    def running(state: _State):
        return (state.it < max_iter) & ~state.converged

    zeros = jnp.zeros_like(S)
    start = _State(
        zeros, zeros, jnp.zeros((convergence_iter, n), bool), jnp.asarray(0, jnp.int32),
        jnp.asarray(False), jnp.zeros(max_iter, jnp.int32), jnp.zeros(max_iter, S.dtype),
    )  # fmt: skip
    return jax.lax.while_loop(running, step, start)


# --- step 7 on the host, in scikit-learn's order -------------------------------------


def _refine(S: np.ndarray, is_exemplar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step 7: ``([K] exemplars, [N] labels)`` from ``[N, N]`` S and ``[N]`` bool."""
    exemplars = np.flatnonzero(is_exemplar)
    k = exemplars.size
    if k == 0:
        return np.zeros(0, np.int64), np.full(S.shape[0], -1, np.int64)
    cluster = np.argmax(S[:, exemplars], axis=1)  # [N]: the most similar exemplar
    cluster[exemplars] = np.arange(k)
    for c in range(k):  # the member with the largest similarity to its cluster
        members = np.flatnonzero(cluster == c)
        exemplars[c] = members[np.argmax(np.sum(S[members[:, None], members], axis=0))]
    cluster = np.argmax(S[:, exemplars], axis=1)
    cluster[exemplars] = np.arange(k)
    labels = exemplars[cluster]
    exemplars = np.unique(labels)
    return exemplars.astype(np.int64), np.searchsorted(exemplars, labels).astype(np.int64)


# --- step 1: similarities -------------------------------------------------------------


def pairwise_l1(X, Y, *, dtype: str = "float32") -> jax.Array:
    """``[N, M]`` L1 distances ``sum_d |X[i, d] - Y[j, d]|`` of ``X [N, D]`` and ``Y [M, D]``.

    Jitted; rows of ``X`` go in blocks of ``B = L1_BLOCK_BYTES // (M D itemsize)``
    (at least 1), so at most one ``[B, M, D]`` block of differences (32 MiB) exists
    beside the ``[N, M]`` result: at N = M = 5,000, D = 576, float32, that is 5
    rows a block and 100 MB of result. ``dtype="float64"`` computes in float64.
    """
    return _l1(X, Y, dtype, sign=1)


def l1_similarity(X, *, dtype: str = "float32") -> jax.Array:
    """``[N, N]`` similarities ``-||X[i] - X[k]||_1`` of ``X [N, D]`` (see :func:`pairwise_l1`).

    Taught in ``notebooks/03_memory_bank.ipynb``.
    """
    return _l1(X, X, dtype, sign=-1)


def _l1(X, Y, dtype, sign):
    if dtype not in DTYPES:
        raise ValueError(f"dtype: expected one of {DTYPES}, got {dtype!r}")
    with _x64(dtype == "float64"):
        X, Y = (jnp.asarray(_check_features(a, name, dtype)) for a, name in ((X, "X"), (Y, "Y")))
        if X.shape[1] != Y.shape[1]:
            raise ValueError(f"X, Y: expected the same number of values per item D, got "
                             f"X {X.shape} and Y {Y.shape}")  # fmt: skip
        rows = max(1, L1_BLOCK_BYTES // max(1, Y.shape[0] * Y.shape[1] * X.dtype.itemsize))
        return _l1_blocks(X, Y, rows=min(rows, X.shape[0]), sign=sign)


@partial(jax.jit, static_argnames=("rows", "sign"))
def _l1_blocks(X, Y, *, rows: int, sign: int):
    # D[i, j] = sum_d |X[i, d] - Y[j, d]|, `rows` rows of X at a time
    distances = jax.lax.map(lambda x: jnp.sum(jnp.abs(x[None, :] - Y), axis=-1), X, batch_size=rows)
    return distances if sign > 0 else -distances


# --- checks and helpers ---------------------------------------------------------------


def _x64(enabled: bool):
    """A context with 64-bit JAX types on or off (never set globally)."""
    ctx = getattr(jax, "enable_x64", None)
    if ctx is None:  # jax < 0.8
        from jax.experimental import enable_x64 as ctx
    return ctx(enabled)


def _as_float_array(a, name: str, dtype: str) -> np.ndarray:
    array = np.asarray(a)
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{name}: expected real numbers, got dtype {array.dtype}")
    array = array.astype(dtype, copy=False)
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ValueError(f"{name}: expected finite values, got {array[tuple(bad)]} at "
                         f"{tuple(int(i) for i in bad)}")  # fmt: skip
    return array


def _check_similarity(S, dtype: str) -> np.ndarray:
    shape = np.shape(S)
    if len(shape) != 2 or shape[0] != shape[1] or shape[0] < 1:
        raise ValueError(f"S: expected a square [N, N] similarity matrix with N >= 1, got "
                         f"shape {shape}")  # fmt: skip
    return _as_float_array(S, "S", dtype)


def _check_features(X, name: str, dtype: str) -> np.ndarray:
    if len(np.shape(X)) != 2 or 0 in np.shape(X):
        raise ValueError(f"{name}: expected [N, D] items with N, D >= 1, got shape {np.shape(X)}")
    return _as_float_array(X, name, dtype)


def _check_key(key):
    if isinstance(key, jax.Array) and jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        if key.shape == ():
            return key
    elif np.shape(key) == (2,) and np.asarray(key).dtype == np.uint32:
        return jnp.asarray(key)  # a raw jax.random.PRNGKey
    raise TypeError(f"key: expected one jax.random key (jax.random.key(0)), got {key!r:.60}")


def _all_equal_off_diagonal(S: np.ndarray) -> bool:
    off = S[~np.eye(S.shape[0], dtype=bool)]
    return bool(np.all(off == off[0]))
