"""ACTOR's losses, its training (data parallel over local devices), sampling, and files.

The loss of one batch, as in the reference:

- ``L_P``: mean squared error over the real frames' 25 × 6 rows (the 6D rotations and the
  translation row);
- ``L_V``: mean squared error over the real frames' vertices, both motions posed on the
  mean-shape body (the fixed subset of :mod:`actionkit.actor.body`) about the root: the
  translation is learnt through its row in ``L_P`` (where a walk's metres of travel would
  otherwise swamp the pose in both terms). The targets depend on the data alone, so
  training poses them once per clip frame (:func:`stacked_targets`) and a crop's are a
  gather and its heading turn (:func:`crop_targets`): the same loss, without forward
  kinematics and skinning of the targets at every step;
- ``L_KL``: ``KL(q(z | x, y) || N(0, I))`` summed over the batch and the latent
  dimensions (the reference's reduction), weighted by :data:`LAMBDA_KL` = 1e-5;

``L = λ_P L_P + λ_V L_V + λ_KL L_KL``. ``λ_P`` and ``λ_V`` are arguments of the compiled
step, not constants in it, so every cell of the loss-weight sweep shares one compile.

Optimiser: AdamW at :attr:`TrainConfig.learning_rate` (PyTorch's default weight decay of
0.01, as the reference gets it). The reference trains at 1e-4 for thousands of epochs;
the kit's presets train for minutes, at 1e-2 (a toy-scale change, measured at
:data:`TRAIN_PRESETS`). Every batch draws one duration in ``[min_frames, max_frames]``.

Data parallel: :func:`train_step` samples the batch, then runs a :func:`jax.shard_map`
over a one-axis mesh of every local device; each device takes a slice of the batch,
and its sums of squares, frame counts and KL are ``psum``-ed, so the loss is normalised
as on one device. Each device draws the reparameterisation noise of its own slice (the
key folded with its index): on several devices the noise, not its distribution, differs
from a one-device run.

Speed: :func:`train_actors` runs :func:`train_steps`, a ``lax.scan`` over chunks of up to
25 steps (the host dispatches once a chunk); ``K`` models share each step, one after
another on a CPU and vmapped on an accelerator (:func:`over_models`). The geometry is
:mod:`actionkit.actor.body`'s frame-minor chain. ``benchmarks/bench_actor.py`` times it.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from . import model as M
from .body import MotionBody, frame_vertices, to_vertices, turned
from .data import Motions, sample_crops
from .rows import safe_rows

FORMAT = "actionkit-actor-v1"
LAMBDA_KL = 1e-5
AXIS = "data"


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """How one ACTOR model trains.

    Attributes:
      steps: optimiser steps; with ``early_stop``, the cap.
      batch_size: crops per step (the reference's 20); a multiple of the local devices.
      learning_rate: AdamW's.
      weight_decay: AdamW's (PyTorch's default, which the reference uses).
      min_frames, max_frames: the range each batch's duration is drawn from.
      eval_every: steps between two validations (:func:`~actionkit.actor.fit.fit_actors`;
        the last step is validated too); with ``early_stop`` it divides ``steps``.
      early_stop: when ``patience`` validations in a row have not lowered a model's best
        criterion by ``min_improvement`` (relative), drop its learning rate by
        ``drop_factor`` (the first ``lr_drops`` times) or stop it; keep its best validated
        parameters. Otherwise train ``steps`` and keep the last.
    """

    steps: int = 1000
    batch_size: int = 20
    learning_rate: float = 1e-3
    weight_decay: float = 0.01
    min_frames: int = 40
    max_frames: int = 100
    eval_every: int = 250
    early_stop: bool = False
    patience: int = 4
    min_improvement: float = 0.02
    lr_drops: int = 1
    drop_factor: float = 0.1

    def __post_init__(self):
        for name in ("steps", "batch_size", "min_frames", "max_frames", "eval_every",
                     "patience"):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name}: expected a positive int, got {v!r}")
        if self.early_stop and self.steps % self.eval_every:
            raise ValueError(f"eval_every: expected a divisor of steps={self.steps} (the cap), "
                             f"got {self.eval_every}")  # fmt: skip
        if not isinstance(self.early_stop, bool):
            raise ValueError(f"early_stop: expected a bool, got {self.early_stop!r}")
        for name in ("min_improvement", "drop_factor"):
            m = getattr(self, name)
            if not (isinstance(m, (int, float)) and not isinstance(m, bool) and 0 <= m < 1):
                raise ValueError(f"{name}: expected a number in [0, 1), got {m!r}")
        d = self.lr_drops
        if not isinstance(d, int) or isinstance(d, bool) or d < 0:
            raise ValueError(f"lr_drops: expected an int >= 0, got {d!r}")
        if self.min_frames > self.max_frames:
            raise ValueError(f"min_frames: expected <= max_frames={self.max_frames}, "
                             f"got {self.min_frames}")  # fmt: skip
        for name in ("learning_rate", "weight_decay"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0 and np.isfinite(v)):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")


# lr 1e-2 at toy scale: measured on synthetic data (32/64/1 layer, no dropout), generated
# accuracy after 1000 steps was 51 % at 1e-2 and 28 % at 3e-3; the reference's 1e-4 needs
# its thousands of epochs. ``default`` trains to the validation criterion
# (:mod:`actionkit.actor.fit`) with a cap of 36,000 steps, at least 3x the latest stop seen
# (11,250 steps, synthetic); ``tiny`` (nbval) trains 60 steps
TRAIN_PRESETS = {
    "tiny": TrainConfig(steps=60, learning_rate=1e-2, eval_every=60),
    "default": TrainConfig(steps=36_000, learning_rate=1e-2, eval_every=250, early_stop=True),
    "full": TrainConfig(steps=100_000, learning_rate=1e-4, eval_every=2_000,
                        early_stop=True),  # the reference's rate
}


def _check_key(key, name: str = "key") -> None:
    if not (isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key)):
        raise TypeError(f"{name}: expected a jax.random.key, got {type(key).__name__}")


# --- the loss ---------------------------------------------------------------------------


def loss_sums(model: M.Actor, body: MotionBody, x, mask, y, key, v_true=None) -> dict:
    """The un-normalised pieces of the loss on one (slice of a) batch: sums of squares of
    the rows and of the vertices over the real frames, their counts, and the KL sum.

    ``v_true [B, T, N, 3]``: the crops' target vertices about the root, when precomputed
    (:func:`crop_targets`); by default computed here from ``x``, as the reference does."""
    xhat, mu, logvar = model(x, mask, y, key)
    m = mask[:, :, None, None].astype(x.dtype)
    frames = jnp.sum(mask)
    # vertices about the root: the translation is L_P's (its row), L_V compares the bodies
    if v_true is None:
        v_true = to_vertices(body, safe_rows(x, mask), translate=False)
    v_true = jax.lax.stop_gradient(v_true)
    v_hat = to_vertices(body, safe_rows(xhat, mask), translate=False)
    n_vert = body.vertices.shape[0]
    return {
        "rows_sq": jnp.sum(m * (xhat - x) ** 2),
        "rows_n": frames * x.shape[-2] * x.shape[-1],
        "verts_sq": jnp.sum(m * (v_hat - v_true) ** 2),
        "verts_n": frames * n_vert * 3,
        "kl": jnp.sum(M.kl_divergence(mu, logvar)),
    }


def combine(sums: Mapping, weights) -> tuple[jax.Array, dict]:
    """``(L, terms)`` from :func:`loss_sums`; ``weights = (λ_P, λ_V)``."""
    lp, lv = weights[0], weights[1]
    terms = {
        "reconstruction": sums["rows_sq"] / sums["rows_n"],
        "vertices": sums["verts_sq"] / sums["verts_n"],
        "kl": sums["kl"],
    }
    total = lp * terms["reconstruction"] + lv * terms["vertices"] + LAMBDA_KL * terms["kl"]
    return total, terms


def loss(model, body, x, mask, y, key, weights=(1.0, 1.0), v_true=None):
    """The loss of one batch on one device: ``(L, {"reconstruction", "vertices", "kl"})``."""
    return combine(loss_sums(model, body, x, mask, y, key, v_true), weights)


def crop_targets(body: MotionBody, targets, index, turn):
    """The L_V targets of crops from their frames' precomputed vertices: ``targets
    [F, N, 3]`` (:func:`~actionkit.actor.body.frame_vertices` of ``rows``), ``index [B, T]``
    and ``turn [B, 3, 3]`` of :func:`~actionkit.actor.data.sample_crops` -> ``[B, T, N, 3]``.
    Padded frames get their clip's last frame: the loss masks them out."""
    return turned(body, targets[index], turn)


