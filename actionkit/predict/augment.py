"""Training data for the kit's action classifiers: mirrored, re-timed, cropped and
class-balanced, and the nested subsets a learning curve trains on.

The CMU data has one subject per class and a few clips each, so a classifier can learn
the clip instead of the action. These are the label-preserving changes that work against
that, all drawn with an explicit ``jax.random`` key inside the jitted training step
(:func:`draw_batch`):

- **Class-balanced sampling** (:func:`balance_tables`, :func:`balanced_index`): a batch row
  is a class drawn uniformly, then a row of that class drawn uniformly, so a class with
  ten times the windows is not seen ten times as often.
- **Mirroring** (:func:`mirror_pose`, :func:`mirror_joints`): the reflection ``x -> -x``
  of the world with every left joint and its right twin swapped (:data:`MIRROR`); a
  left-handed punch is a punch. Joint positions change sign in ``x``; an axis-angle
  rotation ``ω`` (a pseudovector) becomes ``(ω_x, -ω_y, -ω_z)``, as ``M R M`` with
  ``M = diag(-1, 1, 1)``.
- **Tempo and crops** (:func:`resample_joints`, :func:`resample_pose`): ``frames``
  frames read from a longer sequence at ``rate`` input frames per output frame (log-
  uniform in ``[1 / tempo, tempo]``, capped by what the sequence holds) from a random
  start: a faster or slower performance of the same action, anywhere in its window.
  Positions are interpolated linearly; rotations by normalised linear interpolation of
  quaternions (adjacent frames at 30 fps are close, so this is as good as slerp).

The skeleton classifier's joints are of the mean shape (:func:`mean_shape_joints`, β = 0),
as ACTOR's evaluator's are: with one subject per class, bone lengths would name the class.
ACTOR's evaluator's crops at random tempi come from :func:`tempo_crops`.

The learning curve (:func:`prefix_lengths`, :func:`prefix_mask`) keeps, per class, the
training samples inside the first ``fraction`` of that class's training frames, clips in
name order and frames in time: a contiguous part of each class, so the subsets are nested
and none invents a clip boundary; every class keeps at least its first sample.

Shapes: ``N`` samples, ``B`` a batch, ``T`` input frames, ``F`` output frames, ``C``
classes; joints ``[..., 24, 3]`` metres (Y up), poses ``[..., 72]`` axis-angle radians.
Used by :mod:`actionkit.predict.classifiers` and :mod:`actionkit.actor.evaluate`; the
numbers they give on CMU are in :mod:`actionkit.predict.recognition`.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES


def _twin(name: str) -> str:
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a) :]
    return name  # pelvis, spines, neck, head: on the mid line


# MIRROR[j]: the joint whose mirror image joint j is (left_hip <-> right_hip, ...)
MIRROR: tuple[int, ...] = tuple(SMPL_JOINT_NAMES.index(_twin(n)) for n in SMPL_JOINT_NAMES)
_POSE_SIGN = np.array([1.0, -1.0, -1.0], np.float32)  # ω -> (ω_x, -ω_y, -ω_z)
_JOINT_SIGN = np.array([-1.0, 1.0, 1.0], np.float32)  # x -> -x


def mirror_joints(joints):
    """``joints [..., 24, 3]`` -> the mirror image: ``x -> -x``, left and right swapped."""
    return joints[..., MIRROR, :] * _JOINT_SIGN.reshape((1,) * (joints.ndim - 1) + (3,))


def mirror_pose(pose):
    """``pose [..., 72]`` axis-angle -> the mirror image's pose (root included): joint ``j``
    takes its twin's rotation ``ω`` as ``(ω_x, -ω_y, -ω_z)``."""
    lead = pose.shape[:-1]
    rot = pose.reshape(lead + (NUM_JOINTS, 3))[..., MIRROR, :]
    rot = rot * _POSE_SIGN.reshape((1,) * len(lead) + (1, 3))
    return rot.reshape(lead + (3 * NUM_JOINTS,))


# --- tempo and crops ------------------------------------------------------------------------


def _gather(x, index):
    """``x [B, T, ...]``, ``index [B, F]`` ints -> ``[B, F, ...]``."""
    return jax.vmap(lambda xb, ib: xb[ib])(x, index)


