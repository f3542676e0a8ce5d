"""Dual quaternion skinning (Kavan et al. 2007): blends rotations, not matrices, so a
twisted joint keeps its girth where LBS collapses (and it bulges a little at bends).

Linear blend skinning (:func:`actionkit.body.smpl.linear_blend_skinning`)
averages the joints' 3x4 matrices. An average of rotations is not a rotation:
blend a 180 degree twist 50/50 with the identity and the matrix maps a point
onto the twist axis (the "candy wrapper"). Dual quaternion skinning averages
*unit dual quaternions* instead and renormalises, so every vertex still gets a
rigid motion and the limb keeps its radius.

A unit dual quaternion ``q = q_r + eps q_d`` encodes the rigid map
``x -> R x + t`` with ``q_r`` the rotation's unit quaternion and
``q_d = 1/2 (0, t) q_r``. Here it is stored as ``[..., 8]``: ``q_r = (w, x, y, z)``
then ``q_d = (w, x, y, z)``, scalar first as in :mod:`actionkit.body.rotations`.

Shapes: ``V`` vertices, ``J`` joints, ``...`` leading batch dims (poses), which
broadcast between ``transforms`` and ``vertices``. Everything is batched over
``...``, pure, jit-able and differentiable (the hemisphere flips are piecewise
constant, so gradients flow through the blend).

The pose blend shapes fitted to this target live in :mod:`actionkit.body.fitting`.
"""

from __future__ import annotations

import jax.numpy as jnp

from .rotations import matrix_to_quaternion, quaternion_to_matrix


