"""Blender bone conventions, enough to pose the MakeHuman rig (NumPy, float64).

A Blender bone's rest frame has its Y axis along the bone (head -> tail), turned
about that axis by the bone's *roll*; a pose-bone rotation acts in that frame.
So a bone's posed matrix is ``M_b = M_parent @ (B_parent^-1 @ B_b) @ L_b`` with
``B`` the rest matrices and ``L_b`` the local rotation, and its skinning
transform is ``M_b @ B_b^-1``. Everything here works in whatever space the
head and tail positions are given in; the rig file's rolls are defined in
Blender's Z-up space, so positions must be converted there first
(:func:`~actionkit.body.makehuman.assets.mesh_to_blender`).

Taught in ``notebooks/01_build_smpl.ipynb``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def blender_to_mesh_metres(points) -> np.ndarray:
    """``[..., 3]`` Blender coordinates -> the mesh's axes (Y up), kept in metres.

    A pure axis permutation (no scaling round trip), so it is exact.
    """
    p = np.asarray(points, np.float64)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def _axis_angle(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, np.float64)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def bone_rest_rotation(head, tail, roll: float) -> np.ndarray:
    """The 3x3 rest frame of a bone: Y along ``tail - head``, rolled about it.

    As Blender's ``vec_roll_to_mat3``: the shortest rotation taking +Y onto the
    bone direction, then a rotation by ``roll`` about the bone.
    """
    y = np.asarray(tail, np.float64) - np.asarray(head, np.float64)
    y = y / np.linalg.norm(y)
    cos = np.clip(y[1], -1.0, 1.0)
    axis = np.array([y[2], 0.0, -y[0]])  # +Y x y
    if np.linalg.norm(axis) < 1e-12:  # along +Y or -Y already
        align = np.eye(3) if cos > 0 else np.diag([-1.0, -1.0, 1.0])
    else:
        align = _axis_angle(axis, np.arccos(cos))
    return _axis_angle(y, roll) @ align


def euler_xyz(angles) -> np.ndarray:
    """Blender's 'XYZ' Euler rotation (X applied first): ``Rz @ Ry @ Rx``."""
    x, y, z = (float(a) for a in angles)
    rx = _axis_angle([1, 0, 0], x)
    ry = _axis_angle([0, 1, 0], y)
    rz = _axis_angle([0, 0, 1], z)
    return rz @ ry @ rx


def pose_bones(
    bones: Sequence[str],
    parents: Mapping[str, str | None],
    heads: Mapping[str, np.ndarray],
    tails: Mapping[str, np.ndarray],
    rolls: Mapping[str, float],
    rotations: Mapping[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """Skinning transforms ``[4, 4]`` per bone for local rotations (3x3 matrices).

    ``bones`` must list parents before children; bones missing from
    ``rotations`` keep their rest orientation. A vertex posed by bone ``b``
    moves to ``S_b @ [v, 1]``.
    """
    rest, posed, skin = {}, {}, {}
    for b in bones:
        r = np.eye(4)
        r[:3, :3] = bone_rest_rotation(heads[b], tails[b], rolls[b])
        r[:3, 3] = heads[b]
        rest[b] = r
        local = np.eye(4)
        local[:3, :3] = rotations.get(b, np.eye(3))
        parent = parents[b]
        if parent is None:
            posed[b] = r @ local
        else:
            posed[b] = posed[parent] @ np.linalg.inv(rest[parent]) @ r @ local
        skin[b] = posed[b] @ np.linalg.inv(r)
    return skin


def skin_vertices(vertices, weights, transforms) -> np.ndarray:
    """Linear blend skinning in NumPy: ``[N, 3]``, ``[N, B]``, ``[B, 4, 4] -> [N, 3]``."""
    vertices = np.asarray(vertices, np.float64)
    blended = np.einsum("nb,bij->nij", weights, np.asarray(transforms)[:, :3, :])  # [N, 3, 4]
    return np.einsum("nij,nj->ni", blended[:, :, :3], vertices) + blended[:, :, 3]
