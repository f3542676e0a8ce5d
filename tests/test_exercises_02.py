"""Notebook 02's exercise checks: right answers in any spelling pass, stubs say what to do,
each usual mistake is named, and no message for a wrong answer gives the answer away."""

import dataclasses
import re

import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close
from scipy.spatial.transform import Rotation

from actionkit.checks import NOT_DONE, RIGHT, WRONG
from actionkit.motion import bvh, cmu
from actionkit.motion import exercises as ex
from actionkit.motion.exercises import Rx, Ry, Rz


def _stub(*args):
    raise NotImplementedError("your code here")


def _reveals_rotation(message: str) -> bool:
    """Whether ``message`` spells the product (in any notation) or the right message's reason."""
    letters = re.sub(r"[^a-z]", "", message.lower())
    return "rzryrx" in letters or "outermost" in message or "last one acts" in message


# --- the building blocks ------------------------------------------------------------------------


def test_axis_rotations_follow_the_right_hand_rule():
    x, y, z = np.eye(3)
    assert_close(Rx(90.0) @ y, z, scale=1.0)
    assert_close(Ry(90.0) @ z, x, scale=1.0)
    assert_close(Rz(90.0) @ x, y, scale=1.0)
    angles = np.linspace(-180.0, 180.0, 7).reshape(7, 1)  # any leading shape
    for rot in (Rx, Ry, Rz):
        r = rot(angles)
        assert r.shape == (7, 1, 3, 3)
        assert_close(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape), scale=1.0)
        assert_close(np.linalg.det(r), np.ones((7, 1)), scale=1.0)


def test_kit_local_rotation_is_the_readers_and_drives_its_skeleton():
    rng = np.random.default_rng(0)
    z, y, x = rng.uniform(-180.0, 180.0, size=(3, 5))
    assert_close(ex.kit_local_rotation(z, y, x), Rz(z) @ Ry(y) @ Rx(x), scale=1.0)
    motion = bvh.read_bvh(cmu.SAMPLE_BVH)
    frames = slice(0, 10)
    short = dataclasses.replace(motion, motion=motion.motion[frames])
    got = ex.positions_with(short, ex.kit_local_rotation, scale=cmu.SCALE)
    want = bvh.bvh_positions(short, scale=cmu.SCALE)
    assert got.shape == want.shape == (10, 31, 3)
    assert_close(got, want, scale=2.0)  # metres, a 31-joint chain of float64 products


def test_positions_with_refuses_other_channel_orders():
    motion = bvh.parse_bvh(
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n"
        "End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n"
    )
    with pytest.raises(ValueError, match="Zrotation"):
        ex.positions_with(motion, ex.kit_local_rotation)


# --- exercise 1: my_local_rotation ----------------------------------------------------------


def _by_hand(z, y, x):  # cos and sin written out, in radians
    def about(axis, deg):
        a = np.radians(deg)
        c, s, o, i = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
        rows = {
            "x": [[i, o, o], [o, c, -s], [o, s, c]],
            "y": [[c, o, s], [o, i, o], [-s, o, c]],
            "z": [[c, -s, o], [s, c, o], [o, o, i]],
        }[axis]
        return np.moveaxis(np.array(rows), (0, 1), (-2, -1))

    return np.einsum("...ab,...bc,...cd->...ad", about("z", z), about("y", y), about("x", x))


RIGHT_ROTATIONS = {
    "Rz @ Ry @ Rx": lambda z, y, x: Rz(z) @ Ry(y) @ Rx(x),
    "(Rz @ Ry) @ Rx": lambda z, y, x: (Rz(z) @ Ry(y)) @ Rx(x),
    "Rz @ (Ry @ Rx)": lambda z, y, x: Rz(z) @ (Ry(y) @ Rx(x)),
    "np.matmul": lambda z, y, x: np.matmul(Rz(z), np.matmul(Ry(y), Rx(x))),
    "einsum": lambda z, y, x: np.einsum("...ij,...jk,...kl->...il", Rz(z), Ry(y), Rx(x)),
    "scipy intrinsic ZYX": lambda z, y, x: Rotation.from_euler(
        "ZYX", np.stack([z, y, x], -1), degrees=True
    ).as_matrix(),
    "scipy extrinsic xyz": lambda z, y, x: Rotation.from_euler(
        "xyz", np.stack([x, y, z], -1), degrees=True
    ).as_matrix(),
    "by hand, radians": _by_hand,
    "jax.numpy": lambda z, y, x: jnp.asarray(Rz(z)) @ jnp.asarray(Ry(y)) @ jnp.asarray(Rx(x)),
    "a list of matrices": lambda z, y, x: [Rz(a) @ Ry(b) @ Rx(c) for a, b, c in zip(z, y, x)],
}


