"""The predictor's losses (Eq. 6-10) and what they read: the bank as arrays, batches of
windows, and the frozen pieces (joint basis, bank, pose prior, skeleton classifier).

**Losses** (:func:`loss_terms`), each a squared norm over the frames 2…T, as Eq. 7-9
write them, summed over windows and divided by one shared constant, the number of
(window, frame) pairs scored: Eq. 6's terms keep the paper's equal weights and every term
is a per-frame average. θ, β, Π and the joints are summed over their dimensions; the
latents (Eq. 8) are *averaged* over theirs, the "MSE" the paper's text names. Summed,
the ~130 unit-variance latent dimensions are ~85 % of the loss, stage-2 gradient norms
are ~40-400 and a clip at 10 binds on every step (measured; SGD at the paper's rate
diverged with the clip at 200); averaged, the median norm is ~5, the clip binds on
10-30 % of the steps and every variant predicts better (seed 0, both measured on the
synthetic data). Weighted by :class:`~actionkit.predict.train.TrainConfig`'s ``weights``:

- ``parameter`` (Eq. 7): θ, β, Π against the truth;
- ``latent`` (Eq. 8): each predicted latent ``B̂_t`` against the encoding of the
  regressor's estimate of frame ``t``, ``B_t`` (gradient stopped on the target, so the
  encoder cannot shrink both to zero), the mean square over each latent's dimensions;
- ``joints3d``, ``joints2d`` (Eq. 9): root-relative 3D joints in metres (from forward
  kinematics of θ̂, β̂, never the skinned mesh) and their projection by Π̂ against the
  observed 2D keypoints, weighted by visibility;
- ``pose_prior``: the pose reasonability prior. The paper follows HMR's adversarial
  discriminator; the kit uses the Gaussian mixture of the 2D-to-3D chapter
  (:class:`~actionkit.estimate.prior.PosePrior`, its negative log-likelihood);
- ``shape``: ``‖β̂‖²``; ``shape_consistency``: ``‖β̂_t - β̂_{t-1}‖²``;
- ``action`` (``L_action``): ``KL(C ‖ Ĉ)`` between a frozen skeleton classifier's class
  probabilities on the true and the predicted 3D joints of the future frames (one value
  per window, averaged over windows: it weighs as much as one frame of the other terms).

**The heading frame.** The bank's items are turned about the vertical so that their first
frame faces +Z (:mod:`actionkit.memory.dynamics`); the predictor sees each window turned
the same way, by the turn that makes its *last observed* frame face +Z
(:func:`in_heading_frame`), so its queries and the bank's keys agree on the root's three
values. θ's losses are taken in that frame; the 2D keypoints are compared after turning
the predicted joints back, and :func:`~actionkit.predict.train.predict` returns world-frame
poses.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from ..estimate.train import JointBasis, pose_joints
from . import model as M
from .data import OBSERVED, Windows

# --- the bank as arrays -----------------------------------------------------------------


class BankArrays(NamedTuple):
    """A bank's items per class, padded: ``short, long [C, N, Δt, 72]``, masks ``[C, N]``."""

    short: np.ndarray
    short_mask: np.ndarray
    long: np.ndarray
    long_mask: np.ndarray


def bank_arrays(bank, classes) -> BankArrays:
    """Stack ``bank``'s items for ``classes`` (label order); an agnostic bank gives one row
    that every window reads (:func:`memory_index`)."""
    names = ("all",) if bank.agnostic else tuple(classes)
    missing = [c for c in names if c not in bank.classes]
    if missing:
        raise ValueError(f"classes: expected classes of the bank {bank.classes}, got {missing}")
    out = []
    for kind in ("short", "long"):
        mems = [bank.memory(c, kind).items for c in names]
        n = max(len(m) for m in mems)
        items = np.zeros((len(names), n) + mems[0].shape[1:], np.float32)
        mask = np.zeros((len(names), n), bool)
        for i, m in enumerate(mems):
            items[i, : len(m)] = m
            mask[i, : len(m)] = True
        out += [items, mask]
    return BankArrays(*out)


def memory_index(bank: BankArrays, labels) -> np.ndarray:
    """Row of :func:`bank_arrays` each window reads: its class, or 0 for an agnostic bank."""
    labels = np.asarray(labels, np.int32)
    return np.zeros_like(labels) if bank.short.shape[0] == 1 else labels


def memory_index_like(memory, windows: Windows) -> np.ndarray | None:
    """Bank rows for ``windows`` following the training rule: all zeros when training
    read an agnostic bank's single row, else the windows' labels."""
    return np.zeros(len(windows), np.int32) if not np.any(memory) else windows.label


