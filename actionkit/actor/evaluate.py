"""The action-recognition evaluator that ACTOR's tables use, and its four metrics.

ACTOR (Petrovich et al. 2021) scores generated motions as Action2Motion (Guo et al. 2020)
does: a small recogniser trained on *real* motions reads a set of motions (real or
generated), and four numbers summarise what it sees.

The recogniser (:class:`Recogniser`): ``joints [N, T, 24, 3]`` (xyz, each frame flattened
to 72 numbers) -> a 2-layer GRU of width 128 -> its output at the last *valid* frame
(``lengths - 1``) -> ``Linear(128 -> 30)`` -> ``tanh``: the 30-D **features** -> ``Linear(30
-> C)``: the class **logits**. It is trained once, on the real training motions, with
softmax cross-entropy (:func:`train_recogniser`), then frozen.

The metrics, for one set of ``N`` motions with their intended labels:

- **FID** (:func:`fid`, lower is better): the Fréchet distance between Gaussians fitted to
  the set's features and to the real features (training split and test split, two numbers).
- **Accuracy** (:func:`accuracy`, higher is better): how often the recogniser's top class
  is the intended label, ``trace(confusion) / N`` (:func:`confusion_matrix`).
- **Diversity** (:func:`diversity`, "→": closer to the Real row is better): the mean L2
  distance between the features of ``S_d = 200`` random pairs drawn from the whole set.
- **Multimodality** (:func:`multimodality`, "→"): the same within each action, ``S_l = 20``
  random same-class pairs per class, averaged over the classes.

Diversity and multimodality have no "best" value: a generator that matches the data
reproduces the real motions' spread, so the tables compare them with the Real row.
:func:`score_set` computes all five numbers (:data:`SCORES`) once; the reference repeats
the whole evaluation 20 times (fresh generations and fresh random pairs) and reports the
mean and a 95 % interval, which is the caller's loop.

Shapes: ``N`` motions, ``T`` frames, ``J = 24`` joints, ``C`` classes, ``F = 30`` features.
Everything random takes an explicit ``jax.random.key``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import scipy.linalg
from flax import nnx

FEATURES = 30  # the width of the features FID is computed on (Action2Motion's choice)
SCORES = ("fid_train", "fid_test", "accuracy", "diversity", "multimodality")
DIVERSITY_PAIRS = 200  # S_d
MULTIMODALITY_PAIRS = 20  # S_l


# --- checks -------------------------------------------------------------------------------


def _check_positive_int(name: str, value) -> int:
    if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name}: expected an int >= 1, got {value!r}")
    return int(value)


def _check_key(key):
    """``key`` if it is one new-style ``jax.random.key``; ``TypeError`` otherwise."""
    is_key = isinstance(key, jax.Array) and jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)
    if is_key and key.shape == ():
        return key
    if is_key:
        raise TypeError(f"key: expected one jax.random.key, got an array of keys {key.shape}")
    got = f"{key.dtype} {key.shape}" if hasattr(key, "dtype") else type(key).__name__
    raise TypeError(f"key: expected a new-style jax.random.key(seed) (not a raw uint32 "
                    f"jax.random.PRNGKey), got {got}")  # fmt: skip


def _check_joints(joints, num_joints: int, name: str = "joints") -> np.ndarray:
    """``joints`` as finite float32 ``[N, T, J, 3]`` with ``N, T >= 1``, or a ValueError."""
    shape = tuple(np.shape(joints))
    if len(shape) != 4 or shape[2:] != (num_joints, 3) or shape[0] < 1 or shape[1] < 1:
        raise ValueError(f"{name}: expected [N, T, {num_joints}, 3] with N, T >= 1, got {shape}")
    x = np.asarray(joints)
    if x.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers, got dtype {x.dtype}")
    x = x.astype(np.float32)
    if not np.isfinite(x).all():
        raise ValueError(f"{name}: expected finite values, got NaN or inf")
    return x


def _check_labels(labels, n: int, name: str = "labels") -> np.ndarray:
    """``labels`` as int64 ``[n]`` of non-negative ints, or a ValueError."""
    y = np.asarray(labels)
    if y.shape != (n,) or y.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected [{n}] ints, got {y.dtype} {y.shape}")
    if n and y.min() < 0:
        raise ValueError(f"{name}: expected values >= 0, got {y.min()}")
    return y.astype(np.int64)


def _check_label_range(labels: np.ndarray, num_classes: int, name: str = "labels"):
    if labels.size and labels.max() >= num_classes:
        raise ValueError(f"{name}: expected values in [0, {num_classes}), got "
                         f"[{labels.min()}, {labels.max()}]")  # fmt: skip


def _check_lengths(lengths, n: int, t: int) -> np.ndarray:
    """``lengths`` as int32 ``[n]`` in ``[1, t]`` (``None``: all ``t``), or a ValueError."""
    if lengths is None:
        return np.full((n,), t, np.int32)
    x = np.asarray(lengths)
    if x.shape != (n,) or x.dtype.kind not in "iu":
        raise ValueError(f"lengths: expected [{n}] ints, got {x.dtype} {x.shape}")
    if x.min() < 1 or x.max() > t:
        raise ValueError(f"lengths: expected values in [1, {t}] (T = {t}), got "
                         f"[{x.min()}, {x.max()}]")  # fmt: skip
    return x.astype(np.int32)


def _check_features(features, name: str, *, min_rows: int = 1) -> np.ndarray:
    """``features`` as finite float64 ``[N, F]`` with ``N >= min_rows``, or a ValueError."""
    x = np.asarray(features)
    if x.ndim != 2 or x.shape[0] < min_rows or x.shape[1] < 1:
        raise ValueError(f"{name}: expected [N, F] with N >= {min_rows}, F >= 1, got "
                         f"{x.shape}")  # fmt: skip
    if x.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers, got dtype {x.dtype}")
    x = x.astype(np.float64)
    if not np.isfinite(x).all():
        raise ValueError(f"{name}: expected finite values, got NaN or inf")
    return x


# --- the recogniser -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class RecogniserConfig:
    """The sizes of one :class:`Recogniser` (defaults: Action2Motion's / ACTOR's).

    Attributes:
      num_classes: ``C``, the actions.
      joints: ``J``, joints per frame (each frame is ``J x 3`` xyz numbers).
      hidden: the GRU's width.
      layers: stacked GRU layers.
      features: the width of the tanh features FID is computed on.
    """

    num_classes: int
    joints: int = 24
    hidden: int = 128
    layers: int = 2
    features: int = FEATURES

    def __post_init__(self):
        for field in dataclasses.fields(self):
            _check_positive_int(f"RecogniserConfig.{field.name}", getattr(self, field.name))


class Recogniser(nnx.Module):
    """``joints [N, T, J, 3]`` -> ``(features [N, F], logits [N, C])``; a GRU recogniser.

    Args:
      config: its :class:`RecogniserConfig` (kept as ``self.config``).
      rngs: ``nnx.Rngs`` for the initial weights.
    """

    def __init__(self, config: RecogniserConfig, *, rngs: nnx.Rngs):
        if not isinstance(config, RecogniserConfig):
            raise TypeError(f"config: expected a RecogniserConfig, got {type(config).__name__}")
        self.config = config
        widths = [3 * config.joints] + [config.hidden] * config.layers
        # rngs=False: the carry starts at zeros (passed explicitly), so no RNG state is kept
        self.grus = nnx.List([nnx.RNN(nnx.GRUCell(w_in, config.hidden, rngs=rngs), rngs=False)
                              for w_in in widths[:-1]])  # fmt: skip
        self.to_features = nnx.Linear(config.hidden, config.features, rngs=rngs)
        self.head = nnx.Linear(config.features, config.num_classes, rngs=rngs)

    def __call__(self, joints, lengths=None):
        """Features and logits of a batch of motions.

        Args:
          joints: ``[N, T, J, 3]`` float xyz positions.
          lengths: ``[N]`` ints in ``[1, T]``, the valid frames of each motion (default all
            ``T``). The output is read at frame ``lengths - 1``; the GRU is causal, so the
            frames after it cannot change the result.

        Returns:
          ``features [N, F]`` (in ``(-1, 1)``, tanh) and ``logits [N, C]``.
        """
        j = self.config.joints
        if joints.ndim != 4 or tuple(joints.shape[2:]) != (j, 3):
            raise ValueError(f"joints: expected [N, T, {j}, 3], got {tuple(joints.shape)}")
        n, t = joints.shape[:2]
        x = jnp.reshape(joints, (n, t, 3 * j))  # [N, T, 3J]
        for gru in self.grus:
            carry = jnp.zeros((n, self.config.hidden), x.dtype)
            x = gru(x, initial_carry=carry)  # [N, T, H]
        if lengths is None:
            last = x[:, -1, :]  # [N, H]
        else:
            if tuple(jnp.shape(lengths)) != (n,):
                raise ValueError(f"lengths: expected [{n}], got {tuple(jnp.shape(lengths))}")
            last = x[jnp.arange(n), jnp.asarray(lengths) - 1, :]  # [N, H]
        features = jnp.tanh(self.to_features(last))  # [N, F]
        return features, self.head(features)  # [N, F], [N, C]


@dataclasses.dataclass(frozen=True)
class RecogniserTraining:
    """How :func:`train_recogniser` trains.

    Attributes:
      steps: Adam steps.
      batch_size: motions per step, drawn with replacement.
      learning_rate: Adam's learning rate (constant).
      balanced: draw each row's class uniformly, then a motion of it (else motions
        uniformly; :func:`actionkit.predict.augment.balanced_index`).
      mirror: mirror each row (``x -> -x``, left <-> right joints) with probability 1/2
        (needs ``J = 24``, SMPL's joints; :func:`actionkit.predict.augment.mirror_joints`).
        Off by default: on CMU's validation split it cost swordplay (one right-handed
        subject) more than it gave the other classes.
      validate_every: with validation motions, score them every this many steps and
        keep the parameters of the best validation balanced accuracy (ties: lower loss).
    """

    steps: int = 1500
    batch_size: int = 64
    learning_rate: float = 1e-3
    balanced: bool = True
    mirror: bool = False
    validate_every: int = 100

    def __post_init__(self):
        _check_positive_int("RecogniserTraining.steps", self.steps)
        _check_positive_int("RecogniserTraining.batch_size", self.batch_size)
        _check_positive_int("RecogniserTraining.validate_every", self.validate_every)
        for name in ("balanced", "mirror"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"RecogniserTraining.{name}: expected a bool, got "
                                 f"{getattr(self, name)!r}")  # fmt: skip
        lr = self.learning_rate
        ok = isinstance(lr, int | float) and not isinstance(lr, bool) and math.isfinite(lr)
        if not ok or lr <= 0:
            raise ValueError(f"RecogniserTraining.learning_rate: expected a finite float > 0, "
                             f"got {lr!r}")  # fmt: skip


def _loss(params, rest, batch, graphdef):
    """Mean softmax cross-entropy of ``batch = (joints, lengths, labels)``; pure."""
    joints, lengths, labels = batch
    _, logits = nnx.merge(graphdef, params, rest)(joints, lengths)  # [B, C]
    return jnp.mean(optax.softmax_cross_entropy_with_integer_labels(logits, labels))


def _update(params, opt_state, rest, batch, *, graphdef, learning_rate):
    """One Adam step on ``batch``: ``(params, opt_state) -> (params, opt_state, loss)``; pure."""
    loss, grads = jax.value_and_grad(_loss)(params, rest, batch, graphdef)
    # optax.adam is rebuilt inside the trace from the (static) rate: the same compiled step
    # serves every call with the same sizes
    updates, opt_state = optax.adam(learning_rate).update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss


@functools.partial(jax.jit, static_argnames=("graphdef", "batch_size", "learning_rate",
                                             "mirror"))  # fmt: skip
def _train_step(params, opt_state, rest, data, tables, key, *, graphdef, batch_size,
                learning_rate, mirror):  # fmt: skip
    """Draw a minibatch of ``data = (joints, lengths, labels)`` with ``key`` (class-balanced
    by ``tables``, or uniformly when it is None; mirrored half the time when ``mirror``)
    and take one step.

    The sampling is jitted with the step so that each step is a single dispatch.
    """
    from ..predict import augment

    k_row, k_flip = jax.random.split(key)
    if tables is None:
        index = jax.random.randint(k_row, (batch_size,), 0, data[2].shape[0])  # [B]
    else:
        index = augment.balanced_index(k_row, tables, batch_size)
    joints, lengths, labels = (a[index] for a in data)
    if mirror:
        flip = jax.random.bernoulli(k_flip, 0.5, (batch_size, 1, 1, 1))
        joints = jnp.where(flip, augment.mirror_joints(joints), joints)
    return _update(params, opt_state, rest, (joints, lengths, labels), graphdef=graphdef,
                   learning_rate=learning_rate)  # fmt: skip


def _validation_score(recogniser, validation) -> tuple[float, float]:
    """``(balanced accuracy, -cross-entropy)`` of ``validation = (joints, labels)``."""
    joints, labels = validation
    logits = features_and_logits(recogniser, joints)[1]
    hit = np.argmax(logits, axis=-1) == labels
    balanced = float(np.mean([hit[labels == c].mean() for c in np.unique(labels)]))
    log_p = jax.nn.log_softmax(jnp.asarray(logits), axis=-1)
    return balanced, float(np.mean(np.asarray(log_p)[np.arange(len(labels)), labels]))


def train_recogniser(joints, labels, num_classes: int, key, config: RecogniserConfig | None = None,
                     training: RecogniserTraining = RecogniserTraining(), *,
                     lengths=None, validation=None,
                     progress: bool = False) -> Recogniser:  # fmt: skip
    """Train a :class:`Recogniser` on real motions (the training split).

    Args:
      joints: ``[N, T, J, 3]`` float xyz (NumPy or JAX); ``J = config.joints``.
      labels: ``[N]`` ints in ``[0, num_classes)``.
      num_classes: ``C``.
      key: a ``jax.random.key`` (initial weights and minibatches). The same key, data and
        settings give bit-identical parameters.
      config: the sizes; default ``RecogniserConfig(num_classes)``. Its ``num_classes``
        must equal ``num_classes``.
      training: steps, batch size, learning rate (:class:`RecogniserTraining`).
      lengths: ``[N]`` ints in ``[1, T]``, valid frames per motion (default all ``T``).
      validation: ``(joints [M, T', J, 3], labels [M])`` real motions of the validation
        split (never the test split): keep the parameters that score best on them
        (:attr:`RecogniserTraining.validate_every`); ``None``: the last parameters.
      progress: show a tqdm bar with the running loss.

    Returns:
      The trained :class:`Recogniser`.
    """
    key = _check_key(key)
    num_classes = _check_positive_int("num_classes", num_classes)
    if config is None:
        config = RecogniserConfig(num_classes=num_classes)
    if not isinstance(config, RecogniserConfig):
        raise TypeError(f"config: expected a RecogniserConfig or None, got "
                        f"{type(config).__name__}")  # fmt: skip
    if config.num_classes != num_classes:
        raise ValueError(f"config: expected num_classes = {num_classes}, got "
                         f"{config.num_classes}")  # fmt: skip
    if not isinstance(training, RecogniserTraining):
        raise TypeError(f"training: expected a RecogniserTraining, got "
                        f"{type(training).__name__}")  # fmt: skip
    x = _check_joints(joints, config.joints)
    y = _check_labels(labels, x.shape[0])
    _check_label_range(y, num_classes)
    n_valid = _check_lengths(lengths, x.shape[0], x.shape[1])
    if training.mirror and config.joints != 24:
        raise ValueError(f"training: mirror needs SMPL's 24 joints, got J = {config.joints}")
    if validation is not None:
        v_x = _check_joints(validation[0], config.joints, "validation joints")
        v_y = _check_labels(validation[1], v_x.shape[0], "validation labels")
        _check_label_range(v_y, num_classes, "validation labels")
        validation = (v_x, v_y)
    tables = None
    if training.balanced:
        from ..predict.augment import balance_tables

        tables = tuple(jnp.asarray(a) for a in balance_tables(y))

    k_init, k_data = jax.random.split(key)
    model = Recogniser(config, rngs=nnx.Rngs(params=k_init))
    # split once: the loop carries plain pytrees, nnx.merge rebuilds the module at the end
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    opt_state = optax.adam(training.learning_rate).init(params)
    data = (jnp.asarray(x), jnp.asarray(n_valid), jnp.asarray(y, jnp.int32))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=training.steps, desc="action recogniser", unit="step")
    best, best_score = params, None
    for step in range(training.steps):
        params, opt_state, loss = _train_step(
            params, opt_state, rest, data, tables, jax.random.fold_in(k_data, step),
            graphdef=graphdef, batch_size=training.batch_size,
            learning_rate=float(training.learning_rate), mirror=training.mirror,
        )  # fmt: skip
        last = step == training.steps - 1
        if validation is not None and ((step + 1) % training.validate_every == 0 or last):
            score = _validation_score(nnx.merge(graphdef, params, rest), validation)
            if best_score is None or score > best_score:
                best, best_score = params, score
        if bar is not None:
            bar.update(1)
            if step % 50 == 0 or last:
                bar.set_postfix(loss=f"{float(loss):.3f}")  # reading it syncs, so not every step
    if bar is not None:
        bar.close()
    return nnx.merge(graphdef, best if validation is not None else params, rest)


@functools.partial(jax.jit, static_argnums=0)
def _apply(graphdef, state, joints, lengths):
    return nnx.merge(graphdef, state)(joints, lengths)


def features_and_logits(recogniser: Recogniser, joints, *, lengths=None,
                        batch: int = 256) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The recogniser's features and logits of a set of motions (NumPy, float32).

    Args:
      recogniser: a (trained) :class:`Recogniser`.
      joints: ``[N, T, J, 3]`` float xyz.
      lengths: ``[N]`` ints in ``[1, T]``, valid frames per motion (default all ``T``).
      batch: motions per jitted call; the last chunk is padded to ``batch`` so that one
        compiled function serves every ``N`` of a given ``T``.

    Returns:
      ``features [N, F]`` and ``logits [N, C]``.
    """
    if not isinstance(recogniser, Recogniser):
        raise TypeError(f"recogniser: expected a Recogniser, got {type(recogniser).__name__}")
    batch = _check_positive_int("batch", batch)
    x = _check_joints(joints, recogniser.config.joints)
    n, t = x.shape[:2]
    n_valid = _check_lengths(lengths, n, t)
    pad = (-n) % batch
    if pad:
        x = np.concatenate([x, np.zeros((pad,) + x.shape[1:], x.dtype)])
        n_valid = np.concatenate([n_valid, np.full((pad,), t, np.int32)])
    graphdef, state = nnx.split(recogniser)
    feats, logits = [], []
    for i in range(0, n + pad, batch):
        f, lg = _apply(graphdef, state, x[i : i + batch], n_valid[i : i + batch])
        feats.append(np.asarray(f))
        logits.append(np.asarray(lg))
    return np.concatenate(feats)[:n], np.concatenate(logits)[:n]


# --- the metrics --------------------------------------------------------------------------


def fid(features_a, features_b) -> float:
    """The Fréchet distance between Gaussians fitted to two sets of features.

    ``||μ_a - μ_b||² + tr(Σ_a + Σ_b - 2 (Σ_a Σ_b)^½)``, with ``μ`` the mean and ``Σ`` the
    sample covariance (``np.cov``, ``N - 1`` in the denominator) of each set, in float64;
    ``(Σ_a Σ_b)^½`` by ``scipy.linalg.sqrtm``.

    Args:
      features_a: ``[N_a, F]``, ``N_a >= 2``.
      features_b: ``[N_b, F]``, ``N_b >= 2``, the same ``F``.

    Returns:
      The distance, ``>= 0``.
    """
    a = _check_features(features_a, "features_a", min_rows=2)
    b = _check_features(features_b, "features_b", min_rows=2)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"features_b: expected width {a.shape[1]} (as features_a), got "
                         f"{b.shape[1]}")  # fmt: skip
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)  # [F]
    cov_a = np.atleast_2d(np.cov(a, rowvar=False))  # [F, F] (atleast_2d: F = 1 gives a scalar)
    cov_b = np.atleast_2d(np.cov(b, rowvar=False))
    covmean = scipy.linalg.sqrtm(cov_a @ cov_b)
    if not np.isfinite(covmean).all():
        # a singular product can defeat sqrtm; a tiny ridge (as pytorch-fid does) fixes it
        ridge = 1e-6 * np.eye(a.shape[1])
        covmean = scipy.linalg.sqrtm((cov_a + ridge) @ (cov_b + ridge))
    # Σ_a Σ_b has real non-negative eigenvalues (it is similar to a PSD matrix), so any
    # imaginary part is rounding
    covmean = np.real(covmean)
    diff = mu_a - mu_b
    value = float(diff @ diff + np.trace(cov_a) + np.trace(cov_b) - 2.0 * np.trace(covmean))
    return max(value, 0.0)  # rounding can leave a tiny negative for near-identical sets


