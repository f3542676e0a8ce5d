"""Retarget 3D joint trajectories onto the SMPL body by gradient descent.

Given target positions for the 24 SMPL joints over ``T`` frames, find one
shape ``betas [S]`` and per-frame ``pose [T, 72]`` (axis-angle) and
``transl [T, 3]`` whose joints match them. Only joints are fitted, so the
vertices are never formed: SMPL's rest joints are linear in the shape,
``J(beta) = J_regressor (v_template + shapedirs beta)``, and posed joints are
forward kinematics of those (pose blend shapes move vertices, not joints).

The loss (:func:`retarget_loss`), minimised with Adam, is

- data: weighted squared joint error (in cm^2, so the weights below read as
  "how many cm^2 of error one unit of the term is worth");
- smoothness: squared second differences of pose and translation along time,
  never across a segment boundary or into padding;
- priors: ``|beta|^2`` and ``|theta|^2`` (non-root joints): joint positions
  leave the twist about each bone free, the prior picks the smallest;
- joint limits: a soft one-sided penalty on knees and elbows bending the
  wrong way (knee flexion is +x in the kit's T-pose, left elbow -y, right +y);
- bone directions: squared distance between the unit vectors of each bone
  (parent -> child) and the target's. Where the two skeletons' proportions
  differ (CMU torsos are ~25 % shorter than the kit's), positions alone are
  matched by bending the spine and neck back; directions keep each bone
  pointing the way the captured one does. On run/09_01 a weight of 50 cuts
  the neck-to-head direction error from 20 to 9.5 degrees for 1.3 mm more
  mean position error (100: 4 degrees, +2.3 mm). Bones shorter than 1 cm in
  the target are skipped.

Stages: (1) the root orientation is initialised per frame in closed form
(Kabsch on the torso joints); (2) root orientation, translation and shape are
refined with the limbs held in the T-pose; (3) everything is fitted together.
Frames are padded to a power-of-two bucket so one compilation serves many clips.
A ``callback`` sees the loss terms after every chunk of steps, and
:func:`evaluate_fit` computes them for any fit (the packaged clips included), so a
fit can be watched and compared term by term.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm import tqdm

from ..body.kinematics import forward_kinematics
from ..body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from ..body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES
from ..body.smpl import SMPLModel

# torso joints that fix the root orientation (rigid enough for Kabsch)
_TORSO_NAMES = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine2",
    "spine3",
    "left_shoulder",
    "right_shoulder",
)
_TORSO = [SMPL_JOINT_NAMES.index(n) for n in _TORSO_NAMES]
_KNEES = [SMPL_JOINT_NAMES.index(n) for n in ("left_knee", "right_knee")]
_ELBOWS = [SMPL_JOINT_NAMES.index(n) for n in ("left_elbow", "right_elbow")]


@dataclasses.dataclass(frozen=True)
class RetargetConfig:
    """Weights and schedule of :func:`retarget` (defaults: the CMU build)."""

    root_steps: int = 100  # stage 2: root orientation, translation (and shape)
    steps: int = 450  # stage 3: all parameters
    learning_rate: float = 0.02
    smooth: float = 20.0  # per rad^2 (or dm^2) of second difference
    pose_prior: float = 0.05
    shape_prior: float = 2.0  # keeps |beta| inside the MakeHuman population (~2 sd)
    limit: float = 50.0
    direction: float = 50.0  # per unit of squared unit-vector difference, per bone
    chunk: int = 25  # optimiser steps per jitted call (one tqdm update)
    min_bucket: int = 64

    def term_weights(self) -> dict[str, float]:
        """The weight of each term of :func:`retarget_loss` (its ``terms`` keys): the loss is
        ``sum(weight[k] * terms[k])``."""
        return {"data": 1.0, "smooth": self.smooth, "pose_prior": self.pose_prior,
                "shape_prior": self.shape_prior, "limit": self.limit,
                "direction": self.direction}  # fmt: skip


class RetargetReport(dict):
    """Errors of a fit in mm: ``per_joint_mean_mm``/``per_joint_max_mm`` (name -> mm),
    ``mean_mm``, ``max_mm``, plus ``frames``, ``final_loss`` and the loss ``terms``."""


def joint_model(model: SMPLModel):
    """Rest joints as a linear function of shape: ``J0 [24, 3]``, ``dirs [24, 3, S]``."""
    j0 = jnp.einsum("jv,vc->jc", model.J_regressor, model.v_template)
    # dirs[j, c, s] = sum_v J_regressor[j, v] * shapedirs[v, c, s]
    dirs = jnp.einsum("jv,vcs->jcs", model.J_regressor, model.shapedirs)
    return j0, dirs


def posed_joints(j0, dirs, params, parents):
    """Joints of ``params = {pose [T, 24, 3], transl [T, 3], betas [S]}`` -> ``[T, 24, 3]``."""
    rest = j0 + jnp.einsum("jcs,s->jc", dirs, params["betas"])  # [24, 3]
    rot = axis_angle_to_matrix(params["pose"])  # [T, 24, 3, 3]
    world = forward_kinematics(rot, rest, parents)  # [T, 24, 4, 4]
    return world[..., :3, 3] + params["transl"][:, None, :]


def _canonical(rotvec):
    return matrix_to_axis_angle(axis_angle_to_matrix(rotvec))


# Run eagerly, JAX compiles each operation of these the first time it meets a shape:
# seconds for one short clip. Jitted, each is one compilation (the same numbers, to the
# last float32 bit or so: XLA may fuse the operations differently).
_matrix_to_axis_angle = jax.jit(matrix_to_axis_angle)
_canonical_jit = jax.jit(_canonical)


def retarget_loss(params, batch, j0, dirs, parents, cfg: RetargetConfig):
    """Scalar loss and its terms. ``batch``: ``target [T, 24, 3]``, ``weight [24]``,
    ``valid [T]`` (0 on padding), ``link [T-1]`` (1 where frames t, t+1 are one segment)."""
    joints = posed_joints(j0, dirs, params, parents)
    valid = batch["valid"]
    n = jnp.maximum(valid.sum(), 1.0)
    sq = jnp.sum(jnp.square(joints - batch["target"]), axis=-1) * 1e4  # [T, 24] cm^2
    data = jnp.sum(sq * batch["weight"][None, :] * valid[:, None]) / n

    # second differences exist where both neighbouring links are inside a segment
    link2 = batch["link"][1:] * batch["link"][:-1]  # [T-2]
    pose, transl = params["pose"], params["transl"]
    d2_pose = pose[2:] - 2 * pose[1:-1] + pose[:-2]  # [T-2, 24, 3]
    d2_tr = (transl[2:] - 2 * transl[1:-1] + transl[:-2]) * 10.0  # dm: comparable to rad
    smooth = jnp.sum(jnp.square(d2_pose), axis=(1, 2)) + jnp.sum(jnp.square(d2_tr), axis=1)
    smooth = jnp.sum(smooth * link2) / n

    body = pose[:, 1:, :]
    pose_prior = jnp.sum(jnp.sum(jnp.square(body), axis=(1, 2)) * valid) / n
    shape_prior = jnp.sum(jnp.square(params["betas"]))
    # one-sided: knees flex about +x; left elbow flexes about -y, right about +y
    knee_bad = jax.nn.relu(-pose[:, _KNEES, 0])
    elbow_bad = jax.nn.relu(pose[:, _ELBOWS, 1] * jnp.array([[1.0, -1.0]]))
    limit = (
        jnp.sum((jnp.sum(jnp.square(knee_bad), 1) + jnp.sum(jnp.square(elbow_bad), 1)) * valid) / n
    )

    child = jnp.arange(1, NUM_JOINTS)
    par = jnp.asarray(parents[1:])
    bone = joints[:, child] - joints[:, par]  # [T, 23, 3]
    goal = batch["target"][:, child] - batch["target"][:, par]
    goal_len = jnp.linalg.norm(goal, axis=-1, keepdims=True)
    usable = (goal_len[..., 0] > 0.01) * valid[:, None]  # [T, 23]
    unit = bone / jnp.maximum(jnp.linalg.norm(bone, axis=-1, keepdims=True), 1e-6)
    goal_unit = goal / jnp.maximum(goal_len, 1e-6)
    direction = jnp.sum(jnp.sum(jnp.square(unit - goal_unit), -1) * usable) / n

    terms = {"data": data, "smooth": smooth, "pose_prior": pose_prior,
             "shape_prior": shape_prior, "limit": limit, "direction": direction}  # fmt: skip
    loss = (data + cfg.smooth * smooth + cfg.pose_prior * pose_prior
            + cfg.shape_prior * shape_prior + cfg.limit * limit
            + cfg.direction * direction)  # fmt: skip
    return loss, terms


def _free_mask(free, dtype) -> dict:
    """1 where a parameter moves, 0 where it is held: ``free`` names the groups that move
    ("pose" the root orientation, "body" the other joints, "transl", "betas")."""
    root = 1.0 if "pose" in free else 0.0
    body = 1.0 if "pose" in free and "body" in free else 0.0
    pose = [root] + [body] * (NUM_JOINTS - 1)
    return {"pose": jnp.asarray(pose, dtype)[None, :, None],  # [1, 24, 1] for [T, 24, 3]
            "transl": jnp.full((1, 1), float("transl" in free), dtype),  # for [T, 3]
            "betas": jnp.full((1,), float("betas" in free), dtype)}  # fmt: skip


@functools.partial(jax.jit, static_argnames=("parents", "cfg", "num_steps"))
def _run(params, opt_state, batch, j0, dirs, mask, *, parents, cfg, num_steps):
    """``num_steps`` Adam steps; gradients times ``mask`` (:func:`_free_mask`), so held
    parameters get zero gradients. The mask is an argument, not a static choice, so every
    stage runs the same compiled loop. Returns the parameters, optimiser state, loss and
    terms, and what :func:`retarget` reports at the end (the posed joints and the pose as
    canonical axis-angle), computed here so the report needs no compilation of its own."""
    opt = optax.adam(cfg.learning_rate)

    def step(_, carry):
        params, opt_state = carry
        (loss, _), grads = jax.value_and_grad(retarget_loss, has_aux=True)(
            params, batch, j0, dirs, parents, cfg
        )
        grads = jax.tree.map(lambda g, m: g * m, grads, mask)
        updates, opt_state = opt.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    params, opt_state = jax.lax.fori_loop(0, num_steps, step, (params, opt_state))
    loss, terms = retarget_loss(params, batch, j0, dirs, parents, cfg)
    joints = posed_joints(j0, dirs, params, parents)
    return params, opt_state, loss, terms, joints, _canonical(params["pose"])


def kabsch(source, target):
    """Rotations ``R [T, 3, 3]`` minimising ``|R (source - mean) - (target - mean)|``.

    ``source [K, 3]`` (the rest torso), ``target [T, K, 3]``; NumPy, closed form.
    """
    src = source - source.mean(0)
    tgt = target - target.mean(1, keepdims=True)
    h = np.einsum("ka,tkb->tab", src, tgt)  # [T, 3, 3] covariance
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("tab,tbc->tac", u, vt)))  # no reflections
    fix = np.ones((len(d), 3))
    fix[:, 2] = d
    return np.einsum("tba,tb,tcb->tac", vt, fix, u)


def unwrap_axis_angle(rotvec):
    """Make a ``[T, 3]`` sequence of rotation vectors continuous in time.

    ``w`` and ``w - 2 pi w/|w|`` are the same rotation; per frame pick the one
    nearest the previous frame, so smoothness terms see no 2 pi jumps.
    """
    out = np.array(rotvec, dtype=np.float64)
    for t in range(1, len(out)):
        angle = np.linalg.norm(out[t])
        ref = out[t] if angle > 1e-8 else out[t - 1]  # the identity: any axis will do
        if np.linalg.norm(ref) < 1e-8:
            continue
        axis = ref / np.linalg.norm(ref)
        cands = [axis * (angle + 2 * np.pi * k) for k in range(-3, 4)]
        out[t] = min(cands, key=lambda c: np.sum(np.square(c - out[t - 1])))
    return out


def canonical_axis_angle(rotvec):
    """Rotation vectors with angle in ``[0, pi]`` (same rotations). ``[..., 3]``."""
    return np.asarray(_canonical_jit(jnp.asarray(rotvec)))


def _bucket(num: int, minimum: int) -> int:
    return max(minimum, 1 << (num - 1).bit_length())


def retarget(
    target_joints,
    model: SMPLModel,
    *,
    key: jax.Array | None = None,
    fit_shape: bool = True,
    betas=None,
    weights=None,
    segments=None,
    steps: int | None = None,
    smooth: float | None = None,
    config: RetargetConfig = RetargetConfig(),
    progress: bool = True,
    callback: Callable[..., None] | None = None,
):
    """Fit SMPL shape, pose and translation to joint trajectories.

    Args:
      target_joints: ``[T, 24, 3]`` SMPL-joint targets, metres, Y up (any facing).
      model: an SMPL-format body (e.g. ``actionkit.body.makehuman.build.load_body()``).
      key: ``jax.random`` key for a tiny pose jitter that breaks the exact
        symmetry of straight limbs at the T-pose start (default ``key(0)``).
      fit_shape: fit ``betas``; otherwise keep ``betas`` (default zeros).
      betas: ``[S]`` initial (or fixed) shape.
      weights: ``[24]`` per-joint data weights (0 masks a joint; default 1).
      segments: ``[T]`` ints; frames with different ids are separate clips
        sharing one shape (no smoothness across them). Default: one segment.
      steps, smooth: override ``config.steps`` / ``config.smooth``.
      progress: show a tqdm bar.
      callback: called after every ``config.chunk`` steps as ``callback(stage=, step=,
        loss=, terms=)``: the stage (2: root, translation and shape; 3: everything, as
        numbered above), the steps done in that stage, the total loss and the unweighted
        terms (``{name: float}``, weights in :meth:`RetargetConfig.term_weights`).
    Returns:
      ``(pose [T, 72], betas [S], transl [T, 3], report)``: float32 NumPy arrays,
      pose as canonical axis-angle (angles in ``[0, pi]``), and a
      :class:`RetargetReport` of errors in mm over the joints with weight > 0.
    """
    target = np.asarray(target_joints, dtype=np.float64)
    if target.ndim != 3 or target.shape[1:] != (NUM_JOINTS, 3):
        raise ValueError(f"target_joints: expected shape [T, 24, 3], got {target.shape}")
    if not np.all(np.isfinite(target)):
        raise ValueError("target_joints: contains NaN or inf")
    cfg = dataclasses.replace(config, **{k: v for k, v in (("steps", steps), ("smooth", smooth))
                                         if v is not None})  # fmt: skip
    key = jax.random.key(0) if key is None else key
    num_frames, num_betas = len(target), model.num_betas
    weights = np.ones(NUM_JOINTS) if weights is None else np.asarray(weights, np.float64)
    segments = np.zeros(num_frames, int) if segments is None else np.asarray(segments)
    j0, dirs = joint_model(model)
    parents = tuple(model.parents)
    betas0 = np.zeros(num_betas) if betas is None else np.asarray(betas, np.float64)

    # stage 1, closed form: root orientation from the torso, translation from the pelvis
    rest = np.asarray(j0 + jnp.einsum("jcs,s->jc", dirs, jnp.asarray(betas0, j0.dtype)))
    rot = kabsch(rest[_TORSO], target[:, _TORSO])  # [T, 3, 3]
    root = unwrap_axis_angle(np.asarray(_matrix_to_axis_angle(jnp.asarray(rot))))
    transl = target[:, 0] - np.einsum("tab,b->ta", rot, rest[0])

    # pad to a bucket: padded frames repeat the last one and carry no weight
    size = _bucket(num_frames, cfg.min_bucket)
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], size - num_frames, 0)])  # noqa: E731
    link = (segments[1:] == segments[:-1]).astype(np.float64)
    dtype = j0.dtype
    batch = {
        "target": jnp.asarray(pad(target), dtype),
        "weight": jnp.asarray(weights, dtype),
        "valid": jnp.asarray(np.arange(size) < num_frames, dtype),
        "link": jnp.asarray(np.concatenate([link, np.zeros(size - num_frames)]), dtype),
    }
    pose = np.zeros((size, NUM_JOINTS, 3))
    pose[:, 0] = pad(root)
    jitter = 1e-3 * jax.random.normal(key, (size, NUM_JOINTS - 1, 3), dtype)
    params = {
        "pose": jnp.asarray(pose, dtype).at[:, 1:].add(jitter),
        "transl": jnp.asarray(pad(transl), dtype),
        "betas": jnp.asarray(betas0, dtype),
    }

    shape = ("betas",) if fit_shape else ()
    stages = [
        (("pose", "transl") + shape, cfg.root_steps),
        (("pose", "body", "transl") + shape, cfg.steps),
    ]
    bar = tqdm(total=sum(s for _, s in stages), desc=f"retarget {num_frames} frames",
               disable=not progress, leave=False)  # fmt: skip
    for stage, (free, num) in enumerate(stages, start=2):
        opt_state = optax.adam(cfg.learning_rate).init(params)  # fresh moments per stage
        mask = _free_mask(free, dtype)
        for done in range(0, num, cfg.chunk):
            n = min(cfg.chunk, num - done)
            params, opt_state, loss, terms, joints, canonical = _run(
                params, opt_state, batch, j0, dirs, mask, parents=parents, cfg=cfg, num_steps=n
            )
            bar.update(n)
            bar.set_postfix(loss=f"{float(loss):.3g}")
            if callback is not None:
                callback(stage=stage, step=done + n, loss=float(loss),
                         terms={k: float(v) for k, v in terms.items()})  # fmt: skip
    bar.close()

    joints = np.asarray(joints)[:num_frames]
    err = np.linalg.norm(joints - target, axis=-1) * 1000.0  # [T, 24] mm
    used = [j for j in range(NUM_JOINTS) if weights[j] > 0]
    report = RetargetReport(
        per_joint_mean_mm={SMPL_JOINT_NAMES[j]: float(err[:, j].mean()) for j in used},
        per_joint_max_mm={SMPL_JOINT_NAMES[j]: float(err[:, j].max()) for j in used},
        mean_mm=float(err[:, used].mean()),
        max_mm=float(err[:, used].max()),
        frames=num_frames,
        final_loss=float(loss),
        terms={k: float(v) for k, v in terms.items()},
    )
    pose_out = np.asarray(canonical)[:num_frames]
    return (
        pose_out.reshape(num_frames, 3 * NUM_JOINTS).astype(np.float32),
        np.asarray(params["betas"], np.float32),
        np.asarray(params["transl"])[:num_frames].astype(np.float32),
        report,
    )


@functools.partial(jax.jit, static_argnames=("parents", "cfg"))
def _evaluate(params, batch, j0, dirs, *, parents, cfg):
    loss, terms = retarget_loss(params, batch, j0, dirs, parents, cfg)
    joints = posed_joints(j0, dirs, params, parents)
    return loss, terms, jnp.linalg.norm(joints - batch["target"], axis=-1)  # [T, 24] metres


def evaluate_fit(target_joints, pose, betas, transl, model: SMPLModel, *, weights=None,
                 config: RetargetConfig = RetargetConfig()) -> dict:  # fmt: skip
    """The loss terms of a fit, as :func:`retarget` reports them, for any parameters.

    Each joint's rotation vectors are first made continuous in time
    (:func:`unwrap_axis_angle`: stored poses are canonical, angles in ``[0, pi]``, so a root
    that turns past pi would otherwise jump by 2 pi and count as rough).

    Args:
      target_joints: ``[T, 24, 3]`` SMPL-joint targets, metres (one segment).
      pose, betas, transl: ``[T, 72]``, ``[S]``, ``[T, 3]``: a fit (e.g. a packaged clip's).
      model: the body the fit is posed on.
      weights: ``[24]`` per-joint data weights (default 1).
      config: the term weights (:meth:`RetargetConfig.term_weights`).
    Returns:
      ``{"loss": float, "terms": {name: float}, "mean_mm": float}``: the weighted loss, its
      unweighted terms and the mean joint error in mm over joints with weight > 0.
    """
    target = np.asarray(target_joints, np.float64)
    num_frames = len(target)
    if target.shape[1:] != (NUM_JOINTS, 3) or np.shape(pose) != (num_frames, 3 * NUM_JOINTS):
        raise ValueError(f"expected target [T, 24, 3] and pose [T, 72], got {target.shape} and "
                         f"{np.shape(pose)}")  # fmt: skip
    weights = np.ones(NUM_JOINTS) if weights is None else np.asarray(weights, np.float64)
    pose = np.asarray(pose, np.float64).reshape(num_frames, NUM_JOINTS, 3)
    pose = np.stack([unwrap_axis_angle(pose[:, j]) for j in range(NUM_JOINTS)], axis=1)
    j0, dirs = joint_model(model)
    dtype = j0.dtype
    params = {"pose": jnp.asarray(pose, dtype),
              "transl": jnp.asarray(transl, dtype), "betas": jnp.asarray(betas, dtype)}  # fmt: skip
    ones = jnp.ones(num_frames, dtype)
    batch = {"target": jnp.asarray(target, dtype), "weight": jnp.asarray(weights, dtype),
             "valid": ones, "link": ones[1:]}  # fmt: skip
    loss, terms, err = _evaluate(params, batch, j0, dirs, parents=tuple(model.parents), cfg=config)
    used = weights > 0
    return {"loss": float(loss), "terms": {k: float(v) for k, v in terms.items()},
            "mean_mm": float(np.asarray(err)[:, used].mean() * 1000.0)}  # fmt: skip
