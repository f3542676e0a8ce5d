"""The BVH reader: a tokenizer that walks the text without building a token list (every
token with its line number), the HIERARCHY parsed with an explicit stack (no recursion),
the MOTION header checked against the limits before any value is read, and the values
counted and parsed line by line in bounded pieces. :func:`parse_bvh` and :func:`read_bvh`
return a :class:`BVHMotion` or raise a :class:`BVHError` naming the file, line and what was
expected. The limits are read from :mod:`actionkit.motion.bvh` at call time."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from .. import bvh  # the limits, read at call time: a user (or a test) may change them
from .motion import CHANNEL_NAMES, BVHError, BVHMotion

_TOKEN = re.compile(r"\S+")
_SPACE = re.compile(r"\s")
# what str.splitlines() breaks at, so line numbers are the ones an editor shows
_BREAKS = "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"
_LINE = re.compile(f"[^{_BREAKS}]*(?:\r\n|[{_BREAKS}])?")
_PIECE_CHARS = 2**20  # motion lines longer than this are split (at whitespace) into pieces


def _show(token: str) -> str:
    """``token`` quoted for a message; a long one (binary garbage, a line without spaces) cut."""
    if len(token) <= 40:
        return repr(token)
    return f"{token[:40]!r}... ({len(token)} characters)"


def _count_breaks(text: str, start: int, end: int) -> int:
    """Line breaks in ``text[start:end]`` (``\\r\\n`` counts once, as in str.splitlines)."""
    if start == end:  # the usual case: a token at the start of a line
        return 0
    return sum(text.count(b, start, end) for b in _BREAKS) - text.count("\r\n", start, end)


def _value_range() -> str:
    return f"from {-bvh.MAX_ABS_VALUE:g} to {bvh.MAX_ABS_VALUE:g} (MAX_ABS_VALUE)"


class _Tokens:
    """The whitespace tokens of a BVH text, one at a time, with their line numbers.

    No token list is built, so a huge or hostile file costs no memory before a limit stops it.
    """

    def __init__(self, text: str, path: str):
        self.text, self.path = text, path
        self.end = 0  # text offset just past the last token taken
        self.end_line = 1  # the line of that token
        self._scan()

    def _scan(self) -> None:
        m = _TOKEN.search(self.text, self.end)
        if m is None:
            self._next = None
        else:
            line = self.end_line + _count_breaks(self.text, self.end, m.start())
            self._next = (m.group(), line, m.end())

    def error(self, expected: str, got: tuple[str, int] | None = None) -> BVHError:
        if got is None:
            got = self._next[:2] if self._next else ("end of file", self.end_line)
        token, line = got
        return BVHError(f"{self.path}, line {line}: expected {expected}, got {_show(token)}")

    def peek(self) -> str | None:
        return self._next[0] if self._next else None

    def take(self, expected: str) -> tuple[str, int]:
        """The next token and its line; ``expected`` says what, for the end-of-file error."""
        if self._next is None:
            raise self.error(expected)
        token, line, self.end = self._next
        self.end_line = line
        self._scan()
        return token, line

    def expect(self, word: str) -> int:
        token, line = self.take(repr(word))
        if token != word:
            raise self.error(repr(word), (token, line))
        return line

    def number(self, what: str, low: float, high: float, limit: str) -> float:
        """A float in ``[low, high]``; ``limit`` describes the range for the message."""
        token, line = self.take(what)
        try:
            value = float(token)
        except ValueError:
            raise self.error(what, (token, line)) from None
        if not low <= value <= high:  # NaN fails too
            raise self.error(f"{what} {limit}", (token, line))
        return value

    def offset(self, what: str) -> np.ndarray:
        """Three floats within MAX_ABS_VALUE: ``[3]``."""
        return np.array([self.number(what, -bvh.MAX_ABS_VALUE, bvh.MAX_ABS_VALUE, _value_range())
                         for _ in range(3)])  # fmt: skip

    def integer(self, what: str, low: int, high: int, limit: str = "") -> int:
        """A decimal integer in ``[low, high]`` (no sign); ``limit`` names the constant."""
        token, line = self.take(what)
        digits = token.lstrip("0") or "0"
        # the length test before int(): int() refuses a 5000-digit string, and is slow on one
        ok = re.fullmatch(r"[0-9]+", token) and len(digits) <= 18 and low <= int(digits) <= high
        if not ok:
            raise self.error(f"{what} (an integer from {low} to {high}{limit})", (token, line))
        return int(digits)


@dataclasses.dataclass
class _Tree:
    """The HIERARCHY as it is read: per joint its name, parent, offset and channels."""

    names: list = dataclasses.field(default_factory=list)
    lines: dict = dataclasses.field(default_factory=dict)  # name -> line it is declared on
    parents: list = dataclasses.field(default_factory=list)
    offsets: list = dataclasses.field(default_factory=list)
    channels: list = dataclasses.field(default_factory=list)
    end_sites: dict = dataclasses.field(default_factory=dict)

    @property
    def num_channels(self) -> int:
        return sum(len(c) for c in self.channels)


def _parse_hierarchy(tokens: _Tokens) -> _Tree:
    """``HIERARCHY ROOT ...`` up to the root's closing brace, with a stack of open joints."""
    tree = _Tree()
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    open_joints = [_parse_joint_head(tokens, tree, parent=-1)]
    while open_joints:
        token = tokens.peek()
        if token == "JOINT":
            tokens.take("'JOINT'")
            open_joints.append(_parse_joint_head(tokens, tree, parent=open_joints[-1]))
        elif token == "End":
            _parse_end_site(tokens, tree, open_joints[-1])
        elif token == "}":
            tokens.take("'}'")
            open_joints.pop()
        else:
            raise tokens.error("'JOINT', 'End Site' or '}'")
    if tokens.peek() == "ROOT":
        raise tokens.error("'MOTION' (one ROOT per file)")
    if tree.num_channels == 0:
        raise BVHError(
            f"{tokens.path}: expected at least one channel (a CHANNELS line in the HIERARCHY), "
            f"got 0 channels in {len(tree.names)} joints"
        )
    return tree


