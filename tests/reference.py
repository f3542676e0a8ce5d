"""An independent plain-NumPy SMPL, the reference the JAX forward pass is tested against."""

import numpy as np
from scipy.spatial.transform import Rotation


def numpy_smpl(arrays, pose, betas, transl):
    """Plain float64 NumPy SMPL for one body, written from the paper's equations
    with loops instead of einsums and scipy for Rodrigues."""
    a = {k: np.asarray(v, np.float64) for k, v in arrays.items()}
    parents = [-1] + [int(p) for p in arrays["kintree_table"][0][1:]]
    num_j = len(parents)
    v_shaped = a["v_template"] + a["shapedirs"][:, :, : len(betas)] @ betas
    joints = a["J_regressor"] @ v_shaped
    rots = Rotation.from_rotvec(pose.reshape(num_j, 3)).as_matrix()
    feature = np.concatenate([(rots[j] - np.eye(3)).ravel() for j in range(1, num_j)])
    v_posed = v_shaped + a["posedirs"] @ feature
    world = []
    for j in range(num_j):
        local = np.eye(4)
        local[:3, :3] = rots[j]
        local[:3, 3] = joints[j] - (joints[parents[j]] if parents[j] >= 0 else 0)
        world.append(local if parents[j] < 0 else world[parents[j]] @ local)
    verts = np.zeros_like(v_posed)
    for v in range(len(v_posed)):
        blended = np.zeros((4, 4))
        for j in range(num_j):
            rest = np.eye(4)
            rest[:3, 3] = -joints[j]
            blended += a["weights"][v, j] * (world[j] @ rest)
        verts[v] = (blended @ np.append(v_posed[v], 1.0))[:3]
    posed_joints = np.stack([g[:3, 3] for g in world])
    return verts + transl, posed_joints + transl, np.stack(world)
