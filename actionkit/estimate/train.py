"""Training the pose regressor (:mod:`actionkit.estimate.regressor`), its cached copies,
and the out-of-fold estimates the later chapters train on.

The roles of the flax examples' ``train.py``:

- :func:`training_frames` turns clips into flat per-frame targets on the device and the
  start frames of every training window; :func:`sample_batch` draws a :class:`Batch`
  of windows with a key;
- :func:`loss_fn` ``(params, batch, key) -> (loss, aux)`` (the state's constant parts
  keyword-only): one term per supervision, each weight in the config --
  θ as rotation matrices (MSE), β and Π (MSE), root-relative 3D joints (mean
  distance, metres) and the visibility-weighted reprojection of the predicted joints
  with the predicted camera (mean distance, image units);
- :func:`train_step` ``(state, batch, key) -> (state, metrics)``, pure and jitted (its
  graph definition and config ride in the :class:`TrainState` as static fields, so
  every run of one config reuses one compiled step);
- :func:`train_regressor` runs Adam for ``config.steps`` steps (tqdm bar with an ETA).

Joints are computed without skinning the mesh: SMPL regresses its joints from the
shaped rest mesh, and that regression is linear, so the rest joints of any β are
``J_reg v_template + (J_reg shapedirs) β`` (:class:`JointBasis`, 24 x 3 x 10 numbers
instead of 6890 x 3 per frame), then forward kinematics places them -- the same joints
as :func:`~actionkit.body.smpl.smpl_forward`.

**Out of fold.** ACTOR (a later chapter) trains on *estimates* of training clips, so
those must come from a regressor that never saw them: the synthetic training subjects
are split into :data:`FOLDS` ``{S1, S6}``, ``{S7, S8}``, and a fold's clips are
estimated by the regressor trained on the other fold. :func:`estimates` gives, by
default, those of the regressors trained on synthetic *and* CMU training clips
(:mod:`actionkit.estimate.mixed`, which splits the CMU training clips into folds
too); ``training="synthetic"`` gives the first release's, trained on synthetic clips
only, which estimated every CMU clip with the regressor of all four subjects.

Taught in the 2D-to-3D chapter's notebook (coming).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from ..body.kinematics import chain_minor, frames_first, frames_last
from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import NUM_JOINTS
from . import regressor as reg
from .regressor import NUM_BETAS, Estimate, Regressor, RegressorConfig

FOLDS: tuple[tuple[str, ...], ...] = (("S1", "S6"), ("S7", "S8"))
TRAIN_SUBJECTS: tuple[str, ...] = tuple(s for fold in FOLDS for s in fold)
REGRESSOR_SEED = 0  # the key of every cached regressor
FRAME_CHUNK = 1024  # frames per jitted target computation (one compiled shape)


# --- the body's joints, without the mesh -----------------------------------------------------


@functools.partial(jax.tree_util.register_dataclass, data_fields=["template", "dirs"],
                   meta_fields=["parents"])  # fmt: skip
@dataclasses.dataclass(frozen=True)
class JointBasis:
    """The joint regressor applied to the shape space once.

    Attributes:
      template: ``[24, 3]`` rest joints of the mean shape, ``J_reg v_template``.
      dirs: ``[24, 3, S]`` rest-joint blend shapes, ``J_reg shapedirs``.
      parents: the kinematic tree (static).
    """

    template: jax.Array
    dirs: jax.Array
    parents: tuple[int, ...]


def joint_basis(model) -> JointBasis:
    """The :class:`JointBasis` of an :class:`~actionkit.body.smpl.SMPLModel`."""
    # dirs[j, c, s] = sum_v J_reg[j, v] * shapedirs[v, c, s]
    dirs = jnp.einsum("jv,vcs->jcs", model.J_regressor, model.shapedirs[..., :NUM_BETAS])
    return JointBasis(jnp.asarray(model.J_regressor @ model.v_template), dirs,
                      tuple(model.parents))  # fmt: skip


def body_joints(basis: JointBasis, rotations, betas):
    """Posed joints of a body at the origin (no ``transl``), as ``smpl_forward(...).joints``.

    ``rotations [..., 24, 3, 3]``, ``betas [..., 10]`` -> ``[..., 24, 3]``.

    The chain of :func:`~actionkit.body.kinematics.forward_kinematics`, positions only,
    frame-minor (:func:`~actionkit.body.kinematics.chain_minor`: element-wise over frames,
    a tree level at a time); ``tests/test_regressor.py`` checks it against that function.
    """
    lead = jnp.broadcast_shapes(rotations.shape[:-3], betas.shape[:-1])
    rotations = jnp.broadcast_to(rotations, lead + rotations.shape[-3:])
    rot = frames_last(rotations.reshape(lead + (len(basis.parents), 9)), 2)  # [J, 9, F]
    return _posed(basis, [rot[:, i] for i in range(9)], betas, lead)


def pose_joints(basis: JointBasis, pose, betas):
    """:func:`body_joints` of axis-angle poses ``pose [..., 72]`` (``betas [..., 10]``):
    Rodrigues' formula of :func:`~actionkit.body.rotations.axis_angle_to_matrix`, written
    out per matrix entry over frames, so a loss's gradient never visits ``[..., 3, 3]``."""
    from ..body.rotations import _sinc_and_half_cosc

    lead = jnp.broadcast_shapes(pose.shape[:-1], betas.shape[:-1])
    pose = jnp.broadcast_to(pose, lead + pose.shape[-1:])
    w = frames_last(pose.reshape(lead + (len(basis.parents), 3)), 2)  # [J, 3, F]
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    t2 = x * x + y * y + z * z
    a, b = _sinc_and_half_cosc(t2)
    # R = I + a K + b K², K = skew(w), K² = w wᵀ - |w|² I
    rot = [1.0 + b * (x * x - t2), b * x * y - a * z, b * x * z + a * y,
           b * x * y + a * z, 1.0 + b * (y * y - t2), b * y * z - a * x,
           b * x * z - a * y, b * y * z + a * x, 1.0 + b * (z * z - t2)]  # fmt: skip
    return _posed(basis, rot, betas, lead)


