"""The non-learned rows of Sun et al. 2021's Table 1: answers to "what are the next 30
frames?" that need no training, to place the predictor between a floor and a ceiling.

- :func:`constant`  the regressor's estimate of the last observed frame, held for all 30
                    future frames (the motion stops);
- :func:`oracle`    the frozen regressor run on the true future frames themselves
                    (``est_*[:, 15:]``): no prediction can beat the estimator it is fed by,
                    so this is the upper bound;
- :func:`nearest_neighbour`  the training window whose observed motion is closest, and
                    what truly happened after it (:func:`nearest_indices`).

The paper describes its Nearest Neighbor baseline in one line and no code is public;
the choices here are ours, stated in :func:`nearest_indices`.

Every baseline returns a :class:`Prediction` of the 30 future frames, the input of
:func:`actionkit.predict.evaluate.score_windows`. Taught in the predictor chapter's
notebook (coming).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..body.rotations import axis_angle_to_matrix
from .data import FUTURE, OBSERVED

NN_CHUNK = 256  # windows per compiled call of the nearest-neighbour search


class Prediction(NamedTuple):
    """A prediction of the future frames of ``N`` windows (float32 NumPy).

    Attributes:
      pose: ``[N, 30, 72]`` θ, axis-angle.
      betas: ``[N, 30, 10]`` β.
      camera: ``[N, 30, 3]`` Π = (s, tx, ty).
    """

    pose: np.ndarray
    betas: np.ndarray
    camera: np.ndarray


def _held(x) -> np.ndarray:
    """``[N, D]`` -> ``[N, 30, D]``: one frame repeated over the future."""
    x = np.asarray(x, np.float32)
    return np.repeat(x[:, None], FUTURE, axis=1)


def constant(windows) -> Prediction:
    """The regressor's estimate of the last observed frame (``obs_*[:, -1]``), 30 times."""
    return Prediction(_held(windows.obs_pose[:, -1]), _held(windows.obs_betas[:, -1]),
                      _held(windows.obs_camera[:, -1]))  # fmt: skip


def oracle(windows) -> Prediction:
    """The regressor's estimate of the true future frames (``est_*[:, 15:]``)."""
    fut = slice(OBSERVED, OBSERVED + FUTURE)
    return Prediction(*(np.asarray(getattr(windows, f"est_{k}")[:, fut], np.float32)
                        for k in ("pose", "betas", "camera")))  # fmt: skip


# --- nearest neighbour -----------------------------------------------------------------------


@jax.jit
def _observed_joints(basis, pose, betas):
    """``pose [C, 15, 72]``, ``betas [C, 15, 10]`` -> ``[C, 15 * 24 * 3]`` root-relative
    joints, flattened."""
    from ..estimate.train import body_joints

    rotations = axis_angle_to_matrix(pose.reshape(pose.shape[:-1] + (-1, 3)))  # [C, 15, 24, 3, 3]
    joints = body_joints(basis, rotations, betas)  # [C, 15, 24, 3]
    joints = joints - joints[..., :1, :]  # the pelvis (SMPL joint 0) at the origin, per frame
    return joints.reshape(joints.shape[0], -1)


def _chunks(n: int, chunk: int):
    for lo in range(0, n, chunk):
        yield slice(lo, min(lo + chunk, n))


def _padded(x: np.ndarray, size: int) -> np.ndarray:
    return np.concatenate([x, np.repeat(x[-1:], size - len(x), axis=0)]) if len(x) < size else x


def observed_features(windows, basis, *, chunk: int = NN_CHUNK) -> np.ndarray:
    """``[N, 15 * 24 * 3]`` float32: the root-relative 3D joints (metres) of the regressor's
    estimate of each window's 15 observed frames (``obs_pose``, ``obs_betas``), flattened."""
    pose = np.asarray(windows.obs_pose, np.float32)
    betas = np.asarray(windows.obs_betas, np.float32)
    if pose.ndim != 3 or pose.shape[1:] != (OBSERVED, 72):
        raise ValueError(f"windows.obs_pose: expected shape [N, {OBSERVED}, 72], got {pose.shape}")
    if betas.shape != pose.shape[:2] + (10,):
        raise ValueError(f"windows.obs_betas: expected shape [{len(pose)}, {OBSERVED}, 10], "
                         f"got {betas.shape}")  # fmt: skip
    out = [np.asarray(_observed_joints(basis, _padded(pose[s], chunk), _padded(betas[s], chunk)))
           [: s.stop - s.start] for s in _chunks(len(pose), chunk)]  # fmt: skip
    return np.concatenate(out) if out else np.zeros((0, OBSERVED * 24 * 3), np.float32)


