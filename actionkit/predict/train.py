"""Training the predictor (:mod:`actionkit.predict.model`): the losses of Eq. 6-10, the
two-stage optimisation, data parallelism, prediction and files.

**Losses**: :mod:`actionkit.predict.losses` (re-exported here).

**Two stages** (§3.2): stage 1 trains the encoders and decoders alone (no temporal
model) on ``parameter``, autoencoding the regressor's estimate of every frame into the
truth; stage 2 trains everything on the sum. SGD with Nesterov momentum 0.9, learning
rate 0.01 (stage 2: 0.001 after 12 of its 30 epochs); a preset scales the paper's 6 + 30
epochs by one factor (:attr:`TrainConfig.epoch_scale`). Gradients are clipped to a
global norm (the kit's addition: plain SGD at 0.01 on an LSTM otherwise diverges on
some seeds).

**Data parallel.** :func:`train_predictor` places each batch split over the leading
axis across ``jax.local_devices()`` (a one-axis :class:`jax.sharding.Mesh`) and the
parameters replicated; XLA inserts the reductions, so the loss equals the one-device
loss (``tests/test_predict.py`` checks it with two forced host devices).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from ..nnx_files import merge_checked, state_arrays
from . import model as M
from .data import Windows
from .losses import (  # noqa: F401 - the training API, re-exported
    BankArrays,
    Batch,
    Frozen,
    bank_arrays,
    gather_memory,
    loss_terms,
    make_batch,
    memory_index,
    memory_index_like,
    prepared,
    row_memory,
    total_loss,
)

FORMAT = "actionkit-predictor-v1"
VALIDATION_WINDOWS = 128  # validation windows scored after every epoch (model selection)
WEIGHTS = {
    "parameter": 1.0,
    "latent": 0.05,
    "joints3d": 10.0,
    "joints2d": 1.0,
    "pose_prior": 1e-4,
    "shape": 1e-2,
    "shape_consistency": 1.0,
    "action": 1.0,
}


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """How a predictor is trained.

    Attributes:
      batch_size: windows per step (a multiple of the device count).
      epoch_scale: the paper's 6 + 30 epochs (rate drop after 12) times this.
      learning_rate, late_learning_rate: 0.01 and 0.001 (the paper's).
      momentum: Nesterov momentum (0.9).
      clip_norm: gradient norm clip, per branch (θ with the bank's maps, β, Π).
      action_loss: add ``L_action`` (needs a skeleton classifier).
      weights: the loss weights (see the module docstring).
    """

    batch_size: int = 64
    epoch_scale: float = 0.5
    learning_rate: float = 0.01
    late_learning_rate: float = 0.001
    momentum: float = 0.9
    clip_norm: float = 10.0
    action_loss: bool = True
    weights: tuple = tuple(WEIGHTS.items())

    def __post_init__(self):
        if not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise ValueError(f"batch_size: expected a positive int, got {self.batch_size!r}")
        if not self.epoch_scale > 0:
            raise ValueError(f"epoch_scale: expected > 0, got {self.epoch_scale!r}")

    @property
    def weight(self) -> dict:
        return dict(self.weights)

    def epochs(self) -> tuple[float, float, float]:
        """(stage 1, stage 2, stage 2's rate drop) in epochs."""
        return 6 * self.epoch_scale, 30 * self.epoch_scale, 12 * self.epoch_scale


TRAIN_PRESETS = {
    "tiny": TrainConfig(batch_size=16, epoch_scale=0.05),
    "default": TrainConfig(batch_size=64, epoch_scale=0.1),
    "full": TrainConfig(batch_size=256, epoch_scale=1.0),
}


# --- the step -----------------------------------------------------------------------------


class TrainState(NamedTuple):
    params: object
    rest: object
    opt_state: object


@functools.cache
def make_optimizer(config: TrainConfig, stage: int, steps_per_epoch: int):
    """SGD + Nesterov 0.9 after a global-norm clip; stage 2 drops the rate after its 12th
    (scaled) epoch. Cached, so that runs of one config share one compiled step."""
    if stage == 1:
        rate = config.learning_rate
    else:
        drop = max(1, round(config.epochs()[2] * steps_per_epoch))
        rate = optax.piecewise_constant_schedule(
            config.learning_rate, {drop: config.late_learning_rate / config.learning_rate}
        )
    sgd = lambda: optax.chain(  # noqa: E731
        optax.clip_by_global_norm(config.clip_norm),
        optax.sgd(rate, momentum=config.momentum, nesterov=True),
    )
    # one clip per branch: β's large, partly irreducible error (shape is hard to see in
    # 2D) would otherwise scale every θ update down with it
    return optax.multi_transform({b: sgd() for b in BRANCHES}, branch_labels)


BRANCHES = ("theta", "beta", "camera")


def branch_labels(params):
    """The branch each parameter belongs to; the bank's maps go with θ."""

    def label(path, _):
        top = str(getattr(path[0], "key", path[0]))
        return top if top in ("beta", "camera") else "theta"

    return jax.tree_util.tree_map_with_path(label, params)


AXIS = "data"  # the mesh axis windows are split over


def mesh():
    """A one-axis mesh over every local device."""
    from jax.sharding import Mesh

    return Mesh(np.array(jax.local_devices()), (AXIS,))


def local_step(
    state: TrainState,
    batch: Batch,
    frozen: Frozen,
    *,
    graphdef,
    tx,
    weights,
    stage: int,
    classifier_def=None,
):
    """What one device does in :func:`train_step`, on its slice of the batch, inside a
    context that names the mesh axis :data:`AXIS` (``shard_map``, or ``vmap`` in tests)."""
    weights = dict(weights)

    def loss(params):
        model = nnx.merge(graphdef, params, state.rest, copy=True)
        model.train()
        terms = loss_terms(model, batch, frozen, classifier_def=classifier_def, stage=stage)
        _, _, rest = nnx.split(model, nnx.Param, ...)
        return total_loss(terms, weights), (terms, rest)

    (value, (terms, rest)), grads = jax.value_and_grad(loss, has_aux=True)(state.params)
    grads, value, terms = jax.lax.pmean((grads, value, terms), AXIS)
    updates, opt_state = tx.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    return TrainState(params, rest, opt_state), {**terms, "loss": value}


@functools.partial(
    jax.jit,
    static_argnames=("graphdef", "tx", "weights", "stage", "classifier_def"),
    donate_argnums=(0,),
)
def train_step(
    state: TrainState,
    batch: Batch,
    frozen: Frozen,
    *,
    graphdef,
    tx,
    weights,
    stage: int,
    classifier_def=None,
):
    """One optimiser step: ``(state, batch) -> (state, terms)`` (pure, jitted).

    Data parallel by :func:`jax.shard_map` over :func:`mesh`: each device takes its slice
    of the batch (:func:`local_step`), BatchNorm averages its statistics over the mesh
    axis, and gradients and losses are averaged (``pmean``) once, after the backward
    pass, so the loss is the one-device loss. ``graphdef`` must come from a model built
    with ``batch_axis=AXIS``.
    """
    from jax.sharding import PartitionSpec as P

    step = functools.partial(
        local_step,
        graphdef=graphdef,
        tx=tx,
        weights=weights,
        stage=stage,
        classifier_def=classifier_def,
    )
    # check_vma off: the LSTM's zero initial state is the same on every device while its
    # updates are not, which the varying-axes check would reject inside the scan
    return jax.shard_map(
        step, mesh=mesh(), in_specs=(P(), P(AXIS), P()), out_specs=(P(), P()), check_vma=False
    )(state, batch, frozen)


@functools.partial(
    jax.jit,
    static_argnames=("graphdef", "tx", "weights", "stage", "classifier_def"),
    donate_argnums=(0,),
)
def train_steps(
    state: TrainState,
    batches: Batch,
    active,
    frozen: Frozen,
    *,
    graphdef,
    tx,
    weights,
    stage: int,
    classifier_def=None,
):
    """Consecutive :func:`train_step` s in one call (a ``lax.scan``): ``batches`` holds
    ``S`` batches stacked on a leading axis (``[S, batch, ...]``, :func:`stack_batches`),
    ``active [S]`` bools; a step whose ``active`` is False leaves the state as it was
    (the unused tail of an epoch's last chunk). Returns ``(state, terms [S])``. One call
    per chunk keeps the host out of the loop: dispatching each step cost a tenth of it."""
    kw = dict(graphdef=graphdef, tx=tx, weights=weights, stage=stage,
              classifier_def=classifier_def)  # fmt: skip

    def one(state, xs):
        batch, on = xs
        new, terms = train_step(state, batch, frozen, **kw)
        return jax.tree.map(lambda a, b: jnp.where(on, a, b), new, state), terms

    return jax.lax.scan(one, state, (batches, jnp.asarray(active)))


def stack_batches(windows: Windows, rows: np.ndarray, *, memory=None, label=None) -> Batch:
    """:func:`make_batch` of each row of ``rows [S, batch]``, stacked ``[S, batch, ...]``
    and placed on the mesh (every batch split over the devices)."""
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    flat = make_batch(windows, rows.reshape(-1), memory=memory, label=label)
    stacked = jax.tree.map(lambda a: np.asarray(a).reshape(rows.shape + a.shape[1:]), flat)
    n = mesh().size
    if rows.shape[1] % n:
        raise ValueError(f"rows: expected batches of a multiple of the {n} devices, got "
                         f"{rows.shape[1]}")  # fmt: skip
    return jax.device_put(stacked, NamedSharding(mesh(), P(None, AXIS)))


def chunk_size(steps_per_epoch: int, most: int = 25) -> int:
    """Steps per :func:`train_steps` call: an epoch in equal chunks of at most ``most``
    (78 steps -> 4 chunks of 20), so its last chunk wastes few inactive steps."""
    calls = -(-steps_per_epoch // most)
    return -(-steps_per_epoch // calls)


@functools.partial(jax.jit, static_argnames=("graphdef", "weights", "stage", "classifier_def"))
def eval_terms(
    state: TrainState,
    batch: Batch,
    frozen: Frozen,
    *,
    graphdef,
    weights,
    stage: int,
    classifier_def=None,
):
    """The loss terms in evaluation mode (BatchNorm's running statistics)."""
    model = nnx.merge(graphdef, state.params, state.rest, copy=True)
    model.eval()
    terms = loss_terms(model, batch, frozen, classifier_def=classifier_def, stage=stage)
    return {**terms, "loss": total_loss(terms, dict(weights))}


def data_sharding():
    """``(batch sharding, replicated)`` over :func:`mesh`."""
    from jax.sharding import NamedSharding, PartitionSpec

    m = mesh()
    return NamedSharding(m, PartitionSpec(AXIS)), NamedSharding(m, PartitionSpec())


def shard_batch(batch: Batch) -> Batch:
    sharded, _ = data_sharding()
    n = mesh().size
    if batch.pose.shape[0] % n:
        raise ValueError(
            f"batch_size: expected a multiple of the {n} devices of the mesh, got "
            f"{batch.pose.shape[0]}"
        )
    return jax.device_put(batch, sharded)


def replicate(tree):
    return jax.device_put(tree, data_sharding()[1])


# --- a whole run ---------------------------------------------------------------------------


@dataclasses.dataclass
class Trained:
    """A trained predictor and how it got there."""

    model: M.Predictor
    history: dict  # stage -> list of per-step losses
    steps: tuple[int, int]


def _check_key(key) -> None:
    if not (isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key)):
        raise ValueError(f"key: expected a jax.random.key, got {type(key).__name__}")


def train_predictor(
    windows: Windows,
    key,
    config: M.PredictorConfig,
    train: TrainConfig,
    frozen: Frozen,
    *,
    classifier_def=None,
    label=None,
    memory=None,
    validation: Windows | None = None,
    progress: bool = False,
    desc: str = "predictor",
) -> Trained:
    """Train a predictor on ``windows`` (the training split) in two stages.

    Args:
      key: ``jax.random`` key: initialisation and batch order.
      frozen: the bank, prior, joint basis and classifier state the loss reads.
      classifier_def: the skeleton classifier's graph definition (the action loss).
      label, memory: ``[N]`` per-window one-hot labels / bank rows (default: the true
        labels; an agnostic bank's row 0 is picked by :func:`memory_index`).
      validation: windows of the validation split; after every stage-2 epoch the loss
        on (up to :data:`VALIDATION_WINDOWS` of) them is measured and the parameters
        with the lowest are kept: model selection sees the validation split only.
    """
    _check_key(key)
    if train.action_loss and classifier_def is None:
        raise ValueError("classifier_def: expected the skeleton classifier for action_loss=True")
    k_init, k_data = jax.random.split(key)
    model = M.init_predictor(config, k_init, batch_axis=AXIS)
    # the decoders start at the training targets' mean frame: the kit's addition, so that
    # a few hundred toy steps learn the motion rather than where the average body is
    for branch, mean in (
        (model.theta, windows.pose.mean((0, 1))),
        (model.beta, windows.betas.mean(0)),
        (model.camera, windows.camera.mean((0, 1))),
    ):
        branch.decoder.out.bias[...] = jnp.asarray(mean, jnp.float32)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    n = len(windows)
    bs = train.batch_size
    per_epoch = max(1, n // bs)
    e1, e2, _ = train.epochs()
    steps = (max(1, round(e1 * per_epoch)), max(1, round(e2 * per_epoch)))
    weights = tuple(sorted(train.weight.items()))
    frozen = replicate(prepared(frozen))
    history = {1: [], 2: [], "validation": []}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=sum(steps), desc=desc, leave=False, unit="step")
    order_key = k_data
    val_batch, best = None, (np.inf, None, None)
    if validation is not None and len(validation):
        take = np.arange(min(len(validation), VALIDATION_WINDOWS))
        take = np.resize(take, VALIDATION_WINDOWS)  # one compiled shape
        val_memory = None if memory is None else memory_index_like(memory, validation)
        val_batch = replicate(
            jax.tree.map(jnp.asarray, make_batch(validation, take, memory=val_memory))
        )
    for stage, count in ((1, steps[0]), (2, steps[1])):
        tx = make_optimizer(train, stage, per_epoch)
        state = replicate(TrainState(params, rest, tx.init(params)))
        cdef = classifier_def if (stage == 2 and train.action_loss) else None
        done = 0
        chunk = chunk_size(per_epoch)
        while done < count:
            order_key, k = jax.random.split(order_key)
            perm = np.asarray(jax.random.permutation(k, n))
            todo = min(per_epoch, count - done)
            for a in range(0, todo, chunk):
                take = min(chunk, todo - a)
                rows = perm[(a + np.minimum(np.arange(chunk), take - 1))[:, None] * bs
                            + np.arange(bs)[None]]  # fmt: skip
                batches = stack_batches(windows, rows, memory=memory, label=label)
                state, terms = train_steps(
                    state,
                    batches,
                    np.arange(chunk) < take,
                    frozen,
                    graphdef=graphdef,
                    tx=tx,
                    weights=weights,
                    stage=stage,
                    classifier_def=cdef,
                )
                history[stage].extend(np.asarray(terms["loss"])[:take])
                if bar is not None:
                    bar.update(take)
            done += todo
            if stage == 2 and val_batch is not None:
                val = float(
                    eval_terms(
                        state,
                        val_batch,
                        frozen,
                        graphdef=graphdef,
                        weights=weights,
                        stage=2,
                        classifier_def=cdef,
                    )["loss"]
                )
                history["validation"].append(val)
                if val < best[0]:
                    best = (
                        val,
                        jax.tree.map(jnp.copy, state.params),
                        jax.tree.map(jnp.copy, state.rest),
                    )
        params, rest = state.params, state.rest
    if best[1] is not None:
        params, rest = best[1], best[2]
    if bar is not None:
        bar.close()
    history = {s: [float(v) for v in h] for s, h in history.items()}
    return Trained(nnx.merge(graphdef, params, rest), history, steps)


# --- prediction ------------------------------------------------------------------------------


@functools.partial(jax.jit, static_argnames=("graphdef", "future"))
def _forward(graphdef, params, rest, obs, memory, label, *, future: int):
    model = nnx.merge(graphdef, params, rest, copy=True)
    model.eval()
    return model(*obs, memory, label, future=future)


def predict(
    model: M.Predictor,
    windows: Windows,
    bank: BankArrays | None = None,
    *,
    memory=None,
    label=None,
    chunk: int = 128,
    with_read: bool = False,
):
    """The predicted future frames of every window (evaluation mode).

    Args:
      bank: :func:`bank_arrays` (when the model reads a bank).
      memory: ``[N]`` bank row per window (default: ``label``, or row 0 of an agnostic
        bank); at test time the recogniser's top class.
      label: ``[N]`` the class a one-hot model is fed (default: the true labels).
    Returns:
      ``(pose [N, 30, 72], betas [N, 30, 10], camera [N, 30, 3])`` NumPy (and the read
      weights ``{name: [N, T-1, items]}`` with ``with_read``).
    """
    from .data import FUTURE

    n = len(windows)
    label = windows.label if label is None else np.asarray(label, np.int32)
    if memory is None and bank is not None:
        memory = memory_index(bank, label)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    outs, reads = [], []
    for a in range(0, n, chunk):
        idx = np.arange(a, min(a + chunk, n))
        pad = np.concatenate([idx, np.full(chunk - len(idx), idx[-1])])
        w = windows.subset(pad)
        mem = gather_memory(bank, np.asarray(memory)[pad]) if bank is not None else None
        out = _forward(
            graphdef,
            params,
            rest,
            (w.obs_pose, w.obs_betas, w.obs_camera),
            mem,
            jnp.asarray(label[pad]),
            future=FUTURE,
        )
        outs.append(
            tuple(np.asarray(x[: len(idx), -FUTURE:]) for x in (out.pose, out.betas, out.camera))
        )
        if with_read:
            reads.append({k: np.asarray(v[: len(idx)]) for k, v in out.read.items()})
    result = tuple(np.concatenate([o[i] for o in outs]) for i in range(3))
    if with_read:
        keys = reads[0].keys() if reads else ()
        return result, {k: np.concatenate([r[k] for r in reads]) for k in keys}
    return result


# --- files --------------------------------------------------------------------------------


def config_to_json(config: M.PredictorConfig) -> dict:
    return dataclasses.asdict(config)


def predictor_to_arrays(model: M.Predictor, info: Mapping | None = None) -> dict:
    """A flat dict of arrays plus a JSON-able ``"header"`` (format, config, info)."""
    out = {
        "header": {
            "format": FORMAT,
            "config": config_to_json(model.config),
            "info": dict(info or {}),
        }
    }
    out.update(state_arrays(model))
    return out


class PredictorFormatError(ValueError):
    """Not a predictor file, or a key missing, extra or of the wrong shape."""


def predictor_from_arrays(arrays: Mapping, where: str = "predictor") -> M.Predictor:
    """The inverse of :func:`predictor_to_arrays`, every array checked."""
    header = arrays.get("header")
    if not isinstance(header, Mapping) or header.get("format") != FORMAT:
        raise PredictorFormatError(f"{where}: not a predictor (no {FORMAT!r} header)")
    try:
        config = M.PredictorConfig(**header["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise PredictorFormatError(f"{where}: header config: malformed ({err})") from None
    graphdef, abstract = nnx.split(nnx.eval_shape(lambda: M.Predictor(config, rngs=nnx.Rngs(0))))

    def check(key, a, want):
        if a.shape != tuple(want.shape) or a.dtype.kind not in "fi" or not np.isfinite(a).all():
            raise PredictorFormatError(
                f"{where}: {key}: expected finite {list(want.shape)} "
                f"numbers, got {a.dtype} {list(a.shape)}"
            )

    return merge_checked(graphdef, abstract, arrays, check, where=where,
                         error=PredictorFormatError)  # fmt: skip


def save_predictor(model: M.Predictor, path, info: Mapping | None = None) -> Path:
    """Write ``model`` as ``.npz`` (arrays + JSON header), atomically."""
    from .._io import save_npz_with_header

    return save_npz_with_header(path, predictor_to_arrays(model, info))


def load_predictor(path) -> M.Predictor:
    """Read a file of :func:`save_predictor` (no pickle; checked)."""
    from .._io import load_npz_with_header

    arrays = load_npz_with_header(path, error=PredictorFormatError, what="predictor")
    return predictor_from_arrays(arrays, where=str(path))
