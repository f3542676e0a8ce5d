"""Training the predictor (:mod:`actionkit.predict.model`): the losses of Eq. 6-10, the
two-stage optimisation, when to stop and data parallelism (prediction:
:mod:`actionkit.predict.inference`; files: :mod:`actionkit.predict.files`; both re-exported
here).

**Losses**: :mod:`actionkit.predict.losses` (re-exported here).

**Two stages** (§3.2): stage 1 trains the encoders and decoders alone (no temporal
model) on ``parameter``, autoencoding the regressor's estimate of every frame into the
truth, for 6 epochs; stage 2 trains everything on the sum. SGD with Nesterov momentum 0.9,
learning rate 0.01, 0.001 after 12 full stage-2 epochs (the paper's). Gradients are clipped
to a global norm of 10 per branch (the kit's addition); with the latent term averaged
over its dimensions (:mod:`~actionkit.predict.losses`) it shortens 10-30 % of the
stage-2 steps, the outliers; each run records the share of steps it clipped
(:data:`CURVES`).

**When to stop** (:class:`TrainConfig`): the paper trains 30 stage-2 epochs. The kit stops
on the validation split instead: after every stage-2 epoch it scores the θ-only PA-MPJPE
(the predicted θ with the *true* β, so β's partly irreducible error cannot drive the choice)
of up to :data:`VALIDATION_WINDOWS` validation windows, keeps the parameters of the best
epoch, and stops once ``patience`` epochs after the rate drop have not improved the best by
``min_improvement``; the cap, ``max_epochs``, is four times the paper's 30, at least 3x the
latest stop seen (39 epochs, synthetic). A run that hits
it has not converged (:attr:`Trained.converged`). ``tiny`` (nbval) trains fixed epochs.

**Data parallel.** :func:`train_predictor` places each batch split over the leading
axis across ``jax.local_devices()`` (a one-axis :class:`jax.sharding.Mesh`) and the
parameters replicated; XLA inserts the reductions, so the loss equals the one-device
loss (``tests/test_predict.py`` checks it with two forced host devices).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from . import model as M
from .data import Windows
from .files import (  # noqa: F401 - the files API, re-exported
    FORMAT,
    PredictorFormatError,
    config_to_json,
    load_predictor,
    predictor_from_arrays,
    predictor_to_arrays,
    save_predictor,
)
from .inference import predict  # noqa: F401 - re-exported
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

VALIDATION_WINDOWS = 128  # validation windows scored after every epoch (model selection)
# Eq. 6's terms weigh equally (the paper's); the prior and action terms are the kit's
WEIGHTS = {
    "parameter": 1.0,
    "latent": 1.0,
    "joints3d": 1.0,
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
      stage1_epochs: epochs of stage 1 (the paper's 6).
      max_epochs: the cap on stage 2's epochs (four times the paper's 30), or, without
        ``early_stop``, the epochs it trains.
      drop_epoch: stage-2 epochs at the first rate, 12 (the paper's).
      early_stop: stop stage 2 on the validation criterion (module docstring).
      patience: epochs after the drop without a ``min_improvement`` (relative) gain of
        the best validation θ-only PA-MPJPE before stage 2 stops.
      learning_rate, late_learning_rate: 0.01 and 0.001 (the paper's).
      momentum: Nesterov momentum (0.9).
      clip_norm: gradient norm clip, per branch (θ with the bank's maps, β, Π).
      action_loss: add ``L_action`` (needs a skeleton classifier).
      weights: the loss weights (see :mod:`actionkit.predict.losses`).
    """

    batch_size: int = 64
    stage1_epochs: float = 6.0
    max_epochs: float = 120.0
    drop_epoch: float = 12.0
    early_stop: bool = True
    patience: int = 5
    min_improvement: float = 0.005
    learning_rate: float = 0.01
    late_learning_rate: float = 0.001
    momentum: float = 0.9
    clip_norm: float = 10.0
    action_loss: bool = True
    weights: tuple = tuple(WEIGHTS.items())

    def __post_init__(self):
        if not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise ValueError(f"batch_size: expected a positive int, got {self.batch_size!r}")
        for name in ("stage1_epochs", "max_epochs", "drop_epoch"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: expected > 0, got {getattr(self, name)!r}")
        if not isinstance(self.patience, int) or self.patience < 1:
            raise ValueError(f"patience: expected a positive int, got {self.patience!r}")
        unknown = set(self.weight) - set(WEIGHTS)
        if unknown:
            raise ValueError(
                f"weights: expected keys among {sorted(WEIGHTS)}, got {sorted(unknown)}"
            )

    @property
    def weight(self) -> dict:
        return dict(self.weights)


TRAIN_PRESETS = {
    # tiny: a few hundred steps for nbval, fixed (0.3 + 1.5 epochs, the drop after 0.6)
    "tiny": TrainConfig(batch_size=16, stage1_epochs=0.3, max_epochs=1.5, drop_epoch=0.6,
                        early_stop=False),  # fmt: skip
    "default": TrainConfig(batch_size=64),
    "full": TrainConfig(batch_size=256),
}


def should_stop(errors, *, drop_epoch: float, patience: int, min_improvement: float) -> bool:
    """The stopping rule on the validation errors of stage-2 epochs 1…E (``errors``):
    True once ``patience`` epochs, all after the rate drop, passed without an epoch that
    beat the best before it by the relative ``min_improvement``."""
    errors = [float(e) for e in errors]
    best, since = np.inf, 0
    for e in errors:
        since = 0 if e < best * (1 - min_improvement) else since + 1
        best = min(best, e)
    return since >= patience and len(errors) - patience >= drop_epoch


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
        rate = optax.piecewise_constant_schedule(
            config.learning_rate,
            {drop_step(config, steps_per_epoch): config.late_learning_rate / config.learning_rate},
        )
    sgd = lambda: optax.chain(  # noqa: E731
        optax.clip_by_global_norm(config.clip_norm),
        optax.sgd(rate, momentum=config.momentum, nesterov=True),
    )
    # one clip per branch: β's large, partly irreducible error (shape is hard to see in
    # 2D) would otherwise scale every θ update down with it
    return optax.multi_transform({b: sgd() for b in BRANCHES}, branch_labels)


def drop_step(config: TrainConfig, steps_per_epoch: int) -> int:
    """The stage-2 step from which the rate is ``late_learning_rate``."""
    return max(1, round(config.drop_epoch * steps_per_epoch))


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
    norm = branch_norms(grads)
    return TrainState(params, rest, opt_state), {**terms, "loss": value, "grad_norm": norm}


def branch_norms(grads):
    """The largest of the branches' gradient norms (what the per-branch clip compares)."""
    squares = dict.fromkeys(BRANCHES, 0.0)
    labels = branch_labels(grads)
    for g, b in zip(jax.tree.leaves(grads), jax.tree.leaves(labels)):
        squares[b] = squares[b] + jnp.sum(jnp.square(g))
    return jnp.sqrt(jnp.max(jnp.stack([jnp.asarray(v) for v in squares.values()])))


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
    """A trained predictor and how it got there.

    Attributes:
      history: stage (1, 2) -> per-step training losses; ``"grad_norm"`` -> per step the
        largest branch gradient norm (before the clip), stage 1's then stage 2's.
      steps: steps taken in stage 1 and stage 2.
      curves: one point per epoch (:data:`CURVES`; NaN where not measured).
      converged: stage 2 stopped on its criterion before the cap (``None``: trained
        fixed epochs, or nothing to validate on).
      best_epoch: the stage-2 epoch whose parameters were kept (``None``: the last).
    """

    model: M.Predictor
    history: dict
    steps: tuple[int, int]
    curves: dict = dataclasses.field(default_factory=dict)
    converged: bool | None = None
    best_epoch: int | None = None


CURVES = {
    "stage": "1 or 2",
    "epoch": "epochs of that stage done (the last may be partial)",
    "step": "steps of both stages done",
    "train_loss": "mean training loss over the epoch's steps",
    "clipped": "share of the epoch's steps whose gradient the clip shortened",
    "learning_rate": "the rate at the epoch's last step",
    "validation_loss": "total loss on the validation windows (stage 2)",
    "validation_pa_mpjpe": "theta-only PA-MPJPE (mm) of the 30 future frames, validation",
}


def _check_key(key) -> None:
    if not (isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key)):
        raise ValueError(f"key: expected a jax.random.key, got {type(key).__name__}")