def confusion_matrix(predicted, labels, num_classes: int) -> np.ndarray:
    """Counts ``[C, C]`` (int64): ``[i, j]`` = the motions of true label ``i`` predicted ``j``.

    Args:
      predicted: ``[N]`` ints in ``[0, C)``, the recogniser's classes.
      labels: ``[N]`` ints in ``[0, C)``, the intended classes.
      num_classes: ``C``.
    """
    num_classes = _check_positive_int("num_classes", num_classes)
    p = np.asarray(predicted)
    if p.ndim != 1:
        raise ValueError(f"predicted: expected [N] ints, got {p.dtype} {p.shape}")
    p = _check_labels(p, p.shape[0], "predicted")
    y = _check_labels(labels, p.shape[0])
    _check_label_range(p, num_classes, "predicted")
    _check_label_range(y, num_classes)
    flat = np.bincount(y * num_classes + p, minlength=num_classes * num_classes)
    return flat.reshape(num_classes, num_classes).astype(np.int64)


def accuracy(logits, labels, num_classes: int) -> float:
    """The fraction in ``[0, 1]`` of motions whose top class is their label.

    ``trace(confusion_matrix) / N``, as the reference computes it.

    Args:
      logits: ``[N, C]`` (or probabilities), ``N >= 1``.
      labels: ``[N]`` ints in ``[0, C)``.
      num_classes: ``C``.
    """
    num_classes = _check_positive_int("num_classes", num_classes)
    lg = np.asarray(logits)
    if lg.ndim != 2 or lg.shape[0] < 1 or lg.shape[1] != num_classes:
        raise ValueError(f"logits: expected [N, {num_classes}] with N >= 1, got {lg.shape}")
    confusion = confusion_matrix(np.argmax(lg, axis=-1), labels, num_classes)
    return float(np.trace(confusion) / lg.shape[0])