def gather_memory(bank: BankArrays, index) -> M.Memory:
    """The items of bank row ``index[b]`` for each window ``b`` (:class:`~actionkit.predict.
    model.Memory` ``[B, N, ...]``)."""
    return M.Memory(
        bank.short[index], bank.short_mask[index], bank.long[index], bank.long_mask[index]
    )


def row_memory(bank: BankArrays, index) -> M.Memory:
    """:func:`gather_memory`'s reads without the per-window copies: the bank's rows and
    each window's row index (the model maps each row's items once)."""
    return M.Memory(bank.short, bank.short_mask, bank.long, bank.long_mask, jnp.asarray(index))


# --- batches and losses -----------------------------------------------------------------


class Batch(NamedTuple):
    """Windows on the device (see :class:`~actionkit.predict.data.Windows`), plus the
    bank row ``memory`` each reads and the ``label`` a one-hot model is fed."""

    obs_pose: jax.Array
    obs_betas: jax.Array
    obs_camera: jax.Array
    est_pose: jax.Array
    est_betas: jax.Array
    est_camera: jax.Array
    pose: jax.Array
    betas: jax.Array
    camera: jax.Array
    keypoints2d: jax.Array
    visibility: jax.Array
    label: jax.Array
    memory: jax.Array


def make_batch(windows: Windows, index, *, memory=None, label=None) -> Batch:
    """The windows at ``index``; ``memory`` / ``label`` default to the true labels."""
    w = windows.subset(index)
    label = w.label if label is None else np.asarray(label)[index]
    memory = label if memory is None else np.asarray(memory)[index]
    return Batch(
        w.obs_pose,
        w.obs_betas,
        w.obs_camera,
        w.est_pose,
        w.est_betas,
        w.est_camera,
        w.pose,
        w.betas,
        w.camera,
        w.keypoints2d,
        w.visibility.astype(np.float32),
        label.astype(np.int32),
        memory.astype(np.int32),
    )


def _per_frame(x, count):
    """``[B, T, ...]`` per-frame values -> their sum over everything, divided by ``count``
    (the shared constant: windows x frames scored)."""
    return jnp.sum(x) / count


def _sq(x):
    return jnp.sum(jnp.square(x), axis=-1)


def _joints(basis: JointBasis, pose, betas):
    return pose_joints(basis, pose, betas)


def _project(joints, camera):
    return camera[..., None, :1] * (joints[..., :2] + camera[..., None, 1:])


def facing_turn(root):
    """``[..., 3, 3]`` root rotations -> ``[..., 3, 3]`` the turns about the vertical (Y)
    axis that make each face +Z: its yaw undone, tilt and roll kept. The turn the bank's
    items get (:func:`actionkit.memory.dynamics.cut_items`; a test checks they agree)."""
    forward = root[..., :, 2]  # where the body's +Z points
    yaw = jnp.arctan2(forward[..., 0], forward[..., 2])
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    o, i = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, o, -s], -1), jnp.stack([o, i, o], -1),
                      jnp.stack([s, o, c], -1)], -2)  # fmt: skip


def heading_turns(obs_pose):
    """``obs_pose [B, T_obs, 72]`` -> ``[B, 3, 3]``: the turn about the vertical that makes
    each window's last observed frame face +Z (what the bank's items are turned by)."""
    return facing_turn(axis_angle_to_matrix(obs_pose[:, -1, :3]))


def turn_roots(pose, turn):
    """``pose [B, T, 72]`` with each root rotation ``R`` replaced by ``turn[b] @ R``
    (principal-branch axis-angle; other joints unchanged)."""
    root = jnp.einsum("bij,btjk->btik", turn, axis_angle_to_matrix(pose[..., :3]))
    return jnp.concatenate([matrix_to_axis_angle(root), pose[..., 3:]], axis=-1)


def unturn_joints(joints, turn):
    """Joints ``[B, T, J, 3]`` of poses turned by ``turn`` -> the joints of the unturned
    poses: the root joint does not move with the root's rotation, the rest turn about it."""
    root = joints[..., :1, :]
    return root + jnp.einsum("bji,btkj->btki", turn, joints - root)


def in_heading_frame(batch: Batch) -> tuple[Batch, jax.Array]:
    """``(batch with every θ turned by heading_turns, the turns [B, 3, 3])``."""
    turn = jax.lax.stop_gradient(heading_turns(batch.obs_pose))
    turned = {k: turn_roots(getattr(batch, k), turn) for k in ("obs_pose", "est_pose", "pose")}
    return batch._replace(**turned), turn


