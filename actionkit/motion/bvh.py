"""BVH motion files: read, write, and forward kinematics (NumPy, float64).

A BVH file has a HIERARCHY (joints with an OFFSET from their parent, a list of
CHANNELS, and optional End Sites) and a MOTION block (one line of channel
values per frame). Rotation channels are applied in the order they are listed,
each about its own (rotated) axis: ``Zrotation Yrotation Xrotation`` means
``R = Rz @ Ry @ Rx``. Any order and any mix of position and rotation channels
is accepted. A joint's local translation is its OFFSET plus its position
channels (CMU files have a zero root offset, so this is the usual convention).

Every syntax error names the line and what was expected; nothing is read
silently wrong (wrong channel counts, missing values, NaN...).

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from .._io import atomic_open

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


class BVHError(ValueError):
    """A malformed BVH file; the message names the file, the line and what was expected."""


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


class _Tokens:
    """Whitespace tokens with their line numbers, for error messages."""

    def __init__(self, text: str, path: str):
        self.path = path
        self.items = [
            (tok, n) for n, line in enumerate(text.splitlines(), 1) for tok in line.split()
        ]
        self.i = 0

    def error(self, expected: str, got=None) -> BVHError:
        if got is None:
            got_tok, line = (
                self.items[self.i] if self.i < len(self.items) else ("end of file", self._last())
            )
        else:
            got_tok, line = got
        return BVHError(f"{self.path}, line {line}: expected {expected}, got {got_tok!r}")

    def _last(self) -> int:
        return self.items[-1][1] if self.items else 1

    def peek(self) -> str | None:
        return self.items[self.i][0] if self.i < len(self.items) else None

    def next(self, expected: str) -> tuple[str, int]:
        if self.i >= len(self.items):
            raise self.error(expected)
        self.i += 1
        return self.items[self.i - 1]

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise self.error(repr(word), (tok, line))
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise self.error(what, (tok, line)) from None
        if not math.isfinite(value):
            raise self.error(f"a finite {what}", (tok, line))
        return value

    def integer(self, what: str) -> int:
        tok, line = self.next(what)
        if not re.fullmatch(r"\d+", tok):
            raise self.error(what, (tok, line))
        return int(tok)


def _parse_joint(tokens: _Tokens, parent: int, out: dict) -> None:
    name, _ = tokens.next("a joint name")
    index = len(out["names"])
    out["names"].append(name)
    out["parents"].append(parent)
    tokens.expect("{")
    tokens.expect("OFFSET")
    out["offsets"].append([tokens.number("an OFFSET value") for _ in range(3)])
    channels: list[str] = []
    if tokens.peek() == "CHANNELS":
        tokens.next("CHANNELS")
        count = tokens.integer("a channel count")
        for _ in range(count):
            tok, line = tokens.next("a channel name")
            if tok not in CHANNEL_NAMES:
                raise tokens.error(f"one of {', '.join(CHANNEL_NAMES)}", (tok, line))
            channels.append(tok)
        if len(set(channels)) != len(channels):
            raise tokens.error("distinct channel names", (" ".join(channels), line))
    out["channels"].append(tuple(channels))
    while True:
        tok = tokens.peek()
        if tok in ("JOINT",):
            tokens.next("JOINT")
            _parse_joint(tokens, index, out)
        elif tok == "End":
            tokens.next("End")
            tokens.expect("Site")
            tokens.expect("{")
            tokens.expect("OFFSET")
            out["end_sites"][index] = np.array([tokens.number("an OFFSET value") for _ in range(3)])
            tokens.expect("}")
        elif tok == "}":
            tokens.next("}")
            return
        else:
            raise tokens.error("'JOINT', 'End Site' or '}'")


def parse_bvh(text: str, path: str = "<string>") -> BVHMotion:
    """Parse BVH text; see :func:`read_bvh`."""
    tokens = _Tokens(text, path)
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    tree = {"names": [], "parents": [], "offsets": [], "channels": [], "end_sites": {}}
    _parse_joint(tokens, -1, tree)
    if tokens.peek() == "ROOT":
        raise tokens.error("'MOTION' (one ROOT per file)")
    tokens.expect("MOTION")
    tokens.expect("Frames:")
    num_frames = tokens.integer("a frame count")
    tokens.expect("Frame")
    tokens.expect("Time:")
    frame_time = tokens.number("a frame time")
    if frame_time <= 0:
        raise tokens.error(
            "a positive frame time", (str(frame_time), tokens.items[tokens.i - 1][1])
        )
    num_channels = sum(len(c) for c in tree["channels"])
    rest = tokens.items[tokens.i :]
    if len(rest) != num_frames * num_channels:
        # find the first line whose value count is wrong, to name it
        lines: dict[int, int] = {}
        for _, line in rest:
            lines[line] = lines.get(line, 0) + 1
        for line, count in lines.items():
            if count != num_channels:
                raise BVHError(
                    f"{path}, line {line}: expected {num_channels} channel values per frame, "
                    f"got {count}"
                )
        raise BVHError(
            f"{path}: expected {num_frames} frames (header 'Frames:'), got {len(lines)} frame lines"
        )
    try:
        motion = np.array([float(t) for t, _ in rest], np.float64).reshape(num_frames, num_channels)
    except ValueError:
        bad = next((t, n) for t, n in rest if not _is_number(t))
        raise BVHError(f"{path}, line {bad[1]}: expected a channel value, got {bad[0]!r}") from None
    if not np.all(np.isfinite(motion)):
        n = rest[int(np.flatnonzero(~np.isfinite(motion.ravel()))[0])][1]
        raise BVHError(f"{path}, line {n}: expected finite channel values, got NaN or inf")
    return BVHMotion(
        joint_names=tuple(tree["names"]),
        parents=tuple(tree["parents"]),
        offsets=np.array(tree["offsets"], np.float64),
        channels=tuple(tree["channels"]),
        end_sites=tree["end_sites"],
        frame_time=float(frame_time),
        motion=motion,
    )


def _is_number(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def read_bvh(path) -> BVHMotion:
    """Read a BVH file. Raises :class:`BVHError` naming the line on malformed input."""
    path = Path(path)
    return parse_bvh(path.read_text(encoding="latin-1"), str(path))


def _axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    """``[T]`` angles in degrees -> ``[T, 3, 3]`` rotations about x, y or z."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    if axis == "X":
        rows = [[i, o, o], [o, c, -s], [o, s, c]]
    elif axis == "Y":
        rows = [[c, o, s], [o, i, o], [-s, o, c]]
    else:
        rows = [[c, -s, o], [s, c, o], [o, o, i]]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def local_transforms(motion: BVHMotion, frames=None):
    """Per-joint local rotations ``[T, J, 3, 3]`` and translations ``[T, J, 3]`` (file units)."""
    values = motion.motion if frames is None else motion.motion[frames]
    num_t, num_j = values.shape[0], len(motion.joint_names)
    rot = np.broadcast_to(np.eye(3), (num_t, num_j, 3, 3)).copy()
    trans = np.broadcast_to(motion.offsets, (num_t, num_j, 3)).copy()
    for j, (chans, sl) in enumerate(zip(motion.channels, motion.channel_slices())):
        block = values[:, sl]
        for k, ch in enumerate(chans):
            if ch.endswith("rotation"):
                rot[:, j] = rot[:, j] @ _axis_rotation(ch[0], block[:, k])
            else:
                trans[:, j, "XYZ".index(ch[0])] += block[:, k]
    return rot, trans


