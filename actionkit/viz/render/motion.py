"""Motions: many frames of one body under one camera that fits them all, as a
filmstrip (:func:`render_filmstrip`) or a GIF or MP4 written while it is rendered
(:func:`render_motion_gif`).
"""

from __future__ import annotations

import numpy as np

from .mesh import _Job, _job
from .video import save_gif, save_mp4


def frame_indices(num_frames: int, frames) -> np.ndarray:
    """``frames`` as indices into ``num_frames``: a count -> evenly spaced, first and last kept."""
    if np.ndim(frames) == 0:
        k = int(frames)
        if k < 1:
            raise ValueError(f"frames: expected a count >= 1, got {k}")
        return np.unique(np.round(np.linspace(0, num_frames - 1, min(k, num_frames))).astype(int))
    idx = np.asarray(frames, np.int64)
    if idx.ndim != 1 or not len(idx) or idx.min() < -num_frames or idx.max() >= num_frames:
        raise ValueError(f"frames: expected indices in [0, {num_frames}), got {frames}")
    return idx % num_frames


def _strip_translation(vertices, joints):
    """Move every frame so its root (joint 0, else the vertex mean) keeps frame 0's x and z."""
    ref = joints[:, 0] if joints is not None else vertices.mean(1)  # [T, 3]
    shift = ref - ref[:1]
    shift[:, 1] = 0.0  # vertical motion (a jump, a crouch) stays
    return vertices - shift[:, None], None if joints is None else joints - shift[:, None]


def _motion_job(vertices, faces, frames, keep_translation, joints, kwargs) -> _Job:
    v = np.asarray(vertices, np.float64)
    if v.ndim != 3:
        raise ValueError(f"vertices: expected [T, V, 3], got {v.shape}")
    idx = frame_indices(len(v), frames)
    v = v[idx]
    j = None if joints is None else np.asarray(joints, np.float64)[idx]
    if not keep_translation:
        v, j = _strip_translation(v, j)
    return _job(v, faces, joints=j, **kwargs)


def render_filmstrip(
    vertices, faces, *, frames=5, keep_translation: bool = True, joints=None, view="side",
    **kwargs,
) -> np.ndarray:  # fmt: skip
    """Frames of a motion side by side: ``[H, k * W, 3]`` uint8, one camera for all.

    Args:
      vertices: ``[T, V, 3]``.
      frames: how many frames (evenly spaced, first and last included), or their indices.
      keep_translation: ``True`` shows the body moving through one fixed frame;
        ``False`` moves each frame back to frame 0's place on the floor (x, z).
      joints: ``[T, J, 3]`` to draw the skeleton too.
      view: as in :func:`render_mesh` (default ``"side"``: a walk along +Z goes
        left to right). Other ``kwargs`` are :func:`render_mesh`'s.
    """
    job = _motion_job(vertices, faces, frames, keep_translation, joints, kwargs)
    return np.concatenate(list(job.frames(job.camera(view))), axis=1)


def render_motion_gif(
    vertices, faces, path, fps: float = 30, *, stride: int = 1, keep_translation: bool = True,
    joints=None, view="side", **kwargs,
):  # fmt: skip
    """Render ``vertices [T, V, 3]`` (every ``stride``-th frame) to a GIF (or ``.mp4``).

    One camera fits the whole motion. Frames are rendered while the file is
    written, never all held at once. ``fps`` is the motion's rate; the file
    plays at ``fps / stride`` so it lasts as long as the motion. Other
    arguments as in :func:`render_filmstrip`. Returns the path.
    """
    from pathlib import Path

    num = len(vertices)
    job = _motion_job(vertices, faces, np.arange(0, num, int(stride)), keep_translation, joints,
                      kwargs)  # fmt: skip
    frames = job.frames(job.camera(view))
    save = save_mp4 if Path(path).suffix.lower() == ".mp4" else save_gif
    return save(frames, path, fps / stride)