def make_optimizer(config: TrainConfig):
    """AdamW for ``config``. Its learning rate is an entry of the optimiser's state
    (``optax.inject_hyperparams``), so each model of a lockstep can drop its own
    (:meth:`Lockstep.scale_learning_rate`) without a new compile."""
    return _adamw(float(config.learning_rate), float(config.weight_decay))


@functools.cache
def _adamw(learning_rate: float, weight_decay: float):
    # one object per rate and decay, whatever else the configs say: every run of a process
    # with them reuses one compiled step
    return optax.inject_hyperparams(optax.adamw)(learning_rate=learning_rate,
                                                 weight_decay=weight_decay)  # fmt: skip


def sampling(config: TrainConfig) -> TrainConfig:
    """What of ``config`` a training step reads (its crops: batch size and durations),
    the rest at the defaults: the step's static argument, so runs that differ only in
    length or stopping share its compile."""
    return TrainConfig(batch_size=config.batch_size, min_frames=config.min_frames,
                       max_frames=config.max_frames)  # fmt: skip


# --- one step -----------------------------------------------------------------------------


def mesh():
    """A one-axis mesh over every local device."""
    from jax.sharding import Mesh

    return Mesh(np.array(jax.local_devices()), (AXIS,))


def local_step(params, opt_state, x, mask, y, v_true, keys, weights, body, *, graphdef, rest,
               tx):  # fmt: skip
    """One device's share of :func:`train_step`, inside a context naming :data:`AXIS`:
    every model's slice of its batch (``x [K, B / devices, ...]``)."""

    def one(p, o, x, mask, y, v_true, key, w):
        key = jax.random.fold_in(key, jax.lax.axis_index(AXIS))
        counts = jax.lax.psum(
            {"rows_n": jnp.sum(mask) * x.shape[-2] * x.shape[-1],
             "verts_n": jnp.sum(mask) * body.vertices.shape[0] * 3}, AXIS)  # fmt: skip

        def objective(p):
            model = nnx.merge(graphdef, p, rest, copy=True)
            sums = loss_sums(model, body, x, mask, y, key, v_true)
            # this device's part of the global loss: global counts, so the psum is exact
            return combine({**sums, **counts}, w)

        (value, terms), grads = jax.value_and_grad(objective, has_aux=True)(p)
        grads, value, terms = jax.lax.psum((grads, value, terms), AXIS)
        updates, o = tx.update(grads, o, p)
        return optax.apply_updates(p, updates), o, {**terms, "loss": value}

    return over_models(one, params, opt_state, x, mask, y, v_true, keys, weights)


