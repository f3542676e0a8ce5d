"""The frozen pose regressor: 2D keypoints with visibility -> SMPL parameters per frame.

The kit's stand-in for PHD (Zhang et al. 2019) / VIBE, the regressor Sun et al. 2021
freeze and feed into their predictor. The kit has no images, so its "video" is a
clip's 2D keypoints ``[T, 24, 2]`` (weak-perspective projections of the SMPL joints,
with noise) and their visibility ``[T, 24]``. The network runs, per clip:

1. keypoint crop      per frame, the keypoints *zeroed where invisible* (the data
                      still holds the clean projection of a hidden joint: a model
                      that read it would cheat), centred on the visible ones' mean
                      and divided by their spread -- the kit's stand-in for HMR's
                      image crop around the person (:func:`keypoint_frame`)
2. keypoint encoder   per frame, an MLP over the normalised keypoints, the
                      visibility as 24 extra channels and the crop's centre and
                      log-spread -> ``[B, T, C]``
3. temporal encoder   PHD's causal "movie strip": 3 residual blocks, each
                      GroupNorm -> ReLU -> conv(k=3) -> GroupNorm -> ReLU -> conv(k=3);
                      the convolutions pad on the left only, so frame ``t`` sees
                      frames ``<= t``; GroupNorm normalises each frame's channels on
                      their own (never across time, which would leak the future)
4. IEF regressor      HMR's iterative error feedback: start from the mean ``Θ`` of
                      the training set (stored with the model), add a predicted
                      update ``ΔΘ = f([feature_t, Θ_current])`` 3 times; the camera
                      part of ``Θ`` is the crop's, as in HMR, and goes back to the
                      image at the end (:func:`crop_to_image`)
5. decoding           ``Θ = (θ as 6D for 24 joints: 144, β: 10, Π = (s, tx, ty): 3)``;
                      θ through Gram-Schmidt to rotation matrices, then axis-angle

The camera is HMR's weak perspective ``x_2D = s (X_xy + t)`` (:mod:`actionkit.motion.camera`)
applied to the body *at the origin* (no ``transl``): where the data's camera projects
world joints, the regressor's target is ``Π* = (s, tx + transl_x, ty + transl_y)``
(:func:`body_camera`).

:func:`estimate` runs a trained regressor on a clip (jitted; clip lengths are padded
on the right to power-of-two buckets, exact because the network is causal);
:func:`save_regressor` / :func:`load_regressor` write and read ``.npz`` + a JSON header
(no pickle); :func:`evaluate` scores PA-MPJPE against the true bodies beside the
mean-pose baseline. Training lives in :mod:`actionkit.estimate.train`.

Shapes: ``B`` clips or windows, ``T`` frames, ``J = 24`` joints, ``C`` channels,
``S`` IEF steps; metres, axis-angle radians. Sizes come only from :data:`PRESETS`.

Taught in the 2D-to-3D chapter's notebook (coming).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from ..body.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rotation_6d,
    rotation_6d_to_matrix,
)
from ..body.skeleton import NUM_JOINTS

NUM_BETAS = 10
POSE_6D = 6 * NUM_JOINTS  # 144
THETA_SIZE = POSE_6D + NUM_BETAS + 3  # 157: θ (6D), β, Π
INPUT_SIZE = 3 * NUM_JOINTS + 3  # per frame: 48 normalised (x, y), 24 visibilities, 3 crop
FORMAT = "actionkit-pose-regressor-v1"
# readers and writers of this module's files: out of every fingerprint (actionkit.cache)
FILE_IO = ("RegressorConfig.from_json",)  # the files themselves: regressor_files.py
MIN_BUCKET = 32  # the shortest padded length estimate() compiles for


# --- config -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class RegressorConfig:
    """Everything that sizes and trains a :class:`Regressor` (presets in :data:`PRESETS`).

    Attributes:
      width: channels ``C`` of the keypoint encoder's layers and the temporal encoder.
      encoder_layers: linear + ReLU layers of the per-frame keypoint encoder.
      blocks, kernel: residual blocks of the temporal encoder and their conv kernel
        (PHD: 3 blocks, kernel 3; receptive field ``1 + 2 blocks (kernel - 1)`` frames).
      groups: GroupNorm groups (over each frame's ``C`` channels; divides ``width``).
      ief_width: hidden width of the IEF update MLP (two hidden layers).
      ief_steps: IEF iterations (HMR, PHD: 3).
      window: frames per training window.
      batch_size: windows per training step.
      steps: training steps (Adam, cosine-decayed learning rate).
      learning_rate: peak learning rate.
      input_dropout: extra fraction of keypoints hidden from the input while training
        (a key-determined augmentation; the 2D loss still uses the data's visibility).
      w_pose, w_betas, w_camera: weights of the parameter losses (rotation-matrix
        MSE for θ, MSE for β and Π).
      w_joints3d: weight of the root-relative 3D joint error (mean distance, metres).
      w_keypoints2d: weight of the visibility-weighted reprojection error (mean
        distance, image units).
    """

    width: int = 128
    encoder_layers: int = 2
    blocks: int = 3
    kernel: int = 3
    groups: int = 8
    ief_width: int = 256
    ief_steps: int = 3
    window: int = 32
    batch_size: int = 32
    steps: int = 1500
    learning_rate: float = 1e-3
    input_dropout: float = 0.05
    w_pose: float = 1.0
    w_betas: float = 0.1
    w_camera: float = 1.0
    w_joints3d: float = 5.0
    w_keypoints2d: float = 5.0

    def __post_init__(self):
        for name in ("width", "encoder_layers", "blocks", "kernel", "groups", "ief_width",
                     "ief_steps", "window", "batch_size", "steps"):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}: expected an int >= 1, got {value!r}")
        if self.width % self.groups:
            raise ValueError(f"groups: expected a divisor of width {self.width}, "
                             f"got {self.groups}")  # fmt: skip
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{f.name}: expected a finite float >= 0, got {value!r}")
        if not self.input_dropout < 1:
            raise ValueError(f"input_dropout: expected < 1, got {self.input_dropout!r}")

    @property
    def receptive_field(self) -> int:
        """Frames (this one and the past) that one output frame sees."""
        return 1 + 2 * self.blocks * (self.kernel - 1)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping) -> RegressorConfig:
        return cls(**dict(data))


PRESETS: dict[str, RegressorConfig] = {
    # seconds, for the unit tests
    "test": RegressorConfig(width=32, encoder_layers=1, groups=4, ief_width=32, window=16,
                            batch_size=8, steps=40, learning_rate=3e-3),
    # the notebooks under nbval: <= 30 s on 2 CPU cores
    "nbval": RegressorConfig(width=64, groups=8, ief_width=128, window=24, batch_size=16,
                             steps=500, learning_rate=2e-3),
    # the figures: ~4.5 min on 2 CPU cores; 3600 steps, not 1200, for the mixed training
    # set (actionkit.estimate.mixed: its CMU validation curve)
    "default": RegressorConfig(width=96, groups=8, ief_width=192, window=32, batch_size=16,
                               steps=3600, learning_rate=1e-3),
    # the same code on a GPU, larger and longer
    "gpu": RegressorConfig(width=512, encoder_layers=3, groups=16, ief_width=1024, window=64,
                           batch_size=64, steps=20000, learning_rate=5e-4),
}  # fmt: skip


def resolve_config(config: RegressorConfig | str) -> RegressorConfig:
    """A :class:`RegressorConfig`, or the name of one of :data:`PRESETS`."""
    if isinstance(config, RegressorConfig):
        return config
    if isinstance(config, str) and config in PRESETS:
        return PRESETS[config]
    raise ValueError(f"config: expected a RegressorConfig or one of {sorted(PRESETS)}, "
                     f"got {config!r}")  # fmt: skip


# --- the network -------------------------------------------------------------------------


class MeanTheta(nnx.Variable):
    """The training set's mean ``Θ [157]``: the IEF's start, stored with the model and
    never trained (``nnx.Optimizer(..., wrt=nnx.Param)`` and the train step skip it)."""


def default_theta() -> np.ndarray:
    """``[157]``: the rest pose (identity rotations), mean shape, crop camera ``(1, 0, 0)``;
    the start of an untrained regressor (training replaces it by the data's mean)."""
    eye6 = np.array([1, 0, 0, 0, 1, 0], np.float32)
    return np.concatenate([np.tile(eye6, NUM_JOINTS), np.zeros(NUM_BETAS, np.float32),
                           np.array([1.0, 0.0, 0.0], np.float32)])  # fmt: skip


def _per_frame(norm: nnx.GroupNorm, x):
    """GroupNorm over each frame's channels alone: ``[B, T, C] -> [B, T, C]``."""
    return norm(x.reshape(-1, x.shape[-1])).reshape(x.shape)  # (B*T, C) rows, one per frame


def keypoint_frame(keypoints2d, visibility):
    """Each frame's 2D "crop" (HMR's is the image crop around the person).

    ``keypoints2d [..., 24, 2]``, ``visibility [..., 24]`` -> ``(normalised [..., 24, 2],
    centre [..., 2], spread [..., 1])``: the centre is the mean of the visible
    keypoints, the spread their RMS distance from it, and ``normalised = (k - centre) /
    spread`` for visible keypoints, 0 for hidden ones (their stored values are never
    read: ``where``, not a product, so even a NaN there could not leak).
    """
    vis = visibility.astype(bool)[..., None]  # [..., 24, 1]
    w = vis.astype(keypoints2d.dtype)
    masked = jnp.where(vis, keypoints2d, 0.0)  # [..., 24, 2]
    count = jnp.maximum(jnp.sum(w, axis=-2, keepdims=True), 1.0)  # [..., 1, 1]
    centre = jnp.sum(masked, axis=-2, keepdims=True) / count  # [..., 1, 2]
    offsets = w * (masked - centre)  # [..., 24, 2]
    spread = jnp.sqrt(jnp.sum(jnp.square(offsets), axis=(-2, -1), keepdims=True) / count
                      + 1e-6)  # [..., 1, 1]  # fmt: skip
    return offsets / spread, centre[..., 0, :], spread[..., 0, :]


def crop_to_image(camera, centre, spread):
    """A camera of the crop -> of the image: ``s = spread s_c``, ``t = t_c + centre / s``.

    The crop's coordinates are ``u = (x - centre) / spread`` with ``x = s (X + t)``, so
    ``u = s_c (X + t_c)`` for ``s_c = s / spread``, ``t_c = t - centre / s``.
    ``camera [..., 3]``, ``centre [..., 2]``, ``spread [..., 1]`` -> ``[..., 3]``.
    """
    s = spread * camera[..., :1]
    return jnp.concatenate([s, camera[..., 1:] + centre / _nonzero(s)], axis=-1)


def image_to_crop(camera, centre, spread):
    """The inverse of :func:`crop_to_image`."""
    s = camera[..., :1]
    return jnp.concatenate([s / spread, camera[..., 1:] - centre / _nonzero(s)], axis=-1)


def _nonzero(s, eps=1e-3):
    return jnp.where(jnp.abs(s) < eps, jnp.where(s < 0, -eps, eps), s)


class KeypointEncoder(nnx.Module):
    """Step 1, per frame: the normalised keypoints ``[B, T, 24, 2]`` (zero where hidden),
    visibility ``[B, T, 24]``, and the crop's centre ``[B, T, 2]`` and spread
    ``[B, T, 1]`` (:func:`keypoint_frame`) -> ``[B, T, C]``.

    Input per frame: 48 normalised coordinates + 24 visibilities + centre and
    log-spread (3): the pose is in the shape of the 2D skeleton, not in where it
    stands or how large it is in the image.
    """

    def __init__(self, width: int, layers: int, *, rngs: nnx.Rngs):
        sizes = [INPUT_SIZE] + [width] * layers
        self.layers = nnx.List([nnx.Linear(a, b, rngs=rngs)
                                for a, b in zip(sizes[:-1], sizes[1:])])  # fmt: skip

    def __call__(self, normalised, visibility, centre, spread):
        lead = normalised.shape[:-2]
        x = jnp.concatenate([normalised.reshape(lead + (2 * NUM_JOINTS,)),
                             visibility.astype(normalised.dtype), centre,
                             jnp.log(spread)], axis=-1)  # [B, T, 75]  # fmt: skip
        for layer in self.layers:
            x = nnx.relu(layer(x))
        return x


class CausalBlock(nnx.Module):
    """Step 2's residual block: ``x + conv(relu(gn(conv(relu(gn(x))))))``, ``[B, T, C]``.

    Each convolution pads ``kernel - 1`` frames on the left and none on the right, so
    output frame ``t`` depends on input frames ``t - kernel + 1 .. t`` only.
    """

    def __init__(self, width: int, groups: int, kernel: int, *, rngs: nnx.Rngs):
        causal = ((kernel - 1, 0),)  # (left, right) padding of the one time axis
        self.norm1 = nnx.GroupNorm(width, num_groups=groups, rngs=rngs)
        self.conv1 = nnx.Conv(width, width, kernel_size=(kernel,), padding=causal, rngs=rngs)
        self.norm2 = nnx.GroupNorm(width, num_groups=groups, rngs=rngs)
        self.conv2 = nnx.Conv(width, width, kernel_size=(kernel,), padding=causal, rngs=rngs)

    def __call__(self, x):
        h = self.conv1(nnx.relu(_per_frame(self.norm1, x)))  # [B, T, C]
        h = self.conv2(nnx.relu(_per_frame(self.norm2, h)))
        return x + h


class IEFRegressor(nnx.Module):
    """Step 3, HMR's iterative error feedback, per frame:
    ``Θ_0 = mean``, ``Θ_{i+1} = Θ_i + f([feature, Θ_i])`` for ``i < steps``.

    ``features [B, T, C]``, ``mean [157]`` -> every iterate ``[S, B, T, 157]``.
    The last layer starts near zero (HMR: Xavier x 0.01), so an untrained regressor
    answers the mean.
    """

    def __init__(self, features: int, width: int, steps: int, *, rngs: nnx.Rngs):
        self.steps = steps
        self.hidden = nnx.List([nnx.Linear(features + THETA_SIZE, width, rngs=rngs),
                                nnx.Linear(width, width, rngs=rngs)])  # fmt: skip
        small = nnx.initializers.variance_scaling(1e-4, "fan_avg", "uniform")  # Xavier x 0.01
        self.update = nnx.Linear(width, THETA_SIZE, kernel_init=small, rngs=rngs)

    def __call__(self, features, mean):
        theta = jnp.broadcast_to(mean, features.shape[:-1] + (THETA_SIZE,))  # [B, T, 157]
        iterates = []
        for _ in range(self.steps):
            x = jnp.concatenate([features, theta], axis=-1)  # [B, T, C + 157]
            for layer in self.hidden:
                x = nnx.relu(layer(x))
            theta = theta + self.update(x)  # Θ_{i+1} = Θ_i + ΔΘ
            iterates.append(theta)
        return jnp.stack(iterates)  # [S, B, T, 157]


class Regressor(nnx.Module):
    """The whole network (steps 1-4 of the module docstring).

    Args:
      config: its :class:`RegressorConfig` (kept as ``self.config``).
      mean_theta: ``[157]`` the IEF's start (default :func:`default_theta`;
        training passes the training set's mean, :func:`mean_theta`).
      rngs: ``nnx.Rngs`` for the initial weights.

    Calling it maps ``keypoints2d [B, T, 24, 2]``, ``visibility [B, T, 24]`` to the IEF
    iterates ``[S, B, T, 157]``, their cameras in image coordinates; the last is the
    answer (:func:`decode_theta`). Inside, the IEF works in each frame's crop
    (:func:`keypoint_frame`), as HMR's works in the image crop around the person: its
    ``Θ`` and the stored mean hold the crop's camera (:func:`crop_to_image`).
    """

    def __init__(self, config: RegressorConfig, mean_theta=None, *, rngs: nnx.Rngs):
        self.config = config
        mean = jnp.asarray(default_theta() if mean_theta is None else mean_theta, jnp.float32)
        if mean.shape != (THETA_SIZE,):
            raise ValueError(f"mean_theta: expected shape [{THETA_SIZE}], got {mean.shape}")
        self.mean_theta = MeanTheta(mean)
        c = config
        self.encoder = KeypointEncoder(c.width, c.encoder_layers, rngs=rngs)
        self.temporal = nnx.List([CausalBlock(c.width, c.groups, c.kernel, rngs=rngs)
                                  for _ in range(c.blocks)])  # fmt: skip
        self.ief = IEFRegressor(c.width, c.ief_width, c.ief_steps, rngs=rngs)

    def __call__(self, keypoints2d, visibility):
        if keypoints2d.ndim != 4 or keypoints2d.shape[-2:] != (NUM_JOINTS, 2):
            raise ValueError(f"keypoints2d: expected shape [B, T, {NUM_JOINTS}, 2], "
                             f"got {tuple(keypoints2d.shape)}")  # fmt: skip
        if visibility.shape != keypoints2d.shape[:-1]:
            raise ValueError(f"visibility: expected shape {tuple(keypoints2d.shape[:-1])}, "
                             f"got {tuple(visibility.shape)}")  # fmt: skip
        normalised, centre, spread = keypoint_frame(keypoints2d, visibility)
        x = self.encoder(normalised, visibility, centre, spread)  # [B, T, C]
        for block in self.temporal:
            x = block(x)  # [B, T, C], causal
        crop = self.ief(x, self.mean_theta[...])  # [S, B, T, 157], camera of the crop
        return theta_to_image(crop, centre, spread)


def theta_to_image(theta, centre, spread):
    """``Θ [S, B, T, 157]`` with the crop's camera -> with the image's
    (:func:`crop_to_image`; ``centre [B, T, 2]``, ``spread [B, T, 1]``)."""
    lead = theta.shape[:-1]
    camera = crop_to_image(theta[..., POSE_6D + NUM_BETAS :],
                           jnp.broadcast_to(centre[None], lead + (2,)),
                           jnp.broadcast_to(spread[None], lead + (1,)))  # fmt: skip
    return jnp.concatenate([theta[..., : POSE_6D + NUM_BETAS], camera], axis=-1)


def split_theta(theta):
    """``Θ [..., 157]`` -> ``(rotations [..., 24, 3, 3], betas [..., 10], camera [..., 3])``."""
    d6 = theta[..., :POSE_6D].reshape(theta.shape[:-1] + (NUM_JOINTS, 6))
    return (rotation_6d_to_matrix(d6), theta[..., POSE_6D : POSE_6D + NUM_BETAS],
            theta[..., POSE_6D + NUM_BETAS :])  # fmt: skip


def decode_theta(theta):
    """``Θ [..., 157]`` -> ``(pose [..., 72] axis-angle, betas [..., 10], camera [..., 3])``."""
    rotations, betas, camera = split_theta(theta)
    pose = matrix_to_axis_angle(rotations).reshape(theta.shape[:-1] + (3 * NUM_JOINTS,))
    return pose, betas, camera


# --- targets from a clip -----------------------------------------------------------------


def body_camera(clip) -> np.ndarray:
    """``[T, 3]`` the camera of ``clip``'s body placed at the origin:
    ``(s, tx + transl_x, ty + transl_y)`` (the data's camera projects world joints,
    ``s (X_xy + transl_xy + t)``; the regressor predicts a body without ``transl``)."""
    if clip.camera is None:
        raise ValueError(f"{clip.name}: camera: expected [T, 3], got None (no 2D observation)")
    cam = np.asarray(clip.camera, np.float32)
    transl = np.asarray(clip.transl, np.float32)
    return np.concatenate([cam[:, :1], cam[:, 1:] + transl[:, :2]], axis=-1)


@jax.jit
def _theta_rows(pose, betas, camera, keypoints2d, visibility):
    # [T, 72], [T, 10], [T, 3] image camera, [T, 24, 2], [T, 24] -> [T, 157], crop camera
    d6 = matrix_to_rotation_6d(axis_angle_to_matrix(pose.reshape(pose.shape[:-1] + (24, 3))))
    _, centre, spread = keypoint_frame(keypoints2d, visibility)
    return jnp.concatenate([d6.reshape(pose.shape[:-1] + (POSE_6D,)), betas,
                            image_to_crop(camera, centre, spread)], axis=-1)  # fmt: skip


def clip_theta(clip) -> np.ndarray:
    """``[T, 157]`` the ground-truth ``Θ*`` of every frame of ``clip`` as the IEF sees it:
    θ in 6D, β, and :func:`body_camera` expressed in the frame's crop (:func:`image_to_crop`)."""
    t = clip.num_frames
    betas = np.broadcast_to(np.asarray(clip.betas, np.float32)[:NUM_BETAS], (t, NUM_BETAS))
    return np.asarray(_theta_rows(jnp.asarray(clip.pose, jnp.float32), jnp.asarray(betas),
                                  jnp.asarray(body_camera(clip)),
                                  jnp.asarray(clip.keypoints2d, jnp.float32),
                                  jnp.asarray(clip.visibility, bool)))  # fmt: skip


def mean_theta(clips: Sequence) -> np.ndarray:
    """``[157]`` the mean ``Θ*`` (:func:`clip_theta`) over every frame of ``clips``: the
    IEF's start.

    The mean of 6D vectors is not itself a rotation's first two rows, but any
    6-vector decodes to a rotation (Gram-Schmidt), so it is a valid start.
    """
    rows = np.concatenate([clip_theta(c) for c in clips])  # [sum T, 157]
    return rows.astype(np.float64).mean(0).astype(np.float32)


# --- estimates -----------------------------------------------------------------------------


class Estimate(NamedTuple):
    """What the regressor says about each frame of a clip (NumPy, float32).

    Attributes:
      pose: ``[T, 72]`` axis-angle, SMPL joint order.
      betas: ``[T, 10]`` shape (one per frame: the regressor sees frames, not subjects).
      camera: ``[T, 3]`` weak-perspective ``(s, tx, ty)`` of the body at the origin.
    """

    pose: np.ndarray
    betas: np.ndarray
    camera: np.ndarray


def bucket(num_frames: int) -> int:
    """The padded length :func:`estimate` compiles for: the next power of two >= 32."""
    return max(MIN_BUCKET, 1 << max(0, int(num_frames) - 1).bit_length())


@functools.partial(jax.jit, static_argnums=0)
def _predict(graphdef, state, keypoints2d, visibility):
    model = nnx.merge(graphdef, state)
    theta = model(keypoints2d, visibility)[-1]  # [B, T, 157], the last IEF iterate
    return decode_theta(theta)


def predict(regressor: Regressor, keypoints2d, visibility) -> Estimate:
    """The regressor on one sequence: ``keypoints2d [T, 24, 2]``, ``visibility [T, 24]``.

    Jitted; ``T`` is padded on the right to :func:`bucket` ``(T)`` frames, so clips of
    different lengths share compiled shapes. The padding changes nothing: the
    network is causal, and padded frames come after every real one.
    """
    kp = np.asarray(keypoints2d, np.float32)
    vis = np.asarray(visibility)
    if kp.ndim != 3 or kp.shape[1:] != (NUM_JOINTS, 2) or kp.shape[0] < 1:
        raise ValueError(f"keypoints2d: expected shape [T, {NUM_JOINTS}, 2] with T >= 1, "
                         f"got {kp.shape}")  # fmt: skip
    if vis.shape != kp.shape[:2]:
        raise ValueError(f"visibility: expected shape {kp.shape[:2]}, got {vis.shape}")
    t = kp.shape[0]
    pad = bucket(t) - t
    kp = np.pad(kp, ((0, pad), (0, 0), (0, 0)))
    vis = np.pad(vis.astype(bool), ((0, pad), (0, 0)))
    graphdef, state = nnx.split(regressor)
    pose, betas, camera = _predict(graphdef, state, kp[None], vis[None])
    return Estimate(*(np.asarray(a[0, :t], np.float32) for a in (pose, betas, camera)))


def estimate(regressor: Regressor, clip) -> Estimate:
    """The regressor on a :class:`~actionkit.motion.clip.MotionClip`'s 2D keypoints and
    visibility (nothing else of the clip is read); see :func:`predict`."""
    if clip.keypoints2d is None or clip.visibility is None:
        raise ValueError(f"{clip.name}: expected keypoints2d and visibility (a clip seen by "
                         "a camera), got none")  # fmt: skip
    return predict(regressor, clip.keypoints2d, clip.visibility)


def mean_estimate(regressor: Regressor, num_frames: int, clip=None) -> Estimate:
    """The trivial baseline: the regressor's start, the training set's mean ``Θ``, at each
    of ``num_frames`` frames. Its camera is placed in each frame's crop of ``clip``
    (``num_frames`` of its frames) if given, else in the unit crop (centre 0, spread 1).
    """
    t = int(num_frames)
    if clip is None:
        centre, spread = jnp.zeros((1, t, 2)), jnp.ones((1, t, 1))
    else:
        kp = jnp.asarray(clip.keypoints2d[None, :t], jnp.float32)  # [1, T, 24, 2]
        _, centre, spread = keypoint_frame(kp, jnp.asarray(clip.visibility[None, :t], bool))
    theta = jnp.broadcast_to(regressor.mean_theta[...], (1, 1, t, THETA_SIZE))  # [S=1, B=1, T]
    pose, betas, camera = decode_theta(theta_to_image(theta, centre, spread)[0, 0])
    return Estimate(*(np.asarray(a, np.float32) for a in (pose, betas, camera)))


# --- evaluation ------------------------------------------------------------------------------


def lsp_visibility(visibility) -> np.ndarray:
    """``[T, 24]`` SMPL-joint visibility -> ``[T, 14]`` LSP (head top takes the head's)."""
    from ..metrics import SMPL_TO_LSP
    from ..metrics.joints import HEAD

    vis = np.asarray(visibility, bool)
    return vis[:, [*SMPL_TO_LSP, HEAD]]


@jax.jit
def _clip_errors(model, pose, betas, true_pose, true_betas, visible):
    # [T, 72], [T, 10], [T, 72], [T, 10], [T, 14] -> PA-MPJPE [T] mm
    from ..metrics import lsp_joints, pa_mpjpe

    pred = lsp_joints(model, pose, betas, None)  # [T, 14, 3]
    target = lsp_joints(model, true_pose, true_betas, None)
    return pa_mpjpe(pred, target, visible)


def _padded_errors(model, est: Estimate, clip) -> np.ndarray:
    t = clip.num_frames
    pad = bucket(t) - t
    rows = lambda a: np.pad(np.asarray(a, np.float32), ((0, pad), (0, 0)), mode="edge")  # noqa: E731
    true_betas = np.broadcast_to(np.asarray(clip.betas, np.float32), (t, len(clip.betas)))
    vis = np.pad(lsp_visibility(clip.visibility), ((0, pad), (0, 0)), mode="edge")
    err = _clip_errors(model, rows(est.pose), rows(est.betas), rows(clip.pose), rows(true_betas),
                       vis)  # fmt: skip
    return np.asarray(err, np.float64)[:t]


def evaluate(regressor: Regressor, clips: Sequence, *, model=None, estimates=None) -> dict:
    """PA-MPJPE (mm) of the regressor on ``clips``, beside the trivial mean-pose baseline.

    Per frame, the 14 LSP joints (:func:`actionkit.metrics.lsp_joints`) of the estimate
    (its pose and betas) against those of the true body (the clip's pose and betas),
    Procrustes-aligned over the visible joints (LSP visibility from the SMPL joints',
    the head top taking the head's); frames with <= 6 of 14 visible are NaN and left out.

    Args:
      regressor: a trained :class:`Regressor`.
      clips: clips with keypoints2d and visibility.
      model: the body model (default the kit's body, ``actionkit.load_body()``).
      estimates: ``{clip name: Estimate}`` to score instead of running the regressor
        (e.g. out-of-fold ones from :func:`actionkit.estimate.train.estimates`).

    Returns a plain dict (JSON-able): ``pa_mpjpe_mm`` (mean over every scored frame of
    every clip), ``mean_pose_pa_mpjpe_mm`` (the baseline that answers the training
    set's mean Θ every frame, same frames), ``clips``, ``frames`` (scored), and
    ``per_clip`` ``{name: mm}``.
    """
    from ..metrics import mean_error

    if model is None:
        from ..body.makehuman.build import load_body

        model = load_body()
    clips = list(clips)
    if not clips:
        raise ValueError("clips: expected at least one clip, got none")
    errors, baseline, per_clip = [], [], {}
    for clip in clips:
        est = estimate(regressor, clip) if estimates is None else estimates[clip.name]
        err = _padded_errors(model, est, clip)
        base = _padded_errors(model, mean_estimate(regressor, clip.num_frames, clip), clip)
        errors.append(err)
        baseline.append(base)
        per_clip[clip.name] = float(mean_error(err))
    errors, baseline = np.concatenate(errors), np.concatenate(baseline)
    return {
        "pa_mpjpe_mm": float(mean_error(errors)),
        "mean_pose_pa_mpjpe_mm": float(mean_error(baseline)),
        "clips": len(clips),
        "frames": int(np.isfinite(errors).sum()),
        "per_clip": per_clip,
    }


# the files, in their own module (out of every fingerprint), under their old names too
from .regressor_files import (  # noqa: E402, F401 - after the classes they use
    RegressorFormatError,
    load_regressor,
    regressor_from_arrays,
    regressor_info,
    regressor_to_arrays,
    save_regressor,
)
