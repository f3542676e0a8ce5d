"""The exercises of ``notebooks/02_motion_data.ipynb``: checks, and what the notebook uses.

Each check runs the student's function on fixed random inputs, compares it with the
kit's own answer and returns a :class:`~actionkit.checks.Verdict`: right, not done
(the stub is still there) or wrong, with the mistake explained but never the answer.
Right answers are used afterwards (:meth:`~actionkit.checks.Verdict.use`):

- :func:`check_local_rotation`: ``my_local_rotation(z, y, x)``, a BVH joint's local
  rotation from its ``Zrotation Yrotation Xrotation`` channel values. The notebook's
  forward kinematics (:func:`positions_with`) then composes the skeleton with it.
- :func:`check_num_windows`: ``my_num_windows(num_frames, observed, future, stride)``,
  how many windows the dataset API cuts from one clip. The notebook then predicts
  with it how many windows all the CMU clips give, and compares with the API.

The building blocks the notebook hands out are here too: :func:`Rx`, :func:`Ry`,
:func:`Rz` (rotations about one axis, from degrees, broadcast over any shape).
"""

from __future__ import annotations

import itertools

import numpy as np

from ..checks import Verdict, not_done, right, run_student, wrong
from .bvh import BVHMotion, local_transforms

__all__ = [
    "Rx",
    "Ry",
    "Rz",
    "check_local_rotation",
    "check_num_windows",
    "kit_local_rotation",
    "kit_num_windows",
    "positions_with",
]


# --- building blocks ------------------------------------------------------------------------


def _about(axis: int, degrees) -> np.ndarray:
    """``[...]`` degrees -> ``[..., 3, 3]`` rotations about axis 0 (x), 1 (y) or 2 (z)."""
    a = np.radians(np.asarray(degrees, np.float64))
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [k for k in range(3) if k != axis]  # the plane the rotation turns
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., j, j] = c, c
    # right-hand rule: about x, y turns towards z; about y, z towards x; about z, x towards y
    sign = -1.0 if axis == 1 else 1.0  # about y the plane is (x, z), whose positive turn is z->x
    out[..., i, j], out[..., j, i] = -sign * s, sign * s
    return out


def Rx(degrees) -> np.ndarray:
    """Rotation about x by ``degrees`` (right-hand rule): ``[...] -> [..., 3, 3]``."""
    return _about(0, degrees)


def Ry(degrees) -> np.ndarray:
    """Rotation about y by ``degrees`` (right-hand rule): ``[...] -> [..., 3, 3]``."""
    return _about(1, degrees)


def Rz(degrees) -> np.ndarray:
    """Rotation about z by ``degrees`` (right-hand rule): ``[...] -> [..., 3, 3]``."""
    return _about(2, degrees)


# --- exercise 1: a BVH joint's local rotation -----------------------------------------------

_ZYX = ("Zrotation", "Yrotation", "Xrotation")
_AXES = {"x": Rx, "y": Ry, "z": Rz}


def kit_local_rotation(z, y, x) -> np.ndarray:
    """The BVH reader's local rotation for channels ``Zrotation Yrotation Xrotation``.

    ``z, y, x``: ``[...]`` channel values in degrees, in file order -> ``[..., 3, 3]``.
    Computed by :func:`actionkit.motion.bvh.local_transforms` on a one-joint motion, so
    it is the reader's convention by construction.
    """
    z, y, x = np.broadcast_arrays(*(np.asarray(a, np.float64) for a in (z, y, x)))
    values = np.stack([z.ravel(), y.ravel(), x.ravel()], axis=-1)  # [N, 3]
    motion = BVHMotion(joint_names=("joint",), parents=(-1,), offsets=np.zeros((1, 3)),
                       channels=(_ZYX,), end_sites={}, frame_time=1 / 30,
                       motion=values)  # fmt: skip
    rot, _ = local_transforms(motion)  # [N, 1, 3, 3]
    return rot[:, 0].reshape(z.shape + (3, 3))


