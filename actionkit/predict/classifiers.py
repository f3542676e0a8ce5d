"""The predictor's two action classifiers: the recogniser and the skeleton classifier.

Sun et al. 2021 use two classifiers beside the memory-guided predictor, both trained on
the training windows before the predictor and then frozen:

1. **The action recogniser** (§3.1.2). The paper runs a multi-task pose/action network
   (Luvizon et al.) on the observed frames; the class of highest confidence picks the
   *memory bank* the predictor queries (``K_i = W_k S_i``, ``V_i = W_v S_i`` for class
   ``i``). The kit's :class:`Recogniser` reads the regressor's estimates of the 15
   observed frames, ``obs_pose [B, 15, 72]`` axis-angle, and answers logits ``[B, C]``.
2. **The skeleton action classifier** ``φ`` (§3.2). The paper trains a graph-convolution
   network (Liu et al.) on 3D joints; the action-constraint loss compares its answers on
   the predicted and the true future joints, ``L_action = KL(φ(X̂), φ(X))``. The kit's
   :class:`SkeletonClassifier` reads ``joints [B, T, 24, 3]`` (``T = 30`` future frames
   in use, any ``T >= 1`` works) and answers logits ``[B, C]``;
   :func:`skeleton_log_probs` is the pure, differentiable form the loss calls.

Both are the same small temporal network over different per-frame features:

- features    the recogniser: each body joint's rotation as ``R_j - I`` (rotation
              matrices have no branch cut, axis-angle has one at ``π``) and the body's
              tilt, the world's up axis in the root's frame ``R_0^T e_y`` (the heading
              about Y is left out: it says where the camera stands, not the action); the
              skeleton classifier: the joints minus the root joint of their frame, turned
              about Y so the first frame's hips point along +X. Either way each frame
              also gets its change from the frame before, per second (30 fps), so motion
              is one layer away (:mod:`actionkit.predict.action_features`).
- encoder     per-frame linear layer -> ``layers`` residual blocks
              ``x + conv_k(relu(LayerNorm(x)))`` over time (``'SAME'`` padding) ->
              mean over frames -> LayerNorm -> linear to ``C`` logits
              (:class:`TemporalEncoder`). LayerNorm, not BatchNorm: no train/eval state.

Training (:func:`train_recogniser`, :func:`train_skeleton_classifier`) is Adam with
decoupled weight decay, softmax cross-entropy, a cosine-decayed learning rate and optional
dropout (its key an argument of the call, so a model's state is its parameters alone),
through the pure, jitted :func:`train_step`, on batches that are class-balanced, mirrored
left/right and cropped at a random tempo (:mod:`actionkit.predict.augment`, as the config
says); given a validation split, the parameters of the best validation score are kept.
The skeleton classifier reads joints of the mean shape (:func:`mean_shape_joints`, β = 0).
Models are stored as flat dicts of arrays (:func:`to_arrays`; no pickle) and rebuilt from
their config (:func:`recogniser_from_arrays`, :func:`skeleton_from_arrays`), in
:mod:`actionkit.predict.classifier_io` and reachable from here.

Shapes: ``B``/``N`` windows, ``T`` frames, ``J = 24`` joints, ``C`` classes, ``W`` the
width; metres, Y up, axis-angle radians, 30 fps. Sizes come only from
:data:`CLASSIFIER_PRESETS`.

Taught in the predictor chapter's notebook (coming).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from ..body.skeleton import NUM_JOINTS
from . import augment
from .action_features import (  # noqa: F401  (the features are reachable from here)
    FPS,
    POSE_FEATURES,
    SKELETON_FEATURES,
    pose_features,
    skeleton_features,
    with_velocity,
)
from .augment import mean_shape_joints  # noqa: F401  (the skeleton classifier's joints)

POSE_SIZE = 3 * NUM_JOINTS  # 72: axis-angle θ of one frame
CHUNK = 256  # windows per jitted inference call (one compiled shape per T)


# --- config -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ClassifierConfig:
    """Everything that sizes and trains a :class:`Recogniser` or a
    :class:`SkeletonClassifier` (the same network over different features; presets in
    :data:`CLASSIFIER_PRESETS`).

    Attributes:
      width: channels ``W`` of every layer.
      layers: residual temporal-convolution blocks (receptive field
        ``1 + layers (kernel - 1)`` frames before the mean over frames).
      kernel: the convolutions' kernel, in frames.
      steps: training steps (Adam, cosine-decayed learning rate).
      batch_size: windows per step (drawn uniformly, with replacement).
      learning_rate: peak learning rate (decays to 5 % of it).
      weight_decay: decoupled weight decay (AdamW) of the weight matrices and kernels.
      dropout: fraction of activations dropped while training, before each block and
        before the head (0: none). On CMU, whose few clips a classifier can memorise, 0.3
        with weight decay 1e-2 scored best on the validation split.
      balanced: draw each batch row's class uniformly, then a row of it (else rows
        uniformly); :mod:`actionkit.predict.augment`, as are the next three.
      mirror: mirror each batch row (left <-> right) with probability 1/2.
      tempo: read each row at a rate log-uniform in ``[1 / tempo, tempo]`` input frames per
        frame (1: the recorded tempo), from a random start: a random crop.
      validate_every: with validation data, score it every this many steps and keep the
        parameters of the best validation balanced accuracy (ties: the lower loss).
    """

    width: int = 64
    layers: int = 2
    kernel: int = 3
    steps: int = 600
    batch_size: int = 64
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    dropout: float = 0.0
    balanced: bool = True
    mirror: bool = True
    tempo: float = 1.25
    validate_every: int = 100

    def __post_init__(self):
        for name in ("balanced", "mirror"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected a bool, got {getattr(self, name)!r}")
        if not isinstance(self.tempo, int | float) or not 1 <= self.tempo < math.inf:
            raise ValueError(f"tempo: expected a finite float >= 1, got {self.tempo!r}")
        for name in ("width", "layers", "kernel", "steps", "batch_size", "validate_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}: expected an int >= 1, got {value!r}")
        for name in ("learning_rate", "weight_decay", "dropout"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite float >= 0, got {value!r}")
        if not self.dropout < 1:
            raise ValueError(f"dropout: expected < 1, got {self.dropout!r}")

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping) -> ClassifierConfig:
        return cls(**dict(data))


CLASSIFIER_PRESETS: dict[str, ClassifierConfig] = {
    # the unit tests and nbval: a couple of seconds
    "tiny": ClassifierConfig(width=32, layers=2, steps=150, batch_size=32, learning_rate=5e-3),
    # the figures: tens of seconds on 2 CPU cores for ~2500 windows; dropout, weight decay
    # and steps chosen on CMU's validation split (actionkit.predict.recognition)
    "default": ClassifierConfig(width=64, layers=2, steps=1500, batch_size=64,
                                learning_rate=2e-3, weight_decay=1e-2, dropout=0.3),
    # the same code on a GPU, wider, deeper and longer
    "full": ClassifierConfig(width=256, layers=4, steps=5000, batch_size=256,
                             learning_rate=1e-3, weight_decay=1e-3, dropout=0.1),
}  # fmt: skip


def resolve_config(config: ClassifierConfig | str) -> ClassifierConfig:
    """A :class:`ClassifierConfig`, or the name of one of :data:`CLASSIFIER_PRESETS`."""
    if isinstance(config, ClassifierConfig):
        return config
    if isinstance(config, str) and config in CLASSIFIER_PRESETS:
        return CLASSIFIER_PRESETS[config]
    raise ValueError(f"config: expected a ClassifierConfig or one of "
                     f"{sorted(CLASSIFIER_PRESETS)}, got {config!r}")  # fmt: skip


# --- the networks -------------------------------------------------------------------------


class ConvBlock(nnx.Module):
    """``x + conv(relu(LayerNorm(x)))`` over time, ``[B, T, W] -> [B, T, W]``."""

    def __init__(self, width: int, kernel: int, *, rngs: nnx.Rngs):
        self.norm = nnx.LayerNorm(width, rngs=rngs)
        self.conv = nnx.Conv(width, width, kernel_size=(kernel,), padding="SAME", rngs=rngs)

    def __call__(self, x):
        return x + self.conv(nnx.relu(self.norm(x)))


class TemporalEncoder(nnx.Module):
    """Per-frame features ``[B, T, D]`` -> logits ``[B, C]``: a per-frame linear layer,
    :class:`ConvBlock` s over time, the mean over frames, LayerNorm, a linear head.

    ``key``: a ``jax.random`` key turns dropout on (training); ``None`` (the default)
    is inference. The key is an argument, not module state, so the model's state holds
    parameters only.
    """

    def __init__(self, features: int, num_classes: int, config: ClassifierConfig, *,
                 rngs: nnx.Rngs):  # fmt: skip
        w = config.width
        self.embed = nnx.Linear(features, w, rngs=rngs)
        self.blocks = nnx.List([ConvBlock(w, config.kernel, rngs=rngs)
                                for _ in range(config.layers)])  # fmt: skip
        self.norm = nnx.LayerNorm(w, rngs=rngs)
        self.head = nnx.Linear(w, num_classes, rngs=rngs)
        self.rate = config.dropout

    def __call__(self, features, key=None):
        x = self.embed(features)  # [B, T, W]
        n = len(self.blocks) + 1
        keys = [None] * n if key is None else list(jax.random.split(key, n))
        for block, k in zip(self.blocks, keys):
            x = block(_dropout(x, self.rate, k))  # [B, T, W]
        pooled = jnp.mean(x, axis=-2)  # [B, W]: any T gives one vector
        return self.head(_dropout(self.norm(pooled), self.rate, keys[-1]))  # [B, C]


def _dropout(x, rate: float, key):
    """Inverted dropout of ``x`` with ``key``; the identity when ``key`` is None (inference)."""
    if key is None or rate == 0:
        return x
    keep = jax.random.bernoulli(key, 1.0 - rate, x.shape)
    return jnp.where(keep, x / (1.0 - rate), 0.0)


def _check_classes(num_classes) -> int:
    bad = not isinstance(num_classes, int | np.integer) or isinstance(num_classes, bool)
    if bad or num_classes < 1:
        raise ValueError(f"num_classes: expected an int >= 1, got {num_classes!r}")
    return int(num_classes)


class Recogniser(nnx.Module):
    """The action recogniser (§3.1.2): ``obs_pose [B, T, 72]`` axis-angle (``T = 15``
    observed frames in use) -> logits ``[B, C]``; its top class picks the memory bank.

    Args:
      config: its :class:`ClassifierConfig` (kept as ``self.config``).
      num_classes: ``C``.
      rngs: ``nnx.Rngs`` for the initial weights.
    """

    def __init__(self, config: ClassifierConfig, num_classes: int, *, rngs: nnx.Rngs):
        self.config = config
        self.num_classes = _check_classes(num_classes)
        self.encoder = TemporalEncoder(2 * POSE_FEATURES, self.num_classes, config, rngs=rngs)

    def __call__(self, obs_pose, key=None):
        _check_shape(obs_pose, "obs_pose", (POSE_SIZE,), "[B, T, 72]")
        return self.encoder(with_velocity(pose_features(obs_pose)), key)  # [B, T, 420] -> [B, C]


class SkeletonClassifier(nnx.Module):
    """The skeleton action classifier ``φ`` of ``L_action`` (§3.2): ``joints [B, T, 24, 3]``
    (metres, any ``T >= 1``; 30 future frames in use) -> logits ``[B, C]``. Invariant to
    where the body stands and where it faces (:func:`skeleton_features`).

    Args:
      config: its :class:`ClassifierConfig` (kept as ``self.config``).
      num_classes: ``C``.
      rngs: ``nnx.Rngs`` for the initial weights.
    """

    def __init__(self, config: ClassifierConfig, num_classes: int, *, rngs: nnx.Rngs):
        self.config = config
        self.num_classes = _check_classes(num_classes)
        self.encoder = TemporalEncoder(2 * SKELETON_FEATURES, self.num_classes, config,
                                       rngs=rngs)  # fmt: skip

    def __call__(self, joints, key=None):
        _check_shape(joints, "joints", (NUM_JOINTS, 3), "[B, T, 24, 3]")
        return self.encoder(with_velocity(skeleton_features(joints)), key)  # [B, T, 144] -> [B, C]


def _check_shape(x, name: str, tail: tuple[int, ...], pattern: str, *, batch: str = "B"):
    shape = tuple(np.shape(x))
    if len(shape) != 2 + len(tail) or shape[2:] != tail or shape[0] < 1 or shape[1] < 1:
        raise ValueError(f"{name}: expected shape {pattern} with {batch}, T >= 1, got {shape}")


# --- training -----------------------------------------------------------------------------


@functools.partial(jax.tree_util.register_dataclass,
                   data_fields=["step", "params", "rest", "opt_state"],
                   meta_fields=["graphdef", "config"])  # fmt: skip
@dataclasses.dataclass(frozen=True)
class TrainState:
    """Everything a training step reads and writes (a pytree).

    Attributes:
      step: ``[]`` int32 steps taken.
      params: the trainable ``nnx.Param`` state.
      rest: the model's other state (empty for these models, kept for ``nnx.merge``).
      opt_state: the optimiser's state.
      graphdef: the model's structure (static).
      config: the :class:`ClassifierConfig` (static).
    """

    step: jax.Array
    params: Any
    rest: Any
    opt_state: Any
    graphdef: Any
    config: ClassifierConfig

    def model(self):
        """The classifier with the current parameters."""
        return nnx.merge(self.graphdef, self.params, self.rest)


def make_optimizer(config: ClassifierConfig) -> optax.GradientTransformation:
    """AdamW on gradients clipped to global norm 1; the learning rate cosine-decays to
    5 % of ``config.learning_rate``; weight decay on matrices and kernels only (not on
    biases and LayerNorm scales)."""
    schedule = optax.cosine_decay_schedule(config.learning_rate, config.steps, alpha=0.05)
    decay_mask = lambda params: jax.tree.map(lambda p: p.ndim > 1, params)
    return optax.chain(optax.clip_by_global_norm(1.0),
                       optax.adamw(schedule, weight_decay=config.weight_decay,
                                   mask=decay_mask))  # fmt: skip


def init_state(model: Recogniser | SkeletonClassifier) -> TrainState:
    """A fresh :class:`TrainState` holding ``model``'s weights and a new optimiser."""
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    opt_state = make_optimizer(model.config).init(params)
    return TrainState(jnp.zeros((), jnp.int32), params, rest, opt_state, graphdef, model.config)