def bvh_positions(motion: BVHMotion, *, scale: float = 1.0, frames=None, end_sites=False):
    """World joint positions by forward kinematics: ``[T, J, 3]`` (file axes, times ``scale``).

    With ``end_sites=True`` the End Site points follow, in joint order: ``[T, J + E, 3]``.
    """
    rot, trans = local_transforms(motion, frames)
    world_r, world_t = [], []
    for j, p in enumerate(motion.parents):
        if p < 0:
            world_r.append(rot[:, j])
            world_t.append(trans[:, j])
        else:
            world_r.append(world_r[p] @ rot[:, j])
            world_t.append(world_t[p] + np.einsum("tab,tb->ta", world_r[p], trans[:, j]))
    pos = np.stack(world_t, axis=1)
    if end_sites and motion.end_sites:
        ends = [
            world_t[j] + np.einsum("tab,b->ta", world_r[j], off)
            for j, off in sorted(motion.end_sites.items())
        ]
        pos = np.concatenate([pos, np.stack(ends, axis=1)], axis=1)
    return pos * scale


def format_bvh(motion: BVHMotion, precision: int = 6) -> str:
    """BVH text for ``motion`` (the inverse of :func:`parse_bvh`)."""
    children: dict[int, list[int]] = {j: [] for j in range(len(motion.joint_names))}
    for j, p in enumerate(motion.parents):
        if p >= 0:
            children[p].append(j)
    fmt = f"{{:.{precision}f}}"
    lines = ["HIERARCHY"]

    def joint(j: int, depth: int) -> None:
        pad = "\t" * depth
        kind = "ROOT" if motion.parents[j] < 0 else "JOINT"
        lines.append(f"{pad}{kind} {motion.joint_names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(fmt.format(v) for v in motion.offsets[j]))
        if motion.channels[j]:
            lines.append(
                f"{pad}\tCHANNELS {len(motion.channels[j])} " + " ".join(motion.channels[j])
            )
        for c in children[j]:
            joint(c, depth + 1)
        if j in motion.end_sites:
            end = " ".join(fmt.format(v) for v in motion.end_sites[j])
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {end}", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    joint(0, 0)
    lines += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {motion.frame_time:.7f}"]
    lines += [" ".join(fmt.format(v) for v in row) for row in motion.motion]
    return "\n".join(lines) + "\n"


def write_bvh(motion: BVHMotion, path, precision: int = 6) -> Path:
    """Write ``motion`` as a BVH file, atomically."""
    with atomic_open(path, "w") as fh:
        fh.write(format_bvh(motion, precision))
    return Path(path)