def _parse_joint_head(tokens: _Tokens, tree: _Tree, parent: int) -> int:
    """``name { OFFSET x y z [CHANNELS n ...]`` after ROOT or JOINT; returns the joint index."""
    name, line = tokens.take("a joint name")
    if len(tree.names) >= bvh.MAX_JOINTS:
        raise BVHError(
            f"{tokens.path}, line {line}: expected at most {bvh.MAX_JOINTS} joints (MAX_JOINTS), "
            f"got more (joint {_show(name)} is number {len(tree.names) + 1})"
        )
    if "{" in name or "}" in name:
        raise tokens.error("a joint name (without braces)", (name, line))
    if name in tree.lines:
        raise BVHError(
            f"{tokens.path}, line {line}: expected distinct joint names, got {_show(name)} "
            f"again (first on line {tree.lines[name]})"
        )
    tree.lines[name] = line
    tree.names.append(name)
    tree.parents.append(parent)
    tokens.expect("{")
    tokens.expect("OFFSET")
    tree.offsets.append(tokens.offset("an OFFSET value"))
    tree.channels.append(_parse_channels(tokens) if tokens.peek() == "CHANNELS" else ())
    return len(tree.names) - 1


def _parse_channels(tokens: _Tokens) -> tuple[str, ...]:
    """``CHANNELS n name...``: at most 6, each one of CHANNEL_NAMES, all distinct."""
    tokens.take("'CHANNELS'")
    count = tokens.integer("a channel count", 0, len(CHANNEL_NAMES))
    channels = []
    for _ in range(count):
        token, line = tokens.take("a channel name")
        if token not in CHANNEL_NAMES:
            raise tokens.error(f"one of {', '.join(CHANNEL_NAMES)}", (token, line))
        channels.append(token)
    if len(set(channels)) != len(channels):
        raise tokens.error("distinct channel names", (" ".join(channels), line))
    return tuple(channels)