def loss_fn(params, batch, key, *, graphdef, rest):
    """Softmax cross-entropy of one batch: ``batch = (inputs [B, ...], labels [B])``.

    ``graphdef, rest``: the model's other parts (``nnx.split(model, nnx.Param, ...)``).
    ``key``: the dropout key (``config.dropout``). Returns ``(loss, aux)`` with
    ``aux["accuracy"]`` the batch's top-1 accuracy (with dropout on).
    """
    inputs, labels = batch
    logits = nnx.merge(graphdef, params, rest)(inputs, key)  # [B, C]
    loss = jnp.mean(optax.softmax_cross_entropy_with_integer_labels(logits, labels))
    accuracy = jnp.mean((jnp.argmax(logits, axis=-1) == labels).astype(jnp.float32))
    return loss, {"accuracy": accuracy}


@jax.jit
def train_step(state: TrainState, batch, key) -> tuple[TrainState, dict]:
    """One optimiser step on ``batch``: ``(state, batch, key) -> (state, metrics)``; pure."""
    loss = functools.partial(loss_fn, graphdef=state.graphdef, rest=state.rest)
    (value, aux), grads = jax.value_and_grad(loss, has_aux=True)(state.params, batch, key)
    updates, opt_state = make_optimizer(state.config).update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    new = dataclasses.replace(state, step=state.step + 1, params=params, opt_state=opt_state)
    return new, {"loss": value, **aux}


