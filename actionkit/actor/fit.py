"""Training ACTOR to a validation criterion, with learning curves.

:func:`fit_actors` trains ``K`` models in lockstep (:class:`~actionkit.actor.train.Lockstep`)
and every :attr:`~actionkit.actor.train.TrainConfig.eval_every` steps hands the models to
a ``validate`` callable (the chapter's: :func:`actionkit.actor.runs.validator`),
which returns one number per model and name; its ``"criterion"`` (lower is better) decides.

With ``early_stop`` each model keeps the parameters of its best validation; once
``patience`` validations in a row have not lowered its best by ``min_improvement``
(relative, :func:`should_stop`) its learning rate drops by ``drop_factor`` (the first
``lr_drops`` times: at a constant rate AdamW's validation FID swings by 2-4x between
validations, measured on the synthetic data) and the count starts again; the next time it
stops. A stopped model leaves the lockstep (the rest run on as a smaller one, one more
compile), so it costs nothing more. ``steps`` is the cap: a model
still improving there has not converged. Without ``early_stop`` every model trains
``steps`` and keeps its last parameters (``tiny``, nbval), still with its curves.

Each model's curves (:data:`CURVES`) have one point per validation: the training terms
averaged over the steps since the previous one, and whatever ``validate`` measured.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from . import model as M
from .body import MotionBody
from .train import TrainConfig, _chunk, start_lockstep

CURVES = {
    "step": "optimiser steps taken at the validation",
    "loss": "training loss (λ_P L_P + λ_V L_V + λ_KL L_KL), mean of the steps since the last",
    "reconstruction": "training L_P, the same mean",
    "vertices": "training L_V (m²), the same mean",
    "kl_per_sample": "training KL(q(z | x, y) || N(0, I)) per crop (nats), the same mean",
    "learning_rate": "AdamW's learning rate over those steps",
}


class Fit(NamedTuple):
    """What :func:`fit_actors` returns; per-model entries are in key order.

    Attributes:
      models: the ``K`` models (each its best validated parameters with ``early_stop``).
      history: ``{term: [K] arrays}``, each model's per-step training terms (as long as it
        trained).
      curves: ``K`` dicts ``{name: [points]}`` (:data:`CURVES` and ``validate``'s names).
      steps: ``[K]`` steps each model trained.
      best_step: ``[K]`` the step of the kept parameters.
      converged: ``[K]`` bools: the criterion stopped it before the cap (``None`` without
        ``early_stop``).
    """

    models: list
    history: dict
    curves: list
    steps: np.ndarray
    best_step: np.ndarray
    converged: np.ndarray | None


def should_stop(values, *, patience: int, min_improvement: float) -> bool:
    """``values``: one model's criterion per validation, lower is better. True once the
    last ``patience`` of them have not gone below the best before them by a relative
    ``min_improvement``."""
    v = np.asarray(values, np.float64)
    if len(v) <= patience:
        return False
    before = np.min(v[:-patience])
    return bool(np.min(v[-patience:]) > before * (1.0 - min_improvement))


def fit_actors(motions, body: MotionBody, model_config: M.ActorConfig, keys, *,
               config: TrainConfig, validate: Callable[[list], Mapping], weights=None,
               progress: bool | str = False) -> Fit:  # fmt: skip
    """Train ``K`` models (arguments as :func:`~actionkit.actor.train.train_actors`) to
    ``validate``'s criterion: ``validate(models) -> {name: [len(models)] numbers}`` with a
    ``"criterion"`` entry, lower is better; models are passed in key order, those still
    training only."""
    state = start_lockstep(motions, body, model_config, keys, config=config, weights=weights)
    k = len(state.keys)
    every = min(config.eval_every, config.steps)
    chunk = _chunk(math.gcd(every, config.steps))
    active = list(range(k))  # the models still in the lockstep, in its order
    history: list[dict[str, list]] = [{} for _ in range(k)]
    curves: list[dict[str, list]] = [{} for _ in range(k)]
    best = [None] * k  # (criterion, step, model) of each model's best validation
    stopped = [None] * k
    drops = [0] * k
    phase = [0] * k  # the validation at which each model's current learning rate began
    bar = None
    if progress:
        from tqdm.auto import tqdm

        desc = progress if isinstance(progress, str) else "ACTOR"
        bar = tqdm(total=config.steps, desc=desc, unit="step", leave=False)
    step = 0
    while active and step < config.steps:
        block = min(every, config.steps - step)
        terms_block: dict[str, list] = {}
        for first in range(step, step + block, chunk):
            state, terms = state.advance(body, first, chunk, config, model_config.num_classes)
            for name, v in terms.items():
                terms_block.setdefault(name, []).append(np.asarray(v))
            if bar is not None:
                bar.update(chunk)
        step += block
        terms_block = {n: np.concatenate(v) for n, v in terms_block.items()}  # [block, K']
        models = state.models()
        rates = state.learning_rates()
        measured = {n: np.asarray(v, np.float64) for n, v in validate(models).items()}
        if "criterion" not in measured:
            raise ValueError(f"validate: expected a 'criterion' entry, got {sorted(measured)}")
        for j, i in enumerate(active):
            for name, v in terms_block.items():
                history[i].setdefault(name, []).append(v[:, j])
            c = curves[i]
            c.setdefault("step", []).append(step)
            for name in ("loss", "reconstruction", "vertices"):
                c.setdefault(name, []).append(float(np.mean(terms_block[name][:, j])))
            kl = float(np.mean(terms_block["kl"][:, j])) / config.batch_size
            c.setdefault("kl_per_sample", []).append(kl)
            c.setdefault("learning_rate", []).append(float(rates[j]))
            for name, v in measured.items():
                c.setdefault(name, []).append(float(v[j]))
            value = float(measured["criterion"][j])
            if best[i] is None or value < best[i][0] or not config.early_stop:
                best[i] = (value, step, models[j])
        if config.early_stop:
            fired = [i for i in active
                     if len(curves[i]["criterion"]) - phase[i] >= config.patience
                     and should_stop(curves[i]["criterion"], patience=config.patience,
                                     min_improvement=config.min_improvement)]  # fmt: skip
            done = [i for i in fired if drops[i] >= config.lr_drops]
            for i in fired:
                if drops[i] < config.lr_drops:
                    drops[i] += 1
                    phase[i] = len(curves[i]["criterion"])
                    state = state.scale_learning_rate(active.index(i), config.drop_factor)
            for i in done:
                stopped[i] = step
            if done and len(done) < len(active):
                keep = [j for j, i in enumerate(active) if i not in done]
                state = state.take(keep)
                if bar is not None:
                    bar.set_postfix_str(f"{len(keep)} of {k} models still training")
            active = [i for i in active if i not in done]
    if bar is not None:
        bar.close()
    steps = np.array([stopped[i] if stopped[i] is not None else step for i in range(k)])
    return Fit(
        models=[b[2] for b in best],
        history={name: [np.concatenate(h[name]) for h in history] for name in history[0]},
        curves=[{n: np.asarray(v, np.float64) for n, v in c.items()} for c in curves],
        steps=steps,
        best_step=np.array([b[1] for b in best]),
        converged=np.array([s is not None for s in stopped]) if config.early_stop else None,
    )
