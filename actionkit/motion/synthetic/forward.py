"""The body under the programs, jitted: the kit's default body (loaded once), a
subject's rest joints and floor height from its betas, and posed joints by forward
kinematics batched over frames (no skinning).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ...body.kinematics import forward_kinematics
from ...body.rotations import axis_angle_to_matrix
from ...body.skeleton import NUM_JOINTS, SMPL_PARENTS
from ...body.smpl import SMPLModel, regress_joints, shape_blend


@functools.lru_cache(maxsize=1)
def _default_model() -> SMPLModel:
    from ...body.makehuman.build import load_body

    return load_body()


@jax.jit
def _rest_body(model: SMPLModel, betas):
    """``betas [10]`` -> rest joints ``[24, 3]`` and the floor height (lowest vertex y)."""
    v = shape_blend(model.v_template, model.shapedirs, betas)  # [V, 3]
    return regress_joints(model.J_regressor, v), jnp.min(v[:, 1])


@functools.partial(jax.jit, static_argnames="parents")
def _posed_joints(pose, rest_joints, parents=SMPL_PARENTS):
    """``pose [T, 72]``, ``rest_joints [24, 3]`` -> joints ``[T, 24, 3]`` (no transl).

    The same joints as :func:`~actionkit.body.smpl.smpl_forward` (SMPL regresses
    joints from the shaped, unposed mesh, so pose correctives never move them),
    without skinning 7k vertices per frame: forward kinematics batched over T.
    """
    rot = axis_angle_to_matrix(pose.reshape(pose.shape[0], NUM_JOINTS, 3))  # [T, 24, 3, 3]
    rest = jnp.broadcast_to(rest_joints, (pose.shape[0],) + rest_joints.shape)
    return forward_kinematics(rot, rest, parents)[..., :3, 3]


def floor_height(betas, model: SMPLModel | None = None) -> float:
    """The floor for a subject: the lowest vertex of the shaped rest body (metres)."""
    model = _default_model() if model is None else model
    return float(_rest_body(model, jnp.asarray(betas, model.dtype))[1])