def _parse_end_site(tokens: _Tokens, tree: _Tree, joint: int) -> None:
    """``End Site { OFFSET x y z }`` inside ``joint``."""
    _, line = tokens.take("'End'")
    tokens.expect("Site")
    if joint in tree.end_sites:
        raise BVHError(
            f"{tokens.path}, line {line}: expected at most one End Site per joint, got a second "
            f"in {_show(tree.names[joint])}"
        )
    tokens.expect("{")
    tokens.expect("OFFSET")
    tree.end_sites[joint] = tokens.offset("an End Site OFFSET value")
    tokens.expect("}")


def _parse_motion_header(tokens: _Tokens, tree: _Tree) -> tuple[int, float]:
    """``MOTION Frames: T Frame Time: t``; checks T against the limits before any value is read."""
    tokens.expect("MOTION")
    tokens.expect("Frames:")
    num_frames = tokens.integer("a frame count", 1, bvh.MAX_FRAMES, ", MAX_FRAMES")
    for what, count in (("channels", tree.num_channels), ("joints", len(tree.names))):
        if num_frames * count > bvh.MAX_VALUES:
            raise BVHError(
                f"{tokens.path}, line {tokens.end_line}: expected frames x {what} <= "
                f"{bvh.MAX_VALUES} (MAX_VALUES), got {num_frames} x {count} = {num_frames * count}"
            )
    tokens.expect("Frame")
    tokens.expect("Time:")
    limit = (
        f"from {bvh.MIN_FRAME_TIME:g} to {bvh.MAX_FRAME_TIME:g} s (MIN_FRAME_TIME, MAX_FRAME_TIME)"
    )
    frame_time = tokens.number(
        "a positive frame time", bvh.MIN_FRAME_TIME, bvh.MAX_FRAME_TIME, limit
    )
    return num_frames, frame_time


def _pieces(text: str, pos: int, line: int):
    """``(line number, text)`` for each line with tokens in ``text`` from offset ``pos``
    (which is on ``line``).

    Blank lines are skipped at C speed (a file of a billion newlines is no hang). A line
    longer than ``_PIECE_CHARS`` comes in several pieces, cut at whitespace (so no token is
    cut), which keeps ``piece.split()`` small on a file that is one enormous line.
    """
    while (token := _TOKEN.search(text, pos)) is not None:
        line += _count_breaks(text, pos, token.start())
        pos = token.start()
        end = _LINE.match(text, pos).end()  # the rest of the line, its break included
        while end - pos > _PIECE_CHARS:
            cut = _SPACE.search(text, pos + _PIECE_CHARS, end)
            if cut is None:
                break
            yield line, text[pos : cut.start()]
            pos = cut.end()
        yield line, text[pos:end]
        pos, line = end, line + 1


def _line_counts(text: str, pos: int, line: int):
    """``(line number, number of tokens)`` for the lines with tokens from ``pos``."""
    current, count = line, 0
    for n, piece in _pieces(text, pos, line):
        if n != current:
            if count:
                yield current, count
            current, count = n, 0
        count += len(piece.split())
    if count:
        yield current, count


