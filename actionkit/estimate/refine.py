"""The refinement: a better estimate of a clip's bodies by optimisation (the kit's PARE /
SMPLify stand-in; taught in ``notebooks/04_from_2d_to_3d.ipynb``).

Starting from the frozen regressor's estimate, optax fits per clip

- ``pose [T, 72]`` per frame (axis-angle), ``camera [T, 3]`` per frame (``(s, tx, ty)``),
- one ``betas [B]`` for the whole clip (a person does not change shape),

minimising, with ``J_t`` the 24 joints of frame t (joint regressor and forward
kinematics, no mesh) and ``k_t`` the observed keypoints with visibility ``v_t``:

==================  =====================================================================
reprojection        ``sum_t,j v_tj rho(|s_t (J_tj,xy + t_t) - k_tj|^2) / sum v``, with
                    Geman-McClure's ``rho(e) = sigma^2 e / (sigma^2 + e)`` (SMPLify's
                    robust cost: a keypoint far off, a mis-detection, costs at most sigma^2)
pose prior          the mean over frames of the Gaussian mixture's negative log-likelihood
                    (:mod:`actionkit.estimate.prior`, its best component)
shape prior         ``|betas|^2``
smoothness          the mean squared second difference of the root-relative joints
                    (accelerations), and the first difference of the camera
==================  =====================================================================

Each term has a weight in :class:`RefineConfig`; the weights were set on the synthetic
*validation* split, never on a test split: on every third validation clip, from the
notebook-size regressor's estimates (PA-MPJPE 42.7 mm), a reprojection weight of 1, 30,
100, 300 and 1000 gave 42.4, 38.4, 34.9, 31.8 and 30.0 mm (150 steps; 300 steps at 300
gave 29.9 mm for twice the time). The whole optimisation (``steps`` Adam
steps) is one jitted ``lax.scan``; frames are padded to a power of two and masked, so
clips of every length share a few compiled shapes.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..body.kinematics import forward_kinematics
from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import NUM_JOINTS


@dataclasses.dataclass(frozen=True)
class RefineConfig:
    """Weights and optimiser of the refinement (see the module docstring)."""

    steps: int = 150
    learning_rate: float = 0.01
    reprojection: float = 1000.0
    robust_sigma: float = 0.05  # image units (the image is 2 wide; keypoint noise is 0.01)
    pose_prior: float = 2e-5
    shape_prior: float = 1e-4
    smooth_joints: float = 10.0
    smooth_camera: float = 1.0

    def __post_init__(self):
        if not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"RefineConfig.steps: expected an int >= 1, got {self.steps!r}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name != "steps" and not (isinstance(value, int | float) and value >= 0):
                raise ValueError(f"RefineConfig.{f.name}: expected a float >= 0, got {value!r}")
        if self.learning_rate <= 0 or self.robust_sigma <= 0:
            raise ValueError("RefineConfig: learning_rate and robust_sigma must be > 0")


class Refined(NamedTuple):
    """A refined clip: ``pose [T, 72]``, ``betas [T, B]`` (one row repeated), ``camera [T, 3]``,
    and ``history`` ``[steps]`` of the total loss."""

    pose: np.ndarray
    betas: np.ndarray
    camera: np.ndarray
    history: np.ndarray


def geman_mcclure(squared, sigma):
    """SMPLify's robust cost of squared residuals: ``sigma^2 e / (sigma^2 + e)``."""
    s2 = sigma**2
    return s2 * squared / (s2 + squared)


def rest_joint_basis(model):
    """``(J0 [24, 3], dirs [24, 3, B])``: rest joints are ``J0 + dirs @ betas`` (linear in
    betas, since the joint regressor and the shape blend shapes are)."""
    J0 = jnp.einsum("jv,vc->jc", model.J_regressor, model.v_template)
    dirs = jnp.einsum("jv,vcb->jcb", model.J_regressor, model.shapedirs)
    return J0, dirs


def joints_of(pose, betas, basis, parents):
    """``pose [T, 72]``, ``betas [B]`` -> ``[T, 24, 3]`` joints, the body at the origin."""
    J0, dirs = basis
    rest = J0 + jnp.einsum("jcb,b->jc", dirs[..., : betas.shape[-1]], betas)
    rot = axis_angle_to_matrix(pose.reshape(pose.shape[0], NUM_JOINTS, 3))
    G = forward_kinematics(rot, jnp.broadcast_to(rest, (pose.shape[0],) + rest.shape), parents)
    return G[..., :3, 3]


def _prior_factors(prior):
    """What the prior's negative log-likelihood needs, computed once per optimisation (the
    Cholesky factors do not change while the pose does)."""
    inv, half_logdet = prior._inv_chol()  # [C, D, D], [C]
    log_norm = jnp.log(prior.weights) - 0.5 * prior.dim * jnp.log(2 * jnp.pi) - half_logdet
    return {"means": prior.means, "inv": inv, "log_norm": log_norm}