def over_models(fn, *args):
    """``fn`` over the leading (model) axis of ``args``: one model after another on a CPU
    (``lax.map``), all at once elsewhere (``vmap``). On 2 CPU cores the vmapped step of 11
    models ran at 0.7x the models' one-by-one rate: its L_V working set (11 x 20 crops x
    100 frames x 128 vertices x 12 floats, 135 MB a pass) leaves the cache, one model's
    (12 MB) does not; an accelerator has the parallelism a vmap feeds."""
    if jax.default_backend() == "cpu":
        return jax.lax.map(lambda a: fn(*a), args)
    return jax.vmap(fn)(*args)


@functools.partial(
    jax.jit, static_argnames=("graphdef", "tx", "config", "num_classes"), donate_argnums=(0, 1)
)
def train_step(params, opt_state, rest, motions: Motions, rows, body: MotionBody, keys,
               weights, targets=None, *, graphdef, tx, config: TrainConfig,
               num_classes: int):  # fmt: skip
    """One AdamW step of ``K`` models in lockstep, each on its own batch of crops:
    ``-> (params, opt_state, terms)``, everything stacked ``[K, ...]``.

    ``rows [K, F, 25, 6]``: each model's frames, in the clips of ``motions`` (whose own
    ``rows`` are not read): models may learn from different sources of the same clips.
    ``keys [K]``; ``weights [K, 2]``, each model's ``(λ_P, λ_V)`` (traced: one compile
    serves the whole sweep). ``targets [K, F, N, 3]``: :func:`~actionkit.actor.body.
    frame_vertices` of each model's ``rows`` (the same loss, without posing the targets
    every step); ``None`` poses them here. Data parallel over :func:`mesh` (see the module
    docstring)."""
    from jax.sharding import PartitionSpec as P

    def batch(key, frames, frame_targets):
        k_batch, k_model = jax.random.split(key)
        x, mask, y, index, turn = sample_crops(
            motions._replace(rows=frames), k_batch, config.batch_size, config.max_frames,
            config.min_frames, num_classes)  # fmt: skip
        if frame_targets is None:
            v_true = to_vertices(body, safe_rows(x, mask), translate=False)
        else:
            v_true = crop_targets(body, frame_targets, index, turn)
        return x, mask, y, v_true, k_model

    if targets is None:
        x, mask, y, v_true, k_model = jax.vmap(lambda k, f: batch(k, f, None))(keys, rows)
    else:
        x, mask, y, v_true, k_model = jax.vmap(batch)(keys, rows, targets)
    step = functools.partial(local_step, graphdef=graphdef, rest=rest, tx=tx)
    split = P(None, AXIS)  # every model's batch split over the devices
    return jax.shard_map(
        step, mesh=mesh(), in_specs=(P(), P(), split, split, split, split, P(), P(), P()),
        out_specs=(P(), P(), P()), check_vma=False,
    )(params, opt_state, x, mask, y, v_true, k_model, weights, body)  # fmt: skip