def _check_key(key):
    if isinstance(key, jax.Array) and jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        if key.shape == ():
            return key
    elif isinstance(key, jax.Array | np.ndarray) and key.shape == (2,) and key.dtype == np.uint32:
        return jnp.asarray(key)  # a raw jax.random.PRNGKey
    got = f"{key.dtype} {key.shape}" if hasattr(key, "dtype") else type(key).__name__
    raise ValueError(f"key: expected one jax.random key (e.g. jax.random.key(0)), got {got}")


def _check_training_data(x, labels, num_classes, name: str, tail, pattern: str):
    _check_shape(x, name, tail, pattern, batch="N")
    x = np.asarray(x, np.float32)
    if not np.isfinite(x).all():
        raise ValueError(f"{name}: expected finite values, got NaN or inf")
    labels = np.asarray(labels)
    if labels.shape != (x.shape[0],) or labels.dtype.kind not in "iu":
        raise ValueError(f"labels: expected [{x.shape[0]}] ints (one per row of {name}), "
                         f"got {labels.dtype} {labels.shape}")  # fmt: skip
    num_classes = _check_classes(num_classes)
    if labels.min() < 0 or labels.max() >= num_classes:
        raise ValueError(f"labels: expected values in [0, {num_classes}), got "
                         f"[{labels.min()}, {labels.max()}]")  # fmt: skip
    return x, labels.astype(np.int32), num_classes


