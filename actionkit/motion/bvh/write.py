"""The BVH writer: :func:`validate_bvh_motion` checks every field of a :class:`BVHMotion`
against the reader's limits (writable names, one root in depth-first pre-order, distinct
channels, finite bounded values), and :func:`format_bvh` / :func:`write_bvh` print what it
accepts so that it reads back. Refusals are :class:`BVHError` naming the field. The limits
are read from :mod:`actionkit.motion.bvh` at call time."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..._io import atomic_open
from .. import bvh  # the limits, read at call time: a user (or a test) may change them
from .motion import CHANNEL_NAMES, BVHError, BVHMotion
from .read import _show, _value_range


def _field_error(field: str, expected: str, got) -> BVHError:
    return BVHError(f"{field}: expected {expected}, got {got}")


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def _name_problem(name) -> str | None:
    """Why the writer cannot write ``name`` as one token the reader reads back, or None.

    Latin-1 (the file encoding) without whitespace or braces: any name read from a file.
    """
    if not isinstance(name, str):
        return f"{_brief(name)} ({type(name).__name__})"
    if not name:
        return "an empty name"
    for ch in name:
        if ch.isspace() or ch in "{}" or ord(ch) > 0xFF:
            return f"{_show(name)}, which has {ch!r}"
    return None


def _check_names(names) -> int:
    """``joint_names``: 1 to MAX_JOINTS distinct writable names; returns ``J``."""
    if not isinstance(names, (tuple, list)):
        raise _field_error("joint_names", "a tuple of str", type(names).__name__)
    if not 1 <= len(names) <= bvh.MAX_JOINTS:
        raise _field_error("joint_names", f"1 to {bvh.MAX_JOINTS} joints (MAX_JOINTS)", len(names))
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        problem = _name_problem(name)
        if problem:
            raise _field_error(
                f"joint_names[{j}]", "Latin-1 text without whitespace or braces", problem
            )
        if name in seen:
            raise _field_error(f"joint_names[{j}]", "distinct names",
                               f"{_show(name)} again (also joint_names[{seen[name]}])")  # fmt: skip
        seen[name] = j
    return len(names)


def _check_parents(parents, num_joints: int) -> None:
    """One root first, then each joint's parent is the joint before it or one of that joint's
    ancestors: the depth-first pre-order the writer emits, so the columns come back in order."""
    if not isinstance(parents, (tuple, list)) or len(parents) != num_joints:
        got = len(parents) if isinstance(parents, (tuple, list)) else type(parents).__name__
        raise _field_error("parents", f"{num_joints} parent indices (one per joint)", got)
    if not _is_int(parents[0]) or parents[0] != -1:
        raise _field_error("parents[0]", "-1 (the root comes first)", _brief(parents[0]))
    path = [0]  # the root ... the previous joint
    for j in range(1, num_joints):
        p = parents[j]
        if not _is_int(p) or not 0 <= p < j:
            why = "one root per file" if _is_int(p) and p == -1 else "parents before children"
            raise _field_error(f"parents[{j}]", f"a joint index from 0 to {j - 1} ({why})",
                               _brief(p))  # fmt: skip
        while path[-1] != p:
            path.pop()
            if not path:
                raise _field_error(
                    f"parents[{j}]",
                    f"joint {j - 1} or one of its ancestors (depth-first pre-order, the order "
                    "the writer writes)",
                    int(p),
                )
        path.append(j)


def _check_channels(channels, num_joints: int) -> int:
    """Per joint a tuple of distinct CHANNEL_NAMES, at least one in all; returns ``C``."""
    if not isinstance(channels, (tuple, list)) or len(channels) != num_joints:
        got = len(channels) if isinstance(channels, (tuple, list)) else type(channels).__name__
        raise _field_error("channels", f"{num_joints} tuples of channel names (one per joint)",
                           got)  # fmt: skip
    for j, chans in enumerate(channels):
        if not isinstance(chans, (tuple, list)):
            raise _field_error(f"channels[{j}]", "a tuple of channel names", _brief(chans))
        for name in chans:
            if name not in CHANNEL_NAMES:
                raise _field_error(f"channels[{j}]", f"names from {', '.join(CHANNEL_NAMES)}",
                                   _brief(name))  # fmt: skip
        if len(set(chans)) != len(chans):
            raise _field_error(f"channels[{j}]", "distinct channel names", tuple(chans))
    total = sum(len(c) for c in channels)
    if total == 0:
        raise _field_error("channels", "at least one channel", "none")
    return total


def _brief(x) -> str:
    """``repr(x)``, cut short for a message."""
    r = repr(x)
    return r if len(r) <= 60 else f"{r[:60]}... ({len(r)} characters)"


def _real_array(field: str, value, shape: tuple) -> np.ndarray:
    """``value`` as an array of real numbers of ``shape`` (None: any size); not copied."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as err:  # ragged lists
        got = f"{type(value).__name__} ({err})"
        raise _field_error(field, f"an array of shape {shape}", got) from None
    if a.dtype.kind not in "iuf":
        raise _field_error(field, "real numbers", f"dtype {a.dtype}")
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise _field_error(field, f"shape {shape}".replace("None", "T"), a.shape)
    return a


