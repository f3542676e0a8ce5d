"""Joint errors as the Sun et al. 2021 tables report them (protocol of
human_dynamics' public evaluation code, see ``shared/FACTS.md``).

- :func:`mpjpe`     mean per-joint position error after moving the prediction's
                    pelvis (midpoint of the hips, LSP 2 and 3) onto the target's
- :func:`pa_mpjpe`  the same after a similarity Procrustes fit (scale, rotation
                    with the reflection fixed, translation) over the visible joints
- :func:`pck`       2D percentage of correct keypoints after a scale-and-translation
                    fit, threshold ``alpha * img_size`` pixels
- :func:`mean_error`, :func:`per_frame`, :func:`at_frames`: the reductions to a
  table row (errors per future frame, read at frames 1, 5, 10, 20, 30)

Units: inputs in metres, 3D errors in millimetres. (The predecessor code's
tables say mm while its values are metres; here the factor 1000 is applied.)

Visibility and NaN: ``visible [..., J]`` (bool) marks the joints that have a
ground truth. A 3D frame counts only when MORE than 6 joints are visible, a 2D
frame when at least 6 are; a frame that does not count is NaN, and the mean
over frames is a ``nanmean`` (:func:`mean_error`). Within a counted frame the
error is the mean over visible joints only. ``visible=None`` means every joint
is visible and every frame counts.

All functions are batched over any leading dims ``...`` (broadcast between the
inputs) and jitted (``pelvis``, ``alpha`` and ``img_size`` are static), except
:func:`at_frames`, which returns Python floats.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ._arrays import broadcast, floats, mask
from .procrustes import _transform

MIN_VISIBLE_3D = 7  # "a frame counts only if more than 6 of 14 keypoints are visible"
MIN_VISIBLE_2D = 6  # "frames with < 6 visible keypoints are NaN"
PELVIS = (2, 3)  # LSP right_hip, left_hip
MM_PER_M = 1000.0
TABLE_FRAMES = (1, 5, 10, 20, 30)  # the future frames of Sun et al.'s tables (1-based)


def _pair(pred, target, visible, dim: int | str, names=("pred", "target")):
    """Check and broadcast ``pred, target [..., J, dim]`` and ``visible [..., J]``."""
    pred = floats(pred, names[0], ("J", dim))
    num_j, d = pred.shape[-2:]
    target = floats(target, names[1], (num_j, d))
    named, tails = {names[0]: pred, names[1]: target}, {names[0]: 2, names[1]: 2}
    if visible is not None:
        named["visible"], tails["visible"] = mask(visible, "visible", num_j), 1
    out = broadcast(named, tails)
    return out if visible is not None else out + (None,)


def _mean_over_visible(per_joint, visible, min_visible: int):
    """``[..., J] -> [...]``: mean over visible joints; NaN below ``min_visible``."""
    if visible is None:
        return jnp.mean(per_joint, axis=-1)
    count = jnp.sum(visible, axis=-1)
    total = jnp.sum(jnp.where(visible, per_joint, 0.0), axis=-1)
    mean = total / jnp.maximum(count, 1).astype(per_joint.dtype)
    return jnp.where(count >= min_visible, mean, jnp.nan)


def _joint_error_mm(pred, target, visible):
    per_joint = MM_PER_M * jnp.linalg.norm(pred - target, axis=-1)  # [..., J]
    return _mean_over_visible(per_joint, visible, MIN_VISIBLE_3D)


def mpjpe(pred, target, visible=None, *, pelvis=PELVIS):
    """Mean per-joint position error after pelvis alignment, in mm.

    Args:
      pred, target: ``[..., J, 3]`` joints in metres (LSP order for the default
        ``pelvis``).
      visible: ``[..., J]`` bool, or None (all visible).
      pelvis: the joints whose mean is the pelvis; default LSP's two hips. The
        pelvis uses them whether or not they are visible (3D ground truth has
        every joint; visibility only chooses which joints are scored).
    Returns:
      ``[...]`` mm; NaN for frames with 6 or fewer visible joints.
    """
    return _mpjpe(pred, target, visible, tuple(int(p) for p in pelvis))


@partial(jax.jit, static_argnums=3)
def _mpjpe(pred, target, visible, pelvis: tuple[int, ...]):
    pred, target, visible = _pair(pred, target, visible, 3)
    num_j = pred.shape[-2]
    if not pelvis or not all(0 <= p < num_j for p in pelvis):
        raise ValueError(f"pelvis: expected joint indices in [0, {num_j}), got {pelvis}")
    centre = lambda x: x - jnp.mean(x[..., pelvis, :], axis=-2, keepdims=True)  # noqa: E731
    return _joint_error_mm(centre(pred), centre(target), visible)


@jax.jit
def pa_mpjpe(pred, target, visible=None):
    """Mean per-joint position error after Procrustes alignment, in mm.

    The similarity transform (:func:`~actionkit.metrics.procrustes.procrustes_transform`)
    is fitted on the visible joints only, and those are scored.

    Args:
      pred, target: ``[..., J, 3]`` joints in metres.
      visible: ``[..., J]`` bool, or None (all visible).
    Returns:
      ``[...]`` mm; NaN for frames with 6 or fewer visible joints.
    """
    pred, target, visible = _pair(pred, target, visible, 3)
    weights = jnp.ones(pred.shape[:-1], pred.dtype) if visible is None else visible
    scale, rot, trans = _transform(pred, target, weights.astype(pred.dtype))
    aligned = scale[..., None, None] * jnp.einsum("...ab,...jb->...ja", rot, pred)
    return _joint_error_mm(aligned + trans[..., None, :], target, visible)


def to_pixels(keypoints, img_size=224):
    """``[-1, 1]`` image coordinates to pixels: ``(k + 1) * 0.5 * img_size``."""
    return (jnp.asarray(keypoints) + 1.0) * 0.5 * img_size


def pck(pred2d, target2d, visible=None, alpha=0.05, img_size=224):
    """2D percentage of correct keypoints, as a fraction in ``[0, 1]``.

    Both keypoint sets are mapped from ``[-1, 1]`` to pixels (:func:`to_pixels`);
    the prediction is then fitted to the target by the best scale and translation
    only (least squares over the visible keypoints, ``min sum |s p + t - q|^2``,
    no rotation), and a keypoint is correct when it lands within (strictly less
    than) ``alpha * img_size`` pixels of its target: 11.2 px at the defaults.

    Args:
      pred2d, target2d: ``[..., J, 2]`` keypoints in ``[-1, 1]``.
      visible: ``[..., J]`` bool, or None (all visible).
      alpha: threshold as a fraction of ``img_size`` (a Python number: static).
      img_size: the image side in pixels (a Python number: static).
    Returns:
      ``[...]`` the fraction of visible keypoints that are correct; NaN for
      frames with fewer than 6 visible keypoints.
    """
    if not float(alpha) > 0:
        raise ValueError(f"alpha: expected a positive fraction of img_size, got {alpha}")
    if not float(img_size) > 0:
        raise ValueError(f"img_size: expected a positive size in pixels, got {img_size}")
    return _pck(pred2d, target2d, visible, float(alpha), float(img_size))


@partial(jax.jit, static_argnums=(3, 4))
def _pck(pred2d, target2d, visible, alpha: float, img_size: float):
    pred2d, target2d, visible = _pair(pred2d, target2d, visible, 2, ("pred2d", "target2d"))
    p, q = to_pixels(pred2d, img_size), to_pixels(target2d, img_size)
    w = jnp.ones(p.shape[:-1], p.dtype) if visible is None else visible.astype(p.dtype)
    safe = jnp.maximum(jnp.sum(w, axis=-1), 1.0)[..., None]  # [..., 1]
    mu_p = jnp.einsum("...j,...jd->...d", w, p) / safe
    mu_q = jnp.einsum("...j,...jd->...d", w, q) / safe
    x, y = p - mu_p[..., None, :], q - mu_q[..., None, :]
    # s = <x, y>_w / |x|_w^2: the least-squares scale once both are centred (unconstrained,
    # as a linear least-squares solve for (s, t) gives; it is negative only for a nonsense fit)
    var = jnp.einsum("...j,...jd,...jd->...", w, x, x)
    scale = jnp.einsum("...j,...jd,...jd->...", w, x, y) / jnp.where(var > 0, var, 1.0)
    fitted = scale[..., None, None] * x + mu_q[..., None, :]
    correct = (jnp.linalg.norm(fitted - q, axis=-1) < alpha * img_size).astype(p.dtype)
    return _mean_over_visible(correct, visible, MIN_VISIBLE_2D)


def mean_error(errors, axis=None):
    """``nanmean`` of per-frame errors: frames that did not count (NaN) are skipped."""
    return jnp.nanmean(jnp.asarray(errors), axis=axis)


def per_frame(errors):
    """Errors per future frame: ``[B, T] -> [T]`` (any ``[..., T]``), the ``nanmean``
    over every axis but the last."""
    errors = floats(errors, "errors", ("T",))
    return jnp.nanmean(errors.reshape((-1, errors.shape[-1])), axis=0)


def at_frames(errors_per_frame, frames=TABLE_FRAMES) -> dict[int, float]:
    """Read a ``[T]`` curve at 1-based future frames, as the papers' tables do.

    Returns:
      ``{frame: error}``, e.g. ``{1: 57.3, 5: 59.6, ...}`` (Python floats).
    """
    curve = np.asarray(errors_per_frame)
    if curve.ndim != 1:
        raise ValueError(f"errors_per_frame: expected shape [T], got {curve.shape}")
    frames = tuple(int(f) for f in frames)
    bad = [f for f in frames if not 1 <= f <= curve.shape[0]]
    if bad:
        raise ValueError(
            f"frames: expected 1-based frames in [1, {curve.shape[0]}] (T = "
            f"{curve.shape[0]}), got {bad}"
        )
    return {f: float(curve[f - 1]) for f in frames}