def _split_times(times, length: int):
    """Frames before and after each time and the weight of the one after."""
    t = jnp.clip(times, 0.0, length - 1.0)
    i0 = jnp.floor(t).astype(jnp.int32)
    return i0, jnp.minimum(i0 + 1, length - 1), t - i0


def resample_joints(x, times):
    """``x [B, T, ...]`` (positions, or any quantity that interpolates linearly) read at
    fractional frames ``times [B, F]``: ``[B, F, ...]``."""
    i0, i1, w = _split_times(times, x.shape[1])
    w = w.reshape(w.shape + (1,) * (x.ndim - 2))
    return (1.0 - w) * _gather(x, i0) + w * _gather(x, i1)


def _quaternion(aa):
    """``[..., 3]`` axis-angle -> ``[..., 4]`` unit quaternions ``(w, v)``."""
    angle = jnp.linalg.norm(aa, axis=-1, keepdims=True)
    scale = jnp.where(angle > 1e-8, jnp.sin(0.5 * angle) / jnp.maximum(angle, 1e-8), 0.5)
    return jnp.concatenate([jnp.cos(0.5 * angle), scale * aa], axis=-1)


def _axis_angle(q):
    """``[..., 4]`` unit quaternions -> ``[..., 3]`` axis-angle with angle in ``[0, π]``."""
    q = jnp.where(q[..., :1] < 0, -q, q)
    n = jnp.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * jnp.arctan2(n, q[..., :1])
    return q[..., 1:] * jnp.where(n > 1e-8, angle / jnp.maximum(n, 1e-8), 2.0)


def resample_pose(pose, times):
    """``pose [B, T, 72]`` axis-angle read at fractional frames ``times [B, F]``:
    ``[B, F, 72]``, each joint's rotation interpolated as a quaternion (the nearer sign
    of the two, then renormalised)."""
    b, t = pose.shape[:2]
    i0, i1, w = _split_times(times, t)
    q = _quaternion(pose.reshape(b, t, NUM_JOINTS, 3))  # [B, T, 24, 4]
    q0, q1 = _gather(q, i0), _gather(q, i1)  # [B, F, 24, 4]
    q1 = jnp.where(jnp.sum(q0 * q1, -1, keepdims=True) < 0, -q1, q1)
    w = w[..., None, None]
    mid = (1.0 - w) * q0 + w * q1
    mid = mid / jnp.linalg.norm(mid, axis=-1, keepdims=True)
    return _axis_angle(mid).reshape(b, -1, 3 * NUM_JOINTS)


def crop_times(key, batch: int, length, frames: int, tempo: float):
    """``[B, F]`` fractional input frames of ``B`` random crops of ``frames`` frames from
    sequences of ``length`` frames (an int, or ``[B]``): a rate log-uniform in
    ``[1 / tempo, tempo]`` (capped so that the crop fits), then a start uniform over
    where it fits."""
    k_rate, k_start = jax.random.split(key)
    steps = max(frames - 1, 1)
    top = math.log(tempo) if tempo > 1 else 0.0
    rate = jnp.exp(jax.random.uniform(k_rate, (batch,), minval=-top, maxval=top))
    rate = jnp.minimum(rate, (length - 1) / steps)  # [B]
    room = (length - 1) - rate * (frames - 1)  # >= 0
    start = jax.random.uniform(k_start, (batch,)) * room
    return start[:, None] + rate[:, None] * jnp.arange(frames)[None, :]


# --- balanced sampling ------------------------------------------------------------------------


def balance_tables(labels) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`balanced_index` needs, from ``labels [N]`` ints: ``(order [N]`` the rows
    sorted by class, ``first [C']`` where each present class starts in it, ``count [C']``
    its rows``)`` over the ``C'`` classes that have rows."""
    labels = np.asarray(labels)
    order = np.argsort(labels, kind="stable").astype(np.int32)
    classes, first, count = np.unique(labels[order], return_index=True, return_counts=True)
    return order, first.astype(np.int32), count.astype(np.int32)


