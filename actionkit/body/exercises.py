"""Checks for the notebooks' exercises: each says right or wrong, and why.

A check runs the student's function on random inputs (fixed key), compares it
with the library's answer, and recognises the usual mistakes so the message can
point at the fix. It returns a :class:`Verdict` that prints as one line.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np


@dataclasses.dataclass(frozen=True)
class Verdict:
    ok: bool
    message: str

    def __str__(self) -> str:
        return ("right: " if self.ok else "not yet: ") + self.message

    def _repr_pretty_(self, printer, cycle):  # how IPython shows it
        printer.text(str(self))

    def __bool__(self) -> bool:
        return self.ok


# === notebook 00 (owned by the 00 rewrite) ============================================


def _random_rotations(key, shape):
    from .rotations import axis_angle_to_matrix

    return axis_angle_to_matrix(0.8 * jax.random.normal(key, shape + (3,)))


def check_pose_features(fn) -> Verdict:
    """Notebook 00: ``fn(rotations [..., 24, 3, 3]) -> [..., 207]``, SMPL's pose feature."""
    from .smpl import pose_features

    rots = _random_rotations(jax.random.key(0), (2, 24))
    want = np.asarray(pose_features(rots))
    try:
        got = np.asarray(fn(rots))
    except Exception as err:  # the student's code: report, don't crash the notebook
        return Verdict(False, f"your function raised {type(err).__name__}: {err}")
    if got.shape != want.shape:
        hint = ""
        if got.shape[-1] == 216:
            hint = " (216 = 24 x 9: leave the root out, it only turns the whole body)"
        return Verdict(False, f"expected shape {want.shape}, got {got.shape}{hint}")
    if np.allclose(got, want, atol=1e-5):
        return Verdict(True, "R_j - I for joints 1..23, flattened row by row: 207 numbers")
    eye = np.eye(3, dtype=np.float32)
    rel = np.asarray(rots)[:, 1:]
    if np.allclose(got, rel.reshape(2, -1), atol=1e-5):
        return Verdict(False, "subtract the identity: the feature must be zero in the rest pose")
    if np.allclose(got, np.swapaxes(rel - eye, -1, -2).reshape(2, -1), atol=1e-5):
        return Verdict(False, "each 3x3 block is flattened column by column; SMPL goes row by row")
    return Verdict(False, "the values differ from R_j - I for joints 1..23 (check the joint range)")


def check_number(value, expected, explanation: str, *, rtol: float = 1e-6) -> Verdict:
    """A numeric answer: right within ``rtol``; the explanation is shown either way."""
    try:
        ok = bool(np.isclose(float(value), float(expected), rtol=rtol, atol=0))
    except (TypeError, ValueError):
        return Verdict(False, f"expected a number, got {value!r}")
    return Verdict(ok, explanation if ok else f"got {value}; hint: {explanation.split(':')[0]}")


def check_rest_offsets(fn) -> Verdict:
    """Notebook 00: ``fn(rest_joints [J, 3], parents) -> [J, 3]`` local bone offsets."""
    from .skeleton import SMPL_PARENTS

    joints = jax.random.normal(jax.random.key(1), (24, 3))
    parents = np.array(SMPL_PARENTS)
    want = np.asarray(joints) - np.where(
        parents[:, None] >= 0, np.asarray(joints)[np.maximum(parents, 0)], 0
    )
    try:
        got = np.asarray(fn(joints, SMPL_PARENTS))
    except Exception as err:
        return Verdict(False, f"your function raised {type(err).__name__}: {err}")
    if got.shape != want.shape:
        return Verdict(False, f"expected shape {want.shape}, got {got.shape}")
    if np.allclose(got, want, atol=1e-5):
        return Verdict(True, "each joint relative to its parent; the root keeps its position")
    if np.allclose(got[1:], want[1:], atol=1e-5):
        return Verdict(
            False, "the children are right; the root has no parent and keeps its own position"
        )
    if np.allclose(got, -want, atol=1e-5):
        return Verdict(False, "the sign is flipped: offset = joint - parent")
    return Verdict(False, "offsets differ; joint j's offset is J[j] - J[parents[j]]")


# === notebook 01 (owned by the 01 rewrite) ============================================


def check_merged_bone(bone: str, answer: str) -> Verdict:
    """Notebook 01: which SMPL joint does CMU bone ``bone`` end up in?"""
    from .makehuman.build import SMPL_FROM_CMU

    owner = next(j for j, (primary, merged) in SMPL_FROM_CMU.items() if bone in (primary, *merged))
    if answer == owner:
        primary, merged = SMPL_FROM_CMU[owner]
        how = "its head is the joint" if bone == primary else f"merged into {primary}'s joint"
        return Verdict(True, f"{bone} -> {owner} ({how}; weights of merged bones are summed)")
    return Verdict(
        False, f"{bone} is not {answer!r}: look at where the bone starts and what it moves"
    )


def check_shape_scaling(fn) -> Verdict:
    """Notebook 01: ``fn(components [K, D], singular_values [K], num_bodies) -> [K, D]``
    shape directions scaled so that ``beta ~ N(0, I)`` reproduces the population."""
    rng = np.random.default_rng(0)
    comps = np.linalg.qr(rng.normal(size=(12, 4)))[0].T  # [4, 12] orthonormal rows
    sing, n = np.array([9.0, 4.0, 2.0, 1.0]), 50
    want = comps * (sing / np.sqrt(n - 1))[:, None]
    try:
        got = np.asarray(fn(comps, sing, n))
    except Exception as err:
        return Verdict(False, f"your function raised {type(err).__name__}: {err}")
    if got.shape != want.shape:
        return Verdict(False, f"expected shape {want.shape}, got {got.shape}")
    if np.allclose(got, want):
        return Verdict(True, "each component times its standard deviation s_k / sqrt(N - 1)")
    if np.allclose(got, comps * (sing / np.sqrt(n))[:, None]):
        return Verdict(False, "almost: the sample standard deviation divides by N - 1, not N")
    if np.allclose(got, comps * (sing**2 / (n - 1))[:, None]):
        return Verdict(
            False, "that scales by the variance; beta ~ N(0, 1) needs the standard deviation"
        )
    if np.allclose(got, comps * sing[:, None]):
        return Verdict(
            False, "divide the singular values by sqrt(N - 1) to get standard deviations"
        )
    return Verdict(False, "scale each component (row) by its own standard deviation")


# === notebook 02: moves to actionkit/motion/exercises.py ===============================


def check_euler_order(answer: str, channels: str = "Zrotation Yrotation Xrotation") -> Verdict:
    """Notebook 02: the local rotation of a BVH joint with the given rotation channels."""
    axes = [c[0] for c in channels.split() if c.endswith("rotation")]
    want = " @ ".join(f"R{a.lower()}" for a in axes)
    got = " @ ".join(p.strip() for p in str(answer).replace("*", "@").split("@"))
    if got.replace(" ", "") == want.replace(" ", ""):
        return Verdict(True, f"{want}: intrinsic rotations compose left to right in channel order")
    if got.replace(" ", "") == " @ ".join(reversed(want.split(" @ "))).replace(" ", ""):
        return Verdict(False, "reversed: that is the extrinsic reading (fixed axes)")
    return Verdict(False, f"expected a product of {', '.join(f'R{a.lower()}' for a in axes)}")


__all__ = [
    "Verdict",
    "check_euler_order",
    "check_merged_bone",
    "check_number",
    "check_pose_features",
    "check_rest_offsets",
    "check_shape_scaling",
]