def _fit(model, inputs, labels, key, *, kind: str, frames, validation, progress: bool,
         desc: str):  # fmt: skip
    """``config.steps`` steps of :func:`train_step` on batches of
    :func:`actionkit.predict.augment.draw_batch` drawn with ``key``; with ``validation``
    ``(x, labels)``, the parameters of the best validation score (see
    :attr:`ClassifierConfig.validate_every`)."""
    config = model.config
    state = init_state(model)
    frames = inputs.shape[1] if frames is None else int(frames)
    if not 1 <= frames <= inputs.shape[1]:
        raise ValueError(f"frames: expected 1..{inputs.shape[1]} (T of the inputs), got {frames}")
    tables = (tuple(jnp.asarray(a) for a in augment.balance_tables(labels))
              if config.balanced else None)  # fmt: skip
    inputs, labels = jnp.asarray(inputs), jnp.asarray(labels)
    draw = functools.partial(augment.draw_batch, batch=config.batch_size, frames=frames,
                             kind=kind, mirror=config.mirror, tempo=float(config.tempo))
    best, best_score = state.params, None
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=config.steps, desc=desc, unit="step")
    for step in range(config.steps):
        k_batch, k_step = jax.random.split(jax.random.fold_in(key, step))
        state, metrics = train_step(state, draw(inputs, labels, tables, k_batch), k_step)
        last = step == config.steps - 1
        if validation is not None and ((step + 1) % config.validate_every == 0 or last):
            probs = _chunked_probs(state.model(), validation[0])
            score = (balanced_accuracy(probs, validation[1]),
                     -float(np.mean(-np.log(probs[np.arange(len(probs)), validation[1]]
                                            + 1e-12))))  # fmt: skip
            if best_score is None or score > best_score:
                best, best_score = state.params, score
        if bar is not None:
            bar.update(1)
            if step % 50 == 0 or last:
                bar.set_postfix(loss=f"{float(metrics['loss']):.3f}",
                                acc=f"{float(metrics['accuracy']):.2f}")  # fmt: skip
    if bar is not None:
        bar.close()
    return nnx.merge(state.graphdef, best if validation is not None else state.params,
                     state.rest)  # fmt: skip