def _check_value_count(tokens: _Tokens, num_frames: int, num_channels: int) -> None:
    """The values after the frame time number exactly ``T * C``; else name a wrong line.

    Stops at the line that goes past ``T * C`` values, so the work is bounded by the header.
    """
    expected, total, frame_lines, first_bad = num_frames * num_channels, 0, 0, None
    for line, count in _line_counts(tokens.text, tokens.end, tokens.end_line):
        total += count
        frame_lines += 1
        if count != num_channels and first_bad is None:
            first_bad = (line, count)
        if total > expected:
            break
    if total == expected:
        return
    if first_bad is not None:
        line, count = first_bad
        raise BVHError(
            f"{tokens.path}, line {line}: expected {num_channels} channel values per frame, "
            f"got {count}"
        )
    if total > expected:
        raise BVHError(f"{tokens.path}, line {line}: expected {num_frames} frames (header "
                       f"'Frames:'), got more (this is frame {frame_lines})")  # fmt: skip
    raise BVHError(
        f"{tokens.path}: expected {num_frames} frames (header 'Frames:'), "
        f"got {frame_lines} frame lines"
    )


def _parse_values(tokens: _Tokens, num_frames: int, num_channels: int) -> np.ndarray:
    """The ``[T, C]`` channel values after the frame time, finite and within MAX_ABS_VALUE."""
    _check_value_count(tokens, num_frames, num_channels)
    values = np.empty(num_frames * num_channels, np.float64)
    k = 0
    for line, piece in _pieces(tokens.text, tokens.end, tokens.end_line):
        row = piece.split()
        try:
            values[k : k + len(row)] = [float(t) for t in row]
        except ValueError:
            bad = next(t for t in row if not _is_number(t))
            raise BVHError(
                f"{tokens.path}, line {line}: expected a channel value, got {_show(bad)}"
            ) from None
        k += len(row)
    bad = ~(np.abs(values) <= bvh.MAX_ABS_VALUE)  # NaN fails too
    if bad.any():
        line, token = _locate(tokens, int(np.flatnonzero(bad)[0]))
        raise BVHError(f"{tokens.path}, line {line}: expected finite channel values "
                       f"{_value_range()}, got {_show(token)}")  # fmt: skip
    return values.reshape(num_frames, num_channels)


def _locate(tokens: _Tokens, index: int) -> tuple[int, str]:
    """The line and the token of value number ``index`` after the frame time."""
    for line, piece in _pieces(tokens.text, tokens.end, tokens.end_line):
        row = piece.split()
        if index < len(row):
            return line, row[index]
        index -= len(row)
    raise AssertionError("a value index past the values counted")


def parse_bvh(text: str, path: str = "<string>") -> BVHMotion:
    """Parse BVH text; see :func:`read_bvh`. ``path`` names the source in error messages."""
    if not isinstance(text, str):
        raise BVHError(f"{path}: expected BVH text (str), got {type(text).__name__}")
    if len(text) > bvh.MAX_FILE_BYTES:
        raise BVHError(
            f"{path}: expected at most {bvh.MAX_FILE_BYTES} characters (MAX_FILE_BYTES), "
            f"got {len(text)}"
        )
    tokens = _Tokens(text, path)
    tree = _parse_hierarchy(tokens)
    num_frames, frame_time = _parse_motion_header(tokens, tree)
    motion = _parse_values(tokens, num_frames, tree.num_channels)
    return BVHMotion(
        joint_names=tuple(tree.names),
        parents=tuple(tree.parents),
        offsets=np.array(tree.offsets, np.float64),
        channels=tuple(tree.channels),
        end_sites=tree.end_sites,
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
    """Read a BVH file (bytes as Latin-1, so any byte is a character).

    Raises :class:`BVHError` naming the file, the line and what was expected on malformed
    input, and the limit (see the module docstring) on a file too big to be a motion.
    """
    path = Path(path)
    size = path.stat().st_size
    if size > bvh.MAX_FILE_BYTES:
        raise BVHError(f"{path}: expected at most {bvh.MAX_FILE_BYTES} bytes (MAX_FILE_BYTES), "
                       f"got {size}")  # fmt: skip
    with open(path, "rb") as fh:
        data = fh.read(bvh.MAX_FILE_BYTES + 1)  # bounded even for a device or a growing file
    return parse_bvh(data.decode("latin-1"), str(path))
