"""Hostile BVH files and motions: each is refused with a clear BVHError, or reads back as written.

The corpus is built here: nesting far deeper than the recursion limit, huge frame, channel and
value counts, tiny and huge frame times, huge offsets and values, duplicate names, too many
joints, oversized files, binary garbage, a file that is one enormous line, and motions the
writer must refuse (unwritable names, non-finite values, wrong widths, two roots, joints out
of depth-first order, bad channels, end sites and frame times). Anything that could crash,
hang or allocate what the file declares runs in a subprocess (``tests/isolation.py``), so a
crash fails its test instead of the run. Round trips are checked for random valid motions.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from isolation import run_isolated
from numerics import assert_near
from test_bvh import GOOD  # a root with three channels and an End Site; lines refer to it

from actionkit.motion import bvh
from actionkit.motion.bvh import (
    BVHError,
    BVHMotion,
    bvh_positions,
    format_bvh,
    parse_bvh,
    read_bvh,
    write_bvh,
)

EPS = float(np.finfo(np.float64).eps)


def chain_text(depth: int, frames: int = 1) -> str:
    """A chain of ``depth`` joints, each with one Xrotation channel (no indentation)."""
    head = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 1 Xrotation"]
    for k in range(1, depth):
        head += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 1 Xrotation"]
    rows = [" ".join(["1"] * depth)] * frames
    return "\n".join(head + ["}"] * depth + ["MOTION", f"Frames: {frames}", "Frame Time: 0.01"]
                     + rows) + "\n"  # fmt: skip


def flat_text(num_joints: int, channels=("CHANNELS 1 Xrotation",), frames: str = "1",
              rows: str = "0") -> str:  # fmt: skip
    """A root and ``num_joints - 1`` children; joint ``k`` has the CHANNELS line ``channels[k]``
    (none past the end)."""
    lines = [*channels, *[""] * num_joints]
    head = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", lines[0]]
    for k in range(1, num_joints):
        head += [f"JOINT c{k}", "{", "OFFSET 0 1 0", lines[k], "}"]
    return "\n".join(head + ["}", "MOTION", f"Frames: {frames}", "Frame Time: 0.01", rows]) + "\n"


def small_motion(num_frames: int = 3) -> BVHMotion:
    """A 4-joint motion (root, a, b under a, c under a) with an End Site on b."""
    channels = (
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
        ("Yrotation", "Zrotation", "Xrotation"),
        ("Xrotation", "Yrotation"),
        ("Zrotation", "Xposition"),
    )
    values = np.linspace(-90, 90, num_frames * 13).reshape(num_frames, 13)
    return BVHMotion(
        joint_names=("root", "a", "b", "c"),
        parents=(-1, 0, 1, 1),
        offsets=np.array([[0.0, 0, 0], [0, 1.5, 0], [0.25, 0.5, -1], [0, -2, 0.5]]),
        channels=channels,
        end_sites={2: np.array([0.0, 0.0, 1.0])},
        frame_time=1 / 30,
        motion=values,
    )


def isolated_parse(path, timeout: float = 60.0, memory_gib: float = 1.0, after: str = ""):
    """``read_bvh(path)`` (then ``after``, with the result as ``m``) in a fresh interpreter."""
    snippet = f"from actionkit.motion.bvh import *\nm = read_bvh({str(path)!r})\n{after}"
    return run_isolated(snippet, timeout=timeout, memory_gib=memory_gib)


def assert_refused_here(text: str, *fragments: str, path: str = "x.bvh") -> BVHError:
    with pytest.raises(BVHError) as info:
        parse_bvh(text, path)
    message = str(info.value)
    for fragment in (path, *fragments):
        assert fragment in message, f"message lacks {fragment!r}: {message}"
    return info.value


# ---------------------------------------------------------------------------------------------
# the limits


def test_limits_are_documented_module_constants():
    limits = {
        "MAX_FILE_BYTES": 256 * 2**20, "MAX_JOINTS": 1024, "MAX_FRAMES": 10**6,
        "MAX_VALUES": 10**7, "MAX_ABS_VALUE": 1e6, "MIN_FRAME_TIME": 1e-5, "MAX_FRAME_TIME": 1e3,
    }  # fmt: skip
    for name, value in limits.items():
        assert getattr(bvh, name) == value and name in bvh.__doc__, name
    # the writer's widest output (10**7 values of 22 characters) fits the reader's file limit
    assert bvh.MAX_VALUES * (len("-1000000.") + bvh.MAX_PRECISION + 1) < bvh.MAX_FILE_BYTES


# ---------------------------------------------------------------------------------------------
# the hierarchy


def test_nesting_deeper_than_the_recursion_limit_is_refused_by_the_joint_limit(tmp_path):
    depth = 5000
    assert depth > sys.getrecursionlimit() and depth > bvh.MAX_JOINTS
    path = tmp_path / "deep.bvh"
    path.write_text(chain_text(depth))
    outcome = isolated_parse(path, timeout=60)
    line = 6 + 4 * (bvh.MAX_JOINTS - 1)  # 5 root lines, 4 a joint: joint number MAX_JOINTS + 1
    outcome.assert_refused("BVHError", str(path), f"line {line}:", "at most 1024 joints",
                           "(MAX_JOINTS)")  # fmt: skip


def test_a_chain_of_max_joints_reads_runs_and_writes_back(tmp_path):
    # deeper than the recursion limit, within the joint limit: parser and writer use no recursion
    depth = bvh.MAX_JOINTS
    assert depth > sys.getrecursionlimit()
    path = tmp_path / "chain.bvh"
    path.write_text(chain_text(depth, frames=2))
    check = f"""
