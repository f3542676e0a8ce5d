"""Scoring a prediction of the 30 future frames of each window, as Sun et al. 2021's
tables do (§4, Tables 1-6; the protocol in ``shared/FACTS.md``).

For every window and every future frame (1..30):

- **PA-MPJPE** (mm): the 14 LSP joints of the predicted body (θ, β) against those of
  the true body (``windows.pose[:, 15:]``, ``windows.betas``) after a similarity
  Procrustes fit (:func:`actionkit.metrics.pa_mpjpe`); the joints scored are the
  visible ones (:func:`actionkit.estimate.regressor.lsp_visibility` of
  ``windows.visibility[:, 15:]``), and a frame with 6 or fewer is NaN;
- **PCK** (a fraction in [0, 1]): the predicted 24 SMPL joints projected by the
  predicted weak-perspective camera Π, against the 2D keypoints of the window
  (``windows.keypoints2d[:, 15:]``) under their visibility, after a scale-and-
  translation fit; threshold 0.05 x 224 px (:func:`actionkit.metrics.pck`'s defaults).

**With DTW** (``dtw=True``; PHD's and Sun et al.'s "with DTW" rows). Neither paper's
DTW code is public; this is our reading of the text. Per window, the 30 predicted frames
are aligned to the 30 true frames by :func:`actionkit.metrics.dtw_path` on the cost

    c[a, b] = mean over the 14 LSP joints k of | p_a,k - t_b,k |   (metres)

with ``p``, ``t`` the predicted and true LSP joints made root-relative (the pelvis, the
midpoint of the two LSP hips, subtracted per frame), every joint counted whatever its
visibility (the 3D truth has all of them; visibility only chooses what is scored).
Both metrics are then computed on the aligned pairs ``(a, b)`` of the path -- the
target frame ``b`` gives the truth and the visibility -- and the pairs that share a
true frame are averaged (:func:`actionkit.metrics.per_target_frame`), so the result is
still one number per window and *true* future frame. PCK uses the same path as
PA-MPJPE.

Windows are scored in chunks of :data:`CHUNK` (the last one padded by repeating its
last window), so one compiled function serves any number of windows.

Taught in the predictor chapter's notebook (coming).
"""

from __future__ import annotations

import warnings
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ..body.rotations import axis_angle_to_matrix
from ..metrics import TABLE_FRAMES, at_frames, dtw_path, lsp_joints, pa_mpjpe, pck
from ..metrics.errors import PELVIS
from ..metrics.joints import HEAD, SMPL_TO_LSP, head_top_vertex
from .data import FUTURE, LENGTH, OBSERVED

CHUNK = 128  # windows per compiled call
NUM_JOINTS = 24
NUM_BETAS = 10
# LSP visibility from SMPL's (head top takes the head's), as regressor.lsp_visibility
LSP_FROM_SMPL = np.array([*SMPL_TO_LSP, HEAD])


def _check(x, name: str, shape: tuple) -> np.ndarray:
    """``x`` as float32 of exactly ``shape``, or a ValueError naming ``name``."""
    x = np.asarray(x)
    if x.shape != shape:
        want = "[" + ", ".join(str(d) for d in shape) + "]"
        raise ValueError(f"{name}: expected shape {want}, got {x.shape}")
    if not (np.issubdtype(x.dtype, np.floating) or np.issubdtype(x.dtype, np.integer)):
        raise TypeError(f"{name}: expected a real numeric array, got dtype {x.dtype}")
    return x.astype(np.float32)


def _check_windows(windows) -> int:
    n = len(windows)
    want = {"pose": (n, LENGTH, 3 * NUM_JOINTS), "betas": (n, NUM_BETAS),
            "keypoints2d": (n, LENGTH, NUM_JOINTS, 2),
            "visibility": (n, LENGTH, NUM_JOINTS)}  # fmt: skip
    for field, shape in want.items():
        got = np.shape(getattr(windows, field))
        if got != shape:
            raise ValueError(f"windows.{field}: expected shape {list(shape)}, got {got}")
    return n


def project(joints, camera):
    """Weak perspective in jnp: ``joints [..., J, 3]``, ``camera [..., 3] (s, tx, ty)``
    -> ``[..., J, 2]`` = ``s * (X_xy + (tx, ty))``
    (:func:`actionkit.motion.camera.project_weak_perspective`, jit-able)."""
    scale, offset = camera[..., None, :1], camera[..., None, 1:]
    return scale * (joints[..., :2] + offset)