@functools.partial(
    jax.jit,
    static_argnames=("graphdef", "tx", "config", "num_classes", "steps"),
    donate_argnums=(0, 1),
)
def train_steps(params, opt_state, rest, motions: Motions, rows, body: MotionBody, keys,
                weights, targets=None, first=0, *, graphdef, tx, config: TrainConfig,
                num_classes: int, steps: int):  # fmt: skip
    """``steps`` consecutive :func:`train_step` s in one call (a ``lax.scan``): step ``i``
    draws from ``fold_in(keys[k], i)`` for ``i = first, ..., first + steps - 1``, so a run
    does not depend on how it is cut into calls. Returns ``(params, opt_state, terms)``
    with ``terms[name]`` ``[steps, K]``. One call per chunk keeps the host out of the
    loop: on 2 cores, dispatching each step cost about a third of it."""
    kw = dict(graphdef=graphdef, tx=tx, config=config, num_classes=num_classes)

    def one(carry, i):
        p, o = carry
        step_keys = jax.vmap(lambda k: jax.random.fold_in(k, i))(keys)
        p, o, terms = train_step(p, o, rest, motions, rows, body, step_keys, weights, targets,
                                 **kw)  # fmt: skip
        return (p, o), terms

    index = jnp.asarray(first, jnp.int32) + jnp.arange(steps, dtype=jnp.int32)
    (params, opt_state), terms = jax.lax.scan(one, (params, opt_state), index)
    return params, opt_state, terms


def _chunk(steps: int, most: int = 25) -> int:
    """The largest divisor of ``steps`` up to ``most``: every call of :func:`train_steps`
    in a run has one shape, hence one compile."""
    return max(d for d in range(1, min(steps, most) + 1) if steps % d == 0)


# --- whole runs ----------------------------------------------------------------------------


def init_actor(config: M.ActorConfig, key) -> M.Actor:
    _check_key(key)
    return M.Actor(config, rngs=nnx.Rngs(params=key))