def balanced_index(key, tables, batch: int):
    """``[B]`` rows: a present class uniformly, then one of its rows uniformly."""
    order, first, count = tables
    k_class, k_row = jax.random.split(key)
    c = jax.random.randint(k_class, (batch,), 0, first.shape[0])
    offset = jnp.floor(jax.random.uniform(k_row, (batch,)) * count[c]).astype(jnp.int32)
    return order[first[c] + jnp.minimum(offset, count[c] - 1)]


@functools.partial(jax.jit, static_argnames=("batch", "frames", "kind", "mirror", "tempo"))
def draw_batch(inputs, labels, tables, key, *, batch: int, frames: int, kind: str,
               mirror: bool, tempo: float):  # fmt: skip
    """One training batch ``(x [B, F, ...], y [B])`` from ``inputs [N, T, ...]``.

    Rows by :func:`balanced_index` (``tables`` from :func:`balance_tables`) or uniformly
    (``tables=None``); each cropped to ``frames`` frames at a random tempo
    (:func:`crop_times`; none when ``frames == T`` and ``tempo == 1``); each mirrored with
    probability 1/2 when ``mirror``. ``kind``: ``"pose"`` (``[..., 72]`` axis-angle) or
    ``"joints"`` (``[..., 24, 3]`` positions).
    """
    k_row, k_crop, k_flip = jax.random.split(key, 3)
    if tables is None:
        index = jax.random.randint(k_row, (batch,), 0, labels.shape[0])
    else:
        index = balanced_index(k_row, tables, batch)
    x = inputs[index]  # [B, T, ...]
    if frames != x.shape[1] or tempo > 1:
        times = crop_times(k_crop, batch, x.shape[1], frames, tempo)
        x = resample_pose(x, times) if kind == "pose" else resample_joints(x, times)
    if mirror:
        flip = jax.random.bernoulli(k_flip, 0.5, (batch,)).reshape((batch,) + (1,) * (x.ndim - 1))
        x = jnp.where(flip, mirror_pose(x) if kind == "pose" else mirror_joints(x), x)
    return x, labels[index]


# --- the skeleton classifier's joints -------------------------------------------------------------


def mean_shape_joints(basis, pose, chunk: int = 256) -> np.ndarray:
    """``pose [N, T, 72]`` axis-angle -> joints ``[N, T, 24, 3]`` (NumPy) of the mean
    shape (β = 0), root at the origin: what the skeleton classifier reads, trained or
    used (ACTOR's evaluator reads β = 0 joints too). ``basis``:
    :func:`actionkit.estimate.train.joint_basis`. Jitted, in chunks of ``chunk`` windows."""
    pose = np.asarray(pose, np.float32)
    if pose.ndim != 3 or pose.shape[-1] != 3 * NUM_JOINTS or not pose.size:
        raise ValueError(f"pose: expected [N, T, 72] with N, T >= 1, got {pose.shape}")
    fn = _mean_shape_fn(basis)
    n, pad = len(pose), (-len(pose)) % chunk
    x = np.concatenate([pose, np.zeros((pad,) + pose.shape[1:], pose.dtype)]) if pad else pose
    return np.concatenate([np.asarray(fn(x[i : i + chunk])) for i in range(0, n + pad, chunk)])[:n]


def _mean_shape_fn(basis):
    from ..body.rotations import axis_angle_to_matrix
    from ..estimate.train import body_joints

    def joints(pose):  # [B, T, 72] -> [B, T, 24, 3]
        rot = axis_angle_to_matrix(pose.reshape(pose.shape[:-1] + (NUM_JOINTS, 3)))
        zeros = jnp.zeros(pose.shape[:-1] + (basis.dirs.shape[-1],), pose.dtype)
        return body_joints(basis, rot, zeros)

    return jax.jit(joints)


# --- learning-curve subsets ---------------------------------------------------------------------


