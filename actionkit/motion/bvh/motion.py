"""The BVH data model: :class:`BVHMotion` (a parsed file: joints, parents, offsets,
channels, End Sites, frame time and the raw ``[T, C]`` channel values), :class:`BVHError`
(raised by the reader and the writer alike) and ``CHANNEL_NAMES``, the six channels a joint
may list. Re-exported by :mod:`actionkit.motion.bvh`; no parsing or writing here."""

from __future__ import annotations

import dataclasses

import numpy as np

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


class BVHError(ValueError):
    """A malformed BVH file (the message names the file, the line and what was expected), or a
    motion the writer cannot write (the message names the field)."""


@dataclasses.dataclass(frozen=True)
class BVHMotion:
    """A parsed BVH file.

    Attributes:
      joint_names: ``J`` joints with channels or children, in file order.
      parents: ``J`` parent indices, -1 for the root.
      offsets: ``[J, 3]`` offset from the parent, file units.
      channels: per joint, its channel names in file order.
      end_sites: joint index -> ``[3]`` End Site offset (joints that have one).
      frame_time: seconds per frame, as the header says.
      motion: ``[T, C]`` raw channel values, file order (degrees for rotations).
    """

    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: dict[int, np.ndarray]
    frame_time: float
    motion: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def channel_slices(self) -> list[slice]:
        """Where each joint's channels sit in a motion row."""
        out, start = [], 0
        for ch in self.channels:
            out.append(slice(start, start + len(ch)))
            start += len(ch)
        return out
