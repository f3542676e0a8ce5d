"""One observation model for every clip: a camera, 2D keypoints and visibility.

The synthetic generator observes each clip as it makes it
(:mod:`actionkit.motion.synthetic.observe`): a weak-perspective camera
``(s, tx, ty)`` that follows the subject with a slow drift, keypoints with
Gaussian noise (σ = :data:`KEYPOINT_NOISE` image units), joints hidden behind
the torso, and random dropout (:data:`DROPOUT`). The retargeted CMU clips come
without any of it (``camera``, ``keypoints2d`` and ``visibility`` are ``None``,
so the dataset API marks them ``has_2d = False``). :func:`observe_clip` applies
that same model, the same code, to any clip, so both datasets can train and test
the 2D-to-3D chapter alike:

1. joints ``[T, 24, 3]`` from the clip's pose, shape and translation on the body
   (:func:`actionkit.motion.dataset.clip_joints`);
2. one key per clip, ``fold_in(key(OBSERVE_SEED), stable_id(clip.name))`` unless one
   is given: every clip's observation is fixed and independent of which other
   clips are observed, or in what order;
3. the generator's ``_observe`` on those joints, with ``split(key)`` as its
   camera and visibility keys.

The synthetic clips themselves are left exactly as the generator makes them
(its key layout differs: it splits each clip's key five ways); the tests check
that this module's path reproduces them byte for byte from the same joints and
keys. Taught in the 2D-to-3D chapter's notebook (coming).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import numpy as np

from .clip import MotionClip
from .synthetic.generate import _stable_id
from .synthetic.observe import DROPOUT, KEYPOINT_NOISE, _observe

__all__ = ["DROPOUT", "KEYPOINT_NOISE", "OBSERVE_SEED", "observation_key", "observe_clip",
           "observe_joints", "observed_cmu_clips", "stable_id"]  # fmt: skip

OBSERVE_SEED = 0  # the root key of every clip's default observation


def stable_id(name: str) -> int:
    """A fold-in integer for a clip name: its CRC32 (31 bits), the generator's own rule."""
    if not isinstance(name, str):
        raise TypeError(f"name: expected a str, got {type(name).__name__}")
    return _stable_id(name)


def observation_key(name: str):
    """The default key of clip ``name``: ``fold_in(key(OBSERVE_SEED), stable_id(name))``."""
    return jax.random.fold_in(jax.random.key(OBSERVE_SEED), stable_id(name))


def _check_key(key) -> None:
    if isinstance(key, jax.Array) and (
        jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)
        or (key.dtype == np.uint32 and key.shape == (2,))
    ):
        return
    got = type(key).__name__ if not hasattr(key, "dtype") else f"{key.dtype} {key.shape}"
    raise TypeError(f"key: expected a jax.random key (e.g. jax.random.key(0)) or None, got {got}")


def _key_data(key) -> list[int]:
    data = key if key.dtype == np.uint32 else jax.random.key_data(key)
    return [int(v) for v in np.asarray(data).ravel()]


def _observe_keys(k_cam, k_vis, joints, fps):
    """The generator's ``_observe`` on ``joints [T, 24, 3]`` at ``fps``, cast as clips store
    it: camera ``[T, 3]`` and keypoints ``[T, 24, 2]`` float32, visibility ``[T, 24]`` bool."""
    joints = np.asarray(joints, np.float64)
    t = np.arange(joints.shape[0]) / fps  # [T] seconds, as the generator's
    camera, keypoints, visible = _observe(k_cam, k_vis, joints, t, fps)
    return camera.astype(np.float32), keypoints.astype(np.float32), np.asarray(visible, bool)


def observe_joints(joints, fps: float, key):
    """Observe world joints ``[T, 24, 3]`` (metres) at ``fps``: the model of the module doc.

    Returns ``(camera [T, 3], keypoints2d [T, 24, 2], visibility [T, 24])``, float32,
    float32, bool; deterministic in ``key`` (split into the camera and visibility keys).
    """
    _check_key(key)
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (24, 3) or joints.shape[0] < 1:
        raise ValueError(f"joints: expected shape [T, 24, 3] with T >= 1, got {list(joints.shape)}")
    if not np.isfinite(joints).all():
        raise ValueError("joints: expected finite values, got NaN or inf")
    if not (isinstance(fps, int | float | np.number) and 0 < fps < np.inf):
        raise ValueError(f"fps: expected a finite number > 0, got {fps!r}")
    k_cam, k_vis = jax.random.split(key)
    return _observe_keys(k_cam, k_vis, joints, float(fps))


def observe_clip(clip: MotionClip, key=None, *, model=None) -> MotionClip:
    """``clip`` seen through the synthetic observation model (the module docstring).

    Args:
      clip: any :class:`~actionkit.motion.clip.MotionClip` (CMU, synthetic, ...); a
        clip that already has 2D observations gets new ones.
      key: a ``jax.random`` key, or ``None`` for the clip's own fixed key,
        :func:`observation_key` ``(clip.name)``.
      model: the body the joints come from (default: the kit's, ``load_body()``).

    Returns:
      a copy of ``clip`` with ``camera [T, 3]`` (float32, ``(s, tx, ty)``),
      ``keypoints2d [T, 24, 2]`` (float32) and ``visibility [T, 24]`` (bool) set, so
      the dataset API gives it ``has_2d = True``, and ``meta["observed"]`` saying how
      (model, seed, the clip's stable id, the key's data, noise and dropout).

    **Mask keypoints by visibility.** As in the synthetic clips, a keypoint marked
    invisible holds the *clean* projection of its joint (no noise, not hidden): a
    loss or a metric that reads it unmasked sees information a camera would not give.
    """
    if not isinstance(clip, MotionClip):
        raise TypeError(f"clip: expected a MotionClip, got {type(clip).__name__}")
    if clip.num_frames < 1:
        raise ValueError(f"clip: {clip.name} has no frames to observe")
    default = key is None
    key = observation_key(clip.name) if default else key
    _check_key(key)
    from .dataset import clip_joints

    if model is None:
        from .synthetic.forward import _default_model

        model = _default_model()
    joints = clip_joints(model, clip)  # [T, 24, 3] float32, transl included
    camera, keypoints, visible = observe_joints(joints, clip.fps, key)
    observed = {
        "model": "actionkit.motion.synthetic.observe",
        "key": "fold_in(key(OBSERVE_SEED), stable_id(name))" if default else "given",
        "seed": OBSERVE_SEED if default else None,
        "stable_id": stable_id(clip.name),
        "key_data": _key_data(key),
        "keypoint_noise": KEYPOINT_NOISE,
        "dropout": DROPOUT,
        "replaced_2d": clip.keypoints2d is not None,
    }
    return dataclasses.replace(clip, camera=camera, keypoints2d=keypoints, visibility=visible,
                               meta={**clip.meta, "observed": observed})  # fmt: skip


@functools.lru_cache(maxsize=1)
def _observed_cmu() -> tuple[MotionClip, ...]:
    from .cmu import load_cmu_clips

    return tuple(observe_clip(c) for c in load_cmu_clips())


def observed_cmu_clips(model=None) -> list[MotionClip]:
    """All the CMU clips (:func:`actionkit.motion.cmu.load_cmu_clips`), each observed with
    its own fixed key (:func:`observe_clip`).

    Cached for the kit's body (``model=None``); another body is observed afresh each
    call (a body model holds arrays, so it cannot key a cache).
    """
    if model is None:
        return list(_observed_cmu())
    from .cmu import load_cmu_clips

    return [observe_clip(c, model=model) for c in load_cmu_clips()]
