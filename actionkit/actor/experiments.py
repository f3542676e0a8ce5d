"""ACTOR's experiments on the kit's two datasets: the loss-weight sweep (the seed's
Figure 2) and Real vs Real* (its Tables 1-2, with the truth the seed did not have).

Every number comes from one evaluator per dataset (:mod:`actionkit.actor.evaluate`),
trained once on crops of the *true* training motions, and every motion it reads is turned
into joints the same way: :func:`~actionkit.actor.body.to_joints` with β = 0, at
:data:`EVAL_FRAMES` = 60 frames (ACTOR's protocol).

- **The sweep**: ``(λ_P, λ_V)`` over :data:`CELLS` (the 3 × 3 grid of
  :data:`SWEEP_VALUES`), trained on true poses.
- **The sources**: ACTOR trained at ``(1, 1)`` on each source of
  :data:`~actionkit.actor.data.SOURCES` (the true model is the sweep's ``(1, 1)`` cell).
- **The Real rows**: crops of the real test motions scored as generated ones are;
  ``real`` reads the true poses, ``real*<source>`` the test motions as that estimator
  sees them (the seed's Real*).

A seed ``s`` trains every model of the seed together, in lockstep (:func:`members`: the
nine cells and the two estimated sources), each from ``jax.random.key(s)``: the same
initial weights and the same batches in every cell, a paired comparison. The
evaluation of seed ``s`` repeats :attr:`ExperimentConfig.repetitions` times (fresh samples,
fresh crops, fresh pairs). A record holds one seed's mean over its repetitions; the
tables give the mean over seeds and a 95 % Student-t interval over seeds, which covers
training *and* evaluation noise (a record's ``rep_ci95`` is the interval over its
repetitions alone). The reference instead prints 1.96 × the variance over repetitions.

Every trained group and every score is cached (arrays and JSON, no pickle).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import jax
import numpy as np

from . import evaluate as E
from . import model as M
from . import runs as R
from . import train as T
from .body import motion_body
from .data import SOURCES, Motions, eval_crops

# the evaluator, the validation and the cached training live in runs (a trained model's
# cache entry hashes that module, not this one); their names are part of this one's API
from .runs import (  # noqa: F401
    DURATIONS,
    EVAL_FRAMES,
    REFERENCE_SPLITS,
    VALIDATION_CURVES,
    VALIDATION_KEY,
    Evaluator,
    _model_config,
    evaluator,
    joints_of,
    train_config,
    trained,
    validator,
)

SWEEP_VALUES = (0.5, 1.0, 2.0)
CELLS = tuple((lp, lv) for lp in SWEEP_VALUES for lv in SWEEP_VALUES)
SWEEP_TABLE, SOURCES_TABLE = "actor_sweep", "actor_sources"


def cell_name(weights) -> str:
    """``(1.0, 0.5) -> "lp1_lv0.5"``: a sweep cell's method name in the records."""
    return f"lp{weights[0]:g}_lv{weights[1]:g}"


