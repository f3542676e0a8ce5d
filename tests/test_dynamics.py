"""Memory items: short- and long-term windows, canonical poses (branch and heading)."""

import jax
import numpy as np
import pytest
from numerics import assert_close

from actionkit.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from actionkit.memory import dynamics
from actionkit.memory.dynamics import ItemSpec, cut_items, l1_distance, raw_items, wrap_axis_angle


def _pose(seed=0, t=40):
    return (0.4 * np.random.default_rng(seed).standard_normal((t, 72))).astype(np.float32)


def _turned(pose, yaw):
    """The same motion with the root turned by ``yaw`` about Y (another heading)."""
    root = np.asarray(axis_angle_to_matrix(pose[:, :3]))
    turn = np.asarray(axis_angle_to_matrix(np.array([0.0, yaw, 0.0], np.float32)))
    out = pose.copy()
    out[:, :3] = np.asarray(matrix_to_axis_angle(np.einsum("ab,tbc->tac", turn, root)))
    return out


def test_items_are_the_frames_the_paper_names():
    pose = _pose()
    spec = ItemSpec(dt=8, k=3, stride=4)
    short, s_starts = cut_items(pose, spec, "short")
    long, l_starts = cut_items(pose, spec, "long")
    assert short.shape == (9, 8, 72) and list(s_starts) == list(range(0, 33, 4))
    assert long.shape == (5, 8, 72) and list(l_starts) == [0, 4, 8, 12, 16]  # span 22 frames
    # non-root joints are the poses themselves (already on the principal branch here)
    assert_close(short[2, :, 3:], pose[8:16, 3:], scale=2.0)
    assert_close(long[1, :, 3:], pose[4 : 4 + 22 : 3, 3:], scale=2.0)
    assert spec.span("long") == 22 and spec.span("short") == 8


def test_a_clip_shorter_than_an_item_gives_none():
    items, starts = cut_items(_pose(t=21), ItemSpec(), "long")
    assert items.shape == (0, 8, 72) and starts.size == 0


def test_wrapped_rotation_vectors_give_the_same_items():
    pose = _pose(1)
    w = pose[:, 15:18]
    wrapped = pose.copy()
    wrapped[:, 15:18] = w + 2 * np.pi * w / np.linalg.norm(w, axis=1, keepdims=True)
    assert l1_distance(raw_items(pose), raw_items(wrapped)).min() > 10  # far apart raw
    a, _ = cut_items(pose)
    b, _ = cut_items(wrapped)
    assert_close(a, b, scale=np.pi, ulps=64)  # one rotation, one item
    assert np.linalg.norm(wrap_axis_angle(wrapped).reshape(-1, 3), axis=1).max() <= np.pi + 1e-5


@pytest.mark.parametrize("kind", ["short", "long"])
def test_heading_does_not_change_the_items(kind):
    pose = _pose(2)
    a, _ = cut_items(pose, kind=kind)
    b, _ = cut_items(_turned(pose, 2.5), kind=kind)
    raw = raw_items(pose, kind=kind), raw_items(_turned(pose, 2.5), kind=kind)
    assert l1_distance(*raw).min() > 1  # far apart before canonicalisation
    assert_close(a, b, scale=np.pi, ulps=64)


def test_first_frame_faces_forward():
    items, _ = cut_items(_turned(_pose(3), -1.2))
    forward = np.asarray(axis_angle_to_matrix(items[:, 0, :3]))[:, :, 2]  # body +Z in world
    assert_close(forward[:, 0], np.zeros(len(items)), scale=1.0, ulps=64)  # no sideways part
    assert (forward[:, 2] > 0).all()


@pytest.mark.parametrize("bad", [{"dt": 1}, {"k": 1}, {"stride": 0}, {"dt": 2.5}])
def test_bad_specs_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        ItemSpec(**bad)


def test_bad_pose_shapes_are_refused():
    with pytest.raises(ValueError, match=r"pose: expected shape \[T, 72\]"):
        cut_items(np.zeros((10, 69), np.float32))
    with pytest.raises(ValueError, match="kind"):
        cut_items(_pose(), kind="medium")


def test_random_walk_items_slide_one_frame_and_repeat_with_the_key():
    a = dynamics.random_walk_items(jax.random.key(0), 20, dt=8, dims=5)
    assert a.shape == (20, 40) and a.dtype == np.float64
    frames = a.reshape(20, 8, 5)
    np.testing.assert_array_equal(frames[1:, :-1], frames[:-1, 1:])  # windows one frame apart
    np.testing.assert_array_equal(a, dynamics.random_walk_items(jax.random.key(0), 20, dims=5))
    assert not np.array_equal(a, dynamics.random_walk_items(jax.random.key(1), 20, dims=5))
    with pytest.raises(ValueError, match="n: expected an int >= 1, got 0"):
        dynamics.random_walk_items(jax.random.key(0), 0)