def _posed(basis: JointBasis, rot: list, betas, lead: tuple):
    """Joints ``[*lead, J, 3]`` from local rotations (9 arrays ``[J, F]``) and betas."""
    n_joints = len(basis.parents)
    betas = jnp.broadcast_to(betas, lead + betas.shape[-1:])
    # rest[j, c, f] = template[j, c] + sum_s betas[f, s] * dirs[j, c, s]
    flat_betas = betas.reshape(-1, betas.shape[-1])  # [F, S]
    rest = basis.dirs.reshape(n_joints * 3, -1) @ flat_betas.T  # [J * 3, F]
    rest = rest.reshape(n_joints, 3, -1) + basis.template[:, :, None]
    _, pos = chain_minor(rot, [rest[:, c] for c in range(3)], basis.parents)
    return frames_first(pos, lead)


# --- data ----------------------------------------------------------------------------------


class Batch(NamedTuple):
    """Training windows on a leading batch axis (``B`` windows of ``W`` frames).

    Attributes:
      keypoints2d: ``[B, W, 24, 2]`` observed keypoints (hidden ones still hold the
        clean projection: the model masks them).
      visibility: ``[B, W, 24]`` bool.
      rotations: ``[B, W, 24, 3, 3]`` true local joint rotations.
      betas: ``[B, W, 10]`` true shape.
      camera: ``[B, W, 3]`` true camera of the body at the origin (``body_camera``).
      joints3d: ``[B, W, 24, 3]`` true joints, root-relative (pelvis at 0), metres.
    """

    keypoints2d: jax.Array
    visibility: jax.Array
    rotations: jax.Array
    betas: jax.Array
    camera: jax.Array
    joints3d: jax.Array


@jax.jit
def _frame_targets(basis: JointBasis, pose, betas):
    # [N, 72], [N, 10] -> rotations [N, 24, 3, 3], root-relative joints [N, 24, 3]
    rotations = axis_angle_to_matrix(pose.reshape(pose.shape[:-1] + (NUM_JOINTS, 3)))
    joints = body_joints(basis, rotations, betas)
    return rotations, joints - joints[..., :1, :]


