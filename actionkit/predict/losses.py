"""The predictor's losses (Eq. 6-10) and what they read: the bank as arrays, batches of
windows, and the frozen pieces (joint basis, bank, pose prior, skeleton classifier).

**Losses** (:func:`loss_terms`), each a squared norm over its dimensions summed over the
frames 2…T, as Eq. 7-9 write it, and averaged over windows; weighted by
:class:`~actionkit.predict.train.TrainConfig`'s ``weights``:

- ``parameter`` (Eq. 7): θ, β, Π against the truth;
- ``latent`` (Eq. 8): each predicted latent ``B̂_t`` against the encoding of the
  regressor's estimate of frame ``t``, ``B_t`` (gradient stopped on the target, so the
  encoder cannot shrink both to zero);
- ``joints3d``, ``joints2d`` (Eq. 9): root-relative 3D joints in metres (from forward
  kinematics of θ̂, β̂, never the skinned mesh) and their projection by Π̂ against the
  observed 2D keypoints, weighted by visibility;
- ``pose_prior``: the pose reasonability prior. The paper follows HMR's adversarial
  discriminator; the kit uses the Gaussian mixture of the 2D-to-3D chapter
  (:class:`~actionkit.estimate.prior.PosePrior`, its negative log-likelihood);
- ``shape``: ``‖β̂‖²``; ``shape_consistency``: ``‖β̂_t - β̂_{t-1}‖²``;
- ``action`` (``L_action``): ``KL(C ‖ Ĉ)`` between a frozen skeleton classifier's class
  probabilities on the true and the predicted 3D joints of the future frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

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


def _over_frames(x):
    """``[B, T, ...]`` per-frame values -> the sum over frames (Eq. 7-9 sum over t), averaged
    over windows and over any trailing axis."""
    x = jnp.sum(x, axis=1)
    return jnp.mean(x)


def _sq(x):
    return jnp.sum(jnp.square(x), axis=-1)


def _joints(basis: JointBasis, pose, betas):
    return pose_joints(basis, pose, betas)


def _project(joints, camera):
    return camera[..., None, :1] * (joints[..., :2] + camera[..., None, 1:])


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
    if stage == 1:
        pose, betas, camera = model.autoencode(
            batch.est_pose, batch.est_betas, batch.est_camera, memory, batch.label
        )
        return {
            "parameter": _over_frames(
                _sq(pose - batch.pose)
                + _sq(betas - batch.betas[:, None])
                + _sq(camera - batch.camera)
            )
        }
    future = batch.pose.shape[1] - OBSERVED
    out = model(
        batch.obs_pose, batch.obs_betas, batch.obs_camera, memory, batch.label, future=future
    )
    sl = slice(1, None)  # frames 2 … T
    true_betas = batch.betas[:, None]
    terms = {
        "parameter": _over_frames(
            _sq(out.pose - batch.pose[:, sl])
            + _sq(out.betas - true_betas)
            + _sq(out.camera - batch.camera[:, sl])
        )
    }
    targets = jax.lax.stop_gradient(
        model.encode(batch.est_pose[:, sl], batch.est_betas[:, sl], batch.est_camera[:, sl])
    )
    terms["latent"] = sum(
        _over_frames(jnp.mean(jnp.square(p - t), -1)) for p, t in zip(out.latents, targets)
    )
    joints = _joints(frozen.basis, out.pose, out.betas)  # [B, T-1, 24, 3]
    truth = jax.lax.stop_gradient(
        _joints(frozen.basis, batch.pose[:, sl], jnp.broadcast_to(true_betas, out.betas.shape))
    )
    rel = lambda j: j - j[..., :1, :]  # noqa: E731
    terms["joints3d"] = _over_frames(jnp.sum(_sq(rel(joints) - rel(truth)), -1))
    vis = batch.visibility[:, sl]
    terms["joints2d"] = _over_frames(
        jnp.sum(vis * _sq(_project(joints, out.camera) - batch.keypoints2d[:, sl]), -1)
    )
    terms["pose_prior"] = _over_frames(frozen.prior.nll(out.pose))
    terms["shape"] = _over_frames(_sq(out.betas))
    terms["shape_consistency"] = _over_frames(_sq(out.betas[:, 1:] - out.betas[:, :-1]))
    if classifier_def is not None:
        from .classifiers import skeleton_log_probs

        # the classifier reads mean-shape joints (beta = 0), as it was trained: with one
        # subject per class, bone lengths would name the class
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