def positions_with(motion: BVHMotion, local_rotation, *, scale: float = 1.0) -> np.ndarray:
    """Forward kinematics of ``motion`` with ``local_rotation(z, y, x)`` for every joint.

    The same chain as :func:`actionkit.motion.bvh.bvh_positions` (a joint's world
    rotation is its parent's times its own; its position is its parent's plus the
    parent's world rotation applied to its offset), with the local rotations from
    ``local_rotation``. Every joint must list its rotations as ``Zrotation Yrotation
    Xrotation`` (CMU files do). Returns joints ``[T, J, 3]`` times ``scale``.
    """
    _, trans = local_transforms(motion)  # [T, J, 3]: offsets plus position channels
    world_r, world_t = [], []
    for j, (parent, chans, cols) in enumerate(
        zip(motion.parents, motion.channels, motion.channel_slices())
    ):
        rot_names = tuple(c for c in chans if c.endswith("rotation"))
        if rot_names != _ZYX:
            raise ValueError(f"{motion.joint_names[j]}: expected rotation channels {_ZYX}, "
                             f"got {rot_names}")  # fmt: skip
        block = motion.motion[:, cols]
        z, y, x = (block[:, chans.index(c)] for c in _ZYX)
        local = np.asarray(local_rotation(z, y, x), np.float64)  # [T, 3, 3]
        if parent < 0:
            world_r.append(local)
            world_t.append(trans[:, j])
        else:
            world_r.append(world_r[parent] @ local)
            world_t.append(world_t[parent] + np.einsum("tab,tb->ta", world_r[parent], trans[:, j]))
    return np.stack(world_t, axis=1) * scale


def _product(order, values: dict) -> np.ndarray:
    """The product of rotations about ``order``'s axes (letters, left to right) by ``values``."""
    out = None
    for axis in order:
        m = _AXES[axis](values[axis])
        out = m if out is None else out @ m
    return out


def _local_rotation_mistakes(z, y, x) -> list[tuple[np.ndarray, str]]:
    """``(what a usual slip returns, why it is wrong)``, most specific first; none of the
    explanations gives the product away."""
    ref = kit_local_rotation(z, y, x)
    values = {"z": z, "y": y, "x": x}
    slips = [
        (_product("xyz", values),
         "that turns about the parent's fixed axes, one channel after another in the order "
         "listed (the extrinsic reading). BVH channels are intrinsic: each one turns about "
         "the axes as the channels before it have already turned them. Which factor of a "
         "matrix product acts on a vector first?"),
        (np.swapaxes(ref, -1, -2),
         "that is the inverse of the joint's rotation (its transpose): it takes parent "
         "coordinates to the joint's, not the joint's to its parent's"),
        (kit_local_rotation(-z, -y, -x),
         "the angles' signs are flipped: a positive angle turns counter-clockwise when you "
         "look down the axis towards the origin (the right-hand rule)"),
        (kit_local_rotation(np.degrees(z), np.degrees(y), np.degrees(x)),
         "the channel values are degrees; sin and cos take radians (or use Rx, Ry, Rz, "
         "which take degrees)"),
    ]  # fmt: skip
    wrong_axis = (
        "a channel value turns about the wrong axis: the Zrotation value is an angle "
        "about z, the Yrotation value about y and the Xrotation value about x"
    )
    other_order = (
        "the three rotations are composed in an order that is neither the channels' "
        "nor its reverse: the order in the file is the order that matters"
    )
    for order in itertools.permutations("zyx"):  # the axes of the factors, left to right
        for names in itertools.permutations("zyx"):  # whose value each factor turns by
            if names != order:
                slips.append((_product(order, dict(zip(order, (values[n] for n in names)))),
                              wrong_axis))  # fmt: skip
            elif order not in (tuple("zyx"), tuple("xyz")):  # the answer, the extrinsic slip
                slips.append((_product(order, values), other_order))
    return [(s, why) for s, why in slips if not np.allclose(s, ref, atol=1e-9)]


def check_local_rotation(fn) -> Verdict:
    """Exercise 1: ``fn(z, y, x) -> [..., 3, 3]``, a joint's local rotation from its
    ``Zrotation Yrotation Xrotation`` values (degrees), tested on random angles."""
    rng = np.random.default_rng(2)
    z, y, x = rng.uniform(-180.0, 180.0, size=(3, 16))
    got, verdict = run_student(fn, z, y, x, name="my_local_rotation")
    if verdict is not None:
        return verdict
    if got is None or got is Ellipsis:
        return not_done("my_local_rotation returns nothing yet: return the 3 x 3 rotation")
    try:
        got = np.asarray(got, np.float64)
    except (TypeError, ValueError):
        return wrong(f"my_local_rotation should return an array, got {type(got).__name__}")
    if got.shape == (3, 3):
        return wrong("it returned one 3 x 3 matrix for 16 triples of angles: make it work on "
                     "arrays of angles (Rx, Ry, Rz take arrays, return [..., 3, 3])")  # fmt: skip
    if got.shape != (16, 3, 3):
        return wrong(f"for 16 triples of angles, expected shape (16, 3, 3), got {got.shape}")
    want = kit_local_rotation(z, y, x)
    if np.allclose(got, want, atol=1e-6):
        return right(
            "the channels compose left to right in file order: each rotation turns about the "
            "axes the ones before it have turned (intrinsic), so the first channel listed is "
            "the outermost factor and the last one acts on a vector first",
            fn,
        )
    if not np.allclose(np.swapaxes(got, -1, -2) @ got, np.eye(3), atol=1e-6):
        return wrong("that is not a rotation matrix (R^T R should be the identity): build it "
                     "as a product of three rotations about single axes")  # fmt: skip
    for slip, why in _local_rotation_mistakes(z, y, x):
        if np.allclose(got, slip, atol=1e-6):
            return wrong(why)
    return wrong("a rotation, but not the joint's: compose one rotation per channel, each "
                 "about its own axis, and think about which one acts first")  # fmt: skip


