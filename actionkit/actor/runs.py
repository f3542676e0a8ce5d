"""What a trained ACTOR model's numbers depend on: the evaluator, the validation that
stops training, and the cached training of one seed's models.

Kept apart from :mod:`actionkit.actor.experiments` (the presets, the scoring and the
tables) so that a trained model's cache entry hashes only the code that shaped it: the
tables can change without retraining anything.

- :func:`evaluator`: one dataset's frozen recogniser and the real features FID compares
  against (fixed crops of the training, test and validation splits).
- :func:`validator`: the criterion :func:`~actionkit.actor.fit.fit_actors` stops on, FID
  of samples drawn with validation keys against the validation split's crops, and the
  diagnostics beside it (:data:`VALIDATION_CURVES`).
- :func:`trained`: one seed's models, in lockstep, to that criterion (cached).

``config`` arguments are :class:`~actionkit.actor.experiments.ExperimentConfig` s.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from ..body import kinematics
from ..motion.splits import ACTOR_FRAMES
from . import body as body_module
from . import data, rows
from . import evaluate as E
from . import model as M
from . import train as T
from .body import MotionBody, to_joints
from .data import Motions, eval_crops

if TYPE_CHECKING:
    from .experiments import ExperimentConfig

EVAL_FRAMES = ACTOR_FRAMES  # 60
REFERENCE_SPLITS = ("train", "test", "validation")  # the evaluator's fixed real crops
DURATIONS = (40, 60, 80, 100)  # the generation figure's lengths


def train_config(config: ExperimentConfig, dataset: str) -> T.TrainConfig:
    """How ``dataset``'s models train: ``config.train``'s preset, with the steps of
    ``config.dataset_steps`` where it names the dataset."""
    tc = T.TRAIN_PRESETS[config.train]
    steps = dict(config.dataset_steps).get(dataset)
    return tc if steps is None else dataclasses.replace(tc, steps=steps)


# --- joints and the evaluator ------------------------------------------------------------


@jax.jit
def _joints(body: MotionBody, x):
    return to_joints(body, x)


def joints_of(body: MotionBody, x, chunk: int = 512) -> np.ndarray:
    """Rows ``[N, T, 25, 6]`` -> joints ``[N, T, 24, 3]`` (β = 0), NumPy, in chunks."""
    x = np.asarray(x, np.float32)
    if x.ndim != 4 or x.shape[2:] != (25, 6):
        raise ValueError(f"x: expected [N, T, 25, 6] rows, got {x.shape}")
    if not len(x):
        return np.zeros((0, x.shape[1], 24, 3), np.float32)
    return np.concatenate([np.asarray(_joints(body, jnp.asarray(x[s : s + chunk])))
                           for s in range(0, len(x), chunk)])  # fmt: skip


class Evaluator:
    """One dataset's frozen recogniser and the real features FID compares against.

    Attributes:
      recogniser: the trained :class:`~actionkit.actor.evaluate.Recogniser`.
      train_features, test_features, validation_features: ``[n, 30]`` features of fixed
        real crops of the training, test and validation splits (the last only for the
        stopping criterion, :func:`validator`).
      num_classes: ``C``.
      settings: what it was trained from (its cache entry's config).
    """

    def __init__(self, recogniser, train_features, test_features, body: MotionBody,
                 settings: Mapping | None = None, *, validation_features=None):  # fmt: skip
        self.settings = dict(settings or {})  # what it was trained from (its cache config)
        self.validation_features = (None if validation_features is None
                                    else np.asarray(validation_features))  # fmt: skip
        self.recogniser = recogniser
        self.train_features = np.asarray(train_features)
        self.test_features = np.asarray(test_features)
        self.body = body
        self.num_classes = recogniser.config.num_classes

    def features(self, x):
        """Rows ``[N, 60, 25, 6]`` -> ``(features [N, 30], logits [N, C])``."""
        return E.features_and_logits(self.recogniser, joints_of(self.body, x))

    def score(self, x, y, key) -> dict:
        """The five scores (:data:`~actionkit.actor.evaluate.SCORES`) of motions ``x`` meant
        to be of classes ``y``."""
        f, lg = self.features(x)
        return E.score_set(f, lg, y, self.num_classes, key, train_features=self.train_features,
                           test_features=self.test_features)  # fmt: skip


def _recogniser_build(config: dict):
    return E.Recogniser(E.RecogniserConfig(**config), rngs=nnx.Rngs(0))


RECOGNISER_FORMAT = "actionkit-actor-recogniser-v1"


def evaluator(dataset: str, true: Mapping[str, Motions], body: MotionBody, config: ExperimentConfig,
              cache=None, *, progress: bool = False) -> Evaluator:  # fmt: skip
    """The evaluator of ``dataset`` (cached): trained on ``recogniser_per_class`` random
    60-frame crops per class of the true training motions (key ``jax.random.key(0)``)."""
    from .. import cache as cache_module
    from ..nnx_files import module_from_arrays, module_to_arrays

    cache = cache if cache is not None else cache_module.Cache()
    c = int(np.max(np.asarray(true["train"].labels))) + 1
    settings = {"dataset": dataset, "classes": c, "frames": EVAL_FRAMES,
                "per_class": config.recogniser_per_class, "steps": config.recogniser_steps,
                "reference": config.reference_per_class,
                "data": [int(np.asarray(true[s].rows).shape[0]) for s in REFERENCE_SPLITS]}

    def compute():
        k_train, k_rec, k_ref_train, k_ref_test = jax.random.split(jax.random.key(0), 4)
        k_ref_val = jax.random.fold_in(jax.random.key(0), 1)
        x, y = eval_crops(true["train"], k_train, config.recogniser_per_class, EVAL_FRAMES, c)
        rec = E.train_recogniser(joints_of(body, x), y, c, k_rec,
                                 training=E.RecogniserTraining(steps=config.recogniser_steps),
                                 progress=progress)  # fmt: skip
        refs = {}
        for split, k in (("train", k_ref_train), ("test", k_ref_test),
                         ("validation", k_ref_val)):  # fmt: skip
            xr, _ = eval_crops(true[split], k, config.reference_per_class, EVAL_FRAMES, c)
            refs[split] = E.features_and_logits(rec, joints_of(body, xr))[0]
        arrays = module_to_arrays(rec, format=RECOGNISER_FORMAT,
                                  config=dataclasses.asdict(rec.config))  # fmt: skip
        return {
            "recogniser": arrays,
            "train_features": refs["train"],
            "test_features": refs["test"],
            "validation_features": refs["validation"],
        }

    value = cache.get_or_compute(f"actor_evaluator_{dataset}", settings, compute,
                                 code=[E, data, body_module, kinematics, rows,
                                       __name__])  # fmt: skip
    rec = module_from_arrays(value["recogniser"], format=RECOGNISER_FORMAT,
                             build=_recogniser_build, where=f"{dataset} evaluator")[0]  # fmt: skip
    return Evaluator(rec, value["train_features"], value["test_features"], body, settings,
                     validation_features=value["validation_features"])  # fmt: skip


# --- validation ---------------------------------------------------------------------------

VALIDATION_KEY = 30_000  # + seed: the validation draws; scoring uses 10_000 + s and 20_000 + s
VALIDATION_CURVES = {
    "criterion": "the stopping criterion: FID of per_class samples per class (drawn with "
                 "the validation key, the same at every validation) against fixed real "
                 "crops of the validation split",
    "accuracy": "the evaluator's accuracy on those samples",
    "reconstruction_mu": "L_P of fixed validation crops decoded from their posterior mean",
    "accuracy_mu": "the evaluator's accuracy on those reconstructions",
    "accuracy_z0": "the evaluator's accuracy on z = 0 decoded with each crop's label",
    "mu_spread": "posterior-mean spread: std over the fixed crops of μ, mean over dimensions",
}


@functools.partial(jax.jit, static_argnames=("graphdef",))
def _from_mu_and_zero(graphdef, state, x, y):
    model = nnx.merge(graphdef, state, copy=True)
    mask = jnp.ones(x.shape[:2], bool)
    xhat, mu, _ = model(x, mask, y, None)
    return xhat, mu, model.decoder(jnp.zeros_like(mu), y, mask, None)


def validator(ev: Evaluator, validation: Motions, seed: int, config: ExperimentConfig):
    """The ``validate`` of :func:`~actionkit.actor.fit.fit_actors` for one seed's models:
    ``models -> {name: [len(models)]}`` for the names of :data:`VALIDATION_CURVES`. No test
    data and no scoring key: its samples are drawn from ``VALIDATION_KEY + seed``, its
    real crops are the validation split's (true poses)."""
    c = ev.num_classes
    if ev.validation_features is None:
        raise ValueError("ev: expected an evaluator with validation_features (evaluator())")
    k_gen, k_crop = jax.random.split(jax.random.key(VALIDATION_KEY + seed))
    labels = np.repeat(np.arange(c, dtype=np.int32), config.per_class)
    x_real, y_real = eval_crops(validation, k_crop, config.per_class, EVAL_FRAMES, c)

    def validate(models) -> dict:
        out: dict[str, list] = {name: [] for name in VALIDATION_CURVES}
        for model in models:
            f, lg = ev.features(T.generate(model, labels, EVAL_FRAMES, k_gen))
            out["criterion"].append(E.fid(f, ev.validation_features))
            out["accuracy"].append(E.accuracy(lg, labels, c))
            graphdef, state = nnx.split(model)
            xhat, mu, zero = map(np.asarray, _from_mu_and_zero(graphdef, state,
                                                               jnp.asarray(x_real),
                                                               jnp.asarray(y_real)))  # fmt: skip
            out["reconstruction_mu"].append(float(np.mean((xhat - x_real) ** 2)))
            out["accuracy_mu"].append(E.accuracy(ev.features(xhat)[1], y_real, c))
            out["accuracy_z0"].append(E.accuracy(ev.features(zero)[1], y_real, c))
            out["mu_spread"].append(float(np.mean(np.std(mu, axis=0))))
        return {name: np.asarray(v, np.float64) for name, v in out.items()}

    return validate


# --- training groups --------------------------------------------------------------------


def _model_config(config: ExperimentConfig, num_classes: int) -> M.ActorConfig:
    return M.preset_config(config.model, num_classes, max(DURATIONS))


def trained(dataset: str, train_splits: Mapping[str, Motions], body: MotionBody, group, seed: int,
            config: ExperimentConfig, ev: Evaluator, validation: Motions, cache=None, *,
            progress: bool = False, with_fit: bool = False):  # fmt: skip
    """ACTOR models of one seed, one per ``(source, (λ_P, λ_V))`` of ``group``, trained
    together in lockstep to :func:`validator`'s criterion on the true ``validation`` split
    (cached); ``train_splits[source]`` is each source's training split (the same clips).
    Every model starts from ``jax.random.key(seed)``: the same initial weights and batches
    in every cell. Returns
    ``{(source, cell): model}``, with ``with_fit`` also the run's record: ``{"history":
    {term: [K] arrays}, "curves": [K] dicts, "steps", "best_step", "converged": [K]}``."""
    from .. import cache as cache_module
    from . import fit as fit_module

    cache = cache if cache is not None else cache_module.Cache()
    group = [(str(src), tuple(float(w) for w in c)) for src, c in group]
    true = train_splits[group[0][0]]
    num_classes = int(np.max(np.asarray(true.labels))) + 1
    mc = _model_config(config, num_classes)
    tc = train_config(config, dataset)
    settings = {"dataset": dataset, "seed": seed, "group": [[s, list(c)] for s, c in group],
                "model": dataclasses.asdict(mc), "train": dataclasses.asdict(tc),
                "estimator": config.estimator if any(s != "true" for s, _ in group) else None,
                "data": int(np.asarray(true.rows).shape[0]),
                "vertices": int(body.vertices.shape[0]),
                # what the criterion reads: the evaluator and the validation draws
                "validation": {"key": VALIDATION_KEY + seed, "per_class": config.per_class,
                               "data": int(np.asarray(validation.rows).shape[0]),
                               "evaluator": ev.settings}}  # fmt: skip

    def compute():
        desc = f"ACTOR {dataset}, seed {seed} ({len(group)} models in lockstep)"
        fit = fit_module.fit_actors(
            [train_splits[s] for s, _ in group], body, mc, [jax.random.key(seed)] * len(group),
            config=tc, validate=validator(ev, validation, seed, config),
            weights=[c for _, c in group], progress=desc if progress else False,
        )  # fmt: skip
        return {
            "models": [T.actor_to_arrays(m) for m in fit.models],
            "history": {k: [np.asarray(v) for v in hs] for k, hs in fit.history.items()},
            "curves": fit.curves,
            "steps": np.asarray(fit.steps, np.int64),
            "best_step": np.asarray(fit.best_step, np.int64),
            "converged": (np.full(len(group), -1, np.int64) if fit.converged is None
                          else np.asarray(fit.converged, np.int64)),  # fmt: skip
        }

    value = cache.get_or_compute(f"actor_models_{dataset}", settings, compute,
                                 code=[T, fit_module, M, E, data, rows, body_module,
                                       kinematics, __name__])  # fmt: skip
    models = {member: T.actor_from_arrays(a, where=f"{dataset} seed {seed} {member}")
              for member, a in zip(group, value["models"])}  # fmt: skip
    if not with_fit:
        return models
    return models, {k: value[k] for k in ("history", "curves", "steps", "best_step", "converged")}
