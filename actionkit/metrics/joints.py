"""The 14 LSP joints that the Sun et al. 2021 / human_dynamics protocol scores,
from an SMPL-format body, without skinning the mesh.

SMPL has 13 of the 14 joints (its own regressed joints: ankles, knees, hips,
wrists, elbows, shoulders, neck); the 14th, the top of the head, is a vertex
(:func:`head_top_vertex`). :func:`lsp_joints` runs only the parts of the SMPL
forward pass (``actionkit.body.smpl``) that these 14 points need:

1. rest joints        ``J = J_reg v_template + (J_reg shapedirs) beta``: the joint
                      regressor applied to the shape blend shapes once, ``[24, 3, S]``,
                      instead of shaping all ``V`` vertices per frame
2. forward kinematics ``G_j`` along the tree; the 13 posed joints are ``G_j``'s
                      translations
3. the head-top vertex only: its shape and pose blend-shape offsets, then linear
                      blend skinning with its own row of weights

so the cost per frame is the 24-joint chain plus one vertex, not ``V``.

Note: these are SMPL's joints. HMR-style evaluations regress LSP joints with an
extra regressor (their hips sit wider than SMPL's); where a dataset gives its own
LSP joints, score against those and feed the prediction through the same regressor.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ..body.kinematics import forward_kinematics
from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import SMPL_JOINT_NAMES
from ..body.smpl import pose_features, skinning_transforms
from ._arrays import broadcast, floats

LSP_NAMES: tuple[str, ...] = (
    "right_ankle", "right_knee", "right_hip", "left_hip", "left_knee", "left_ankle",
    "right_wrist", "right_elbow", "right_shoulder", "left_shoulder", "left_elbow",
    "left_wrist", "neck", "head_top",
)  # fmt: skip

# SMPL joint index of each LSP joint but the last (head top, a vertex): LSP and
# SMPL use the same names for these 13
SMPL_TO_LSP: tuple[int, ...] = tuple(SMPL_JOINT_NAMES.index(n) for n in LSP_NAMES[:-1])

HEAD = SMPL_JOINT_NAMES.index("head")  # 15
UP_AXIS = 1  # the kit's (and SMPL's) up axis is +Y


def _head_top_index(model):
    """The rule of :func:`head_top_vertex` in jnp, so it also runs on a traced model."""
    head_bound = jnp.argmax(model.weights, axis=-1) == HEAD  # [V]
    height = jnp.where(head_bound, model.v_template[:, UP_AXIS], -jnp.inf)
    return jnp.argmax(height)


def head_top_vertex(model) -> int:
    """The vertex that stands in for LSP's head top: among the template vertices
    whose largest skinning weight is SMPL's ``head`` joint, the highest (max ``y``)
    in the rest template.

    On the kit's body (``actionkit.load_body()``) this is vertex 3686, on the
    crown about 15 cm above the head joint. On the official SMPL mesh the rule
    lands on the crown too: in its T-pose the arms are level with the shoulders,
    so the highest head-skinned vertex is the top of the skull. (No SMPL index
    is quoted here: the rule is the definition, computed from the file.)

    Raises:
      ValueError: if no vertex has the head joint as its largest weight.
    """
    bound = np.asarray(model.weights).argmax(axis=-1) == HEAD
    if not bound.any():
        raise ValueError(
            f"model: expected some vertex whose largest skinning weight is the head "
            f"joint ({HEAD}), got none among {model.num_vertices} vertices"
        )
    return int(_head_top_index(model))


@jax.jit
def lsp_from_smpl(joints24, head_top):
    """Pick the 14 LSP joints out of SMPL's.

    Args:
      joints24: ``[..., 24, 3]`` SMPL joints (``smpl_forward(...).joints``).
      head_top: ``[..., 3]`` the head-top vertex (``vertices[..., head_top_vertex(m), :]``).
    Returns:
      ``[..., 14, 3]`` in :data:`LSP_NAMES` order.
    """
    joints24 = floats(joints24, "joints24", (len(SMPL_JOINT_NAMES), 3))
    head_top = floats(head_top, "head_top", (3,))
    joints24, head_top = broadcast({"joints24": joints24, "head_top": head_top},
                                   {"joints24": 2, "head_top": 1})  # fmt: skip
    return jnp.concatenate([joints24[..., SMPL_TO_LSP, :], head_top[..., None, :]], axis=-2)


def lsp_joints(model, pose, betas=None, transl=None, *, head_top=None):
    """The 14 LSP joints of a posed, shaped body, in metres.

    Equals ``lsp_from_smpl(out.joints, out.vertices[..., head_top, :])`` for
    ``out = smpl_forward(model, pose, betas, transl)`` up to float rounding, at
    the cost of the joint chain and one vertex (see the module docstring).

    Args:
      model: an :class:`~actionkit.body.smpl.SMPLModel` (a pytree: may be a
        jitted function's argument).
      pose: ``[..., 72]`` axis-angle, SMPL joint order.
      betas: ``[..., S']`` shape coefficients, ``S' <= S``; default the template.
      transl: ``[..., 3]`` global translation; default zeros.
      head_top: the head-top vertex index (static: a Python int); default
        :func:`head_top_vertex`'s rule, computed inside (it runs traced too).
    Leading dims of the three inputs broadcast against each other.

    Returns:
      ``[..., 14, 3]`` in :data:`LSP_NAMES` order.
    """
    if head_top is not None and not 0 <= int(head_top) < model.num_vertices:
        raise ValueError(
            f"head_top: expected a vertex index in [0, {model.num_vertices}), got {head_top}"
        )
    return _lsp_joints(model, pose, betas, transl, None if head_top is None else int(head_top))


@partial(jax.jit, static_argnums=4)
def _lsp_joints(model, pose, betas, transl, head_top: int | None):
    num_j = model.num_joints
    pose = floats(pose, "pose", (3 * num_j,)).astype(model.dtype)
    named, tails = {"pose": pose}, {"pose": 1}
    if betas is not None:
        named["betas"] = floats(betas, "betas", ("S",)).astype(model.dtype)
        if named["betas"].shape[-1] > model.num_betas:
            raise ValueError(
                f"betas: expected shape [..., S] with S <= {model.num_betas} (the model's "
                f"shape components), got {tuple(named['betas'].shape)}"
            )
        tails["betas"] = 1
    if transl is not None:
        named["transl"] = floats(transl, "transl", (3,)).astype(model.dtype)
        tails["transl"] = 1
    named = dict(zip(named, broadcast(named, tails)))
    pose = named["pose"]
    lead = pose.shape[:-1]
    index = _head_top_index(model) if head_top is None else head_top

    # 1. rest joints and the head-top vertex of this shape
    rest = jnp.broadcast_to(model.J_regressor @ model.v_template, lead + (num_j, 3))
    vertex = jnp.broadcast_to(model.v_template[index], lead + (3,))
    if betas is not None:
        betas = named["betas"]
        dirs = model.shapedirs[..., : betas.shape[-1]]
        # joint_dirs[j, c, s] = sum_v J_reg[j, v] shapedirs[v, c, s]: S' columns, not V
        joint_dirs = jnp.einsum("jv,vcs->jcs", model.J_regressor, dirs)
        rest = rest + jnp.einsum("...s,jcs->...jc", betas, joint_dirs)
        vertex = vertex + jnp.einsum("...s,cs->...c", betas, dirs[index])

    # 2. forward kinematics, and the head-top vertex's pose correctives
    rotations = axis_angle_to_matrix(pose.reshape(lead + (num_j, 3)))
    G = forward_kinematics(rotations, rest, model.parents)  # [..., 24, 4, 4]
    # offset[..., c] = sum_p features[..., p] posedirs[index, c, p]
    vertex = vertex + jnp.einsum("...p,cp->...c", pose_features(rotations), model.posedirs[index])

    # 3. linear blend skinning of that one vertex: T = sum_j w_j A_j, then T [v; 1]
    A = skinning_transforms(G, rest)  # [..., 24, 3, 4]
    T = jnp.einsum("j,...jab->...ab", model.weights[index], A)  # [..., 3, 4]
    vertex = jnp.einsum("...ab,...b->...a", T[..., :3], vertex) + T[..., 3]

    out = lsp_from_smpl(G[..., :3, 3], vertex)
    if transl is not None:
        out = out + named["transl"][..., None, :]
    return out