def _qmul(a, b):
    """Hamilton product of quaternions ``(w, x, y, z)``. ``[..., 4], [..., 4] -> [..., 4]``."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - jnp.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + jnp.cross(av, bv)
    return jnp.concatenate([w, v], axis=-1)


def _check_rigid(transforms, name: str):
    transforms = jnp.asarray(transforms)
    if transforms.ndim < 2 or transforms.shape[-2:] != (3, 4):
        raise ValueError(f"{name}: expected shape [..., 3, 4], got {tuple(transforms.shape)}")
    return transforms


def rigid_to_dual_quaternion(transforms):
    """Rigid ``[R | t]`` to a unit dual quaternion. ``[..., 3, 4] -> [..., 8]``.

    The rotation part has ``w >= 0`` (from :func:`~actionkit.body.rotations.matrix_to_quaternion`);
    its sign is arbitrary as far as the rigid map goes (``q`` and ``-q`` are the
    same motion), which is why blending has to pick hemispheres.
    """
    transforms = _check_rigid(transforms, "transforms")
    q_r = matrix_to_quaternion(transforms[..., :3])
    t = transforms[..., 3]
    t_quat = jnp.concatenate([jnp.zeros_like(t[..., :1]), t], axis=-1)
    q_d = 0.5 * _qmul(t_quat, q_r)
    return jnp.concatenate([q_r, q_d], axis=-1)


def _normalise(dual_quats):
    """Divide by the norm of the rotation part (a blend's norm is < 1). ``[..., 8]``."""
    norm = jnp.linalg.norm(dual_quats[..., :4], axis=-1, keepdims=True)
    # a vertex with all-zero weights has no rotation to speak of; avoid 0/0
    return dual_quats / jnp.maximum(norm, jnp.finfo(dual_quats.dtype).tiny)


def _rotation_and_translation(dual_quats):
    """Quaternion ``q_r`` and translation ``t`` of a unit dual quaternion.

    ``t = 2 vec(q_d conj(q_r)) = 2 (w_r v_d - w_d v_r + v_r x v_d)``. A blended
    dual quaternion has ``q_r . q_d != 0`` in general; this formula reads off the
    rigid part and ignores that (Kavan et al. 2007, section 3.2).
    """
    w_r, v_r = dual_quats[..., :1], dual_quats[..., 1:4]
    w_d, v_d = dual_quats[..., 4:5], dual_quats[..., 5:]
    return dual_quats[..., :4], 2.0 * (w_r * v_d - w_d * v_r + jnp.cross(v_r, v_d))


def dual_quaternion_to_rigid(dual_quats):
    """Dual quaternion (normalised first) to rigid ``[R | t]``. ``[..., 8] -> [..., 3, 4]``."""
    dual_quats = jnp.asarray(dual_quats)
    if dual_quats.ndim < 1 or dual_quats.shape[-1] != 8:
        raise ValueError(f"dual_quats: expected shape [..., 8], got {tuple(dual_quats.shape)}")
    q_r, t = _rotation_and_translation(_normalise(dual_quats))
    return jnp.concatenate([quaternion_to_matrix(q_r), t[..., None]], axis=-1)


def blend_dual_quaternions(weights, dual_quats):
    """Per-vertex weighted blend of the joints' dual quaternions, normalised.

    Before blending, each joint's ``q`` is flipped to ``-q`` (the same rigid
    motion) when its rotation part lies in the other hemisphere from the
    vertex's *dominant* joint (largest weight), so the blend takes the short
    way round. A single global reference (say the root's quaternion) is not
    enough: a wrist's global rotation may be more than 180 degrees of quaternion
    arc from the pelvis's while within a few degrees of the forearm's, which is
    what the wrist's vertices are blended with.

    Args:
      weights: ``[V, J]`` skinning weights (rows sum to 1).
      dual_quats: ``[..., J, 8]`` the joints' unit dual quaternions.
    Returns:
      ``[..., V, 8]`` one unit dual quaternion per vertex.
    """
    weights = jnp.asarray(weights)
    dual_quats = jnp.asarray(dual_quats)
    if weights.ndim != 2:
        raise ValueError(f"weights: expected shape [V, J], got {tuple(weights.shape)}")
    num_j = weights.shape[1]
    if dual_quats.ndim < 2 or dual_quats.shape[-2:] != (num_j, 8):
        raise ValueError(
            f"dual_quats: expected shape [..., {num_j}, 8] (J = {num_j} from weights), "
            f"got {tuple(dual_quats.shape)}"
        )
    q_r = dual_quats[..., :4]
    # same[..., i, j] = +1 where joints i and j share a hemisphere, else -1: J x J
    # dot products per pose, then one row per vertex (its dominant joint's) by gather
    dots = jnp.einsum("...ik,...jk->...ij", q_r, q_r)  # [..., J, J]
    same = jnp.where(dots < 0, -1.0, 1.0).astype(weights.dtype)
    dominant = jnp.argmax(weights, axis=-1)  # [V]
    gathered = same[..., dominant, :]  # [..., V, J]
    signed = jnp.broadcast_to(weights, gathered.shape) * gathered
    # blended[..., v, k] = sum_j signed[..., v, j] * dual_quats[..., j, k]
    blended = jnp.einsum("...vj,...jk->...vk", signed, dual_quats)
    return _normalise(blended)


def apply_dual_quaternion(dual_quats, points):
    """Move points by unit dual quaternions. ``[..., 8], [..., 3] -> [..., 3]``.

    The rotation is applied as ``p + 2 w (v x p) + 2 v x (v x p)`` (no matrix
    per point): one fused pass over the vertices.
    """
    q_r, t = _rotation_and_translation(dual_quats)
    w, v = q_r[..., :1], q_r[..., 1:]
    vxp = jnp.cross(v, points)
    return points + 2.0 * w * vxp + 2.0 * jnp.cross(v, vxp) + t


def dual_quaternion_skinning(weights, transforms, vertices):
    """Skin vertices by blending the joints' rigid transforms as dual quaternions.

    The drop-in alternative to
    :func:`~actionkit.body.smpl.linear_blend_skinning`, same arguments: it
    equals LBS on vertices bound to one joint (and wherever the blended joints
    share a rotation) and keeps each vertex's motion rigid elsewhere, so twisted
    limbs do not collapse.

    Args:
      weights: ``[V, J]`` skinning weights.
      transforms: ``[..., J, 3, 4]`` rigid maps of rest-pose points, the
        ``A_j = G_j T(-J_j)`` of :func:`~actionkit.body.smpl.skinning_transforms`.
      vertices: ``[..., V, 3]`` rest-pose vertices (leading dims broadcast
        against ``transforms``').
    Returns:
      ``[..., V, 3]`` skinned vertices.
    """
    weights = jnp.asarray(weights)
    transforms = _check_rigid(transforms, "transforms")
    vertices = jnp.asarray(vertices)
    if weights.ndim != 2:
        raise ValueError(f"weights: expected shape [V, J], got {tuple(weights.shape)}")
    num_v, num_j = weights.shape
    if transforms.ndim < 3 or transforms.shape[-3] != num_j:
        raise ValueError(
            f"transforms: expected shape [..., {num_j}, 3, 4] (J = {num_j} from weights), "
            f"got {tuple(transforms.shape)}"
        )
    if vertices.ndim < 2 or vertices.shape[-2:] != (num_v, 3):
        raise ValueError(
            f"vertices: expected shape [..., {num_v}, 3] (V = {num_v} from weights), "
            f"got {tuple(vertices.shape)}"
        )
    lead = jnp.broadcast_shapes(transforms.shape[:-3], vertices.shape[:-2])
    dq = rigid_to_dual_quaternion(transforms)  # [..., J, 8]
    dq = jnp.broadcast_to(dq, lead + dq.shape[-2:])
    vertices = jnp.broadcast_to(vertices, lead + vertices.shape[-2:])
    return apply_dual_quaternion(blend_dual_quaternions(weights, dq), vertices)