def source_name(source: str, real: bool) -> str:
    """The sources table's row names: ``real``, ``real*regressor``, ``actor``,
    ``actor*refinement``, ..."""
    base = "real" if real else "actor"
    return base if source == "true" else f"{base}*{source}"


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """The sizes of one run of the chapter's experiments.

    Attributes:
      model: the :data:`~actionkit.actor.model.PRESETS` entry ACTOR is built from.
      train: the :data:`~actionkit.actor.train.TRAIN_PRESETS` entry it trains with.
      dataset_steps: ``((dataset, steps), ...)``: datasets that train for other than the
        preset's steps (:func:`train_config`).
      seeds: training seeds (and evaluation seeds of the Real rows).
      sweep_seeds: how many of them train the sweep's eight cells off ``(1, 1)``
        (:func:`members`); ``None``: all. ``(1, 1)`` and the estimated sources train every
        seed.
      repetitions: evaluations per seed.
      per_class: motions generated (or real crops drawn) per class and repetition.
      reference_per_class: real crops per class whose features FID compares against
        (drawn once, from the training and from the test split).
      recogniser_per_class: real training crops per class the evaluator learns from.
      recogniser_steps: its Adam steps.
      estimator: the 2D-to-3D preset whose estimates are the estimated sources.
    """

    model: str = "default"
    train: str = "default"
    seeds: int = 3
    sweep_seeds: int | None = None
    repetitions: int = 20
    per_class: int = 30
    reference_per_class: int = 100
    recogniser_per_class: int = 200
    recogniser_steps: int = 1500
    estimator: str = "default"
    dataset_steps: tuple = ()

    def __post_init__(self):
        for pair in self.dataset_steps:
            ok = isinstance(pair, tuple) and len(pair) == 2 and isinstance(pair[0], str)
            if not ok or not isinstance(pair[1], int) or isinstance(pair[1], bool) or pair[1] < 1:
                raise ValueError(f"dataset_steps: expected (dataset, steps >= 1) pairs, got "
                                 f"{self.dataset_steps!r}")  # fmt: skip
        if self.model not in M.PRESETS:
            raise ValueError(f"model: expected one of {sorted(M.PRESETS)}, got {self.model!r}")
        if self.train not in T.TRAIN_PRESETS:
            raise ValueError(f"train: expected one of {sorted(T.TRAIN_PRESETS)}, got "
                             f"{self.train!r}")  # fmt: skip
        for name in ("seeds", "repetitions", "per_class", "reference_per_class",
                     "recogniser_per_class", "recogniser_steps"):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name}: expected a positive int, got {v!r}")
        n = self.sweep_seeds
        if n is not None and (not isinstance(n, int) or isinstance(n, bool)
                              or not 1 <= n <= self.seeds):  # fmt: skip
            raise ValueError(f"sweep_seeds: expected None or an int in 1..seeds={self.seeds}, "
                             f"got {n!r}")  # fmt: skip
        if self.per_class < 2:
            raise ValueError(f"per_class: expected >= 2 (multimodality pairs two motions of a "
                             f"class), got {self.per_class}")  # fmt: skip


PRESETS = {
    # nbval size: a notebook's sweep in a few minutes on two cores
    "tiny": ExperimentConfig(
        model="tiny",
        train="tiny",
        seeds=2,
        repetitions=3,
        per_class=10,
        reference_per_class=20,
        recogniser_per_class=60,
        recogniser_steps=300,
    ),  # fmt: skip
    # both datasets train to the validation criterion (TRAIN_PRESETS["default"]); the
    # eight cells off (1, 1) train 2 seeds of 3 (one seed's 11 models take ~50 min here)
    "default": ExperimentConfig(sweep_seeds=2),
    "full": ExperimentConfig(
        model="full",
        train="full",
        per_class=100,
        reference_per_class=300,
        recogniser_per_class=500,
        recogniser_steps=5000,
    ),  # fmt: skip
}


def _score_settings(config: ExperimentConfig, dataset: str) -> dict:
    # what decides a score: the config, with the dataset's own steps where they differ
    # from the preset's (so other datasets' cached scores do not depend on the override)
    out = {k: v for k, v in dataclasses.asdict(config).items() if k != "dataset_steps"}
    steps = dict(config.dataset_steps).get(dataset)
    return out if steps is None else {**out, "steps": steps}


def preset(name: str) -> ExperimentConfig:
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {name!r}")
    return PRESETS[name]


# --- training groups --------------------------------------------------------------------


def members(sources: bool = True, sweep: bool = True) -> tuple:
    """The models one seed trains, as ``(source, (λ_P, λ_V))``: the sweep's cells on the
    true poses (only ``(1, 1)`` unless ``sweep``), then ``(1, 1)`` on each estimated
    source when ``sources``."""
    out = [("true", c) for c in (CELLS if sweep else ((1.0, 1.0),))]
    if sources:
        out += [(s, (1.0, 1.0)) for s in SOURCES[1:]]
    return tuple(out)


def dataset_motions(dataset: str, config: ExperimentConfig, cache, *, sources: bool = True,
                    progress: bool = False):  # fmt: skip
    """``(classes, {source: {split: Motions}})``: the true poses, and with ``sources`` the
    estimated ones of ``config.estimator``."""
    from . import sources as sources_module

    if sources:
        return sources_module.cached_motions(dataset, cache, config.estimator, progress=progress)
    classes, true = sources_module.true_motions(dataset, cache)
    return classes, {"true": true}


def seed_members(config: ExperimentConfig, seed: int, sources: bool = True) -> tuple:
    """:func:`members` of seed ``seed``: the whole sweep for the first
    ``config.sweep_seeds`` seeds, ``(1, 1)`` alone (and the sources) after."""
    n = config.seeds if config.sweep_seeds is None else config.sweep_seeds
    return members(sources, sweep=seed < n)