class Frozen(NamedTuple):
    """What the loss reads but never trains: the joint basis, the bank, the pose prior
    (a :class:`~actionkit.estimate.prior.PosePrior`, or its :meth:`~actionkit.estimate.
    prior.PosePrior.factored` form, which training uses: :func:`prepared`), and the
    skeleton classifier's state (``None`` without the action loss)."""

    basis: JointBasis
    bank: BankArrays
    prior: object
    classifier: object


def prepared(frozen: Frozen) -> Frozen:
    """``frozen`` with the prior's Cholesky factors computed once (the same loss; inside
    the step they cost an eighth of it)."""
    from ..estimate.prior import PosePrior

    prior = frozen.prior
    return frozen._replace(prior=prior.factored() if isinstance(prior, PosePrior) else prior)


def loss_terms(
    model: M.Predictor, batch: Batch, frozen: Frozen, *, classifier_def=None, stage: int = 2
) -> dict:
    """The weighted-sum's terms (see the module docstring), each a scalar."""
    memory = row_memory(frozen.bank, batch.memory) if model.config.uses_bank else None
    batch, turn = in_heading_frame(batch)
    n_win = batch.pose.shape[0]
    if stage == 1:
        pose, betas, camera = model.autoencode(
            batch.est_pose, batch.est_betas, batch.est_camera, memory, batch.label
        )
        count = n_win * batch.pose.shape[1]
        return {
            "parameter": _per_frame(
                _sq(pose - batch.pose)
                + _sq(betas - batch.betas[:, None])
                + _sq(camera - batch.camera),
                count,
            )
        }
    future = batch.pose.shape[1] - OBSERVED
    out = model(
        batch.obs_pose, batch.obs_betas, batch.obs_camera, memory, batch.label, future=future
    )
    sl = slice(1, None)  # frames 2 … T
    count = n_win * (batch.pose.shape[1] - 1)
    per_frame = lambda x: _per_frame(x, count)  # noqa: E731
    true_betas = batch.betas[:, None]
    terms = {
        "parameter": per_frame(
            _sq(out.pose - batch.pose[:, sl])
            + _sq(out.betas - true_betas)
            + _sq(out.camera - batch.camera[:, sl])
        )
    }
    targets = jax.lax.stop_gradient(
        model.encode(batch.est_pose[:, sl], batch.est_betas[:, sl], batch.est_camera[:, sl])
    )
    mse = lambda p, t: jnp.mean(jnp.square(p - t), -1)  # noqa: E731
    terms["latent"] = per_frame(sum(mse(p, t) for p, t in zip(out.latents, targets)))
    joints = _joints(frozen.basis, out.pose, out.betas)  # [B, T-1, 24, 3], heading frame
    truth = jax.lax.stop_gradient(
        _joints(frozen.basis, batch.pose[:, sl], jnp.broadcast_to(true_betas, out.betas.shape))
    )
    rel = lambda j: j - j[..., :1, :]  # noqa: E731
    terms["joints3d"] = per_frame(jnp.sum(_sq(rel(joints) - rel(truth)), -1))
    vis = batch.visibility[:, sl]
    world = unturn_joints(joints, turn)  # the keypoints were seen in the world's frame
    terms["joints2d"] = per_frame(
        jnp.sum(vis * _sq(_project(world, out.camera) - batch.keypoints2d[:, sl]), -1)
    )
    terms["pose_prior"] = per_frame(frozen.prior.nll(out.pose))
    terms["shape"] = per_frame(_sq(out.betas))
    terms["shape_consistency"] = per_frame(_sq(out.betas[:, 1:] - out.betas[:, :-1]))
    if classifier_def is not None:
        from .classifiers import skeleton_log_probs

        # the classifier reads mean-shape joints (beta = 0), as it was trained: with one
        # subject per class, bone lengths would name the class; its features are
        # heading-aligned, so the turn does not change them
        fut = slice(-future, None)
        zero = jnp.zeros_like(out.betas[:, fut])
        true_future = batch.pose[:, sl][:, fut]
        log_c = jax.lax.stop_gradient(skeleton_log_probs(
            classifier_def, frozen.classifier, _joints(frozen.basis, true_future, zero)
        ))  # fmt: skip
        log_hat = skeleton_log_probs(
            classifier_def, frozen.classifier, _joints(frozen.basis, out.pose[:, fut], zero)
        )
        terms["action"] = jnp.mean(jnp.sum(jnp.exp(log_c) * (log_c - log_hat), -1))
    return terms


def total_loss(terms: Mapping, weights: Mapping):
    return sum(weights[k] * v for k, v in terms.items())
