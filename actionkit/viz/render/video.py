"""Frames to files: :func:`save_gif` (Pillow, streamed) and :func:`save_mp4` (H.264,
needs the optional ``imageio-ffmpeg``), both written atomically.
"""

from __future__ import annotations

import numpy as np

from ..._io import atomic_open, atomic_path


def save_gif(frames, path, fps: float = 30, *, loop: int = 0):
    """Write ``frames`` (``[T, H, W, 3]`` uint8, or an iterable of ``[H, W, 3]``) as a GIF.

    Frames are streamed to Pillow, so an iterator is never held in memory at
    once; the file appears atomically. GIF stores delays in 1/100 s, so 30 fps
    plays at 1/0.03 = 33 fps; Pillow also merges identical consecutive frames
    into one longer frame. Returns the path.
    """
    from pathlib import Path

    from PIL import Image

    if fps <= 0:
        raise ValueError(f"fps: expected > 0, got {fps}")
    it = iter(frames)
    first = next(it, None)
    if first is None:
        raise ValueError("frames: expected at least one frame")

    def image(a):
        a = np.asarray(a)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[-1] not in (3, 4):
            raise ValueError(f"frames: expected [H, W, 3] uint8 images, got {a.shape} {a.dtype}")
        return Image.fromarray(np.ascontiguousarray(a[..., :3]))

    path = Path(path)
    with atomic_open(path, "wb") as fh:
        image(first).save(fh, format="GIF", save_all=True, append_images=(image(a) for a in it),
                          duration=round(1000 / fps), loop=loop, optimize=False)  # fmt: skip
    return path


def video_available() -> bool:
    """Whether MP4 output works here (it needs the optional ``imageio-ffmpeg``)."""
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("imageio", "imageio_ffmpeg"))


def save_mp4(frames, path, fps: float = 30):
    """Write ``frames`` (``[T, H, W, 3]`` uint8 or an iterable) as an H.264 MP4, atomically.

    Needs ``imageio-ffmpeg`` (not a dependency of the kit); raises ImportError without it.
    """
    from pathlib import Path

    if not video_available():
        raise ImportError("save_mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                          "save_gif needs nothing extra")  # fmt: skip
    import imageio

    path = Path(path)
    with atomic_path(path) as tmp, imageio.get_writer(tmp, fps=fps, format="FFMPEG",
                                                       macro_block_size=1) as w:  # fmt: skip
        for f in frames:
            w.append_data(np.asarray(f, np.uint8))
    return path