def seed_models(dataset: str, seed: int, config: ExperimentConfig | str = "default", cache=None,
                *, sources: bool = True, progress: bool = False) -> dict:  # fmt: skip
    """One seed's models as :func:`run_dataset` trains them (read from the cache once it
    has run): ``{(source, (λ_P, λ_V)): model}``."""
    from ..body.makehuman.build import load_body

    config = preset(config) if isinstance(config, str) else config
    _, motions = dataset_motions(dataset, config, cache, sources=sources, progress=progress)
    body = motion_body(load_body())
    ev = evaluator(dataset, motions["true"], body, config, cache, progress=progress)
    return trained(dataset, {s: m["train"] for s, m in motions.items()}, body,
                   seed_members(config, seed, sources), seed, config, ev,
                   motions["true"]["validation"], cache, progress=progress)  # fmt: skip


# --- scoring ------------------------------------------------------------------------------


def score_generator(ev: Evaluator, model: M.Actor, key, config: ExperimentConfig) -> list[dict]:
    """``repetitions`` evaluations of ``model``: each generates ``per_class`` motions of
    every class at 60 frames and scores them. Returns one score dict per repetition."""
    c = ev.num_classes
    labels = np.repeat(np.arange(c, dtype=np.int32), config.per_class)
    out = []
    for r in range(config.repetitions):
        k_gen, k_score = jax.random.split(jax.random.fold_in(key, r))
        x = T.generate(model, labels, EVAL_FRAMES, k_gen)
        out.append(ev.score(x, labels, k_score))
    return out


def score_real(ev: Evaluator, motions: Motions, key, config: ExperimentConfig) -> list[dict]:
    """``repetitions`` evaluations of real test crops (``per_class`` random 60-frame crops
    of every class per repetition)."""
    out = []
    for r in range(config.repetitions):
        k_crop, k_score = jax.random.split(jax.random.fold_in(key, r))
        x, y = eval_crops(motions, k_crop, config.per_class, EVAL_FRAMES, ev.num_classes)
        out.append(ev.score(x, y, k_score))
    return out


def _records(scores: list[dict], *, table: str, method: str, dataset: str, seed: int,
             config_hash: str, **extra) -> list[dict]:  # fmt: skip
    from ..predict.tables import check_record, t_interval

    out = []
    for metric in E.SCORES:
        values = [s[metric] for s in scores]
        mean, ci, _, n = t_interval(values)
        out.append(check_record({
            "table": table, "method": method, "dataset": dataset, "seed": seed,
            "metric": metric, "horizon": EVAL_FRAMES, "dtw": False, "value": mean,
            "config_hash": config_hash, "repetitions": n,
            "rep_ci95": None if np.isnan(ci) else ci, **extra,
        }))  # fmt: skip
    return out


# --- a whole dataset ----------------------------------------------------------------------


def _run_meta(member, seed: int, fit: Mapping, j: int) -> dict:
    """One model's line in the tables' ``meta["runs"]``."""
    src, cell = member
    converged = int(np.asarray(fit["converged"])[j])
    return {"source": src, "cell": cell_name(cell), "seed": seed,
            "steps": int(np.asarray(fit["steps"])[j]),
            "best_step": int(np.asarray(fit["best_step"])[j]),
            "converged": None if converged < 0 else bool(converged)}  # fmt: skip


def curve_method(source: str, cell) -> str:
    """A model's name in the curves file: its sweep cell, or ``actor*<source>``."""
    return cell_name(cell) if source == "true" else source_name(source, False)


def _curves_run(member, seed: int, fit: Mapping, j: int) -> dict:
    """One model's run in :mod:`actionkit.curves`' layout (``best_epoch``: the 1-based
    validation whose parameters were kept)."""
    meta = _run_meta(member, seed, fit, j)
    c = {k: np.asarray(v, np.float64) for k, v in fit["curves"][j].items()}
    best = int(np.flatnonzero(c["step"] == meta["best_step"])[0]) + 1
    return {"method": curve_method(*member), "seed": seed, "steps": [meta["steps"]],
            "converged": meta["converged"], "best_epoch": best, "curves": c}  # fmt: skip


def _stopping_text(tc: T.TrainConfig) -> str:
    if not tc.early_stop:
        return f"fixed {tc.steps} steps, the last parameters kept"
    drops = (f"the learning rate drops {1 / tc.drop_factor:g}x after {tc.patience} validations "
             f"without a {100 * tc.min_improvement:g} % gain ({tc.lr_drops} time(s)), and the "
             f"model stops when {tc.patience} more pass without one") if tc.lr_drops else (
             f"stopped after {tc.patience} validations without a "
             f"{100 * tc.min_improvement:g} % gain")  # fmt: skip
    return (f"validated every {tc.eval_every} steps on the FID of samples drawn with "
            f"validation keys against fixed real crops of the validation split; {drops}; "
            f"the best validated parameters kept; cap {tc.steps} steps")


