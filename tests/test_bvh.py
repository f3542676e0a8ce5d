"""BVH reading, writing, forward kinematics and errors on broken files."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numerics import assert_close, assert_near
from scipy.spatial.transform import Rotation

from actionkit.motion.bvh import BVHError, BVHMotion, bvh_positions, parse_bvh, read_bvh, write_bvh
from actionkit.motion.cmu import read_manifest

CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"


def small_motion(num_frames=4, seed=0) -> BVHMotion:
    """A 4-joint chain with mixed channel orders and an end site."""
    rng = np.random.default_rng(seed)
    channels = (
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
        ("Yrotation", "Zrotation", "Xrotation"),
        ("Xrotation", "Yrotation"),
        ("Zrotation", "Xposition", "Yrotation"),
    )
    motion = np.round(rng.uniform(-90, 90, (num_frames, sum(map(len, channels)))), 4)
    return BVHMotion(
        joint_names=("root", "a", "b", "c"),
        parents=(-1, 0, 1, 1),
        offsets=np.array([[0.0, 0, 0], [0, 1.5, 0], [0.25, 0.5, -1], [0, -2, 0.5]]),
        channels=channels,
        end_sites={2: np.array([0.0, 0.0, 1.0])},
        frame_time=1 / 30,
        motion=motion,
    )


def test_round_trip(tmp_path):
    m = small_motion()
    back = read_bvh(write_bvh(m, tmp_path / "m.bvh"))
    assert back.joint_names == m.joint_names and back.parents == m.parents
    assert back.channels == m.channels
    printed = "written with 6 decimals: off by at most 5e-7"
    assert_near(back.motion, m.motion, atol=5e-7, why=printed)
    assert_near(back.offsets, m.offsets, atol=5e-7, why=printed)
    assert_near(back.end_sites[2], m.end_sites[2], atol=5e-7, why=printed)
    assert back.frame_time == pytest.approx(1 / 30, rel=1e-5)
    assert_near(
        bvh_positions(back, end_sites=True), bvh_positions(m, end_sites=True), atol=1e-5,
        why="angles off by 5e-7 degrees (1e-8 rad) on lever arms of a few units",
    )  # fmt: skip


def test_forward_kinematics_by_hand():
    # root turns 90 degrees about Z, so the child's +Y offset points to -X
    channels = (("Xposition", "Yposition", "Zposition", "Zrotation"), ())
    m = BVHMotion(("root", "child"), (-1, 0), np.array([[0.0, 0, 0], [0, 2.0, 0]]), channels,
                  {1: np.array([0.0, 1, 0])}, 0.01, np.array([[1.0, 0, 0, 90]]))  # fmt: skip
    pos = bvh_positions(m, end_sites=True)
    # cos(90 degrees) is 6e-17, not 0: rounding at the scale of the 2-unit offsets
    assert_close(pos[0], [[1, 0, 0], [-1, 0, 0], [-2, 0, 0]], scale=3)
    assert_close(bvh_positions(m, scale=0.5)[0, 1], [-0.5, 0, 0], scale=1.5)


def test_rotation_order_follows_the_channels():
    # "Zrotation Xrotation Yrotation" is Rz @ Rx @ Ry: scipy's intrinsic "ZXY"
    m = small_motion(num_frames=1)
    from actionkit.motion.bvh import local_transforms

    rot, _ = local_transforms(m)
    z, x, y = m.motion[0, 3:6]
    # rotation matrices: entries of size 1
    assert_close(
        rot[0, 0], Rotation.from_euler("ZXY", [z, x, y], degrees=True).as_matrix(), scale=1
    )
    yy, zz, xx = m.motion[0, 6:9]
    assert_close(
        rot[0, 1], Rotation.from_euler("YZX", [yy, zz, xx], degrees=True).as_matrix(), scale=1
    )


GOOD = """HIERARCHY
ROOT r
{
 OFFSET 0 0 0
 CHANNELS 3 Xposition Yposition Zrotation
 End Site
 {
  OFFSET 0 1 0
 }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0
1 1 10
"""


@pytest.mark.parametrize(
    "broken, message",
    [
        (GOOD.replace("HIERARCHY", "HIERARCH"), r"line 1: expected 'HIERARCHY', got 'HIERARCH'"),
        (
            GOOD.replace(" OFFSET 0 0 0", " OFFSET 0 zero 0"),
            r"line 4: expected an OFFSET value, got 'zero'",
        ),
        (
            GOOD.replace("Zrotation", "Wrotation"),
            r"line 5: expected one of Xposition.*got 'Wrotation'",
        ),
        (
            GOOD.replace("CHANNELS 3", "CHANNELS x"),
            r"line 5: expected a channel count \(an integer from 0 to 6\), got 'x'",
        ),
        (GOOD.replace("1 1 10", "1 1"), r"line 15: expected 3 channel values per frame, got 2"),
        (GOOD.replace("1 1 10", "1 one 10"), r"line 15: expected a channel value, got 'one'"),
        (GOOD.replace("1 1 10", "1 nan 10"), r"line 15: expected finite channel values"),
        (GOOD.replace("Frames: 2", "Frames: 3"), r"expected 3 frames \(header 'Frames:'\), got 2"),
        (
            GOOD.replace("Frame Time: 0.1", "Frame Time: 0"),
            r"line 13: expected a positive frame time",
        ),
        (GOOD.split("MOTION")[0][:-3], r"expected 'JOINT', 'End Site' or '}', got 'end of file'"),
        (GOOD.replace(" }\n}", " }\n JOINT"), r"expected a joint name|expected '\{'"),
        # missing MOTION, a second ROOT, trailing garbage
        (GOOD.split("MOTION")[0], r"line 10: expected 'MOTION', got 'end of file'"),
        (GOOD.replace("MOTION", "MOTOIN"), r"line 11: expected 'MOTION', got 'MOTOIN'"),
        (GOOD.replace("MOTION", "ROOT s\n{\nOFFSET 0 0 0\n}\nMOTION"), r"one ROOT per file"),
        (GOOD + "junk\n", r"line 16: expected 3 channel values per frame, got 1"),
        (
            GOOD + "2 2 20\n",
            r"line 16: expected 2 frames \(header 'Frames:'\), got more \(this is frame 3\)",
        ),
        (GOOD.replace("1 1 10", "1 1 10junk"), r"line 15: expected a channel value, got '10junk'"),
    ],
)
def test_broken_files_name_the_line(broken, message):
    parse_bvh(GOOD)  # the unbroken text is fine
    with pytest.raises(BVHError, match=message):
        parse_bvh(broken, "x.bvh")


@pytest.mark.skipif(not CMU.exists(), reason="the shared CMU clips are not here")
def test_every_shared_clip_reads():
    # the folder holds exactly the files its manifest lists (the count grows between releases)
    rows = read_manifest(CMU)
    files = sorted(CMU.glob("*/*.bvh"))
    assert sorted(f.relative_to(CMU).as_posix() for f in files) == sorted(r["file"] for r in rows)
    frames = {r["file"]: int(r["frames"]) for r in rows}
    names = set()
    for f in files:
        m = read_bvh(f)
        assert m.num_frames == frames[f.relative_to(CMU).as_posix()]
        assert len(m.joint_names) == 31 and m.num_frames > 100
        assert m.motion.shape == (m.num_frames, 6 + 3 * 30)
        names.add(m.joint_names[0])
    assert names == {"Hips", "hip"}  # both naming variants
    m = read_bvh(CMU / "walk" / "02_01.bvh")
    assert m.frame_time == pytest.approx(1 / 120, rel=1e-4)
    pos = bvh_positions(m, scale=0.056444)  # CMU units -> metres
    stature = np.ptp(pos[1, :, 1])
    assert 1.2 < stature < 1.9  # head joint to toe, a person


def test_frozen_and_replace():
    m = small_motion()
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.frame_time = 1.0