def _check_validation(validation, name: str, tail, pattern: str, num_classes: int):
    if validation is None:
        return None
    x, y = validation
    x, y, _ = _check_training_data(x, y, num_classes, f"validation {name}", tail, pattern)
    return x, y


def train_recogniser(obs_pose, labels, num_classes: int, key,
                     config: ClassifierConfig | str = "default", *, frames: int | None = None,
                     validation=None, progress: bool = False) -> Recogniser:  # fmt: skip
    """Train a :class:`Recogniser` on observed windows (balanced, mirrored, re-timed
    batches as ``config`` says).

    Args:
      obs_pose: ``[N, T, 72]`` the regressor's axis-angle estimates of training windows:
        the observed frames (``T = 15``), or more (all 45) to crop ``frames`` from.
      labels: ``[N]`` ints in ``[0, num_classes)``.
      num_classes: ``C``.
      key: ``jax.random`` key (initial weights, batches). Same key, data and config:
        the same parameters.
      config: a :class:`ClassifierConfig` or a preset name (:data:`CLASSIFIER_PRESETS`).
      frames: frames per training crop (default ``T``; 15 for the observed frames).
      validation: ``(obs_pose [M, frames, 72], labels [M])``: keep the parameters that
        score best on it (never the test split).
      progress: a tqdm bar (with the running loss and batch accuracy).
    """
    key = _check_key(key)
    config = resolve_config(config)
    x, y, c = _check_training_data(obs_pose, labels, num_classes, "obs_pose", (POSE_SIZE,),
                                   "[N, T, 72]")  # fmt: skip
    val = _check_validation(validation, "obs_pose", (POSE_SIZE,), "[M, T, 72]", c)
    k_init, k_data = jax.random.split(key)
    model = Recogniser(config, c, rngs=nnx.Rngs(params=k_init))
    return _fit(model, x, y, k_data, kind="pose", frames=frames, validation=val,
                progress=progress, desc="action recogniser")  # fmt: skip