@pytest.mark.parametrize("spelling", RIGHT_ROTATIONS)
def test_local_rotation_accepts_every_right_spelling(spelling):
    fn = RIGHT_ROTATIONS[spelling]
    verdict = ex.check_local_rotation(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(ex.kit_local_rotation) is fn  # theirs is used afterwards


def test_local_rotation_stubs_say_what_to_do(capsys):
    for stub in (_stub, lambda z, y, x: None, lambda z, y, x: ..., None):
        verdict = ex.check_local_rotation(stub)
        assert verdict.status == NOT_DONE, verdict
        assert str(verdict).startswith("not done yet: ")
        assert verdict.use(ex.kit_local_rotation) is ex.kit_local_rotation
    assert "until yours passes" in capsys.readouterr().out


def _raises(z, y, x):
    raise ValueError("shapes do not match")


LOCAL_ROTATION_MISTAKES = {
    "extrinsic": (lambda z, y, x: Rx(x) @ Ry(y) @ Rz(z), "extrinsic"),
    "scipy extrinsic zyx": (
        lambda z, y, x: Rotation.from_euler(
            "zyx", np.stack([z, y, x], -1), degrees=True
        ).as_matrix(),
        "extrinsic",
    ),  # fmt: skip
    "transposed": (lambda z, y, x: np.swapaxes(Rz(z) @ Ry(y) @ Rx(x), -1, -2), "inverse"),
    "negated angles": (lambda z, y, x: Rz(-z) @ Ry(-y) @ Rx(-x), "signs"),
    "degrees as radians": (
        lambda z, y, x: _by_hand(np.degrees(z), np.degrees(y), np.degrees(x)),
        "degrees",
    ),
    "values swapped": (lambda z, y, x: Rz(x) @ Ry(y) @ Rx(z), "wrong axis"),
    "another order": (lambda z, y, x: Ry(y) @ Rz(z) @ Rx(x), "neither"),
    "one matrix": (lambda z, y, x: Rz(z[0]) @ Ry(y[0]) @ Rx(x[0]), "arrays"),
    "wrong shape": (lambda z, y, x: (Rz(z) @ Ry(y) @ Rx(x)).reshape(16, 9), "expected shape"),
    "not a rotation": (lambda z, y, x: 2.0 * Rz(z), "not a rotation"),
    "an error": (_raises, "raised ValueError"),
    "a string": (lambda z, y, x: "Rz @ Ry @ Rx", "should return an array"),
    "some rotation": (lambda z, y, x: Rz(z + 1.0) @ Ry(y) @ Rx(x), "think about which"),
}


@pytest.mark.parametrize("mistake", LOCAL_ROTATION_MISTAKES)
def test_local_rotation_names_each_mistake_without_the_answer(mistake):
    fn, words = LOCAL_ROTATION_MISTAKES[mistake]
    verdict = ex.check_local_rotation(fn)
    assert verdict.status == WRONG, verdict
    assert words in verdict.message, verdict
    assert str(verdict).startswith("not right yet: ")
    assert not _reveals_rotation(verdict.message), verdict


def test_every_local_rotation_explanation_keeps_the_answer():
    z, y, x = np.random.default_rng(1).uniform(-180.0, 180.0, size=(3, 4))
    explanations = {why for _, why in ex._local_rotation_mistakes(z, y, x)}
    assert len(explanations) >= 6
    for why in explanations:
        assert not _reveals_rotation(why), why


# --- exercise 2: my_num_windows ---------------------------------------------------------------


def test_kit_num_windows_is_the_dataset_api():
    for case, want in [((90, 15, 30, 5), 10), ((45, 15, 30, 1), 1), ((44, 15, 30, 1), 0),
                       ((20, 15, 30, 5), 0), ((100, 15, 30, 1), 56)]:  # fmt: skip
        assert ex.kit_num_windows(*case) == want, case


RIGHT_WINDOWS = {
    "formula": lambda t, o, f, s: max(0, (t - o - f) // s + 1),
    "range": lambda t, o, f, s: len(range(0, t - o - f + 1, s)),
    "count starts": lambda t, o, f, s: sum(1 for start in range(0, t, s) if start + o + f <= t),
    "numpy": lambda t, o, f, s: np.maximum(0, np.floor((t - o - f) / s) + 1).astype(np.int64),
    "float": lambda t, o, f, s: float(max(0, (t - o - f) // s + 1)),
}


@pytest.mark.parametrize("spelling", RIGHT_WINDOWS)
def test_num_windows_accepts_every_right_spelling(spelling):
    fn = RIGHT_WINDOWS[spelling]
    verdict = ex.check_num_windows(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(ex.kit_num_windows) is fn


def test_num_windows_stubs_say_what_to_do():
    for stub in (_stub, lambda t, o, f, s: None, lambda t, o, f, s: ..., None):
        verdict = ex.check_num_windows(stub)
        assert verdict.status == NOT_DONE, verdict


WINDOW_MISTAKES = {
    "no +1": (lambda t, o, f, s: (t - o - f) // s, "one short"),
    "no +1, clamped": (lambda t, o, f, s: max(0, (t - o - f) // s), "one short"),
    "no observed": (lambda t, o, f, s: max(0, (t - f) // s + 1), "both count"),
    "no future": (lambda t, o, f, s: max(0, (t - o) // s + 1), "both count"),
    "negative for short clips": (lambda t, o, f, s: (t - o - f) // s + 1, "shorter than one"),
    "no stride": (lambda t, o, f, s: max(0, t - o - f + 1), "stride"),
    "rounded up": (lambda t, o, f, s: max(0, -(-(t - o - f) // s) + 1), "round down"),
    "a constant": (lambda t, o, f, s: 10, "list the first frames"),
    "a string": (lambda t, o, f, s: "ten", "should return a number"),
    "an error": (lambda t, o, f, s: 1 // 0, "raised ZeroDivisionError"),
}


@pytest.mark.parametrize("mistake", WINDOW_MISTAKES)
def test_num_windows_names_each_mistake_without_the_answer(mistake):
    fn, words = WINDOW_MISTAKES[mistake]
    verdict = ex.check_num_windows(fn)
    assert verdict.status == WRONG, verdict
    assert words in verdict.message, verdict
    assert "// stride + 1" not in verdict.message and "(T - W)" not in verdict.message
    for case in ex._WINDOW_CASES:  # nor the count of any case it was tried on
        pattern = rf"\b{ex.kit_num_windows(*case)} windows?\b"
        assert not re.search(pattern, verdict.message), verdict
