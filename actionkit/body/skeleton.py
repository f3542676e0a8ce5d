"""SMPL's kinematic tree: the 24 joint names and their parents, stated once.

Every module that needs joint names or the tree imports them from here
(taught in ``notebooks/00_smpl_forward.ipynb``).
"""

from __future__ import annotations

SMPL_JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)  # fmt: skip

# parent index of each joint; -1 marks the root (the files store 2**32 - 1 there)
SMPL_PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)  # fmt: skip

NUM_JOINTS = len(SMPL_JOINT_NAMES)  # 24
NUM_POSE_FEATURES = 9 * (NUM_JOINTS - 1)  # 207: (R_j - I) for the 23 non-root joints


def validate_parents(parents, num_joints: int | None = None) -> tuple[int, ...]:
    """Check a parent list and return it as a tuple of Python ints.

    A valid list has the root first (parent -1) and every other joint after its
    parent (``0 <= parents[j] < j``), so one pass in index order visits parents
    before children.
    """
    try:
        parents = tuple(int(p) for p in parents)
    except (TypeError, ValueError) as err:
        raise TypeError(f"parents: expected a sequence of ints, got {parents!r}") from err
    if num_joints is not None and len(parents) != num_joints:
        raise ValueError(f"parents: expected {num_joints} entries, got {len(parents)}")
    if not parents or parents[0] != -1:
        raise ValueError(f"parents: expected the root (parent -1) first, got {parents[:1]}")
    for j, p in enumerate(parents[1:], start=1):
        if not 0 <= p < j:
            raise ValueError(
                f"parents[{j}]: expected a parent index in [0, {j}) so that parents "
                f"come before children, got {p}"
            )
    return parents


def chain(joint: int, parents=SMPL_PARENTS) -> list[int]:
    """Joint indices from the root down to ``joint`` (inclusive)."""
    out = [joint]
    while parents[out[-1]] >= 0:
        out.append(parents[out[-1]])
    return out[::-1]


def depth(parents=SMPL_PARENTS) -> list[int]:
    """Number of bones between each joint and the root."""
    return [len(chain(j, parents)) - 1 for j in range(len(parents))]