def _check_weights(weights) -> np.ndarray:
    w = np.asarray(weights, np.float32)
    if w.ndim != 2 or w.shape[1] != 2 or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError(f"weights: expected [K, 2] rows (λ_P, λ_V) of finite numbers >= 0, "
                         f"got {np.asarray(weights).tolist()!r}")  # fmt: skip
    return w


def _stacked_rows(motions, k: int):
    """``(motions, rows [K, F, 25, 6])`` from one :class:`Motions` (every model learns from
    it) or ``K`` of them over the same clips (same starts, lengths and labels)."""
    if isinstance(motions, Motions):
        return motions, jnp.broadcast_to(motions.rows, (k,) + tuple(motions.rows.shape))
    motions = list(motions)
    if len(motions) != k or not all(isinstance(m, Motions) for m in motions):
        raise TypeError(f"motions: expected Motions or a list of {k} Motions (one per key), got "
                        f"{[type(m).__name__ for m in motions]}")  # fmt: skip
    first = motions[0]
    for i, m in enumerate(motions[1:], 1):
        same = all(np.array_equal(np.asarray(getattr(m, f)), np.asarray(getattr(first, f)))
                   for f in ("starts", "lengths", "labels"))  # fmt: skip
        if not same or np.shape(m.rows) != np.shape(first.rows):
            raise ValueError(f"motions[{i}]: expected the clips of motions[0] (same starts, "
                             f"lengths, labels and rows shape {np.shape(first.rows)}), got "
                             f"rows {np.shape(m.rows)} over other clips")  # fmt: skip
    return first, jnp.stack([jnp.asarray(m.rows) for m in motions])


def stacked_targets(body: MotionBody, rows) -> jax.Array:
    """``rows [K, F, 25, 6] -> [K, F, N, 3]``: every model's per-frame L_V targets
    (:func:`~actionkit.actor.body.frame_vertices`), posed once per distinct source."""
    rows = np.asarray(rows)
    distinct: list[tuple[np.ndarray, jax.Array]] = []
    out = []
    for r in rows:
        for seen, v in distinct:
            if r is seen or np.array_equal(r, seen):
                out.append(v)
                break
        else:
            distinct.append((r, frame_vertices(body, r)))
            out.append(distinct[-1][1])
    return jnp.stack(out)


class Lockstep(NamedTuple):
    """``K`` models mid-training, stacked on a leading axis (:func:`start_lockstep`):
    what :func:`train_steps` reads and returns, and what it needs besides."""

    params: object
    opt_state: object
    rest: object
    graphdef: object
    tx: object
    motions: Motions
    rows: jax.Array  # [K, F, 25, 6]
    targets: jax.Array  # [K, F, N, 3]
    keys: jax.Array  # [K] training keys
    weights: jax.Array  # [K, 2]

    def advance(self, body: MotionBody, first: int, steps: int, config: TrainConfig,
                num_classes: int) -> tuple[Lockstep, dict]:  # fmt: skip
        """Steps ``first … first + steps - 1``: ``(state, {term: [steps, K]})``."""
        params, opt_state, terms = train_steps(
            self.params, self.opt_state, self.rest, self.motions, self.rows, body, self.keys,
            self.weights, self.targets, first, graphdef=self.graphdef, tx=self.tx,
            config=sampling(config), num_classes=num_classes, steps=steps,
        )  # fmt: skip
        return self._replace(params=params, opt_state=opt_state), terms

    def take(self, index) -> Lockstep:
        """The models at ``index`` alone (a smaller lockstep: one more compile)."""
        index = jnp.asarray(index, jnp.int32)
        pick = lambda tree: jax.tree.map(lambda a: a[index], tree)  # noqa: E731
        return self._replace(params=pick(self.params), opt_state=pick(self.opt_state),
                             rows=self.rows[index], targets=self.targets[index],
                             keys=self.keys[index], weights=self.weights[index])  # fmt: skip

    def learning_rates(self) -> np.ndarray:
        """``[K]`` each model's current learning rate."""
        return np.asarray(self.opt_state.hyperparams["learning_rate"], np.float64)

    def scale_learning_rate(self, index: int, factor: float) -> Lockstep:
        """Model ``index``'s learning rate times ``factor`` (the others unchanged)."""
        hp = dict(self.opt_state.hyperparams)
        hp["learning_rate"] = hp["learning_rate"].at[index].multiply(factor)
        return self._replace(opt_state=self.opt_state._replace(hyperparams=hp))

    def models(self) -> list[M.Actor]:
        params = jax.device_get(self.params)
        k = len(self.keys)
        return [nnx.merge(self.graphdef, jax.tree.map(lambda a, i=i: jnp.asarray(a[i]), params),
                          self.rest) for i in range(k)]  # fmt: skip