def _nll(factors, pose):
    """``pose [T, 72] -> [T]``: the prior's best-component negative log-likelihood (as
    :meth:`PosePrior.nll`), from :func:`_prior_factors`."""
    x = pose[:, 3:]  # [T, 69]: the root is not in the prior
    y = jnp.einsum("tcd,ced->tce", x[:, None, :] - factors["means"][None], factors["inv"])
    log_density = factors["log_norm"][None] - 0.5 * jnp.sum(y * y, -1)  # [T, C]
    return -jnp.max(log_density, axis=-1)


def _loss(params, data, basis, prior, config: RefineConfig, parents):
    pose, betas, camera = params["pose"], params["betas"], params["camera"]
    keypoints, visible, mask = (
        data["keypoints"],
        data["visible"],
        data["mask"],
    )  # [T,24,2] [T,24] [T]
    joints = joints_of(pose, betas, basis, parents)  # [T, 24, 3]
    projected = camera[:, None, :1] * (joints[..., :2] + camera[:, None, 1:])
    weight = visible * mask[:, None]
    residual = jnp.sum((projected - keypoints) ** 2, axis=-1)
    reproj = jnp.sum(weight * geman_mcclure(residual, config.robust_sigma)) / jnp.maximum(
        jnp.sum(weight), 1.0
    )
    frames = jnp.maximum(jnp.sum(mask), 1.0)
    prior = jnp.sum(_nll(prior, pose) * mask) / frames
    shape = jnp.sum(betas**2)
    local = joints - joints[:, :1]
    accel = local[2:] - 2 * local[1:-1] + local[:-2]  # [T-2, 24, 3]
    m2 = mask[2:] * mask[1:-1] * mask[:-2]
    smooth_j = jnp.sum(jnp.sum(accel**2, axis=(1, 2)) * m2) / jnp.maximum(jnp.sum(m2), 1.0)
    m1 = mask[1:] * mask[:-1]
    smooth_c = jnp.sum(jnp.sum(jnp.diff(camera, axis=0) ** 2, axis=-1) * m1) / jnp.maximum(
        jnp.sum(m1), 1.0
    )
    terms = {"reprojection": reproj, "pose_prior": prior, "shape_prior": shape,
             "smooth_joints": smooth_j, "smooth_camera": smooth_c}  # fmt: skip
    total = sum(getattr(config, name) * value for name, value in terms.items())
    return total, terms


@partial(jax.jit, static_argnames=("config", "parents"))
def _optimise(params, data, basis, prior, *, config: RefineConfig, parents):
    tx = optax.adam(config.learning_rate)
    prior = _prior_factors(prior)

    def step(carry, _):
        params, state = carry
        (loss, _), grads = jax.value_and_grad(_loss, has_aux=True)(
            params, data, basis, prior, config, parents
        )
        updates, state = tx.update(grads, state, params)
        return (optax.apply_updates(params, updates), state), loss

    (params, _), history = jax.lax.scan(step, (params, tx.init(params)), None, config.steps)
    return params, history


def loss_terms(model, prior, clip, estimate, config: RefineConfig = RefineConfig()) -> dict:
    """The refinement's terms (unweighted) at ``estimate`` (its betas averaged over frames)."""
    params, data = _problem(clip, estimate)
    _, terms = _loss(params, data, rest_joint_basis(model), _prior_factors(prior), config,
                     tuple(model.parents))  # fmt: skip
    return {k: float(v) for k, v in terms.items()}


def refine(model, prior, clip, estimate, config: RefineConfig = RefineConfig()) -> Refined:
    """Refine one clip's estimate against its 2D keypoints (see the module docstring).

    Args:
      model: the body model (:func:`actionkit.load_body`).
      prior: a :class:`~actionkit.estimate.prior.PosePrior`.
      clip: a :class:`~actionkit.motion.clip.MotionClip` with ``keypoints2d`` and
        ``visibility`` (its true pose is never read).
      estimate: the regressor's output for the clip: ``pose [T, 72]``, ``betas [T, B]``
        and ``camera [T, 3]`` (a :class:`~actionkit.estimate.regressor.Estimate`).
      config: the weights and the optimiser.

    Returns a :class:`Refined`. Deterministic: no randomness.
    """
    if clip.keypoints2d is None or clip.visibility is None:
        raise ValueError(f"clip: {clip.name} has no 2D keypoints; observe it first "
                         "(actionkit.motion.observe.observe_clip)")  # fmt: skip
    params, data = _problem(clip, estimate)
    t = clip.num_frames
    out, history = _optimise(params, data, rest_joint_basis(model), prior, config=config,
                             parents=tuple(model.parents))  # fmt: skip
    betas = np.asarray(out["betas"], np.float32)
    return Refined(pose=np.asarray(out["pose"], np.float32)[:t],
                   betas=np.broadcast_to(betas, (t, betas.size)).copy(),
                   camera=np.asarray(out["camera"], np.float32)[:t],
                   history=np.asarray(history))  # fmt: skip