@partial(jax.jit, static_argnums=7)
def _features(model, basis, pose, betas, camera, true_pose, true_betas, head_top: int):
    """Per chunk of ``C`` windows, ``T = S = 30`` frames:
    pose ``[C, T, 72]``, betas ``[C, T, 10]``, camera ``[C, T, 3]``, true_pose ``[C, S, 72]``,
    true_betas ``[C, S, 10]`` -> predicted and true LSP joints ``[C, T, 14, 3]``,
    ``[C, S, 14, 3]``, and the predicted 2D joints ``[C, T, 24, 2]``."""
    from ..estimate.train import body_joints

    pred = lsp_joints(model, pose, betas, head_top=head_top)
    target = lsp_joints(model, true_pose, true_betas, head_top=head_top)
    rotations = axis_angle_to_matrix(pose.reshape(pose.shape[:-1] + (NUM_JOINTS, 3)))
    pred2d = project(body_joints(basis, rotations, betas), camera)  # [C, T, 24, 2]
    return pred, target, pred2d


def _root_relative(lsp):
    """``[..., 14, 3]`` minus the pelvis, the midpoint of LSP's two hips."""
    return lsp - jnp.mean(lsp[..., PELVIS, :], axis=-2, keepdims=True)


@jax.jit
def _dtw_costs(pred, target):
    """``[C, T, 14, 3]``, ``[C, S, 14, 3]`` -> ``[C, T, S]`` DTW frame costs (metres):
    ``cost[c, a, b]`` = mean over joints of ``|p[c, a] - t[c, b]|``, both root-relative."""
    p, t = _root_relative(pred), _root_relative(target)
    diff = p[:, :, None] - t[:, None, :]  # [C, T, S, 14, 3]
    return jnp.mean(jnp.linalg.norm(diff, axis=-1), axis=-1)


@jax.jit
def _path_scores(pred, target, pred2d, keypoints2d, visibility, i, j, valid):
    """Both metrics on the pairs of a path, averaged per true frame.

    Args:
      pred, target: ``[C, T, 14, 3]``, ``[C, S, 14, 3]`` LSP joints.
      pred2d, keypoints2d: ``[C, T, 24, 2]``, ``[C, S, 24, 2]``.
      visibility: ``[C, S, 24]`` bool (of the true frames).
      i, j: ``[C, L]`` int path steps (predicted frame ``i`` paired with true frame
        ``j``); valid: ``[C, L]`` bool, False on the padding after a path's end.
    Returns:
      PA-MPJPE, PCK ``[C, S]``.
    """
    take = jax.vmap(lambda x, k: x[k])  # [C, T, ...] at [C, L] -> [C, L, ...]
    vis24 = take(visibility, j)  # [C, L, 24]
    vis14 = vis24[..., LSP_FROM_SMPL]  # [C, L, 14]
    pa = pa_mpjpe(take(pred, i), take(target, j), vis14)  # [C, L]
    pk = pck(take(pred2d, i), take(keypoints2d, j), vis24)  # [C, L]
    num_s = target.shape[1]
    # onehot[c, l, s]: step l of window c is a pair with true frame s
    onehot = (j[..., None] == jnp.arange(num_s)[None, None]) & valid[..., None]  # [C, L, S]
    count = jnp.sum(onehot, axis=1).astype(pa.dtype)  # [C, S], >= 1 on any full path

    def per_true_frame(err):  # [C, L] -> [C, S]; a NaN pair makes its frame NaN
        return jnp.sum(jnp.where(onehot, err[..., None], 0.0), axis=1) / count

    return per_true_frame(pa), per_true_frame(pk)


def _padded(x: np.ndarray, size: int) -> np.ndarray:
    """``x [n, ...]`` with its last row repeated up to ``size`` rows."""
    return np.concatenate([x, np.repeat(x[-1:], size - len(x), axis=0)]) if len(x) < size else x