def train_skeleton_classifier(joints, labels, num_classes: int, key,
                              config: ClassifierConfig | str = "default", *,
                              frames: int | None = None, validation=None,
                              progress: bool = False) -> SkeletonClassifier:  # fmt: skip
    """Train a :class:`SkeletonClassifier` on 3D joint sequences (batches as
    :func:`train_recogniser`'s).

    Args:
      joints: ``[N, T, 24, 3]`` joints in metres, of the mean shape (β = 0,
        :func:`mean_shape_joints`: with one subject per class, bone lengths would name
        the class): the true future joints of training windows (``T = 30``), or the
        whole windows to crop ``frames`` from.
      labels: ``[N]`` ints in ``[0, num_classes)``.
      num_classes: ``C``.
      key: ``jax.random`` key (initial weights, batches).
      config: a :class:`ClassifierConfig` or a preset name (:data:`CLASSIFIER_PRESETS`).
      frames: frames per training crop (default ``T``).
      validation: ``(joints [M, frames, 24, 3], labels [M])``, as :func:`train_recogniser`.
      progress: a tqdm bar.
    """
    key = _check_key(key)
    config = resolve_config(config)
    x, y, c = _check_training_data(joints, labels, num_classes, "joints", (NUM_JOINTS, 3),
                                   "[N, T, 24, 3]")  # fmt: skip
    val = _check_validation(validation, "joints", (NUM_JOINTS, 3), "[M, T, 24, 3]", c)
    k_init, k_data = jax.random.split(key)
    model = SkeletonClassifier(config, c, rngs=nnx.Rngs(params=k_init))
    return _fit(model, x, y, k_data, kind="joints", frames=frames, validation=val,
                progress=progress, desc="skeleton classifier")  # fmt: skip


# --- inference ----------------------------------------------------------------------------