@partial(jax.jit, static_argnames=("config", "parents"))
def _optimise_batch(params, data, basis, prior, *, config: RefineConfig, parents):
    # clips of one padded length, optimised side by side (independent Adam states)
    run = partial(_optimise.__wrapped__, config=config, parents=parents)
    return jax.vmap(run, in_axes=(0, 0, None, None))(params, data, basis, prior)


def refine_many(model, prior, clips, estimates, config: RefineConfig = RefineConfig(), *,
                batch: int = 16, progress: bool = False) -> list[Refined]:  # fmt: skip
    """:func:`refine` for many clips: clips of one padded length go up to ``batch`` at a
    time through one vmapped, jitted optimisation (the same numbers as one by one; a
    group is padded to a power of two, so few shapes compile).

    ``estimates``: one per clip, in order. Returns one :class:`Refined` per clip, in order.
    """
    clips, estimates = list(clips), list(estimates)
    if len(clips) != len(estimates):
        raise ValueError(f"estimates: expected one per clip ({len(clips)}), got {len(estimates)}")
    for clip in clips:
        if clip.keypoints2d is None or clip.visibility is None:
            raise ValueError(f"clips: {clip.name} has no 2D keypoints; observe it first")
    groups: dict[int, list[int]] = {}
    for i, clip in enumerate(clips):
        groups.setdefault(_bucket(clip.num_frames), []).append(i)
    jobs = [
        idx[k : k + batch] for _, idx in sorted(groups.items()) for k in range(0, len(idx), batch)
    ]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(clips), desc="refinement", unit="clip")
    basis, parents = rest_joint_basis(model), tuple(model.parents)
    out: list[Refined | None] = [None] * len(clips)
    for job in jobs:
        problems = [_problem(clips[i], estimates[i]) for i in job]
        while len(problems) & (len(problems) - 1):  # a power of two: few compiled shapes
            problems.append(problems[-1])
        params = jax.tree.map(lambda *x: jnp.stack(x), *[p for p, _ in problems])
        data = jax.tree.map(lambda *x: jnp.stack(x), *[d for _, d in problems])
        best, history = _optimise_batch(params, data, basis, prior, config=config,
                                        parents=parents)  # fmt: skip
        for b, i in enumerate(job):
            t = clips[i].num_frames
            betas = np.asarray(best["betas"][b], np.float32)
            out[i] = Refined(pose=np.asarray(best["pose"][b], np.float32)[:t],
                             betas=np.broadcast_to(betas, (t, betas.size)).copy(),
                             camera=np.asarray(best["camera"][b], np.float32)[:t],
                             history=np.asarray(history[b]))  # fmt: skip
        if bar is not None:
            bar.update(len(job))
    if bar is not None:
        bar.close()
    return out


# --- helpers -------------------------------------------------------------------------------


def _bucket(n: int) -> int:
    return max(32, 1 << max(0, n - 1).bit_length())


def _problem(clip, estimate):
    """Padded parameters and data of one clip: frames past the end repeat the last one and
    are masked out of every term."""
    t = clip.num_frames
    size = _bucket(t)
    pad = ((0, size - t),)

    def padded(x, dtype=np.float32):
        x = np.asarray(x, dtype)
        return np.pad(x, pad + ((0, 0),) * (x.ndim - 1), mode="edge")

    pose, camera = np.asarray(estimate.pose), np.asarray(estimate.camera)
    for name, value, width in (("estimate.pose", pose, 72), ("estimate.camera", camera, 3)):
        if value.shape != (t, width):
            raise ValueError(f"{name}: expected shape [{t}, {width}] for {clip.name}, got "
                             f"{value.shape}")  # fmt: skip
    betas = np.asarray(estimate.betas, np.float32)
    betas = betas.mean(axis=0) if betas.ndim == 2 else betas
    params = {"pose": jnp.asarray(padded(pose)), "betas": jnp.asarray(betas),
              "camera": jnp.asarray(padded(camera))}  # fmt: skip
    data = {"keypoints": jnp.asarray(padded(clip.keypoints2d)),
            "visible": jnp.asarray(padded(clip.visibility, np.float32)),
            "mask": jnp.asarray(np.arange(size) < t, jnp.float32)}  # fmt: skip
    return params, data