def _mean_distance(x: np.ndarray, i: np.ndarray, j: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(x[i] - x[j], axis=-1)))


def diversity(features, key, pairs: int = DIVERSITY_PAIRS) -> float:
    """The mean L2 distance between the features of ``pairs`` random pairs of motions.

    The first and the second motion of each pair are two independent uniform draws (with
    ``jax.random``) from the whole set, as in the reference: a pair may repeat and a motion
    may be paired with itself (``i == j``, distance 0), so two motions at distance ``d`` give
    ``d / 2`` in expectation.

    Args:
      features: ``[N, F]``, ``N >= 2``.
      key: a ``jax.random.key``.
      pairs: ``S_d`` (200 in the reference).
    """
    key = _check_key(key)
    x = _check_features(features, "features", min_rows=2)
    pairs = _check_positive_int("pairs", pairs)
    k_i, k_j = jax.random.split(key)
    i = np.asarray(jax.random.randint(k_i, (pairs,), 0, x.shape[0]))
    j = np.asarray(jax.random.randint(k_j, (pairs,), 0, x.shape[0]))
    return _mean_distance(x, i, j)


def multimodality(features, labels, key, pairs: int = MULTIMODALITY_PAIRS) -> float:
    """The mean L2 distance between the features of random same-class pairs.

    Per class, ``pairs`` pairs, each two independent uniform draws among that class's
    motions (so, as in :func:`diversity` and the reference, ``i == j`` pairs can occur);
    the class's mean distance; then the mean over the classes with at least 2 motions
    (a class with one motion says nothing about its spread, and is skipped). Each class's
    draws come from ``fold_in(key, label)``, so they do not depend on the other classes.

    Args:
      features: ``[N, F]``.
      labels: ``[N]`` non-negative ints.
      key: a ``jax.random.key``.
      pairs: ``S_l`` (20 in the reference).
    """
    key = _check_key(key)
    x = _check_features(features, "features")
    y = _check_labels(labels, x.shape[0])
    pairs = _check_positive_int("pairs", pairs)
    means = []
    for label in np.unique(y):
        members = np.flatnonzero(y == label)  # [n_c]
        if members.size < 2:
            continue
        k_i, k_j = jax.random.split(jax.random.fold_in(key, int(label)))
        i = members[np.asarray(jax.random.randint(k_i, (pairs,), 0, members.size))]
        j = members[np.asarray(jax.random.randint(k_j, (pairs,), 0, members.size))]
        means.append(_mean_distance(x, i, j))
    if not means:
        raise ValueError("labels: expected at least one class with >= 2 motions, got none")
    return float(np.mean(means))