import numpy as np
assert len(m.joint_names) == {depth} and m.parents[-1] == {depth - 2}
pos = bvh_positions(m)
assert pos.shape == (2, {depth}, 3) and np.all(np.isfinite(pos))
back = parse_bvh(format_bvh(m))
assert back.parents == m.parents and back.joint_names == m.joint_names
assert np.array_equal(back.motion, m.motion)
"""
    outcome = isolated_parse(path, timeout=90, after=check)
    assert not outcome.crashed and outcome.raised is None, outcome.describe()


def test_too_many_joints_are_refused():
    parse_bvh(flat_text(bvh.MAX_JOINTS))  # at the limit is fine
    assert_refused_here(flat_text(bvh.MAX_JOINTS + 1), "at most 1024 joints", "(MAX_JOINTS)",
                        f"line {6 + 5 * (bvh.MAX_JOINTS - 1)}:", "'c1024'")  # fmt: skip


def test_duplicate_joint_names_name_both_lines():
    text = GOOD.replace(" End Site\n {\n  OFFSET 0 1 0\n }", " JOINT r\n {\n  OFFSET 0 1 0\n }")
    assert_refused_here(text, "line 6:", "distinct joint names", "'r' again", "first on line 2")


@pytest.mark.parametrize(
    "count", ["7 Xposition Yposition Zposition Xrotation Yrotation Zrotation Xposition",
              "1000000000", "-3", "+3", "9" * 5000],
)  # fmt: skip
def test_channel_counts_outside_0_to_6_are_refused(tmp_path, count):
    path = tmp_path / "channels.bvh"
    path.write_text(GOOD.replace("CHANNELS 3 Xposition Yposition Zrotation", f"CHANNELS {count}"))
    outcome = isolated_parse(path, timeout=30)
    outcome.assert_refused("BVHError", str(path), "line 5:",
                           "expected a channel count (an integer from 0 to 6)")  # fmt: skip


def test_a_second_end_site_in_one_joint_is_refused():
    end = " End Site\n {\n  OFFSET 0 1 0\n }\n"
    text = GOOD.replace(end, end + end.replace("0 1 0", "0 2 0"))
    assert_refused_here(text, "line 10:", "at most one End Site per joint", "in 'r'")


def test_a_brace_is_not_a_joint_name():
    text = GOOD.replace(" End Site\n {\n  OFFSET 0 1 0\n }", " JOINT\n {\n  OFFSET 0 1 0\n }")
    assert_refused_here(text, "line 7:", "expected a joint name (without braces), got '{'")


# ---------------------------------------------------------------------------------------------
# the motion header and values


def test_a_huge_frame_count_without_channels_is_refused(tmp_path):
    path = tmp_path / "nochannels.bvh"
    path.write_text(flat_text(3, channels=(), frames="1000000000000", rows=""))
    outcome = isolated_parse(path, timeout=30, after="bvh_positions(m)")
    outcome.assert_refused("BVHError", str(path), "expected at least one channel", "got 0")


@pytest.mark.parametrize(
    "frames", ["1000000000000", "1000001", "0", "+2", "-2", "2.0", "9" * 5000]
)  # fmt: skip
def test_frame_counts_outside_1_to_max_frames_are_refused(tmp_path, frames):
    path = tmp_path / "frames.bvh"
    path.write_text(GOOD.replace("Frames: 2", f"Frames: {frames}"))
    outcome = isolated_parse(path, timeout=30)
    expected = "expected a frame count (an integer from 1 to 1000000, MAX_FRAMES)"
    outcome.assert_refused("BVHError", str(path), "line 12:", expected)


@pytest.mark.parametrize(
    "joints, channels, what",
    [(4, ["CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation"]
      + ["CHANNELS 2 Xrotation Yrotation"] * 3, "channels"),
     (11, ["CHANNELS 1 Xrotation"], "joints")],
)  # fmt: skip
def test_frames_times_channels_or_joints_over_max_values_are_refused_from_the_header(
    tmp_path, joints, channels, what
):
    # 10**6 frames are allowed, but not with 12 channels or 11 joints: refused from the header
    # (the file has one short frame line, which a reader counting values first would name)
    path = tmp_path / "values.bvh"
    path.write_text(flat_text(joints, channels, frames="1000000", rows="0"))
    got = "1000000 x 12" if what == "channels" else "1000000 x 11"
    outcome = isolated_parse(path, timeout=30)
    outcome.assert_refused("BVHError", str(path), f"expected frames x {what} <= 10000000",
                           "(MAX_VALUES)", got)  # fmt: skip


@pytest.mark.parametrize("frame_time", ["1e-320", "0.000001", "-0.1", "1e9", "nan", "inf"])
def test_frame_times_outside_the_limits_are_refused(frame_time):
    assert_refused_here(GOOD.replace("Frame Time: 0.1", f"Frame Time: {frame_time}"),
                        "line 13:", "from 1e-05 to 1000 s (MIN_FRAME_TIME, MAX_FRAME_TIME)",
                        f"got {frame_time!r}")  # fmt: skip


def test_frame_times_within_the_limits_read_and_write_back_exactly():
    for t in (bvh.MIN_FRAME_TIME, 1.2345678901e-5, 1 / 120, 1 / 30, 999.99999, bvh.MAX_FRAME_TIME):
        m = parse_bvh(GOOD.replace("Frame Time: 0.1", f"Frame Time: {t!r}"))
        assert m.frame_time == t and np.isfinite(m.fps)
        assert parse_bvh(format_bvh(m)).frame_time == t  # not just to 7 decimals


@pytest.mark.parametrize(
    "old, new, line, what",
    [
        (" OFFSET 0 0 0", " OFFSET 0 1e308 0", 4, "an OFFSET value"),
        (" OFFSET 0 0 0", " OFFSET 0 0 -1000000.5", 4, "an OFFSET value"),
        ("  OFFSET 0 1 0", "  OFFSET 0 1e308 0", 8, "an End Site OFFSET value"),
        ("  OFFSET 0 1 0", "  OFFSET 0 nan 0", 8, "an End Site OFFSET value"),
        ("1 1 10", "1 1e308 10", 15, "finite channel values"),
        ("1 1 10", "1 1 -1e7", 15, "finite channel values"),
        ("1 1 10", "1 1 inf", 15, "finite channel values"),
    ],
)
def test_offsets_and_values_beyond_max_abs_value_are_refused(old, new, line, what):
    assert_refused_here(GOOD.replace(old, new), f"line {line}:",
                        f"expected {what} from -1e+06 to 1e+06 (MAX_ABS_VALUE), got")  # fmt: skip


def test_at_max_abs_value_everywhere_forward_kinematics_stays_finite():
    big, depth = bvh.MAX_ABS_VALUE, 500
    text = chain_text(depth).replace("OFFSET 0 1 0", f"OFFSET {big} {-big} {big}")
    text = text.replace("CHANNELS 1 Xrotation", "CHANNELS 4 Xposition Yposition Zposition "
                        "Xrotation")  # fmt: skip
    text = text.replace(" ".join(["1"] * depth), " ".join([f"{big}"] * 4 * depth))
    pos = bvh_positions(parse_bvh(text))
    assert np.all(np.isfinite(pos))
    with pytest.raises(BVHError, match="MAX_ABS_VALUE"):
        over = float(np.nextafter(big, np.inf))
        parse_bvh(text.replace(f"OFFSET {big} ", f"OFFSET {over!r} ", 1))


# ---------------------------------------------------------------------------------------------
# big files and garbage


def test_a_file_over_max_file_bytes_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.bvh"
    with open(path, "wb") as fh:  # sparse: no disk, but the reader would see 256 MiB of NULs
        fh.truncate(bvh.MAX_FILE_BYTES + 1)
    outcome = isolated_parse(path, timeout=30, memory_gib=0.5)
    outcome.assert_refused("BVHError", str(path), f"expected at most {bvh.MAX_FILE_BYTES} bytes",
                           "(MAX_FILE_BYTES)", f"got {bvh.MAX_FILE_BYTES + 1}")  # fmt: skip


def test_text_over_max_file_bytes_is_refused_before_tokenizing(monkeypatch):
    monkeypatch.setattr(bvh, "MAX_FILE_BYTES", len(GOOD) - 1)
    assert_refused_here(GOOD, f"expected at most {len(GOOD) - 1} characters (MAX_FILE_BYTES)",
                        f"got {len(GOOD)}")  # fmt: skip


def test_binary_garbage_is_refused_with_a_short_message(tmp_path):
    rng = np.random.default_rng(7)
    noise = rng.integers(0, 256, 200_000, dtype=np.uint8).tobytes()
    solid = bytes(b for b in noise if not chr(b).isspace())  # one huge token
    cases = {
        "noise.bvh": noise,
        "solid.bvh": solid,
        "name.bvh": GOOD.encode().replace(b"ROOT r", b"ROOT " + solid),  # a 190 kB name
        "value.bvh": GOOD.encode().replace(b"1 1 10", b"1 1 " + solid),
        "utf16.bvh": GOOD.encode("utf-16"),
    }
    for name, data in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(BVHError) as info:
            read_bvh(path)
        message = str(info.value)
        assert str(path) in message and "expected" in message and len(message) < 400, message


def test_a_file_that_is_one_enormous_line_reads_in_bounded_memory(tmp_path):
    # 5 million values on one line: a token list would take a gigabyte, the limit is half that
    frames = 833_334
    head = GOOD.split("MOTION")[0].replace("CHANNELS 3 Xposition Yposition Zrotation",
                                           "CHANNELS 6 Xposition Yposition Zposition Zrotation "
                                           "Xrotation Yrotation").replace("\n", " ")  # fmt: skip
    text = f"{head} MOTION Frames: {frames} Frame Time: 0.01 " + "0.5 " * (6 * frames)
    (tmp_path / "line.bvh").write_text(text)
    (tmp_path / "short.bvh").write_text(text.replace(f"Frames: {frames}", "Frames: 2"))
    check = f"assert m.motion.shape == ({frames}, 6) and (m.motion == 0.5).all()"
    outcome = isolated_parse(tmp_path / "line.bvh", timeout=60, memory_gib=0.5, after=check)
    assert not outcome.crashed and outcome.raised is None, outcome.describe()
    outcome = isolated_parse(tmp_path / "short.bvh", timeout=60, memory_gib=0.5)
    outcome.assert_refused("BVHError", "line 1:", "expected 6 channel values per frame",
                           f"got {6 * frames}")  # fmt: skip


def test_a_file_of_blank_lines_is_refused_in_bounded_memory(tmp_path):
    # 60 million line breaks between the header and the frames (and inside the hierarchy):
    # skipped without a list of lines, the line numbers still right
    blank = "\n" * 30_000_000
    text = GOOD.replace("MOTION", blank + "MOTION").replace("0 0 0\n1 1 10", blank + "0 0 0\n1 1")
    (tmp_path / "blank.bvh").write_text(text)
    outcome = isolated_parse(tmp_path / "blank.bvh", timeout=60, memory_gib=0.5)
    outcome.assert_refused("BVHError", f"line {15 + 2 * 30_000_000}:",
                           "expected 3 channel values per frame, got 2")  # fmt: skip


HOSTILE_TOKENS = ["1e308", "-1e7", "nan", "inf", "0", "-1", "1e-320", "{", "}", "JOINT", "r",
                  "End", "Site", "OFFSET", "CHANNELS", "7", "MOTION", "Frames:", "99999999999999",
                  "9" * 5000, "\x00\xff", "ROOT", "Xrotation"]  # fmt: skip


def test_mutated_files_read_sanely_or_are_refused_with_a_bvh_error():
    """Token-level mutations of a small file: read within the limits, or a BVHError."""
    rng = np.random.default_rng(11)
    base = GOOD.replace(" End Site", " JOINT a\n {\n  OFFSET 0 1 0\n  CHANNELS 1 Xrotation\n"
                        "  End Site\n  {\n   OFFSET 0 0 1\n  }\n }\n End Site")  # fmt: skip
    base = base.replace("0 0 0\n1 1 10", "0 0 0 5\n1 1 10 6")
    lines = base.splitlines()
    read = refused = 0
    for _ in range(600):
        mutated = [line.split() for line in lines]
        for _ in range(rng.integers(1, 3)):
            row = mutated[rng.integers(len(mutated))]
            k = int(rng.integers(len(row) + 1))
            action = rng.integers(3)
            if action == 0 or not row:
                row.insert(k, HOSTILE_TOKENS[rng.integers(len(HOSTILE_TOKENS))])
            elif action == 1:
                row[min(k, len(row) - 1)] = HOSTILE_TOKENS[rng.integers(len(HOSTILE_TOKENS))]
            else:
                del row[min(k, len(row) - 1)]
        text = "\n".join(" ".join(row) for row in mutated)
        try:
            m = parse_bvh(text, "m.bvh")
        except BVHError as err:
            assert str(err).startswith("m.bvh") and len(str(err)) < 400, str(err)
            refused += 1
            continue
        read += 1
        assert len(set(m.joint_names)) == len(m.joint_names) <= bvh.MAX_JOINTS
        assert m.num_frames >= 1 and m.motion.shape[1] == sum(map(len, m.channels)) >= 1
        assert bvh.MIN_FRAME_TIME <= m.frame_time <= bvh.MAX_FRAME_TIME
        assert np.all(np.isfinite(bvh_positions(m, end_sites=True)))
        back = parse_bvh(format_bvh(m))  # what the reader accepts, the writer writes
        assert back.joint_names == m.joint_names and back.parents == m.parents
    assert read >= 10 and refused >= 400, (read, refused)  # both sides are exercised


# ---------------------------------------------------------------------------------------------
# the writer

M = small_motion()
C = 13  # channels of M
WIDE = np.broadcast_to(0.0, (bvh.MAX_FRAMES + 1, C))  # views: no memory for the big shapes


def _with(**fields) -> BVHMotion:
    return dataclasses.replace(M, **fields)


def _rename(j: int, name) -> BVHMotion:
    names = list(M.joint_names)
    names[j] = name
    return _with(joint_names=tuple(names))


def _set(field: str, index, value) -> BVHMotion:
    array = np.array(getattr(M, field), dtype=np.float64)
    array[index] = value
    return _with(**{field: array})


def _flat_motion(num_joints: int, num_frames: int = 1) -> BVHMotion:
    return BVHMotion(tuple(f"j{k}" for k in range(num_joints)), (-1,) + (0,) * (num_joints - 1),
                     np.zeros((num_joints, 3)), (("Xrotation",),) + ((),) * (num_joints - 1), {},
                     0.01, np.broadcast_to(0.0, (num_frames, 1)))  # fmt: skip


UNWRITABLE = {
    # case -> (motion, fragments of the message)
    "not a motion": ({"joint_names": ("r",)}, ["motion: expected a BVHMotion, got dict"]),
    "space in name": (_rename(1, "left arm"), ["joint_names[1]", "without whitespace", "' '"]),
    "newline in name": (_rename(2, "b\nJOINT x"), ["joint_names[2]", "'\\n'"]),
    "empty name": (_rename(1, ""), ["joint_names[1]", "an empty name"]),
    "brace name": (_rename(3, "{"), ["joint_names[3]", "braces", "'{'"]),
    "brace inside name": (_rename(3, "c}"), ["joint_names[3]", "'}'"]),
    "tab in name": (_rename(0, "ro\tot"), ["joint_names[0]", "'\\t'"]),
    "not latin-1 name": (_rename(1, "髋"), ["joint_names[1]", "Latin-1", "'髋'"]),
    "int name": (_rename(1, 7), ["joint_names[1]", "got 7 (int)"]),
    "duplicate names": (_rename(3, "a"), ["joint_names[3]", "distinct", "also joint_names[1]"]),
    "no joints": (_with(joint_names=()), ["joint_names", "1 to 1024 joints (MAX_JOINTS)", "got 0"]),
    "too many joints": (
        _flat_motion(bvh.MAX_JOINTS + 1),
        ["joint_names", "(MAX_JOINTS)", "got 1025"],
    ),
    "two roots": (_with(parents=(-1, 0, -1, 1)), ["parents[2]", "one root per file", "got -1"]),
    "root not first": (_with(parents=(1, -1, 1, 1)), ["parents[0]", "-1 (the root comes first)"]),
    "child before parent": (
        _with(parents=(-1, 2, 0, 1)),
        ["parents[1]", "parents before children", "got 2"],
    ),
    "own parent": (_with(parents=(-1, 1, 1, 1)), ["parents[1]", "got 1"]),
    "not depth-first": (
        _with(parents=(-1, 0, 0, 1)),
        ["parents[3]", "depth-first pre-order", "got 1"],
    ),
    "float parent": (_with(parents=(-1, 0.0, 1, 1)), ["parents[1]", "got 0.0"]),
    "bool parent": (_with(parents=(-1, False, 1, 1)), ["parents[1]", "got False"]),
    "short parents": (_with(parents=(-1, 0, 1)), ["parents", "4 parent indices", "got 3"]),
    "unknown channel": (
        _with(channels=M.channels[:3] + (("Wrotation", "Xposition"),)),
        ["channels[3]", "names from Xposition", "'Wrotation'"],
    ),
    "duplicate channel": (
        _with(channels=M.channels[:3] + (("Xposition", "Xposition"),)),
        ["channels[3]", "distinct channel names"],
    ),
    "channel string": (
        _with(channels=M.channels[:3] + ("Xposition",)),
        ["channels[3]", "a tuple of channel names", "'Xposition'"],
    ),
    "short channels": (_with(channels=M.channels[:3]), ["channels", "4 tuples", "got 3"]),
    "no channels": (
        _with(channels=((),) * 4, motion=np.zeros((3, 0))),
        ["channels: expected at least one channel"],
    ),
    "nan offset": (_set("offsets", (1, 2), np.nan), ["offsets[1, 2]", "a finite value", "nan"]),
    "inf offset": (_set("offsets", (2, 0), -np.inf), ["offsets[2, 0]", "-inf"]),
    "huge offset": (_set("offsets", (3, 1), 1e308), ["offsets[3, 1]", "(MAX_ABS_VALUE)"]),
    "offset shape": (_with(offsets=np.zeros((4, 2))), ["offsets", "shape (4, 3)", "(4, 2)"]),
    "complex offsets": (_with(offsets=np.zeros((4, 3), complex)), ["offsets", "real numbers"]),
    "ragged offsets": (_with(offsets=[[0, 0, 0], [0, 0]]), ["offsets", "an array of shape"]),
    "nan value": (_set("motion", (1, 5), np.nan), ["motion[1, 5]", "a finite value", "nan"]),
    "inf value": (_set("motion", (0, 0), np.inf), ["motion[0, 0]", "inf"]),
    "huge value": (_set("motion", (2, 12), -2e6), ["motion[2, 12]", "(MAX_ABS_VALUE)", "-2"]),
    "narrow motion": (_with(motion=M.motion[:, :-1]), ["motion", "shape (T, 13)", "(3, 12)"]),
    "wide motion": (_with(motion=np.zeros((3, 14))), ["motion", "shape (T, 13)", "(3, 14)"]),
    "flat motion": (_with(motion=M.motion.ravel()), ["motion", "shape (T, 13)", "(39,)"]),
    "zero frames": (_with(motion=np.zeros((0, C))), ["motion", "1 to 1000000 frames", "got 0"]),
    "too many frames": (_with(motion=WIDE), ["motion", "(MAX_FRAMES)", "got 1000001"]),
    "too many values": (
        _with(motion=WIDE[:800_000]),
        ["motion", "frames x channels <= 10000000", "(MAX_VALUES)", "800000 x 13"],
    ),
    "too many joint-frames": (
        _flat_motion(11, 10**6),
        ["motion", "frames x joints", "(MAX_VALUES)", "1000000 x 11"],
    ),
    "string values": (_with(motion=M.motion.astype(str)), ["motion", "real numbers", "dtype"]),
    "end site on no joint": (_with(end_sites={4: np.zeros(3)}), ["end_sites", "0 to 3", "got 4"]),
    "end site on root -1": (_with(end_sites={-1: np.zeros(3)}), ["end_sites", "got -1"]),
    "end site named": (_with(end_sites={"b": np.zeros(3)}), ["end_sites", "got 'b'"]),
    "nan end site": (
        _with(end_sites={2: np.array([0, np.nan, 1])}),
        ["end_sites[2][1]", "a finite value"],
    ),
    "end site shape": (_with(end_sites={2: np.zeros(2)}), ["end_sites[2]", "shape (3,)"]),
    "end sites list": (_with(end_sites=[np.zeros(3)]), ["end_sites", "a dict", "got list"]),
    "zero frame time": (
        _with(frame_time=0.0),
        ["frame_time", "(MIN_FRAME_TIME, MAX_FRAME_TIME)", "got 0.0"],
    ),
    "negative frame time": (_with(frame_time=-0.1), ["frame_time", "got -0.1"]),
    "tiny frame time": (_with(frame_time=1e-320), ["frame_time", "from 1e-05 to 1000", "1e-320"]),
    "huge frame time": (_with(frame_time=1e9), ["frame_time", "got 1000000000.0"]),
    "nan frame time": (_with(frame_time=float("nan")), ["frame_time", "got nan"]),
    "int overflow frame time": (_with(frame_time=10**400), ["frame_time", "from 1e-05"]),
    "string frame time": (_with(frame_time="0.1"), ["frame_time", "a number", "got '0.1'"]),
    "bool frame time": (_with(frame_time=True), ["frame_time", "a number of seconds", "got True"]),
}


@pytest.mark.parametrize("case", list(UNWRITABLE))
def test_the_writer_refuses_what_it_cannot_write(case, tmp_path):
    motion, fragments = UNWRITABLE[case]
    for write in (bvh.validate_bvh_motion, format_bvh, lambda m: write_bvh(m, tmp_path / "w.bvh")):
        with pytest.raises(BVHError) as info:
            write(motion)
        for fragment in fragments:
            assert fragment in str(info.value), f"{fragment!r} not in {info.value}"
    assert not list(tmp_path.iterdir()), "a refused motion left a file"


@pytest.mark.parametrize("precision", [-1, 13, 2.5, True, "6"])
def test_the_writer_refuses_a_precision_it_cannot_round_trip(precision):
    with pytest.raises(BVHError, match=r"precision: expected an integer from 0 to 12"):
        format_bvh(M, precision)


# ---------------------------------------------------------------------------------------------
# round trips

NAME_CHARS = [chr(c) for c in range(0x21, 0x100) if not chr(c).isspace() and chr(c) not in "{}"]


def random_motion(rng: np.random.Generator) -> BVHMotion:
    """A random valid motion: a random tree in depth-first order, channel subsets in random
    orders, Latin-1 names, End Sites, a frame time anywhere in the limits, values of any size."""
    num_joints = int(rng.integers(1, 40))
    parents, path = [-1], [0]
    for j in range(1, num_joints):
        del path[int(rng.integers(1, len(path) + 1)) :]  # close some open joints, keep the root
        parents.append(path[-1])
        path.append(j)
    names = []
    while len(names) < num_joints:
        name = "".join(rng.choice(NAME_CHARS, int(rng.integers(1, 12))))
        if name not in names:
            names.append(name)
    channels = [tuple(map(str, rng.permutation(bvh.CHANNEL_NAMES)[: rng.integers(0, 7)]))
                for _ in range(num_joints)]  # fmt: skip
    if not any(channels):
        channels[0] = ("Zrotation",)
    width = sum(map(len, channels))
    scale = bvh.MAX_ABS_VALUE * 10.0 ** -rng.integers(0, 9)  # tiny to the limit
    frame_time = float(np.exp(rng.uniform(np.log(bvh.MIN_FRAME_TIME), np.log(bvh.MAX_FRAME_TIME))))
    values = rng.uniform(-scale, scale, (int(rng.integers(1, 6)), width))
    values[rng.random(values.shape) < 0.05] = bvh.MAX_ABS_VALUE  # the limit itself
    return BVHMotion(
        joint_names=tuple(names),
        parents=tuple(parents),
        offsets=rng.uniform(-scale, scale, (num_joints, 3)),
        channels=tuple(channels),
        end_sites={int(j): rng.uniform(-scale, scale, 3)
                   for j in rng.choice(num_joints, int(rng.integers(0, num_joints + 1)), False)},
        frame_time=float(rng.choice([frame_time, bvh.MIN_FRAME_TIME, bvh.MAX_FRAME_TIME, 1 / 30])),
        motion=values,
    )  # fmt: skip


def assert_same_motion(back: BVHMotion, m: BVHMotion, precision: int) -> None:
    """Structure and frame time exactly; numbers to the printed precision."""
    assert back.joint_names == m.joint_names and back.parents == m.parents
    assert back.channels == m.channels and sorted(back.end_sites) == sorted(m.end_sites)
    assert back.frame_time == m.frame_time
    # printing rounds to `precision` decimals, reading back rounds once more (relative eps)
    atol = 0.5 * 10.0**-precision + EPS * bvh.MAX_ABS_VALUE
    why = f"{precision} decimals printed, then parsed to float64"
    assert_near(back.motion, m.motion, atol=atol, why=why)
    assert_near(back.offsets, m.offsets, atol=atol, why=why)
    for j, offset in m.end_sites.items():
        assert_near(back.end_sites[j], offset, atol=atol, why=why)


def test_random_valid_motions_round_trip_through_text_and_files(tmp_path):
    rng = np.random.default_rng(2024)
    for k in range(150):
        m = random_motion(rng)
        precision = int(rng.integers(0, bvh.MAX_PRECISION + 1))
        bvh.validate_bvh_motion(m)
        assert_same_motion(parse_bvh(format_bvh(m, precision)), m, precision)
        if k % 10 == 0:  # through a Latin-1 file too
            assert_same_motion(read_bvh(write_bvh(m, tmp_path / f"m{k}.bvh", precision)), m,
                               precision)  # fmt: skip


CORRUPTIONS = [
    lambda m, rng: dataclasses.replace(
        m, frame_time=float(rng.choice([0, 1e-6, 1e-5, 999.9, 1e3 + 1, -1, np.nan]))),
    lambda m, rng: _corrupt_array(m, "motion", rng),
    lambda m, rng: _corrupt_array(m, "offsets", rng),
    lambda m, rng: dataclasses.replace(m, parents=tuple(rng.permutation(m.parents))),
    lambda m, rng: dataclasses.replace(m, joint_names=tuple(
        rng.choice(["a", "a b", "", "{", "x\n", "é", "ü\x00", "ok"]) for _ in m.joint_names)),
    lambda m, rng: dataclasses.replace(m, channels=tuple(m.channels[i] for i in
                                                         rng.permutation(len(m.channels)))),
    lambda m, rng: dataclasses.replace(m, end_sites={int(rng.integers(-2, len(m.parents) + 2)):
                                                     rng.uniform(-1, 1, 3)}),
    lambda m, rng: dataclasses.replace(m, motion=m.motion[:, : int(rng.integers(0, 3))]),
]  # fmt: skip


def _corrupt_array(m: BVHMotion, field: str, rng) -> BVHMotion:
    array = np.array(getattr(m, field), np.float64)
    array.flat[int(rng.integers(array.size))] = rng.choice(
        [np.nan, np.inf, -np.inf, 1e6, -1e6, np.nextafter(1e6, 2e6), 1e308, 0.0]
    )
    return dataclasses.replace(m, **{field: array})


def test_whatever_the_writer_accepts_reads_back():
    rng = np.random.default_rng(99)
    written = refused = 0
    for _ in range(300):
        m = random_motion(rng)
        m = CORRUPTIONS[int(rng.integers(len(CORRUPTIONS)))](m, rng)
        try:
            text = format_bvh(m)
        except BVHError as err:
            assert str(err).split("[")[0].split(":")[0] in {f.name for f in dataclasses.fields(m)}
            refused += 1
            continue
        written += 1
        assert_same_motion(parse_bvh(text), m, 6)
    assert written >= 50 and refused >= 50, (written, refused)  # both sides are exercised