@jax.jit
def _nearest(query, train, train_sq):
    """``query [C, F]``, ``train [M, F]``, ``train_sq [M]`` -> argmin over ``M`` of the
    squared L2 distance, ``|q|^2 + |t|^2 - 2 q . t`` (``[C]`` int)."""
    # d[c, m] = |q_c|^2 + |t_m|^2 - 2 sum_f q[c, f] t[m, f]
    d = jnp.sum(query**2, axis=-1)[:, None] + train_sq[None, :] - 2.0 * query @ train.T
    return jnp.argmin(d, axis=-1)


def _basis(model, basis):
    from ..estimate.train import joint_basis

    if basis is not None:
        return basis
    if model is None:
        from ..body.makehuman.build import load_body

        model = load_body()
    return joint_basis(model)


def nearest_indices(train, query, model=None, *, basis=None, chunk: int = NN_CHUNK) -> np.ndarray:
    """For each query window, the index of the training window whose observed motion is
    closest: ``[N_query]`` int64 into ``train``.

    Features (:func:`observed_features`): the 24 joints of the regressor's estimate of the
    15 observed frames, each frame's pelvis moved to the origin, flattened (15 x 24 x 3);
    distance: squared Euclidean. Only what a predictor may see at test time enters (the
    estimates, not the truth). Root-relative keeps the body's orientation (the root
    rotation turns every joint) and drops only where it stands. Ties go to the lower index.

    Args:
      train, query: :class:`~actionkit.predict.data.Windows`.
      model: the body model whose joints are compared (default ``load_body()``);
        ignored when ``basis`` is given.
      basis: its :func:`~actionkit.estimate.train.joint_basis`.
      chunk: query windows per compiled call (the last one padded).
    """
    if len(train) == 0:
        raise ValueError("train: expected at least one training window, got none")
    basis = _basis(model, basis)
    train_f = observed_features(train, basis, chunk=chunk)
    query_f = observed_features(query, basis, chunk=chunk)
    # centre both on the training mean: the distances are unchanged, and |x|^2 - 2 x.y + |y|^2
    # loses less to float32 cancellation
    mean = train_f.mean(axis=0, dtype=np.float64).astype(np.float32)
    train_f, query_f = jnp.asarray(train_f - mean), query_f - mean
    train_sq = jnp.sum(train_f**2, axis=-1)
    out = [np.asarray(_nearest(_padded(query_f[s], chunk), train_f, train_sq))[: s.stop - s.start]
           for s in _chunks(len(query_f), chunk)]  # fmt: skip
    return np.concatenate(out).astype(np.int64) if out else np.zeros(0, np.int64)


def nearest_neighbour(train, query, model=None, *, basis=None, chunk: int = NN_CHUNK,
                      indices=None) -> Prediction:  # fmt: skip
    """The Nearest Neighbor row: the true continuation of the closest training window.

    The pose is the neighbour's true future, ``train.pose[k, 15:]`` for ``k`` =
    :func:`nearest_indices` (or ``indices``, when the caller has them already). β and Π are
    the query's own estimate of its last observed frame, held: another person's shape and
    another clip's camera say nothing about this one, and would only add their
    difference to the error.

    Args: as :func:`nearest_indices`; ``indices [N_query]`` skips the search.
    """
    if indices is None:
        indices = nearest_indices(train, query, model, basis=basis, chunk=chunk)
    indices = np.asarray(indices)
    if indices.shape != (len(query),):
        raise ValueError(f"indices: expected shape [{len(query)}], got {indices.shape}")
    pose = np.asarray(train.pose, np.float32)[indices, OBSERVED : OBSERVED + FUTURE]
    held = constant(query)
    return Prediction(pose, held.betas, held.camera)