def training_frames(clips: Sequence, basis: JointBasis, window: int) -> tuple[Batch, jax.Array]:
    """Every frame of ``clips`` flattened (fields of :class:`Batch` without ``B``, so
    ``[F, ...]``, on the device) and ``[N]`` the flat index of each window's first frame.

    Windows never cross clips; a clip shorter than ``window`` gives none.
    """
    clips = list(clips)
    missing = [c.name for c in clips if c.keypoints2d is None or c.visibility is None]
    if missing:
        raise ValueError(f"clips: expected 2D keypoints and visibility, {missing[:3]} have none")
    pose = np.concatenate([np.asarray(c.pose, np.float32) for c in clips])
    betas = np.concatenate([np.broadcast_to(np.asarray(c.betas, np.float32)[:NUM_BETAS],
                                            (c.num_frames, NUM_BETAS)) for c in clips])  # fmt: skip
    total = len(pose)
    pad = (-total) % FRAME_CHUNK
    pose_p = np.pad(pose, ((0, pad), (0, 0)))
    betas_p = np.pad(betas, ((0, pad), (0, 0)))
    rotations, joints = [], []
    for i in range(0, total + pad, FRAME_CHUNK):
        r, j = _frame_targets(basis, pose_p[i : i + FRAME_CHUNK], betas_p[i : i + FRAME_CHUNK])
        rotations.append(r)
        joints.append(j)
    frames = Batch(
        keypoints2d=jnp.asarray(np.concatenate([c.keypoints2d for c in clips]), jnp.float32),
        visibility=jnp.asarray(np.concatenate([c.visibility for c in clips]), bool),
        rotations=jnp.concatenate(rotations)[:total],
        betas=jnp.asarray(betas),
        camera=jnp.asarray(np.concatenate([reg.body_camera(c) for c in clips])),
        joints3d=jnp.concatenate(joints)[:total],
    )
    starts, offset = [], 0
    for c in clips:
        starts.append(offset + np.arange(max(0, c.num_frames - window + 1)))
        offset += c.num_frames
    starts = np.concatenate(starts).astype(np.int32)
    if not len(starts):
        longest = max(c.num_frames for c in clips)
        raise ValueError(f"config.window: {window} frames is longer than every clip "
                         f"(the longest has {longest})")  # fmt: skip
    return frames, jnp.asarray(starts)


def window_probabilities(clips: Sequence, window: int, weights: Sequence[float]) -> np.ndarray:
    """``[N]`` the probability of each window of :func:`training_frames` (same order) when
    clip ``i`` gets the share ``weights[i] / sum(weights)`` of all draws, spread evenly
    over its windows (a clip without a window gets none, the rest renormalised)."""
    weights = np.asarray(weights, np.float64)
    if weights.shape != (len(clips),) or not (np.isfinite(weights).all() and (weights >= 0).all()):
        raise ValueError(f"weights: expected {len(clips)} finite numbers >= 0, got {weights.shape}")
    counts = np.array([max(0, c.num_frames - window + 1) for c in clips])
    per_window = np.where(counts > 0, weights / np.maximum(counts, 1), 0.0)  # [clips]
    probs = np.repeat(per_window, counts)  # [N], clip by clip as the starts are
    if not probs.sum() > 0:
        raise ValueError("weights: every clip with a window has weight 0")
    return (probs / probs.sum()).astype(np.float32)


@functools.partial(jax.jit, static_argnames=("batch_size", "window"))
def sample_batch(frames: Batch, starts, key, probs=None, *, batch_size: int,
                 window: int) -> Batch:  # fmt: skip
    """``batch_size`` windows of ``window`` frames, starts drawn with ``key``: uniformly,
    or with ``probs [N]`` (:func:`window_probabilities`) the probability of each start."""
    first = jax.random.choice(key, starts, (batch_size,), p=probs)  # [B]
    index = first[:, None] + jnp.arange(window)[None, :]  # [B, W] flat frame indices
    return jax.tree.map(lambda a: a[index], frames)


# --- loss ----------------------------------------------------------------------------------


def _distance(a, b):
    """``|a - b|`` over the last axis, with a finite gradient at 0."""
    return jnp.sqrt(jnp.sum(jnp.square(a - b), axis=-1) + 1e-12)