def _dtw_paths(cost: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``[C, T, S]`` costs -> ``i, j, valid [C, T + S - 1]``; rows past ``count`` (padding)
    get the identity path."""
    c, t, s = cost.shape
    length = t + s - 1
    i = np.zeros((c, length), np.int32)
    j = np.zeros((c, length), np.int32)
    valid = np.zeros((c, length), bool)
    for k in range(c):
        if k < count:
            pi, pj = dtw_path(cost[k])
        else:
            pi = pj = np.arange(min(t, s))
        i[k, : len(pi)], j[k, : len(pj)], valid[k, : len(pi)] = pi, pj, True
    return i, j, valid


def score_windows(model, pose, betas, camera, windows, *, dtw: bool = False,
                  basis=None) -> dict[str, np.ndarray]:  # fmt: skip
    """PA-MPJPE and PCK of a prediction of every window's 30 future frames.

    Args:
      model: the :class:`~actionkit.body.smpl.SMPLModel` (e.g. ``load_body()``).
      pose: ``[N, 30, 72]`` predicted θ (axis-angle) of the future frames.
      betas: ``[N, 30, 10]`` predicted β.
      camera: ``[N, 30, 3]`` predicted Π = (s, tx, ty).
      windows: the :class:`~actionkit.predict.data.Windows` predicted (``N`` of them).
      dtw: align each prediction to the truth in time first (the module docstring).
      basis: :func:`actionkit.estimate.train.joint_basis` of ``model`` (computed when None).
    Returns:
      ``{"pa_mpjpe": [N, 30] mm, "pck": [N, 30] fraction}`` float64, indexed by the true
      future frame; NaN where a frame has too few visible joints.
    """
    from ..estimate.train import joint_basis

    n = _check_windows(windows)
    pose = _check(pose, "pose", (n, FUTURE, 3 * NUM_JOINTS))
    betas = _check(betas, "betas", (n, FUTURE, NUM_BETAS))
    camera = _check(camera, "camera", (n, FUTURE, 3))
    if n == 0:
        return {"pa_mpjpe": np.zeros((0, FUTURE)), "pck": np.zeros((0, FUTURE))}
    basis = joint_basis(model) if basis is None else basis
    head_top = head_top_vertex(model)

    fut = slice(OBSERVED, LENGTH)
    true_pose = np.asarray(windows.pose, np.float32)[:, fut]
    true_betas = np.repeat(np.asarray(windows.betas, np.float32)[:, None], FUTURE, axis=1)
    keypoints = np.asarray(windows.keypoints2d, np.float32)[:, fut]
    visibility = np.asarray(windows.visibility, bool)[:, fut]
    identity = np.broadcast_to(np.arange(FUTURE, dtype=np.int32), (CHUNK, FUTURE))
    every = np.ones((CHUNK, FUTURE), bool)

    out = {"pa_mpjpe": [], "pck": []}
    for lo in range(0, n, CHUNK):
        part = slice(lo, min(lo + CHUNK, n))
        count = part.stop - lo
        args = [_padded(a[part], CHUNK) for a in (pose, betas, camera, true_pose, true_betas)]
        pred, target, pred2d = _features(model, basis, *args, head_top)
        if dtw:
            i, j, valid = _dtw_paths(np.asarray(_dtw_costs(pred, target)), count)
        else:
            i, j, valid = identity, identity, every
        pa, pk = _path_scores(pred, target, pred2d, _padded(keypoints[part], CHUNK),
                              _padded(visibility[part], CHUNK), i, j, valid)  # fmt: skip
        out["pa_mpjpe"].append(np.asarray(pa, np.float64)[:count])
        out["pck"].append(np.asarray(pk, np.float64)[:count])
    return {k: np.concatenate(v) for k, v in out.items()}


def at_horizons(scores, frames=TABLE_FRAMES) -> dict[int, float]:
    """``[N, 30]`` scores -> ``{frame: nanmean over windows}`` at 1-based future frames
    (default 1, 5, 10, 20, 30: the columns of Sun et al.'s tables)."""
    scores = np.asarray(scores, np.float64)
    if scores.ndim != 2:
        raise ValueError(f"scores: expected shape [N, T], got {scores.shape}")
    with warnings.catch_warnings():  # a frame no window scored is NaN, without a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        curve = np.nanmean(scores, axis=0) if len(scores) else np.full(scores.shape[1], np.nan)
    return at_frames(curve, frames)