def _bounded(field: str, a: np.ndarray) -> np.ndarray:
    """``a`` as float64, every entry finite and within MAX_ABS_VALUE."""
    a = a.astype(np.float64)
    bad = ~(np.abs(a) <= bvh.MAX_ABS_VALUE)  # NaN fails too
    if bad.any():
        index = tuple(int(i) for i in np.unravel_index(int(np.flatnonzero(bad)[0]), a.shape))
        raise _field_error(f"{field}[{', '.join(map(str, index))}]",
                           f"a finite value {_value_range()}", a[index])  # fmt: skip
    return a


def _check_end_sites(end_sites, num_joints: int) -> dict[int, np.ndarray]:
    """Joint index -> ``[3]`` offset, within MAX_ABS_VALUE."""
    if not isinstance(end_sites, dict):
        raise _field_error("end_sites", "a dict joint index -> [3] offset",
                           type(end_sites).__name__)  # fmt: skip
    out = {}
    for j, offset in end_sites.items():
        if not _is_int(j) or not 0 <= j < num_joints:
            raise _field_error("end_sites", f"joint indices from 0 to {num_joints - 1} as keys",
                               _brief(j))  # fmt: skip
        out[int(j)] = _bounded(f"end_sites[{j}]", _real_array(f"end_sites[{j}]", offset, (3,)))
    return out


def _check_frame_time(frame_time) -> float:
    if not (_is_int(frame_time) or isinstance(frame_time, (float, np.floating))):
        raise _field_error("frame_time", "a number of seconds", _brief(frame_time))
    try:
        t = float(frame_time)
    except OverflowError:  # an int beyond float
        t = math.inf
    if not bvh.MIN_FRAME_TIME <= t <= bvh.MAX_FRAME_TIME:  # NaN fails too
        raise _field_error(
            "frame_time",
            f"seconds from {bvh.MIN_FRAME_TIME:g} to {bvh.MAX_FRAME_TIME:g} (MIN_FRAME_TIME, "
            "MAX_FRAME_TIME)",
            _brief(frame_time),
        )
    return t


def _check_motion(motion, num_channels: int, num_joints: int) -> np.ndarray:
    """``[T, C]`` values with 1 <= T <= MAX_FRAMES, within MAX_VALUES and MAX_ABS_VALUE."""
    values = _real_array("motion", motion, (None, num_channels))
    num_frames = values.shape[0]
    if not 1 <= num_frames <= bvh.MAX_FRAMES:
        raise _field_error("motion", f"1 to {bvh.MAX_FRAMES} frames (MAX_FRAMES)", num_frames)
    for what, count in (("channels", num_channels), ("joints", num_joints)):
        if num_frames * count > bvh.MAX_VALUES:  # before the float64 copy
            raise _field_error("motion", f"frames x {what} <= {bvh.MAX_VALUES} (MAX_VALUES)",
                               f"{num_frames} x {count}")  # fmt: skip
    return _bounded("motion", values)


@dataclasses.dataclass(frozen=True)
class _Checked:
    """The fields of a valid BVHMotion, normalised (float64 arrays, int keys)."""

    names: tuple
    parents: tuple
    offsets: np.ndarray
    channels: tuple
    end_sites: dict
    frame_time: float
    motion: np.ndarray