def loss_fn(params, batch: Batch, key, *, graphdef, rest, body: JointBasis,
            config: RegressorConfig):  # fmt: skip
    """The training loss of one batch, on the last IEF iterate.

    Args:
      params: the trainable ``nnx.Param`` state.
      batch: a :class:`Batch` of ``[B, W, ...]`` windows.
      key: ``jax.random`` key of the input dropout (``config.input_dropout``).
      graphdef, rest: the rest of the model (``nnx.split(model, nnx.Param, ...)``).
      body: the :class:`JointBasis` joints are computed with.
      config: the weights.
    Returns:
      ``(loss, aux)``; ``aux`` holds each term and ``mpjpe_mm`` (root-relative).
    """
    model = nnx.merge(graphdef, params, rest)
    visible = batch.visibility
    seen = visible
    if config.input_dropout > 0:
        seen = seen & jax.random.bernoulli(key, 1.0 - config.input_dropout, visible.shape)
    theta = model(batch.keypoints2d, seen)[-1]  # [B, W, 157]
    rotations, betas, camera = reg.split_theta(theta)  # [B, W, 24, 3, 3], [B, W, 10], [B, W, 3]
    pose = jnp.mean(jnp.square(rotations - batch.rotations))
    shape = jnp.mean(jnp.square(betas - batch.betas))
    cam = jnp.mean(jnp.square(camera - batch.camera))
    joints = body_joints(body, rotations, betas)  # [B, W, 24, 3], body at the origin
    rel = joints - joints[..., :1, :]
    joints3d = jnp.mean(_distance(rel, batch.joints3d))
    # weak perspective, x = s (X_xy + t), scored on the joints the camera saw
    projected = camera[..., None, :1] * (joints[..., :2] + camera[..., None, 1:])  # [B, W, 24, 2]
    w = visible.astype(projected.dtype)
    keypoints2d = jnp.sum(w * _distance(projected, batch.keypoints2d)) / jnp.maximum(w.sum(), 1.0)
    loss = (config.w_pose * pose + config.w_betas * shape + config.w_camera * cam
            + config.w_joints3d * joints3d + config.w_keypoints2d * keypoints2d)  # fmt: skip
    aux = {"pose": pose, "betas": shape, "camera": cam, "joints3d": joints3d,
           "keypoints2d": keypoints2d, "mpjpe_mm": 1000.0 * joints3d}  # fmt: skip
    return loss, aux


# --- state and step ------------------------------------------------------------------------


@functools.partial(jax.tree_util.register_dataclass,
                   data_fields=["step", "params", "rest", "opt_state", "body"],
                   meta_fields=["graphdef", "config"])  # fmt: skip
@dataclasses.dataclass(frozen=True)
class TrainState:
    """Everything a training step reads and writes (a pytree).

    Attributes:
      step: ``[]`` int32 steps taken.
      params: the trainable ``nnx.Param`` state.
      rest: the model's other state (the mean ``Θ``), never trained.
      opt_state: Adam's state.
      body: the :class:`JointBasis` of the loss (constant).
      graphdef: the model's structure (static).
      config: the :class:`RegressorConfig` (static).
    """

    step: jax.Array
    params: Any
    rest: Any
    opt_state: Any
    body: JointBasis
    graphdef: Any
    config: RegressorConfig

    def model(self) -> Regressor:
        """The regressor with the current parameters."""
        return nnx.merge(self.graphdef, self.params, self.rest)


def make_optimizer(config: RegressorConfig) -> optax.GradientTransformation:
    """Adam on gradients clipped to global norm 1, the learning rate warmed up linearly
    over the first 5 % of the steps, then cosine-decayed to 5 % of the peak."""
    warmup = max(1, config.steps // 20)
    schedule = optax.warmup_cosine_decay_schedule(
        0.0, config.learning_rate, warmup, config.steps, end_value=0.05 * config.learning_rate
    )
    return optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))


@functools.partial(jax.jit, static_argnames="config")
def _init(key, mean_theta, *, config: RegressorConfig):
    # jitted: one compiled initialiser instead of hundreds of eager ops
    model = Regressor(config, mean_theta, rngs=nnx.Rngs(params=key))
    _, params, rest = nnx.split(model, nnx.Param, ...)
    return params, rest, make_optimizer(config).init(params)


def init_state(key, config: RegressorConfig, mean_theta, body: JointBasis) -> TrainState:
    """A fresh :class:`TrainState`: weights drawn with ``key``, the IEF starting at
    ``mean_theta [157]``."""
    shapes = nnx.eval_shape(lambda: Regressor(config, rngs=nnx.Rngs(0)))
    graphdef = nnx.split(shapes, nnx.Param, ...)[0]
    params, rest, opt_state = _init(key, jnp.asarray(mean_theta, jnp.float32), config=config)
    return TrainState(jnp.zeros((), jnp.int32), params, rest, opt_state, body, graphdef, config)


@jax.jit
def train_step(state: TrainState, batch: Batch, key) -> tuple[TrainState, dict]:
    """One Adam step on ``batch``: ``(state, batch, key) -> (state, metrics)``; pure."""
    loss = functools.partial(loss_fn, graphdef=state.graphdef, rest=state.rest,
                             body=state.body, config=state.config)  # fmt: skip
    (value, aux), grads = jax.value_and_grad(loss, has_aux=True)(state.params, batch, key)
    updates, opt_state = make_optimizer(state.config).update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    new = dataclasses.replace(state, step=state.step + 1, params=params, opt_state=opt_state)
    return new, {"loss": value, **aux}


