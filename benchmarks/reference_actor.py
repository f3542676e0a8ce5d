"""The reference ACTOR step that ``bench_actor.py`` measures the kit's against: the kit's
step as it stood before its speed-ups, kept here (and only here) so both run in one
process on one machine.

Its differences from :func:`actionkit.actor.train.train_steps`, all in how, none in what:

- forward kinematics on ``[..., 24, 3, 3]`` matrices, one joint at a time, and skinning
  through the body model's general ``pose_blend`` / ``linear_blend_skinning``;
- L_V's targets posed from every crop at every step;
- the models of a lockstep ``vmap``-ped together;
- one host dispatch per step.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from actionkit.actor import model as M
from actionkit.actor import train as T
from actionkit.actor.body import PARENTS, MotionBody
from actionkit.actor.data import Motions, sample_crops
from actionkit.actor.rows import safe_rows
from actionkit.body.rotations import rotation_6d_to_matrix
from actionkit.body.smpl import linear_blend_skinning, pose_blend, pose_features


def _matmul3(a, b):
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def _lift(a, like):
    return jnp.reshape(a, (1,) * (like.ndim - a.ndim) + a.shape)


def chain(rotations, rest_joints):
    """``[..., 24, 3, 3]``, ``[24, 3]`` -> global rotations and joint positions."""
    parent = np.array([max(p, 0) for p in PARENTS])
    is_child = np.array([[p >= 0] for p in PARENTS], np.float32)
    offsets = rest_joints - rest_joints[parent] * is_child
    rot = [rotations[..., 0, :, :]]
    pos = [jnp.broadcast_to(offsets[0], rotations.shape[:-3] + (3,))]
    for j in range(1, len(PARENTS)):
        p = PARENTS[j]
        rot.append(_matmul3(rot[p], rotations[..., j, :, :]))
        pos.append(pos[p] + jnp.sum(rot[p] * _lift(offsets[j], rot[p]), axis=-1))
    return jnp.stack(rot, axis=-3), jnp.stack(pos, axis=-2)


def to_vertices(body: MotionBody, x) -> jax.Array:
    """``x [..., 25, 6]`` -> the subset's vertices about the root ``[..., N, 3]``."""
    rot = rotation_6d_to_matrix(x[..., :24, :])
    g_rot, g_pos = chain(rot, body.rest_joints)
    trans = g_pos - jnp.sum(g_rot * _lift(body.rest_joints[:, None, :], g_rot), axis=-1)
    transforms = jnp.concatenate([g_rot, trans[..., None]], axis=-1)
    blend = pose_blend(body.posedirs, pose_features(rot))
    return linear_blend_skinning(body.weights, transforms, _lift(body.vertices, blend) + blend)


def _loss_sums(model, body, x, mask, y, key):
    xhat, mu, logvar = model(x, mask, y, key)
    m = mask[:, :, None, None].astype(x.dtype)
    frames = jnp.sum(mask)
    v_true = jax.lax.stop_gradient(to_vertices(body, safe_rows(x, mask)))
    v_hat = to_vertices(body, safe_rows(xhat, mask))
    return {"rows_sq": jnp.sum(m * (xhat - x) ** 2), "rows_n": frames * x.shape[-2] * x.shape[-1],
            "verts_sq": jnp.sum(m * (v_hat - v_true) ** 2),
            "verts_n": frames * body.vertices.shape[0] * 3,
            "kl": jnp.sum(M.kl_divergence(mu, logvar))}  # fmt: skip


@functools.partial(jax.jit, static_argnames=("graphdef", "tx", "config", "num_classes"),
                   donate_argnums=(0, 1))  # fmt: skip
def step(params, opt_state, rest, motions: Motions, body: MotionBody, keys, weights, *,
         graphdef, tx, config: T.TrainConfig, num_classes: int):  # fmt: skip
    """One AdamW step of ``K`` models (``keys [K]``, ``weights [K, 2]``), all on
    ``motions``' own rows, on one device."""

    def one(p, o, key, w):
        k_batch, k_model = jax.random.split(key)
        x, mask, y, _, _ = sample_crops(motions, k_batch, config.batch_size, config.max_frames,
                                        config.min_frames, num_classes)  # fmt: skip

        def objective(p):
            model = nnx.merge(graphdef, p, rest, copy=True)
            return T.combine(_loss_sums(model, body, x, mask, y, k_model), w)

        (value, terms), grads = jax.value_and_grad(objective, has_aux=True)(p)
        updates, o = tx.update(grads, o, p)
        return optax.apply_updates(p, updates), o, {**terms, "loss": value}

    return jax.vmap(one)(params, opt_state, keys, weights)
