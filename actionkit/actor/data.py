"""ACTOR's data: every clip of a split as 6D rows, and crops of it drawn inside ``jit``.

A :class:`Motions` holds a split's clips end to end (``rows [F, 25, 6]``, see
:mod:`actionkit.actor.rows`) with each clip's start, length and label. Three **sources**
give the rows of the same clips:

- ``"true"``: the clip's own pose and root translation;
- ``"regressor"``: the frozen 2D-to-3D regressor's out-of-fold estimate (the seed's VIBE);
- ``"refinement"``: that estimate refined against the 2D keypoints (the seed's PARE).

An estimate has no 3D translation: its weak-perspective camera ``(s, tx, ty)`` places the
body at the origin, so ``(tx, ty)`` relative to the first frame is where the body moved
*in the image*. That is what an estimator can see: the camera pans with the subject, so
the straight-line part of a walk is lost, and depth is lost entirely (its row is 0).

Crops (:func:`sample_batch`): a class uniformly, a clip of it uniformly, one duration for
the whole batch, a start uniformly; a clip shorter than the duration gives what it has and
the rest is masked. Translation is made relative to the crop's first frame, and the crop
is turned to face +Z at that frame (:func:`face_forward`); padded frames are zeros.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..body.rotations import matrix_to_rotation_6d, rotation_6d_to_matrix
from .rows import ROWS_SHAPE

SOURCES = ("true", "regressor", "refinement")
SPLITS = ("train", "test")


class Motions(NamedTuple):
    """A split's clips, end to end (a pytree of arrays).

    Attributes:
      rows: ``[F, 25, 6]`` float32, every clip's frames in order.
      starts: ``[C]`` int32, clip ``c``'s first frame in ``rows``.
      lengths: ``[C]`` int32, its frame count.
      labels: ``[C]`` int32, its class.
    """

    rows: jax.Array
    starts: jax.Array
    lengths: jax.Array
    labels: jax.Array

    @property
    def num_clips(self) -> int:
        return int(self.starts.shape[0])

    def to_arrays(self) -> dict:
        return {k: np.asarray(v) for k, v in self._asdict().items()}

    @classmethod
    def from_arrays(cls, arrays, where: str = "motions") -> Motions:
        rows = np.asarray(arrays["rows"], np.float32)
        if rows.ndim != 3 or rows.shape[1:] != ROWS_SHAPE:
            raise ValueError(f"{where}: rows: expected [F, 25, 6], got {rows.shape}")
        ints = [np.asarray(arrays[k], np.int32) for k in ("starts", "lengths", "labels")]
        if len({a.shape for a in ints}) != 1 or ints[0].ndim != 1:
            raise ValueError(f"{where}: starts, lengths, labels: expected equal [C] shapes, got "
                             f"{[a.shape for a in ints]}")  # fmt: skip
        starts, lengths, _ = ints
        if (starts < 0).any() or (lengths < 1).any() or (starts + lengths > len(rows)).any():
            raise ValueError(f"{where}: clips run outside rows [{len(rows)}]")
        return cls(jnp.asarray(rows), *(jnp.asarray(a) for a in ints))


def motions_from_rows(rows: list[np.ndarray], labels) -> Motions:
    """Clips' rows (each ``[T, 25, 6]``) and labels -> :class:`Motions`."""
    if not rows:
        raise ValueError("rows: expected at least one clip, got none")
    lengths = np.array([len(r) for r in rows], np.int32)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int32)
    return Motions.from_arrays({
        "rows": np.concatenate(rows), "starts": starts, "lengths": lengths,
        "labels": np.asarray(labels, np.int32),
    })  # fmt: skip


def sample_batch(motions: Motions, key, batch_size: int, max_frames: int, min_frames: int,
                 num_classes: int):  # fmt: skip
    """Crops for one training step (jittable; see the module docstring).

    Returns ``x [B, max_frames, 25, 6]``, ``mask [B, max_frames]``, ``y [B]`` int32; the
    batch's duration is uniform in ``[min_frames, max_frames]``.
    """
    return sample_crops(motions, key, batch_size, max_frames, min_frames, num_classes)[:3]