@jax.jit
def eval_loss(state: TrainState, batch: Batch) -> dict:
    """The loss terms on ``batch`` without input dropout (for held-out windows)."""
    config = dataclasses.replace(state.config, input_dropout=0.0)
    value, aux = loss_fn(state.params, batch, None, graphdef=state.graphdef, rest=state.rest,
                         body=state.body, config=config)  # fmt: skip
    return {"loss": value, **aux}


def train_regressor(clips: Sequence, key, config: RegressorConfig | str = "default", *,
                    weights: Sequence[float] | None = None, model=None,
                    progress: bool = False) -> tuple[Regressor, dict]:  # fmt: skip
    """Train a :class:`Regressor` on windows of ``clips``.

    Args:
      clips: training clips with 2D keypoints and visibility (the training split only:
        the caller picks it, e.g. :func:`actionkit.memory.sources.training_clips`).
      key: ``jax.random`` key (initial weights, windows, input dropout). Same key,
        clips and config: the same parameters, bit for bit.
      config: a :class:`RegressorConfig` or a preset name (:data:`~.regressor.PRESETS`).
      weights: ``[len(clips)]`` each clip's share of the drawn windows
        (:func:`window_probabilities`, e.g. :func:`actionkit.estimate.mixed.clip_weights`);
        ``None`` draws every window alike.
      model: the body model of the joint losses (default the kit's, ``actionkit.load_body()``).
      progress: a tqdm bar (with an ETA and the running loss).

    Returns:
      ``(regressor, history)``: ``history`` holds ``[steps]`` arrays of the loss and
      each term, and ``seconds`` (wall time of the loop, compilation included).
    """
    config = reg.resolve_config(config)
    if model is None:
        from ..body.makehuman.build import load_body

        model = load_body()
    clips = list(clips)
    if not clips:
        raise ValueError("clips: expected at least one training clip, got none")
    basis = joint_basis(model)
    frames, starts = training_frames(clips, basis, config.window)
    probs = None if weights is None else jnp.asarray(
        window_probabilities(clips, config.window, weights))  # fmt: skip
    k_init, k_data = jax.random.split(key)
    state = init_state(k_init, config, reg.mean_theta(clips), basis)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=config.steps, desc="pose regressor", unit="step")
    start = time.perf_counter()
    logs = []
    for step in range(config.steps):
        k_batch, k_step = jax.random.split(jax.random.fold_in(k_data, step))
        batch = sample_batch(frames, starts, k_batch, probs, batch_size=config.batch_size,
                             window=config.window)  # fmt: skip
        state, metrics = train_step(state, batch, k_step)
        logs.append(metrics)
        if bar is not None:
            bar.update(1)
            if step % 50 == 0 or step == config.steps - 1:
                bar.set_postfix(loss=f"{float(metrics['loss']):.4f}",
                                mpjpe=f"{float(metrics['mpjpe_mm']):.0f}mm")  # fmt: skip
    logs = jax.device_get(logs)
    seconds = time.perf_counter() - start
    if bar is not None:
        bar.close()
    history = {k: np.array([m[k] for m in logs], np.float32) for k in logs[0]}
    history["seconds"] = seconds
    return state.model(), history


# --- cached regressors and out-of-fold estimates -------------------------------------------


def _code_modules():
    from ..body import kinematics, rotations, smpl
    from ..memory import sources
    from ..motion import splits, synthetic

    return [reg, kinematics, rotations, smpl, sources, splits,
            *sources.synthetic_modules(synthetic)]  # fmt: skip