def start_lockstep(motions, body: MotionBody, model_config: M.ActorConfig, keys, *,
                   config: TrainConfig, weights=None) -> Lockstep:  # fmt: skip
    """``K`` freshly initialised models and their optimiser, one per key, checked (see
    :func:`train_actors` for the arguments)."""
    keys = list(keys) if not isinstance(keys, jax.Array) or keys.ndim else [keys]
    if not keys:
        raise ValueError("keys: expected at least one jax.random.key, got none")
    for i, k in enumerate(keys):
        _check_key(k, f"keys[{i}]")
    if not isinstance(motions, (Motions, list, tuple)):
        raise TypeError(f"motions: expected Motions or a list of Motions, got "
                        f"{type(motions).__name__}")  # fmt: skip
    motions, rows = _stacked_rows(motions, len(keys))
    w = _check_weights(np.ones((len(keys), 2)) if weights is None else weights)
    if len(w) != len(keys):
        raise ValueError(f"weights: expected {len(keys)} rows (one per key), got {len(w)}")
    if config.max_frames > model_config.max_frames:
        raise ValueError(f"config.max_frames: expected <= the model's max_frames="
                         f"{model_config.max_frames}, got {config.max_frames}")  # fmt: skip
    n_dev = len(jax.local_devices())
    if config.batch_size % n_dev:
        raise ValueError(f"config.batch_size: expected a multiple of the {n_dev} local devices, "
                         f"got {config.batch_size}")  # fmt: skip
    labels = np.asarray(motions.labels)
    missing = sorted(set(range(model_config.num_classes)) - set(labels.tolist()))
    if missing:
        raise ValueError(f"motions: every class needs a clip; classes {missing} have none")
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    splits = [jax.random.split(k) for k in keys]
    models = [init_actor(model_config, k_init) for k_init, _ in splits]
    graphdef, _, rest = nnx.split(models[0], nnx.Param, ...)
    params = jax.tree.map(
        lambda *a: jnp.stack(a), *[nnx.split(m, nnx.Param, ...)[1] for m in models]
    )
    tx = make_optimizer(config)
    # replicated from the start, as the step returns them: one compile, not two
    replicated = NamedSharding(mesh(), P())
    params = jax.device_put(params, replicated)
    opt_state = jax.device_put(jax.vmap(tx.init)(params), replicated)
    return Lockstep(params, opt_state, rest, graphdef, tx, motions, rows,
                    stacked_targets(body, rows), jnp.stack([k for _, k in splits]),
                    jnp.asarray(w))  # fmt: skip


def train_actors(motions, body: MotionBody, model_config: M.ActorConfig, keys, *,
                 config: TrainConfig = TrainConfig(), weights=None,
                 progress: bool | str = False) -> tuple[list[M.Actor], dict]:  # fmt: skip
    """Train ``K`` ACTOR models at once, one per key, for ``config.steps`` (no validation:
    :func:`~actionkit.actor.fit.fit_actors` trains to a criterion).

    Args:
      motions: a training split (:class:`Motions`) every model learns from, or ``K`` of
        them over the same clips (e.g. the true poses and each estimator's), one per model.
      keys: ``K`` ``jax.random.key`` s (a list or a ``[K]`` key array); model ``k`` is
        initialised and trained from ``keys[k]`` alone (its random draws do not depend on
        the other keys).
      weights: ``[K, 2]`` rows ``(λ_P, λ_V)``; default all ones.
      progress: a tqdm bar (a string names it).

    Returns:
      ``(models, history)``: ``K`` models and ``history[term]`` ``[K, steps]``.
    """
    state = start_lockstep(motions, body, model_config, keys, config=config, weights=weights)
    history: dict[str, list] = {}
    chunk = _chunk(config.steps)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        desc = progress if isinstance(progress, str) else "ACTOR"
        bar = tqdm(total=config.steps, desc=desc, unit="step", leave=False)
    for first in range(0, config.steps, chunk):
        state, terms = state.advance(body, first, chunk, config, model_config.num_classes)
        for k, v in terms.items():
            history.setdefault(k, []).append(v)
        if bar is not None:
            bar.update(chunk)
    if bar is not None:
        bar.close()
    history = {k: np.asarray(jnp.concatenate(v).T) for k, v in history.items()}
    return state.models(), history