def score_set(features, logits, labels, num_classes: int, key, *, train_features,
              test_features, diversity_pairs: int = DIVERSITY_PAIRS,
              multimodality_pairs: int = MULTIMODALITY_PAIRS) -> dict[str, float]:  # fmt: skip
    """One evaluation repetition of one set of motions (real or generated).

    Args:
      features: ``[N, F]`` the recogniser's features of the set.
      logits: ``[N, C]`` its logits of the set.
      labels: ``[N]`` the intended classes (the conditioning labels of generated motions).
      num_classes: ``C``.
      key: a ``jax.random.key``, split between diversity and multimodality.
      train_features: ``[N_train, F]`` features of the real training motions.
      test_features: ``[N_test, F]`` features of the real test motions.
      diversity_pairs: ``S_d``.
      multimodality_pairs: ``S_l``.

    Returns:
      ``{name: value}`` for the names of :data:`SCORES`; accuracy is a fraction in
      ``[0, 1]`` (the tables print percent).
    """
    key = _check_key(key)
    x = _check_features(features, "features", min_rows=2)
    lg = np.asarray(logits)
    if lg.ndim != 2 or lg.shape[0] != x.shape[0]:
        raise ValueError(f"logits: expected [{x.shape[0]}, {num_classes}] (a row per row of "
                         f"features), got {lg.shape}")  # fmt: skip
    train = _check_features(train_features, "train_features", min_rows=2)
    test = _check_features(test_features, "test_features", min_rows=2)
    for name, real in (("train_features", train), ("test_features", test)):
        if real.shape[1] != x.shape[1]:
            raise ValueError(f"{name}: expected width {x.shape[1]} (as features), got "
                             f"{real.shape[1]}")  # fmt: skip
    k_div, k_mm = jax.random.split(key)
    return {
        "fid_train": fid(x, train),
        "fid_test": fid(x, test),
        "accuracy": accuracy(lg, labels, num_classes),
        "diversity": diversity(x, k_div, diversity_pairs),
        "multimodality": multimodality(x, labels, k_mm, multimodality_pairs),
    }