def cached_regressor(name: str, subjects: Sequence[str], config: RegressorConfig | str = "default",
                     *, dataset: str = "synthetic", cache=None,
                     progress: bool = False) -> Regressor:  # fmt: skip
    """The regressor trained on the training clips of ``subjects``, from the result cache.

    Args:
      name: the cache entry's name (its folder), e.g. ``"pose_regressor"``.
      subjects: the training subjects whose clips (training split of ``dataset``)
        it learns from, e.g. :data:`TRAIN_SUBJECTS` or one of :data:`FOLDS`.
      config: a :class:`RegressorConfig` or a preset name.
      dataset: ``"synthetic"`` (the only dataset with 2D observations of every clip).
      cache: an :class:`actionkit.cache.Cache` (default: the default cache folder).
      progress: a progress bar while training.

    The entry is keyed by the config, the subjects, the seed, the data and the code
    of the regressor, its training and the data generator.
    """
    from .. import cache as cache_module
    from ..memory import sources

    config = reg.resolve_config(config)
    if isinstance(subjects, str):
        raise TypeError(f"subjects: expected a list of subject ids, got the string {subjects!r}")
    subjects = sorted(subjects)
    cache = cache if cache is not None else cache_module.Cache()
    settings = {"dataset": dataset, "subjects": subjects, "config": config.to_json(),
                "seed": REGRESSOR_SEED, "data": sources._data_version(dataset)}  # fmt: skip

    def compute():
        clips = [c for c in sources.training_clips(dataset) if c.subject in subjects]
        if not clips:
            raise ValueError(f"subjects: no {dataset} training clips of {subjects}")
        regressor, history = train_regressor(clips, jax.random.key(REGRESSOR_SEED), config,
                                             progress=progress)  # fmt: skip
        info = {"subjects": subjects, "clips": len(clips), "seconds": history["seconds"],
                "final_loss": float(history["loss"][-1]),
                "final_mpjpe_mm": float(history["mpjpe_mm"][-1])}  # fmt: skip
        return reg.regressor_to_arrays(regressor, info)

    arrays = cache.get_or_compute(name, settings, compute, code=_code_modules())
    return reg.regressor_from_arrays(arrays, where=f"cache entry {name}")


def fold_of(subject: str) -> int:
    """The index in :data:`FOLDS` of a training subject's fold."""
    for i, fold in enumerate(FOLDS):
        if subject in fold:
            return i
    raise ValueError(f"subject: {subject!r} is in no fold of {FOLDS}")


TRAININGS = ("mixed", "synthetic")


def estimates(dataset: str, cache=None, preset: str = "default", *, training: str = "mixed",
              progress: bool = False) -> dict[str, Estimate]:  # fmt: skip
    """``{clip name: Estimate}`` for every clip (and piece) of ``dataset``, out of fold.

    ``training="mixed"`` (what the later chapters read): the regressors trained on the
    synthetic and the CMU training clips, routed out of fold in both datasets
    (:func:`actionkit.estimate.mixed.mixed_estimates`).

    ``training="synthetic"`` (the first release's, kept for comparison):

    - ``"synthetic"``: a training clip of a subject in fold ``k`` of :data:`FOLDS` is
      estimated by the regressor trained on the other fold's subjects; validation and
      test clips by the regressor trained on all of :data:`TRAIN_SUBJECTS`.
    - ``"cmu"``: every clip, as the CMU plan's pieces, observed by the synthetic
      camera model (:func:`actionkit.motion.observe.observed_cmu_clips`) and estimated
      by the regressor trained on all synthetic training subjects (it never sees CMU).

    Regressors come from the result cache with ``preset``'s config.
    """
    from ..memory import sources

    if training not in TRAININGS:
        raise ValueError(f"training: expected one of {TRAININGS}, got {training!r}")
    if dataset not in sources.DATASETS:
        raise ValueError(f"dataset: expected 'synthetic' or 'cmu', got {dataset!r}")
    if training == "mixed":
        from . import mixed

        return mixed.mixed_estimates(dataset, cache=cache, preset=preset, progress=progress)
    config = reg.resolve_config(preset)
    full = lambda: cached_regressor(f"pose_regressor_{preset}", TRAIN_SUBJECTS, config,  # noqa: E731
                                    cache=cache, progress=progress)  # fmt: skip
    if dataset == "synthetic":
        clips, plan = sources.dataset_clips("synthetic")
        folds = [cached_regressor(f"pose_regressor_{preset}", fold, config, cache=cache,
                                  progress=progress) for fold in FOLDS]  # fmt: skip
        everyone = full()
        out = {}
        for clip in clips:
            if plan.assignment[clip.name] == "train":
                chosen = folds[1 - fold_of(clip.subject)]  # the fold that did not see it
            else:
                chosen = everyone
            out[clip.name] = reg.estimate(chosen, clip)
        return out
    from ..motion.observe import observed_cmu_clips

    _, plan = sources.dataset_clips("cmu")
    everyone = full()
    return {clip.name: reg.estimate(everyone, clip)
            for clip in plan.pieces(observed_cmu_clips())}  # fmt: skip
