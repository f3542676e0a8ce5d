"""Dynamic time warping: align a predicted motion to the ground truth in time
before scoring it.

PHD (Zhang et al. 2019) and Sun et al. 2021 report their future-frame errors
twice, as predicted and "with DTW": the predicted sequence is first aligned to
the ground truth by DTW, so a future that has the right poses at a slightly
wrong speed is not charged for its timing. Neither paper's DTW evaluation code
is public; this module is built from the papers' text, with the textbook
choices stated here:

- frame cost: the mean joint distance between a predicted and a true frame
  (or any ``frame_cost`` given);
- steps ``(1, 0)``, ``(0, 1)``, ``(1, 1)``, unweighted; the path starts at
  ``(0, 0)`` and ends at ``(T - 1, S - 1)``, so every frame of both is used;
- after warping, :func:`per_target_frame` averages the errors of the path steps
  that share a ground-truth frame, to read a curve at future frames 1..S.

The dynamic programme ``D[i, j] = c[i, j] + min(D[i-1, j], D[i, j-1], D[i-1, j-1])``
is one ``jax.lax.scan`` over rows (:func:`accumulated_cost`, jit-able); the
backtrack to a path is NumPy (:func:`dtw_path`).

Shapes: ``T`` predicted frames, ``S`` ground-truth frames, ``L`` path steps
(``max(T, S) <= L <= T + S - 1``). Unbatched: vmap :func:`accumulated_cost`
for a batch; paths have different lengths.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ._arrays import floats


def _cost_matrix(cost, name="cost"):
    cost = jnp.asarray(cost)
    if cost.ndim != 2 or 0 in cost.shape:
        raise ValueError(f"{name}: expected shape [T, S] with T, S >= 1, got {tuple(cost.shape)}")
    return floats(cost, name, ("T", "S"))


def _rows(cost):
    def row(carry, c):
        above, corner = carry  # D[i-1, :], and D[i-1, -1] (0 before the first row)
        diagonal = jnp.concatenate([corner[None], above[:-1]])  # D[i-1, j-1]
        enter = jnp.minimum(above, diagonal)  # best way into row i at column j
        # D[i, j] = c[j] + min(enter[j], D[i, j-1]) unrolls to
        #   min_{k <= j} (enter[k] + c[k] + ... + c[j]): a running min over prefix sums
        csum = jnp.cumsum(c)
        d = csum + jax.lax.cummin(enter - csum + c)
        return (d, jnp.asarray(jnp.inf, c.dtype)), d

    start = (jnp.full(cost.shape[1:], jnp.inf, cost.dtype), jnp.zeros((), cost.dtype))
    return jax.lax.scan(row, start, cost)[1]


_rows_jit = jax.jit(_rows)


def accumulated_cost(cost):
    """``D [T, S]``: ``D[i, j]`` is the least total cost of a monotone path from
    ``(0, 0)`` to ``(i, j)``; ``D[-1, -1]`` is the DTW distance. Jit-able.

    Rounding: each row is a prefix sum, so ``D`` carries float rounding at the
    size of the row sums.
    """
    return _rows_jit(_cost_matrix(cost))


def dtw_path(cost):
    """The optimal warping path of a ``[T, S]`` cost matrix.

    Returns:
      ``(i [L], j [L])`` NumPy int arrays: step ``k`` pairs predicted frame
      ``i[k]`` with ground-truth frame ``j[k]``; ``(0, 0)`` first,
      ``(T - 1, S - 1)`` last, each step one of ``(1, 0), (0, 1), (1, 1)``.
      Ties prefer the diagonal step.
    """
    D = np.asarray(accumulated_cost(cost))
    i, j = D.shape[0] - 1, D.shape[1] - 1
    path = [(i, j)]
    while i > 0 or j > 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:  # walk back to the cheapest predecessor (diagonal first on ties)
            steps = ((i - 1, j - 1), (i - 1, j), (i, j - 1))
            i, j = min(steps, key=lambda s: D[s])
        path.append((i, j))
    i, j = np.array(path[::-1], dtype=np.int64).T
    return i, j


def mean_joint_distance(a, b):
    """Frame cost ``[..., 3]``, ``[..., 3] -> []``: the mean over joints (every
    axis but the last) of the Euclidean distance."""
    return jnp.mean(jnp.linalg.norm(a - b, axis=-1))


@partial(jax.jit, static_argnums=0)
def _pairwise(frame_cost, pred, target):
    """``[T, S]``: ``frame_cost`` of every pair of frames."""
    return jax.vmap(jax.vmap(frame_cost, (None, 0)), (0, None))(pred, target)


def dtw_align(pred, target, frame_cost=None):
    """Warp ``pred`` and ``target`` onto one time axis.

    Args:
      pred: ``[T, ...]`` predicted frames (e.g. ``[T, 14, 3]`` joints).
      target: ``[S, ...]`` ground-truth frames, same per-frame shape.
      frame_cost: ``(a [...], b [...]) -> []``, the cost of pairing two frames
        (vmapped over both sequences); default :func:`mean_joint_distance`.
    Returns:
      ``(pred_aligned [L, ...], target_aligned [L, ...])``: the frames along the
      optimal path (:func:`dtw_path`); score them with any metric, e.g.
      ``pa_mpjpe(*dtw_align(pred, target))``.
    """
    pred, target = jnp.asarray(pred), jnp.asarray(target)
    if pred.ndim < 1 or target.ndim < 1 or pred.shape[1:] != target.shape[1:]:
        raise ValueError(
            f"pred, target: expected shapes [T, ...] and [S, ...] with the same frame "
            f"shape, got {tuple(pred.shape)} and {tuple(target.shape)}"
        )
    cost = _pairwise(mean_joint_distance if frame_cost is None else frame_cost, pred, target)
    if cost.shape != (pred.shape[0], target.shape[0]):
        raise ValueError(
            f"frame_cost: expected a scalar per pair of frames (a [T, S] = "
            f"{(pred.shape[0], target.shape[0])} matrix), got shape {tuple(cost.shape)}"
        )
    i, j = dtw_path(cost)
    return pred[i], target[j]


def per_target_frame(errors, j, num_frames: int):
    """``[L] -> [S]``: the mean error of the path steps at each ground-truth
    frame ``j`` (every frame appears at least once on a DTW path)."""
    errors = floats(errors, "errors", ("L",))
    j = np.asarray(j)
    if errors.ndim != 1 or j.shape != errors.shape:
        raise ValueError(
            f"errors, j: expected two [L] arrays, got {tuple(errors.shape)} and {j.shape}"
        )
    total = jax.ops.segment_sum(errors, j, num_segments=num_frames)
    count = jax.ops.segment_sum(jnp.ones_like(errors), j, num_segments=num_frames)
    return total / count
