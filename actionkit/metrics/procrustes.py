"""Similarity Procrustes: the scale, rotation and translation that best map one
point set onto another (Umeyama 1991), solved per leading index ``...``.

The steps, in the order :func:`procrustes_transform` runs them:

1. centre both sets on their (weighted) means ``mu_p``, ``mu_q``
2. cross-covariance   ``K = sum_j w_j y_j x_j^T`` (``x``, ``y`` the centred points)
3. SVD                ``K = U diag(s) V^T``
4. reflection fix     ``d = sign(det U det V)``; ``R = U diag(1, .., 1, d) V^T``
   (without it, a mirrored prediction could be "aligned" by a reflection, which
   no rigid motion of a body can do)
5. scale              ``c = sum_i s_i D_ii / sum_j w_j |x_j|^2``
6. translation        ``t = mu_q - c R mu_p``

so that ``c R p_j + t`` is the least-squares fit to ``q_j`` over the weighted
joints. This is the alignment of PA-MPJPE (HMR's and human_dynamics'
``compute_similarity_transform``), with optional 0/1 visibility weights.
Batched over any leading dims ``...`` (broadcast between the inputs); jitted.
Shapes: ``J`` points, ``D`` coordinates (3 for joints; any ``D`` works).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._arrays import broadcast, floats


def _inputs(pred, target, weights):
    pred = floats(pred, "pred", ("J", "D"))
    num_j, dim = pred.shape[-2:]
    target = floats(target, "target", (num_j, dim))
    if weights is None:
        weights = jnp.ones(pred.shape[-2:-1], pred.dtype)
    else:
        weights = jnp.asarray(weights)
        if weights.dtype == jnp.bool_:
            weights = weights.astype(pred.dtype)
        weights = floats(weights, "weights", (num_j,)).astype(pred.dtype)
    return broadcast({"pred": pred, "target": target, "weights": weights},
                     {"pred": 2, "target": 2, "weights": 1})  # fmt: skip


@jax.jit
def procrustes_transform(pred, target, weights=None):
    """The similarity transform that best maps ``pred`` onto ``target``.

    Args:
      pred: ``[..., J, D]`` points to move (``D = 3`` for joints).
      target: ``[..., J, D]`` points to fit.
      weights: ``[..., J]`` non-negative weights, or 0/1 (bool) visibility that
        restricts the fit to the visible joints; default all ones.
    Returns:
      ``(scale [...], R [..., D, D], t [..., D])`` with ``scale * R @ p + t`` the
      least-squares fit of each ``p`` to its target; ``det R = +1`` always.
      A frame whose weights sum to zero gets NaN; one whose weighted ``pred``
      points all coincide gets ``scale = 0`` (every point lands on ``mu_q``).
    """
    return _transform(*_inputs(pred, target, weights))


def _transform(pred, target, w):
    wsum = jnp.sum(w, axis=-1)  # [...]
    ok = wsum > 0
    safe = jnp.where(ok, wsum, 1.0)[..., None]
    mu_p = jnp.einsum("...j,...jd->...d", w, pred) / safe  # [..., D]
    mu_q = jnp.einsum("...j,...jd->...d", w, target) / safe
    x = pred - mu_p[..., None, :]  # [..., J, D]
    y = target - mu_q[..., None, :]
    # K[..., a, b] = sum_j w[..., j] y[..., j, a] x[..., j, b]
    cov = jnp.einsum("...j,...ja,...jb->...ab", w, y, x)
    u, s, vt = jnp.linalg.svd(cov)
    d = jnp.sign(jnp.linalg.det(u) * jnp.linalg.det(vt))
    d = jnp.where(d == 0, 1.0, d).astype(pred.dtype)  # a NaN-free frame always gets +-1
    flip = jnp.concatenate([jnp.ones(s.shape[:-1] + (s.shape[-1] - 1,), s.dtype), d[..., None]], -1)
    rot = jnp.einsum("...ab,...b,...bc->...ac", u, flip, vt)  # U diag(1, .., d) V^T
    var = jnp.einsum("...j,...jd,...jd->...", w, x, x)
    scale = jnp.where(var > 0, jnp.sum(s * flip, -1) / jnp.where(var > 0, var, 1.0), 0.0)
    trans = mu_q - scale[..., None] * jnp.einsum("...ab,...b->...a", rot, mu_p)
    nan = jnp.asarray(jnp.nan, pred.dtype)
    return (
        jnp.where(ok, scale, nan),
        jnp.where(ok[..., None, None], rot, nan),
        jnp.where(ok[..., None], trans, nan),
    )


@jax.jit
def procrustes_align(pred, target, weights=None):
    """``pred`` moved by :func:`procrustes_transform`: ``[..., J, D]``.

    Every joint is moved, the invisible ones too; only the fit is restricted
    to the joints ``weights`` selects.
    """
    pred, target, w = _inputs(pred, target, weights)
    scale, rot, trans = _transform(pred, target, w)
    moved = jnp.einsum("...ab,...jb->...ja", rot, pred)
    return scale[..., None, None] * moved + trans[..., None, :]