def prefix_lengths(clip_frames, clip_labels, fraction: float, need: int = 1) -> np.ndarray:
    """``[K]`` ints: how many of each clip's first frames the first ``fraction`` of its
    class's frames hold.

    A class's frames are its clips end to end in index order (``clip_frames [K]``,
    ``clip_labels [K]``; pass clips in name order). The budget is ``fraction`` of the
    class's frames, or, if more, what reaches the end of the first ``need`` frames of its
    first clip that has them, so that every class keeps a sample of ``need`` frames.
    Growing fractions give growing lengths (nested subsets).
    """
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction: expected a number in (0, 1], got {fraction!r}")
    frames, labels = np.asarray(clip_frames, np.int64), np.asarray(clip_labels)
    if frames.shape != labels.shape or frames.ndim != 1:
        raise ValueError(f"clip_frames, clip_labels: expected equal [K] shapes, got "
                         f"{frames.shape}, {labels.shape}")  # fmt: skip
    kept = np.zeros_like(frames)
    for c in np.unique(labels):
        mine = np.flatnonzero(labels == c)
        offset = np.concatenate([[0], np.cumsum(frames[mine])[:-1]])  # each clip's first frame
        long = np.flatnonzero(frames[mine] >= need)
        least = offset[long[0]] + need if len(long) else 0
        budget = max(math.floor(fraction * frames[mine].sum() + 1e-9), least)
        kept[mine] = np.clip(budget - offset, 0, frames[mine])
    return kept


def prefix_mask(labels, clip, start, length: int, clip_frames, clip_labels,
                fraction: float) -> np.ndarray:  # fmt: skip
    """``[N]`` bool: the samples (``labels [N]``, ``clip [N]`` an index into
    ``clip_frames``, ``start [N]`` its first frame there, ``length`` frames each) inside the
    first ``fraction`` of their class's frames (:func:`prefix_lengths`): nested in
    ``fraction``, and every class keeps its first sample if that starts at frame 0."""
    clip, start = np.asarray(clip, np.int64), np.asarray(start, np.int64)
    if (np.asarray(clip_labels)[clip] != np.asarray(labels)).any():
        raise ValueError("labels: expected each sample's class to be its clip's")
    kept = prefix_lengths(clip_frames, clip_labels, fraction, need=length)
    return start + length <= kept[clip]


def tempo_crops(motions, key, per_class: int, frames: int, num_classes: int,
                tempo: float = 1.25):  # fmt: skip
    """ACTOR-format training crops at random tempi: per class, ``per_class`` crops of
    ``frames`` frames, each from a clip of at least ``frames`` frames drawn uniformly,
    read at a rate log-uniform in ``[1 / tempo, tempo]`` (capped to fit the clip) from a
    uniform start, rows interpolated linearly (6D rotations are renormalised where they
    are read). Translation relative to the first frame and facing +Z there, as
    :func:`actionkit.actor.data.crop` makes them. ``motions``: an
    :class:`~actionkit.actor.data.Motions`. Returns ``(x [n, frames, 25, 6], y [n])``
    NumPy, classes in order; a class without such a clip is left out."""
    from ..actor.data import face_forward

    lengths, labels = np.asarray(motions.lengths), np.asarray(motions.labels)
    starts, rows = np.asarray(motions.starts), np.asarray(motions.rows)
    times, ys = [], []
    keys = jax.random.split(key, num_classes)
    for c in range(num_classes):
        ok = np.flatnonzero((labels == c) & (lengths >= frames))
        if not len(ok):
            continue
        k_clip, k_crop = jax.random.split(keys[c])
        pick = ok[np.asarray(jax.random.randint(k_clip, (per_class,), 0, len(ok)))]
        t = np.asarray(crop_times(k_crop, per_class, jnp.asarray(lengths[pick], jnp.float32),
                                  frames, tempo), np.float64)  # fmt: skip
        times.append(t + starts[pick, None])  # [per_class, frames] rows of `rows`
        ys.append(np.full(per_class, c, np.int32))
    t = np.concatenate(times)
    i0 = np.floor(t).astype(np.int64)
    w = (t - i0)[..., None, None]
    i1 = np.minimum(i0 + 1, len(rows) - 1)  # never past the clip: t <= its last frame
    x = (1.0 - w) * rows[i0] + w * rows[i1]  # [n, frames, 25, 6]
    x[:, :, 24, :] -= x[:, :1, 24, :]
    return np.asarray(face_forward(jnp.asarray(x, jnp.float32))), np.concatenate(ys)