def _checked(motion: BVHMotion) -> _Checked:
    if not isinstance(motion, BVHMotion):
        raise _field_error("motion", "a BVHMotion", type(motion).__name__)
    num_joints = _check_names(motion.joint_names)
    _check_parents(motion.parents, num_joints)
    num_channels = _check_channels(motion.channels, num_joints)
    return _Checked(
        names=tuple(motion.joint_names),
        parents=tuple(int(p) for p in motion.parents),
        offsets=_bounded("offsets", _real_array("offsets", motion.offsets, (num_joints, 3))),
        channels=tuple(tuple(c) for c in motion.channels),
        end_sites=_check_end_sites(motion.end_sites, num_joints),
        frame_time=_check_frame_time(motion.frame_time),
        motion=_check_motion(motion.motion, num_channels, num_joints),
    )


def validate_bvh_motion(motion: BVHMotion) -> None:
    """Check that the writer can write ``motion`` and that it reads back the same.

    Raises :class:`BVHError` naming the field, what was expected and what was received:
    names (Latin-1, no whitespace or braces, distinct), parents (one root, in
    depth-first pre-order), channels (distinct CHANNEL_NAMES, at least one), ``[J, 3]`` offsets,
    End Sites on joints, a frame time and ``[T, C]`` values within the reader's limits.
    """
    _checked(motion)


def _hierarchy_lines(m: _Checked, fmt) -> list[str]:
    """The HIERARCHY block, written with a stack of open joints (the order is pre-order)."""
    lines = ["HIERARCHY"]

    def close(j: int, depth: int) -> None:  # the End Site goes after the children
        pad = "\t" * depth
        if j in m.end_sites:
            end = " ".join(map(fmt, m.end_sites[j].tolist()))
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {end}", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    open_joints: list[int] = []
    for j, parent in enumerate(m.parents):
        while open_joints and open_joints[-1] != parent:
            close(open_joints.pop(), len(open_joints))
        pad = "\t" * len(open_joints)
        lines.append(f"{pad}{'ROOT' if parent < 0 else 'JOINT'} {m.names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(map(fmt, m.offsets[j].tolist())))
        if m.channels[j]:
            lines.append(f"{pad}\tCHANNELS {len(m.channels[j])} " + " ".join(m.channels[j]))
        open_joints.append(j)
    while open_joints:
        close(open_joints.pop(), len(open_joints))
    return lines


def format_bvh(motion: BVHMotion, precision: int = 6) -> str:
    """BVH text for ``motion`` (the inverse of :func:`parse_bvh`).

    Offsets and values are printed with ``precision`` decimals (0 to MAX_PRECISION), the frame
    time exactly (the shortest decimal that reads back the same float). Raises
    :class:`BVHError` naming the field when :func:`validate_bvh_motion` refuses ``motion``.
    """
    if not _is_int(precision) or not 0 <= precision <= bvh.MAX_PRECISION:
        raise _field_error("precision", f"an integer from 0 to {bvh.MAX_PRECISION} (MAX_PRECISION)",
                           _brief(precision))  # fmt: skip
    m = _checked(motion)
    fmt = f"{{:.{int(precision)}f}}".format
    frame_time = np.format_float_positional(m.frame_time, unique=True, trim="-")
    lines = _hierarchy_lines(m, fmt)
    lines += ["MOTION", f"Frames: {m.motion.shape[0]}", f"Frame Time: {frame_time}"]
    lines += [" ".join(map(fmt, row)) for row in m.motion.tolist()]
    text = "\n".join(lines) + "\n"
    if len(text) > bvh.MAX_FILE_BYTES:  # long names can get there
        raise _field_error("motion", f"a BVH text of at most {bvh.MAX_FILE_BYTES} characters "
                           "(MAX_FILE_BYTES)", len(text))  # fmt: skip
    return text


def write_bvh(motion: BVHMotion, path, precision: int = 6) -> Path:
    """Write ``motion`` as a BVH file, atomically; see :func:`format_bvh`.

    The motion is checked before the file is touched; the text is Latin-1, as it is read.
    """
    text = format_bvh(motion, precision)
    with atomic_open(path, "w", encoding="latin-1") as fh:
        fh.write(text)
    return Path(path)