def run_dataset(
    dataset: str,
    config: ExperimentConfig | str = "default",
    cache=None,
    *,
    sources: bool = True,
    progress: bool = False,
) -> dict:
    """Train and score everything of ``dataset``: ``{"classes", "sweep": records,
    "sources": records, "meta"}`` (records in :mod:`actionkit.predict.tables`' schema).

    ``sources=False`` skips the estimated sources (and their Real* rows): no estimator
    runs, so this is the cheap path the notebooks take.
    """
    from .. import cache as cache_module
    from ..body.makehuman.build import load_body
    from ..predict.tables import config_hash

    config = preset(config) if isinstance(config, str) else config
    cache = cache if cache is not None else cache_module.Cache()
    body = motion_body(load_body())
    classes, motions = dataset_motions(dataset, config, cache, sources=sources, progress=progress)
    ev = evaluator(dataset, motions["true"], body, config, cache, progress=progress)
    h = config_hash(dataclasses.asdict(config))
    settings = {"dataset": dataset, "config": _score_settings(config, dataset)}

    def scored(name, fn):
        # a score list per (what, seed), cached as JSON-able numbers
        def compute():
            return {"scores": [{k: float(v) for k, v in s.items()} for s in fn()]}

        return cache.get_or_compute(f"actor_scores_{dataset}", {**settings, "what": name},
                                    compute, code=[E, T, M, R, __name__])["scores"]  # fmt: skip

    sweep_records, source_records, runs, curves = [], [], [], []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=config.seeds, desc=f"ACTOR experiments, {dataset}", unit="seed")
    splits = {src: m["train"] for src, m in motions.items()}
    for s in range(config.seeds):
        group = seed_members(config, s, sources)
        models, fit = trained(dataset, splits, body, group, s, config, ev,
                              motions["true"]["validation"], cache, progress=progress,
                              with_fit=True)  # fmt: skip
        runs += [_run_meta(member, s, fit, j) for j, member in enumerate(group)]
        curves += [_curves_run(member, s, fit, j) for j, member in enumerate(group)]
        for (src, cell), model in models.items():
            sc = scored(f"{src}/{cell_name(cell)}/{s}", lambda m=model, s=s: score_generator(
                ev, m, jax.random.key(20_000 + s), config))  # fmt: skip
            if src == "true":
                sweep_records += _records(sc, table=SWEEP_TABLE, method=cell_name(cell),
                                          dataset=dataset, seed=s, config_hash=h,
                                          lambda_p=cell[0], lambda_v=cell[1])  # fmt: skip
            if cell == (1.0, 1.0):
                source_records += _records(sc, table=SOURCES_TABLE,
                                           method=source_name(src, False), dataset=dataset,
                                           seed=s, config_hash=h, source=src)  # fmt: skip
        for src in motions:
            real = scored(f"real/{src}/{s}", lambda src=src, s=s: score_real(
                ev, motions[src]["test"], jax.random.key(10_000 + s), config))  # fmt: skip
            rec = _records(real, table=SOURCES_TABLE, method=source_name(src, True),
                           dataset=dataset, seed=s, config_hash=h, source=src)  # fmt: skip
            source_records += rec
            if src == "true":
                sweep_records += [{**r, "table": SWEEP_TABLE} for r in rec]
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    meta = {"dataset": dataset, "classes": list(classes), "config": dataclasses.asdict(config),
            "config_hash": h, "frames": EVAL_FRAMES,
            "generated_per_class": config.per_class, "real_per_class": config.per_class,
            "reference_per_class": config.reference_per_class,
            "seeds": config.seeds, "repetitions": config.repetitions,
            "sweep_seeds": config.seeds if config.sweep_seeds is None else config.sweep_seeds,
            "vertices": int(body.vertices.shape[0]),
            "model": dataclasses.asdict(_model_config(config, len(classes))),
            "train": dataclasses.asdict(train_config(config, dataset))}  # fmt: skip
    meta["runs"] = runs
    meta["stopping"] = _stopping_text(train_config(config, dataset))
    return {"classes": classes, "sweep": sweep_records, "sources": source_records, "meta": meta,
            "curves": curves}