def _start_decoders(model: M.Predictor, windows: Windows) -> None:
    """Decoders start at the training targets' mean frame (in the heading frame): the kit's
    addition, so that the first steps learn the motion rather than where the average body
    is."""
    from .losses import heading_turns, turn_roots

    turn = heading_turns(jnp.asarray(windows.obs_pose))
    pose = turn_roots(jnp.asarray(windows.pose), turn)
    for branch, mean in (
        (model.theta, pose.mean((0, 1))),
        (model.beta, windows.betas.mean(0)),
        (model.camera, windows.camera.mean((0, 1))),
    ):
        branch.decoder.out.bias[...] = jnp.asarray(mean, jnp.float32)


def validation_error(model, windows: Windows, bank, memory, body, basis) -> float:
    """θ-only PA-MPJPE (mm) of ``windows``' 30 future frames: the predicted θ with the true
    β (and camera), mean over windows and frames; ``body`` scores them (``load_body()``)."""
    from .data import FUTURE
    from .evaluate import score_windows

    pose, _, camera = predict(model, windows, bank, memory=memory)
    betas = np.repeat(np.asarray(windows.betas, np.float32)[:, None], FUTURE, axis=1)
    scores = score_windows(body, pose, betas, camera, windows, basis=basis)
    return float(np.nanmean(scores["pa_mpjpe"]))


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
      validation: windows of the validation split: after every stage-2 epoch the θ-only
        PA-MPJPE of (up to :data:`VALIDATION_WINDOWS` of) them is measured, the best
        epoch's parameters are kept and the stopping rule reads them (module docstring):
        model selection sees the validation split only.
    """
    _check_key(key)
    if train.action_loss and classifier_def is None:
        raise ValueError("classifier_def: expected the skeleton classifier for action_loss=True")
    k_init, k_data = jax.random.split(key)
    model = M.init_predictor(config, k_init, batch_axis=AXIS)
    _start_decoders(model, windows)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    n = len(windows)
    bs = train.batch_size
    per_epoch = max(1, n // bs)
    budget = (max(1, round(train.stage1_epochs * per_epoch)),
              max(1, round(train.max_epochs * per_epoch)))  # fmt: skip
    weights = tuple(sorted(train.weight.items()))
    host_bank = frozen.bank
    frozen = replicate(prepared(frozen))
    history = {1: [], 2: [], "grad_norm": []}
    curves = {k: [] for k in CURVES}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        # the cap is an upper bound: stage 2 usually stops well before it
        bar = tqdm(total=sum(budget), desc=desc, leave=False, unit="step")
    order_key = k_data
    val, val_batch, best = None, None, (np.inf, None, None, None)
    if validation is not None and len(validation):
        from ..body.makehuman.build import load_body

        body = load_body()  # read once: validation scores its joints every epoch
        val = validation.subset(np.arange(min(len(validation), VALIDATION_WINDOWS)))
        val_rows = (memory_index(host_bank, val.label) if memory is None
                    else memory_index_like(memory, val))  # fmt: skip
        pad = np.resize(np.arange(len(val)), VALIDATION_WINDOWS)  # one compiled shape
        val_batch = replicate(jax.tree.map(jnp.asarray, make_batch(val, pad, memory=val_rows)))
    converged, total_steps = None, 0
    for stage, count in ((1, budget[0]), (2, budget[1])):
        tx = make_optimizer(train, stage, per_epoch)
        late_from = drop_step(train, per_epoch) if stage == 2 else None  # as make_optimizer
        state = replicate(TrainState(params, rest, tx.init(params)))
        cdef = classifier_def if (stage == 2 and train.action_loss) else None
        done, errors = 0, []
        chunk = chunk_size(per_epoch)
        while done < count:
            order_key, k = jax.random.split(order_key)
            perm = np.asarray(jax.random.permutation(k, n))
            todo = min(per_epoch, count - done)
            losses, norms = [], []
            for a in range(0, todo, chunk):
                take = min(chunk, todo - a)
                rows = perm[(a + np.minimum(np.arange(chunk), take - 1))[:, None] * bs
                            + np.arange(bs)[None]]  # fmt: skip
                batches = stack_batches(windows, rows, memory=memory, label=label)
                state, terms = train_steps(
                    state, batches, np.arange(chunk) < take, frozen,
                    graphdef=graphdef, tx=tx, weights=weights, stage=stage, classifier_def=cdef,
                )  # fmt: skip
                losses.extend(np.asarray(terms["loss"])[:take])
                norms.extend(np.asarray(terms["grad_norm"])[:take])
                if bar is not None:
                    bar.update(take)
            done += todo
            total_steps += todo
            history[stage].extend(losses)
            history["grad_norm"].extend(norms)
            point = {
                "stage": stage, "epoch": done / per_epoch, "step": total_steps,
                "train_loss": float(np.mean(losses)),
                "clipped": float(np.mean(np.asarray(norms) > train.clip_norm)),
                "learning_rate": (train.late_learning_rate  # at the epoch's last step
                                  if late_from is not None and done > late_from
                                  else train.learning_rate),
                "validation_loss": np.nan, "validation_pa_mpjpe": np.nan,
            }  # fmt: skip
            if stage == 2 and val is not None:
                point["validation_loss"] = float(eval_terms(
                    state, val_batch, frozen, graphdef=graphdef, weights=weights, stage=2,
                    classifier_def=cdef,
                )["loss"])  # fmt: skip
                current = nnx.merge(graphdef, state.params, state.rest)
                err = validation_error(current, val, host_bank if config.uses_bank else None,
                                       val_rows, body, frozen.basis)  # fmt: skip
                point["validation_pa_mpjpe"] = err
                errors.append(err)
                if err < best[0]:
                    best = (err, jax.tree.map(jnp.copy, state.params),
                            jax.tree.map(jnp.copy, state.rest), len(errors))  # fmt: skip
            for k, v in point.items():
                curves[k].append(v)
            if stage == 2 and train.early_stop and errors and should_stop(
                errors, drop_epoch=train.drop_epoch, patience=train.patience,
                min_improvement=train.min_improvement,
            ):  # fmt: skip
                converged = True
                break
        else:
            if stage == 2 and train.early_stop and val is not None:
                converged = False  # the cap stopped it
        params, rest = state.params, state.rest
        if stage == 1:
            steps1 = done
    if bar is not None:
        bar.close()
    best_epoch = None
    if best[1] is not None:
        params, rest, best_epoch = best[1], best[2], best[3]
    history = {s: [float(v) for v in h] for s, h in history.items()}
    curves = {k: [float(v) for v in vs] for k, vs in curves.items()}
    return Trained(nnx.merge(graphdef, params, rest), history, (steps1, done), curves,
                   converged, best_epoch)  # fmt: skip