def sample_crops(motions: Motions, key, batch_size: int, max_frames: int, min_frames: int,
                 num_classes: int):  # fmt: skip
    """:func:`sample_batch`'s crops, and where they came from: ``(x, mask, y, index
    [B, max_frames], turn [B, 3, 3])``, ``index`` the frame of ``rows`` each crop frame
    copies and ``turn`` the rotation :func:`face_forward` gave it (what per-frame
    precomputed quantities need, e.g. the L_V targets of :func:`actionkit.actor.body.turned`)."""
    k_class, k_clip, k_len, k_start = jax.random.split(key, 4)
    y = jax.random.randint(k_class, (batch_size,), 0, num_classes)
    # a clip of class y, uniformly: Gumbel-max over that class's clips
    same = motions.labels[None, :] == y[:, None]  # [B, C]
    g = jax.random.gumbel(k_clip, same.shape)
    clip = jnp.argmax(jnp.where(same, g, -jnp.inf), axis=1)
    duration = jax.random.randint(k_len, (), min_frames, max_frames + 1)
    length = jnp.minimum(duration, motions.lengths[clip])  # [B]
    room = motions.lengths[clip] - length + 1
    start = motions.starts[clip] + jnp.floor(
        jax.random.uniform(k_start, (batch_size,)) * room
    ).astype(jnp.int32)
    x, mask, index, turn = _crop(motions, start, length, max_frames)
    return x, mask, y, index, turn


def crop(motions: Motions, start, length, max_frames: int):
    """Frames ``start[i] : start[i] + length[i]`` of ``rows``, translation relative to the
    first, padded to ``max_frames`` with zeros: ``(x [B, T, 25, 6], mask [B, T])``."""
    return _crop(motions, start, length, max_frames)[:2]


def _crop(motions: Motions, start, length, max_frames: int):
    t = jnp.arange(max_frames)
    mask = t[None, :] < length[:, None]
    idx = start[:, None] + jnp.minimum(t[None, :], length[:, None] - 1)
    x = motions.rows[idx]  # [B, T, 25, 6]
    turn = heading_turn(x)
    x = _turned(x.at[:, :, 24, :].add(-x[:, :1, 24, :]), turn)
    return jnp.where(mask[:, :, None, None], x, 0.0), mask, idx, turn


def heading_turn(x):
    """``[B, T, 25, 6] -> [B, 3, 3]``: ``R_y(-yaw)``, the turn about the vertical (Y) that
    makes each crop face +Z at its first frame (:func:`face_forward`)."""
    r0 = rotation_6d_to_matrix(x[:, 0, 0])  # [B, 3, 3] the root at frame 0
    yaw = jnp.arctan2(r0[:, 0, 2], r0[:, 2, 2])  # where the body's +Z points, about Y
    c, s = jnp.cos(-yaw), jnp.sin(-yaw)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, zero, s], -1), jnp.stack([zero, one, zero], -1),
                      jnp.stack([-s, zero, c], -1)], -2)  # fmt: skip


def face_forward(x):
    """Turn crops ``[B, T, 25, 6]`` about the vertical (Y) so that each faces +Z at its
    first frame: the root rotation and the translation (already relative to frame 0) are
    rotated by the inverse of frame 0's heading (:func:`heading_turn`).

    The clips come with any heading (a synthetic subject or a CMU take faces anywhere), so
    without this a walk's travel would point anywhere and neither the model nor the
    recogniser could tell it from the class. HumanAct12, the reference's data, is filmed
    facing roughly one way; this gives the kit's data the same property."""
    return _turned(x, heading_turn(x))


def _turned(x, turn):
    root = jnp.einsum("bij,btjk->btik", turn, rotation_6d_to_matrix(x[:, :, 0]))
    transl = jnp.einsum("bij,btj->bti", turn, x[:, :, 24, :3])
    x = x.at[:, :, 0].set(matrix_to_rotation_6d(root))
    return x.at[:, :, 24, :3].set(transl)


def eval_crops(motions: Motions, key, per_class: int, frames: int, num_classes: int):
    """``per_class`` random crops of exactly ``frames`` frames from each class's clips that
    are long enough: ``(x [n, frames, 25, 6], y [n])``, classes in order (NumPy).

    A class with no such clip is left out (the caller states which)."""
    lengths = np.asarray(motions.lengths)
    labels = np.asarray(motions.labels)
    starts, ys = [], []
    keys = jax.random.split(key, num_classes)
    for c in range(num_classes):
        ok = np.flatnonzero((labels == c) & (lengths >= frames))
        if not len(ok):
            continue
        kc, ks = jax.random.split(keys[c])
        pick = ok[np.asarray(jax.random.randint(kc, (per_class,), 0, len(ok)))]
        u = np.asarray(jax.random.uniform(ks, (per_class,)))
        offs = np.floor(u * (lengths[pick] - frames + 1)).astype(np.int32)
        starts.append(np.asarray(motions.starts)[pick] + offs)
        ys.append(np.full(per_class, c, np.int32))
    start = jnp.asarray(np.concatenate(starts))
    x, _ = crop(motions, start, jnp.full(start.shape, frames, jnp.int32), frames)
    return np.asarray(x), np.concatenate(ys)