def skeleton_log_probs(classifier_graphdef, classifier_state, joints):
    """``log φ(joints)``: ``joints [B, T, 24, 3]`` -> log-probabilities ``[B, C]``.

    Pure and differentiable in ``joints`` (and in the state), so another model's jitted
    loss can call it with a frozen classifier:
    ``graphdef, state = nnx.split(classifier)``; then
    ``L_action = KL(φ(X̂), φ(X))`` needs two calls. Gradients reach ``classifier_state``
    too: a loss that must not train it differentiates w.r.t. its own parameters only.
    """
    logits = nnx.merge(classifier_graphdef, classifier_state)(joints)  # [B, C]
    return jax.nn.log_softmax(logits, axis=-1)


@functools.partial(jax.jit, static_argnums=0)
def _probs(graphdef, state, x):
    return jax.nn.softmax(nnx.merge(graphdef, state)(x), axis=-1)


def _chunked_probs(model, x) -> np.ndarray:
    # fixed CHUNK rows per call (the last padded), so every N shares one compiled shape
    graphdef, state = nnx.split(model)
    n = x.shape[0]
    pad = (-n) % CHUNK
    x = np.concatenate([x, np.zeros((pad,) + x.shape[1:], x.dtype)]) if pad else x
    out = [np.asarray(_probs(graphdef, state, x[i : i + CHUNK])) for i in range(0, n + pad, CHUNK)]
    return np.concatenate(out)[:n]


def recognise(recogniser: Recogniser, obs_pose) -> np.ndarray:
    """Class probabilities ``[N, C]`` (NumPy) of ``obs_pose [N, T, 72]``; jitted, in
    chunks of :data:`CHUNK` windows. ``argmax`` picks the memory bank."""
    _check_shape(obs_pose, "obs_pose", (POSE_SIZE,), "[N, T, 72]", batch="N")
    return _chunked_probs(recogniser, np.asarray(obs_pose, np.float32))


def classify(classifier: SkeletonClassifier, joints) -> np.ndarray:
    """Class probabilities ``[N, C]`` (NumPy) of ``joints [N, T, 24, 3]``; jitted, in
    chunks of :data:`CHUNK` windows."""
    _check_shape(joints, "joints", (NUM_JOINTS, 3), "[N, T, 24, 3]", batch="N")
    return _chunked_probs(classifier, np.asarray(joints, np.float32))


def accuracy(probs, labels) -> float:
    """Top-1 accuracy of ``probs [N, C]`` (or logits) against ``labels [N]``."""
    probs, labels = np.asarray(probs), np.asarray(labels)
    if probs.ndim != 2 or probs.shape[0] < 1:
        raise ValueError(f"probs: expected shape [N, C] with N >= 1, got {probs.shape}")
    if labels.shape != probs.shape[:1]:
        raise ValueError(f"labels: expected shape {probs.shape[:1]}, got {labels.shape}")
    return float(np.mean(np.argmax(probs, axis=-1) == labels))


def balanced_accuracy(probs, labels) -> float:
    """The mean over the classes present in ``labels [N]`` of their recall, the share of
    their rows whose top class of ``probs [N, C]`` is right: a majority-class guess
    scores ``1 / (classes present)``."""
    probs, labels = np.asarray(probs), np.asarray(labels)
    accuracy(probs, labels)  # the same checks
    hit = np.argmax(probs, axis=-1) == labels
    return float(np.mean([hit[labels == c].mean() for c in np.unique(labels)]))


# --- arrays in, arrays out, and the cache: in actionkit.predict.classifier_io ---------------

_IO = ("to_arrays", "recogniser_from_arrays", "skeleton_from_arrays", "cached_recogniser",
       "cached_skeleton_classifier", "_digest")  # fmt: skip


def __getattr__(name: str):
    # loaded on first use (PEP 562), so either module can be imported first
    if name in _IO:
        from . import classifier_io

        return getattr(classifier_io, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