def train_actor(motions: Motions, body: MotionBody, model_config: M.ActorConfig, key, *,
                config: TrainConfig = TrainConfig(), weights=(1.0, 1.0),
                progress: bool | str = False) -> tuple[M.Actor, dict]:  # fmt: skip
    """One model: :func:`train_actors` with one key. Returns ``(model, history)`` with
    ``history[term]`` ``[steps]``. Same key, same model."""
    _check_key(key)
    models, history = train_actors(motions, body, model_config, [key], config=config,
                                   weights=[weights], progress=progress)  # fmt: skip
    return models[0], {k: v[0] for k, v in history.items()}


# --- sampling -----------------------------------------------------------------------------


@functools.partial(jax.jit, static_argnames=("graphdef", "frames"))
def _generate(graphdef, state, y, lengths, keys, *, frames: int):
    model = nnx.merge(graphdef, state, copy=True)
    z = jax.vmap(lambda k: jax.random.normal(k, (model.config.latent,), jnp.float32))(keys)
    return model.decoder(z, y, M.lengths_mask(lengths, frames), None)


def generate(model: M.Actor, labels, lengths, key, *, frames: int | None = None,
             chunk: int = 256) -> np.ndarray:  # fmt: skip
    """Sample one motion per label: ``labels [n]``, ``lengths [n]`` (or one int) ->
    ``[n, frames, 25, 6]`` NumPy rows, zeros past each length. ``frames`` (default: the
    longest length) must not exceed the model's ``max_frames``. Sample ``i`` draws its
    ``z`` from ``fold_in(key, i)``: it does not depend on how many are drawn with it."""
    _check_key(key)
    labels = np.asarray(labels)
    if labels.ndim != 1 or labels.dtype.kind not in "iu":
        raise ValueError(f"labels: expected [n] ints, got {labels.dtype} {labels.shape}")
    c = model.config.num_classes
    if len(labels) and (labels.min() < 0 or labels.max() >= c):
        raise ValueError(
            f"labels: expected classes in [0, {c}), got {labels.min()}..{labels.max()}"
        )
    lengths = np.broadcast_to(np.asarray(lengths), labels.shape).astype(np.int32)
    frames = int(lengths.max(initial=1)) if frames is None else int(frames)
    if (lengths < 1).any() or lengths.max(initial=1) > frames or frames > model.config.max_frames:
        raise ValueError(f"lengths: expected 1..{min(frames, model.config.max_frames)} frames "
                         f"(the model's max_frames={model.config.max_frames}), got "
                         f"{lengths.min(initial=0)}..{lengths.max(initial=0)}")  # fmt: skip
    graphdef, state = nnx.split(model)
    chunk = max(1, min(chunk, len(labels)))
    out = []
    for s in range(0, len(labels), chunk):
        n = min(chunk, len(labels) - s)
        y, ln = np.zeros(chunk, np.int32), np.ones(chunk, np.int32)
        y[:n], ln[:n] = labels[s : s + n], lengths[s : s + n]
        keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(s, s + chunk))
        x = _generate(graphdef, state, jnp.asarray(y), jnp.asarray(ln), keys, frames=frames)
        out.append(np.asarray(x)[:n])
    return np.concatenate(out) if out else np.zeros((0, frames, 25, 6), np.float32)


# the files, in their own module (out of every fingerprint), under their old names too
from .files import actor_from_arrays, actor_to_arrays, load_actor, save_actor  # noqa: E402, F401
