"""Fitting tools for SMPL-format bodies: pose blend shapes and joint regressors.

A body built from artist assets has a template, skinning weights and a
skeleton, but not the two learned parts of SMPL:

- **pose blend shapes** (``posedirs``), the correctives that fix LBS's
  artifacts. :func:`fit_pose_blend_shapes` learns them so that LBS plus
  correctives approaches dual quaternion skinning
  (:func:`~actionkit.body.skinning.dual_quaternion_skinning`), which does not
  collapse twisted limbs (it does not keep volume either: it bulges at bends),
  on random poses (:func:`sample_poses`);
- a **joint regressor** (``J_regressor``), so that joints follow body shape.
  :func:`fit_joint_regressor` fits a sparse, non-negative, rows-sum-to-1 one
  from example shapes and their joints.

The shape space is a PCA of a population (:func:`principal_components`), its
components scaled by their standard deviations (:func:`scale_components`).

All are generic over any SMPL-format model and tested on the toy model.
Units: metres in, millimetres in the reports. Shapes: ``N`` poses or shapes,
``V`` vertices, ``J`` joints, ``P = 207`` pose features.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from tqdm import tqdm  # plain text bars: tqdm.auto warns in kernels without ipywidgets

from .kinematics import forward_kinematics
from .rotations import axis_angle_to_matrix
from .skeleton import NUM_JOINTS, NUM_POSE_FEATURES, SMPL_JOINT_NAMES
from .skinning import dual_quaternion_skinning
from .smpl import (
    SMPLModel,
    linear_blend_skinning,
    pose_blend,
    pose_features,
    regress_joints,
    skinning_transforms,
)

# reported regions: vertices whose *dominant* joint (largest weight) is one of these
REGIONS: dict[str, tuple[str, ...]] = {
    "shoulders": ("left_shoulder", "right_shoulder"),
    "elbows": ("left_elbow", "right_elbow"),
    "wrists": ("left_wrist", "right_wrist"),
    "hips": ("left_hip", "right_hip"),
    "knees": ("left_knee", "right_knee"),
}


# --- random poses --------------------------------------------------------------------


def _joint_indices(joints) -> list[int]:
    if joints is None:
        return list(range(1, NUM_JOINTS))
    out = []
    for j in joints:
        idx = SMPL_JOINT_NAMES.index(j) if isinstance(j, str) and j in SMPL_JOINT_NAMES else j
        if not isinstance(idx, (int, np.integer)) or not 1 <= idx < NUM_JOINTS:
            raise ValueError(
                f"joints: expected SMPL joint names or indices in [1, {NUM_JOINTS}) "
                f"(the root is never posed), got {j!r}"
            )
        out.append(int(idx))
    return out


def sample_poses(key: jax.Array, num: int, scale: float | Sequence[float] = 0.5, joints=None):
    """Random body poses for fitting correctives. ``-> [num, 72]`` float32.

    Each posed joint's axis-angle components are independent truncated normals,
    ``scale_j * N(0, 1)`` cut at two standard deviations, so no component
    exceeds ``2 scale_j`` radians (with the default 0.5: up to 1 rad per axis,
    about 0.87 rad, 50 degrees, of total angle on average). The root stays zero
    (pose correctives ignore it) and so do joints left out of ``joints``.

    This is a crude stand-in for real joint limits: knees bend both ways and
    spines twist as far as shoulders. That is fine for learning correctives,
    which should cover more than the poses a body will take.

    Args:
      key: ``jax.random`` key; the same key gives the same poses.
      num: number of poses ``N``.
      scale: standard deviation in radians, one for all joints or 24 values
        (one per SMPL joint; the root's is ignored).
      joints: names or indices of the joints to pose (default all but the root).
    """
    if not isinstance(num, (int, np.integer)) or num < 0:
        raise ValueError(f"num: expected a non-negative int, got {num!r}")
    scale = np.asarray(scale, np.float32)
    if scale.shape not in ((), (NUM_JOINTS,)):
        raise ValueError(f"scale: expected a float or shape [{NUM_JOINTS}], got {scale.shape}")
    if np.any(scale < 0):
        raise ValueError(f"scale: expected non-negative standard deviations, got {scale}")
    mask = np.zeros((NUM_JOINTS, 1), np.float32)
    mask[_joint_indices(joints)] = 1.0
    std = mask * np.broadcast_to(scale, (NUM_JOINTS,))[:, None]  # [24, 1]
    std = np.broadcast_to(std, (int(num), NUM_JOINTS, 3))
    unit = jax.random.truncated_normal(key, -2.0, 2.0, std.shape)
    return (unit * jnp.asarray(std)).reshape(int(num), 3 * NUM_JOINTS)


# --- pose blend shapes ---------------------------------------------------------------


def _damped_solve(m, r, damping: float):
    """``((1 - damping) M^T M + damping I)^-1 M^T r`` per vertex, by the 3x3 adjugate.

    A blended rotation has singular values ``s`` in ``[0, 1]``; along each, this
    scales by ``s / ((1 - damping) s^2 + damping)`` instead of ``1 / s``: exactly 1
    where ``M`` is a rotation (``s = 1``: no bias on rigidly skinned vertices), at most
    ``1 / (2 sqrt(damping (1 - damping)))`` where LBS collapses (``s -> 0``), where
    plain Tikhonov ``M^T M + damping I`` would also shrink the well-posed vertices.

    ``[..., 9]`` (row-major ``M``), ``[..., 3] -> [..., 3]``. Written out, not
    ``jnp.linalg.solve``: millions of 3x3 systems as one fused elementwise pass.
    """
    c = [[m[..., 3 * a + b] for b in range(3)] for a in range(3)]  # c[a][b] = M_ab
    h = [[(1 - damping) * sum(c[k][a] * c[k][b] for k in range(3)) + (damping if a == b else 0.0)
          for b in range(3)] for a in range(3)]  # fmt: skip
    rhs = [sum(c[k][a] * r[..., k] for k in range(3)) for a in range(3)]  # M^T r
    # H is symmetric positive definite (damping > 0): its adjugate is its cofactor matrix
    cof = [[h[(a + 1) % 3][(b + 1) % 3] * h[(a + 2) % 3][(b + 2) % 3]
            - h[(a + 1) % 3][(b + 2) % 3] * h[(a + 2) % 3][(b + 1) % 3]
            for b in range(3)] for a in range(3)]  # fmt: skip
    det = sum(h[0][b] * cof[0][b] for b in range(3))
    return jnp.stack([sum(cof[a][b] * rhs[b] for b in range(3)) / det for a in range(3)], -1)


@functools.partial(jax.jit, static_argnames=("target", "damping"))
def _pose_data(model: SMPLModel, poses, target, damping):
    """Everything the fit needs from a batch of poses ``[B, 72]`` (template shape).

    Returns ``features [B, P]``, the rest-space target offsets ``d* [B, V, 3]``,
    the skinning transforms ``A [B, J, 3, 4]``, the target vertices ``[B, V, 3]``
    and the distance ``[B, V]`` from plain LBS to the target.
    """
    lead = poses.shape[:-1]
    rotations = axis_angle_to_matrix(poses.reshape(lead + (model.num_joints, 3)))
    rest_joints = regress_joints(model.J_regressor, model.v_template)  # [J, 3]
    rest_joints = jnp.broadcast_to(rest_joints, lead + rest_joints.shape)
    G = forward_kinematics(rotations, rest_joints, model.parents)
    A = skinning_transforms(G, rest_joints)  # [B, J, 3, 4]
    verts = jnp.broadcast_to(model.v_template, lead + model.v_template.shape)
    lbs = linear_blend_skinning(model.weights, A, verts)
    goal = target(model.weights, A, verts)
    # LBS of (v + d) is LBS(v) + M_v d with M_v = sum_j w_vj R_j, so the rest-space
    # offset that reaches the target is M_v^-1 (goal - lbs). M_v is singular where
    # LBS collapses (a 180 degree twist, 50/50): damp the inverse there, or a few
    # metre-sized offsets would dominate the least squares.
    flat_rot = A[..., :3].reshape(lead + (model.num_joints, 9))
    m = jnp.einsum("vj,...jk->...vk", model.weights, flat_rot)  # [B, V, 9]
    offsets = _damped_solve(m, goal - lbs, damping)
    return pose_features(rotations), offsets, A, goal, jnp.linalg.norm(lbs - goal, axis=-1)


@jax.jit
def _corrected_distance(model: SMPLModel, posedirs, features, A, goal):
    """``[B, V]`` distance from LBS with correctives ``posedirs`` to the target."""
    lead = features.shape[:-1]
    verts = jnp.broadcast_to(model.v_template, lead + model.v_template.shape)
    skinned = linear_blend_skinning(model.weights, A, verts + pose_blend(posedirs, features))
    return jnp.linalg.norm(skinned - goal, axis=-1)


def _local_features(weights: np.ndarray, parents: Sequence[int]) -> dict[tuple[int, ...], list]:
    """Group vertices by the joints whose local rotations can move them off LBS.

    The gap DQS - LBS at a vertex, pulled back to rest space by ``M_v``, is unchanged by a
    rigid motion shared by all the joints it is skinned to (both skinnings and
    ``M_v`` move with it). So it depends only on the *relative* transforms of
    those joints: on the local rotations along the tree paths between them,
    excluding their lowest common ancestor (whose rotation moves them all).
    A vertex bound to a single joint needs no corrective at all. (For a custom
    target that is not equivariant this way the grouping is only a prior, which
    ``locality="auto"`` checks on held-out poses.)

    Returns ``{joint tuple: vertex indices}``; joint indices are ``1..J-1``.
    """
    chains = []
    for j in range(len(parents)):
        c = [j]
        while parents[c[-1]] >= 0:
            c.append(parents[c[-1]])
        chains.append(c)  # joint, parent, ..., root
    groups: dict[tuple[int, ...], list] = {}
    for v, row in enumerate(weights):
        influences = np.flatnonzero(row > 0)
        common = (
            set.intersection(*(set(chains[j]) for j in influences)) if len(influences) else set()
        )
        lca = max(common, default=0)  # deepest shared ancestor: indices grow with depth
        support = set()
        for j in influences:
            support.update(chains[j][: chains[j].index(lca)] if lca in chains[j] else chains[j])
        support.discard(0)  # the root has no pose feature
        groups.setdefault(tuple(sorted(support)), []).append(v)
    return groups


def _solve_posedirs(ftf, ftd, ridge, groups):
    """Ridge solution ``[V*3, P]``; with ``groups``, each vertex only sees its joints."""
    num_p = ftf.shape[0]
    lhs = ftf + ridge * np.eye(num_p)
    if groups is None:
        return np.linalg.solve(lhs, ftd).T  # one P x P system, all V*3 right-hand sides
    out = np.zeros((ftd.shape[1], num_p))
    for joints, verts in groups.items():
        if not joints:
            continue
        cols = np.concatenate([np.arange(9 * (j - 1), 9 * j) for j in joints])
        rows = (3 * np.asarray(verts)[:, None] + np.arange(3)).ravel()  # n = 3 v + c
        sol = np.linalg.solve(lhs[np.ix_(cols, cols)], ftd[np.ix_(cols, rows)])
        out[np.ix_(rows, cols)] = sol.T
    return out


def _error_stats(dist_mm: np.ndarray, prefix: str, regions: dict) -> dict[str, float]:
    """Mean and 95th percentile of ``[N, V]`` distances, overall and per region."""
    out = {
        f"{prefix}_mean_mm": float(dist_mm.mean()),
        f"{prefix}_p95_mm": float(np.percentile(dist_mm, 95)),
    }
    for name, verts in regions.items():
        d = dist_mm[:, verts]
        out[f"{name}_{prefix}_mean_mm"] = float(d.mean()) if d.size else float("nan")
        out[f"{name}_{prefix}_p95_mm"] = float(np.percentile(d, 95)) if d.size else float("nan")
    return out


def fit_pose_blend_shapes(
    model: SMPLModel,
    key: jax.Array,
    num_poses: int = 1500,
    target: str | Callable = "dqs",
    ridge: float = 1e-3,
    holdout: float = 0.2,
    batch: int = 128,
    *,
    locality: bool | str = True,
    damping: float = 0.3,
    scale: float | Sequence[float] = 0.5,
    progress: bool = True,
):
    """Learn pose blend shapes that make LBS + correctives approach ``target``.

    For pose features ``f`` (207) the correctives are ``d = P f`` in rest space
    and LBS gives ``v' = LBS(v) + M_v d_v``, ``M_v = sum_j w_vj R_j``. Per pose and
    vertex the offset that would hit the target exactly is
    ``d*_v = M_v^-1 (target_v - LBS_v)`` (damped where ``M_v`` is near singular);
    ``P`` is its ridge least-squares fit over random poses (:func:`sample_poses`,
    template shape, ``model.posedirs`` ignored):
    ``min_P  mean_poses ||d* - P f||^2 + ridge ||P||^2``. All ``V*3`` outputs
    share one design matrix, so this is one ``P x P`` solve in float64.

    With ``locality`` each vertex may only use the features of the joints that
    can move it off LBS (see ``_local_features``: the joints on the tree paths
    between its influencing joints). The default is local: it won on every toy
    model tried while this was written, so the choice was made without looking
    at the body it is used on. ``"auto"`` fits both and keeps the one with the
    lower held-out error; since that picks on the held-out poses, use it to
    explore, not for numbers you report. With ``"auto"`` both errors are reported.

    Correctives fitted at the template shape also act on other betas (SMPL's
    posedirs do too); they stay zero in the rest pose by construction (``f = 0``).

    Args:
      model: any SMPL-format model.
      key: ``jax.random`` key for the poses; same key, same result.
      num_poses: ``N``, training plus held-out.
      target: ``"dqs"`` or a skinning function with the signature of
        :func:`~actionkit.body.skinning.dual_quaternion_skinning`.
      ridge: ridge weight on ``||P||^2`` (relative to the mean over poses).
      holdout: fraction of the poses held out for the report, in ``(0, 1)``.
      batch: poses per jitted step (peak memory grows as ``batch * V * J``).
      locality: ``True``, ``False`` or ``"auto"``.
      damping: in ``(0, 1]``, for the damped inverse
        ``((1 - damping) M^T M + damping I)^-1 M^T``: exact where ``M_v`` is a
        rotation, the gain capped at ``1 / (2 sqrt(damping (1 - damping)))`` (1.09
        at the default) where LBS collapses. Picked on the toy model, whose
        held-out mean error is 8.6 mm at 0.01 and 7.0 mm at 0.3.
      scale: pose standard deviation for :func:`sample_poses`.
      progress: show a tqdm bar (it appears only after 2 s).

    Returns:
      ``(posedirs [V, 3, 207] in the model's dtype, report)``. The report is a dict
      of floats, distances in mm over held-out poses x vertices: ``lbs_*`` plain LBS
      vs target, ``fit_*`` with the chosen correctives, ``global_fit_*`` and
      ``local_fit_*`` for each variant fitted, each ``*_mean_mm`` and ``*_p95_mm``,
      also per region (``elbows_lbs_mean_mm``, ...: vertices whose dominant joint
      is in :data:`REGIONS`, so regions do not overlap); ``{region}_num_vertices``,
      ``local`` (1.0 if the local fit was kept), ``num_train``, ``num_holdout``,
      ``seconds``.
    """
    start = time.perf_counter()
    if not isinstance(model, SMPLModel):
        raise TypeError(f"model: expected an SMPLModel, got {type(model).__name__}")
    if model.num_joints != NUM_JOINTS:
        raise ValueError(f"model: expected {NUM_JOINTS} joints, got {model.num_joints}")
    if target == "dqs":
        target = dual_quaternion_skinning
    elif not callable(target):
        raise ValueError(f"target: expected 'dqs' or a skinning function, got {target!r}")
    if not 0.0 < holdout < 1.0:
        raise ValueError(f"holdout: expected a fraction in (0, 1), got {holdout}")
    num_hold = int(round(holdout * num_poses))
    if num_hold < 1 or num_poses - num_hold < 1:
        raise ValueError(
            f"num_poses: expected enough poses for both splits at holdout = {holdout}, "
            f"got {num_poses} ({num_poses - num_hold} train, {num_hold} held out)"
        )
    if ridge < 0:
        raise ValueError(f"ridge: expected a non-negative float, got {ridge}")
    if not 0.0 < damping <= 1.0:
        raise ValueError(f"damping: expected a float in (0, 1], got {damping}")
    if locality not in (True, False, "auto"):
        raise ValueError(f"locality: expected True, False or 'auto', got {locality!r}")
    if batch < 1:
        raise ValueError(f"batch: expected a positive int, got {batch}")

    poses = np.asarray(sample_poses(key, num_poses, scale))
    num_train = num_poses - num_hold  # the poses are i.i.d.: the last ones are held out
    num_v, num_p = model.num_vertices, NUM_POSE_FEATURES
    ftf = np.zeros((num_p, num_p))
    ftd = np.zeros((num_p, num_v * 3))
    held = []  # (features, A, goal, plain-LBS distance) per held-out batch
    bar = tqdm(
        total=num_poses, unit="pose", desc="pose blend shapes", delay=2, disable=not progress
    )
    for lo in range(0, num_poses, batch):
        chunk = poses[lo : lo + batch]
        size = len(chunk)
        # pad to a fixed batch so the jitted step compiles once (zero pose: zero data)
        padded = np.concatenate([chunk, np.zeros((batch - size, chunk.shape[1]), chunk.dtype)])
        feats, offsets, A, goal, dist = _pose_data(model, jnp.asarray(padded), target, damping)
        n_tr = int(np.clip(num_train - lo, 0, size))  # rows of this chunk that train
        if n_tr:
            f = np.asarray(feats[:n_tr], np.float64)
            ftf += f.T @ f
            ftd += f.T @ np.asarray(offsets[:n_tr], np.float64).reshape(n_tr, -1)
        if n_tr < size:
            held.append((feats[n_tr:size], A[n_tr:size], goal[n_tr:size], dist[n_tr:size]))
        bar.update(size)
    bar.close()
    ftf /= num_train  # the mean over poses, so `ridge` does not depend on N
    ftd /= num_train

    dominant = np.asarray(jnp.argmax(model.weights, axis=-1))
    regions = {name: np.flatnonzero(np.isin(dominant, [SMPL_JOINT_NAMES.index(j) for j in js]))
               for name, js in REGIONS.items()}  # fmt: skip
    report: dict[str, float] = {"num_train": float(num_train), "num_holdout": float(num_hold)}
    report.update({f"{name}_num_vertices": float(len(v)) for name, v in regions.items()})
    plain = np.concatenate([np.asarray(h[3]) for h in held]) * 1e3
    report.update(_error_stats(plain, "lbs", regions))

    variants = ["global", "local"] if locality == "auto" else ["local" if locality else "global"]
    best = None
    for name in variants:
        local = name == "local"
        groups = _local_features(np.asarray(model.weights), model.parents) if local else None
        flat = _solve_posedirs(ftf, ftd, ridge, groups)
        posedirs = jnp.asarray(flat.reshape(num_v, 3, num_p), model.dtype)
        dist = np.concatenate(
            [np.asarray(_corrected_distance(model, posedirs, f, A, g)) for f, A, g, _ in held]
        ) * 1e3  # fmt: skip
        report.update(_error_stats(dist, f"{name}_fit", regions))
        if best is None or dist.mean() < best[0].mean():
            best = (dist, name, posedirs)
    dist, name, posedirs = best
    report.update(_error_stats(dist, "fit", regions))
    report["local"] = float(name == "local")
    report["seconds"] = time.perf_counter() - start
    return posedirs, report


# --- joint regressor -----------------------------------------------------------------


def fit_joint_regressor(
    vertices,
    joints,
    *,
    support: int = 64,
    holdout: float = 0.2,
    key: jax.Array | None = None,
    min_weight: float = 1e-9,
):
    """Fit a sparse non-negative joint regressor whose rows sum to 1.

    For each joint, the candidates are the ``support`` vertices nearest to it in
    the mean training shape; its row ``r`` solves, over the training shapes'
    x, y, z stacked, ``min ||A r - b||^2  s.t.  r >= 0, sum r = 1`` by NNLS, the
    sum as one heavily weighted extra row, then renormalised exactly. With
    ``sum r = 1`` the fit is written on offsets, ``A_k = v_k - joint``, ``b = 0``,
    which is the same problem but independent of where each shape sits. Rows
    that sum to 1 make the joints move with any translation of the body, and
    non-negative ones keep each joint inside its vertices' hull.

    Args:
      vertices: ``[N, V, 3]`` example shapes in the rest pose (metres).
      joints: ``[N, J, 3]`` their joint positions.
      support: candidate vertices per joint (at most ``V``).
      holdout: fraction of shapes held out for the report, in ``[0, 1)``.
      key: ``jax.random`` key for the split; ``None`` holds out the last shapes.
      min_weight: weights below this (relative to the row's sum) are set to zero
        before the exact renormalisation.

    Returns:
      ``(J_regressor [J, V] float64, report)``; the report holds floats
      ``holdout_mean_mm``, ``holdout_max_mm``, ``train_mean_mm``, ``num_train``,
      ``num_holdout`` and per-joint arrays ``joint_mean_mm [J]``,
      ``joint_max_mm [J]`` (held out) and ``nonzeros [J]`` (non-zeros per row).
      The held-out numbers are NaN when nothing is held out.
    """
    vertices = np.asarray(vertices, np.float64)
    joints = np.asarray(joints, np.float64)
    if vertices.ndim != 3 or vertices.shape[-1] != 3:
        raise ValueError(f"vertices: expected shape [N, V, 3], got {vertices.shape}")
    num_s, num_v, _ = vertices.shape
    if joints.ndim != 3 or joints.shape[0] != num_s or joints.shape[-1] != 3:
        raise ValueError(
            f"joints: expected shape [N, J, 3] with N = {num_s} (from vertices), got {joints.shape}"
        )
    if not isinstance(support, (int, np.integer)) or support < 1:
        raise ValueError(f"support: expected a positive int, got {support!r}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout: expected a fraction in [0, 1), got {holdout}")
    num_hold = int(round(holdout * num_s))
    if num_s - num_hold < 1:
        raise ValueError(f"vertices: expected at least one training shape, got N = {num_s}")
    order = np.arange(num_s) if key is None else np.asarray(jax.random.permutation(key, num_s))
    train, test = order[: num_s - num_hold], order[num_s - num_hold :]

    num_j = joints.shape[1]
    k = min(int(support), num_v)
    mean_v, mean_j = vertices[train].mean(0), joints[train].mean(0)
    regressor = np.zeros((num_j, num_v))
    for j in range(num_j):
        cand = np.argsort(np.linalg.norm(mean_v - mean_j[j], axis=-1), kind="stable")[:k]
        offsets = vertices[train][:, cand, :] - joints[train][:, j : j + 1, :]  # [N', K, 3]
        a = offsets.transpose(0, 2, 1).reshape(-1, k)  # rows (shape, xyz), one column per vertex
        # the sum row weighs 1e3 x the data's norm: the optimum misses sum r = 1 by
        # ~1e-6 relative, and the renormalisation below closes the rest
        penalty = 1e3 * max(np.linalg.norm(a), 1e-12)
        a = np.concatenate([a, np.full((1, k), penalty)])
        b = np.concatenate([np.zeros(len(a) - 1), [penalty]])
        r, _ = scipy.optimize.nnls(a, b)
        # NNLS leaves ~1e-13 round-off on vertices it did not pick: drop it, so the
        # row's support is the vertices the fit chose
        r = np.where(r > min_weight * r.sum(), r, 0.0)
        regressor[j, cand] = r / r.sum()

    def errors(idx):  # [n, J] distances in mm
        pred = np.einsum("jv,nvc->njc", regressor, vertices[idx])
        return np.linalg.norm(pred - joints[idx], axis=-1) * 1e3

    err = errors(test) if num_hold else np.full((0, num_j), np.nan)
    nan_j = np.full(num_j, np.nan)
    report = {
        "holdout_mean_mm": float(err.mean()) if num_hold else float("nan"),
        "holdout_max_mm": float(err.max()) if num_hold else float("nan"),
        "train_mean_mm": float(errors(train).mean()),
        "num_train": float(len(train)),
        "num_holdout": float(num_hold),
        "joint_mean_mm": err.mean(0) if num_hold else nan_j,
        "joint_max_mm": err.max(0) if num_hold else nan_j,
        "nonzeros": np.count_nonzero(regressor, axis=1),
    }
    return regressor, report


# --- shape space ---------------------------------------------------------------------


def principal_components(bodies):
    """PCA of a population of bodies, the way the build's shape space is made.

    Computed through the small ``N x N`` Gram matrix (the same components as an SVD
    of the centred data, as ``N << 3V``); each component's sign is fixed so that its
    largest entry is positive (a decomposition leaves it arbitrary). This is the
    first half of :func:`actionkit.body.makehuman.build.shape_space`, which then scales
    the components with :func:`scale_components`.

    Args:
      bodies: ``[N, V, 3]`` the population, in one pose (metres).
    Returns:
      ``(mean [V, 3], components [N - 1, V * 3], singular_values [N - 1])``: unit-length
      rows, largest singular value first (centring leaves rank ``N - 1``). Row ``k``
      flattens ``[V, 3]`` as ``3 v + c``.
    """
    bodies = np.asarray(bodies, np.float64)
    if bodies.ndim != 3 or bodies.shape[-1] != 3 or len(bodies) < 2:
        raise ValueError(f"bodies: expected shape [N, V, 3] with N >= 2, got {bodies.shape}")
    n, v, _ = bodies.shape
    flat = bodies.reshape(n, -1)
    mean = flat.mean(0)
    centred = flat - mean
    eigval, eigvec = np.linalg.eigh(centred @ centred.T)
    order = np.argsort(eigval)[::-1][: n - 1]
    sing = np.sqrt(np.clip(eigval[order], 0.0, None))
    comps = (eigvec[:, order].T @ centred) / sing[:, None]
    signs = np.sign(comps[np.arange(len(comps)), np.abs(comps).argmax(1)])
    return mean.reshape(v, 3), comps * signs[:, None], sing


def scale_components(components, singular_values, num_bodies: int):
    """``[K, D], [K] -> [K, D]``: each unit component times its standard deviation.

    With ``N`` bodies the sample covariance of the centred data ``X`` is
    ``X^T X / (N - 1)``; its eigenvalue along component ``k`` is ``s_k^2 / (N - 1)``,
    so the standard deviation is ``s_k / sqrt(N - 1)``, and ``beta ~ N(0, I)`` then
    draws bodies with the population's spread (as in SMPL). Taught, as an exercise,
    in ``notebooks/01_build_smpl.ipynb``.
    """
    components = np.asarray(components, np.float64)
    singular_values = np.asarray(singular_values, np.float64)
    if components.ndim != 2 or singular_values.shape != components.shape[:1]:
        raise ValueError(
            f"components [K, D] and singular_values [K]: got {components.shape} "
            f"and {singular_values.shape}"
        )
    if num_bodies < 2:
        raise ValueError(f"num_bodies: expected at least 2, got {num_bodies}")
    return components * (singular_values / np.sqrt(num_bodies - 1))[:, None]