# --- exercise 2: windows per clip -------------------------------------------------------------


def kit_num_windows(num_frames: int, observed: int, future: int, stride: int) -> int:
    """Windows of ``observed + future`` frames, ``stride`` apart, that the dataset API cuts
    from one clip of ``num_frames`` frames (asked of :meth:`MotionDataset.windows` itself)."""
    from .clip import MotionClip
    from .dataset import MotionDataset, WindowConfig

    config = WindowConfig(observed=observed, future=future, stride=stride)

    def clip(name, frames):
        return MotionClip(name=name, action="a", subject="s", fps=30.0,
                          pose=np.zeros((frames, 72), np.float32),
                          betas=np.zeros(10, np.float32),
                          transl=np.zeros((frames, 3), np.float32))  # fmt: skip

    # a second clip exactly one window long, so the index is never empty
    index = MotionDataset([clip("asked", num_frames), clip("filler", config.length)]).windows(
        config
    )
    return int(np.sum(index.clip == 0))


# (num_frames, observed, future, stride): short, exact, long clips, strides that do and
# do not divide the slack
_WINDOW_CASES = [(90, 15, 30, 5), (45, 15, 30, 1), (44, 15, 30, 1), (100, 15, 30, 1),
                 (90, 15, 30, 7), (30, 10, 10, 4), (20, 15, 30, 5), (61, 20, 20, 3)]  # fmt: skip


def _window_slips(t: int, o: int, f: int, s: int) -> dict[str, int]:
    w = o + f
    return {
        "one": (t - w) // s,
        "length": max(0, (t - f) // s + 1),
        "length_o": max(0, (t - o) // s + 1),
        "negative": (t - w) // s + 1,
        "stride": max(0, t - w + 1),
        "ceil": max(0, -(-(t - w) // s) + 1),
    }


_WINDOW_WHY = {
    "one": "one short: a clip exactly one window long holds one window (starting at frame 0), "
    "so count the first start too",
    "length": "a window is the observed frames followed by the future ones: both count in its "
    "length",
    "length_o": "a window is the observed frames followed by the future ones: both count in its "
    "length",
    "negative": "right for long clips, but a clip shorter than one window gives no windows, "
    "not a negative number",
    "stride": "that counts every start; with a stride only every stride-th start is used",
    "ceil": "one too many when the stride does not divide the spare frames: a window must fit "
    "inside the clip, so round down",
}


def check_num_windows(fn) -> Verdict:
    """Exercise 2: ``fn(num_frames, observed, future, stride) -> int``, the windows the
    dataset API cuts from one clip; tested on short, exact and long clips."""
    got = []
    for case in _WINDOW_CASES:
        value, verdict = run_student(fn, *case, name="my_num_windows")
        if verdict is not None:
            return verdict
        if value is None or value is Ellipsis:
            return not_done("my_num_windows returns nothing yet: return the number of windows")
        try:
            number = float(value)
        except (TypeError, ValueError):
            return wrong(f"my_num_windows should return a number, got {type(value).__name__}")
        got.append(number)
    want = [kit_num_windows(*c) for c in _WINDOW_CASES]
    if got == want:
        return right(
            "a window may start at 0, stride, 2 stride, ... as long as its last frame is in "
            "the clip: (T - W) // stride + 1 starts for T >= W, none for shorter clips",
            fn,
        )
    wrong_cases = [c for c, g, w in zip(_WINDOW_CASES, got, want) if g != w]
    for slip, why in _WINDOW_WHY.items():
        predicted = [_window_slips(*c)[slip] for c in _WINDOW_CASES]
        if got in (predicted, [max(0, p) for p in predicted]):  # with or without a clamp at 0
            return wrong(why)
    t, o, f, s = wrong_cases[0]
    return wrong(f"not the dataset's count for a {t}-frame clip with {o} observed + {f} future "
                 f"frames and stride {s}: list the first frames a window can start at")  # fmt: skip
