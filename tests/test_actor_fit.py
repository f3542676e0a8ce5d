"""Training ACTOR to a validation criterion (``actionkit.actor.fit``)."""

from __future__ import annotations

import actor_toys
import jax
import numpy as np
import pytest

from actionkit.actor import fit as F
from actionkit.actor import model as M
from actionkit.actor import train as T

C = actor_toys.C


@pytest.fixture(scope="module")
def config():
    return actor_toys.config()


@pytest.fixture(scope="module")
def body():
    return actor_toys.body()


@pytest.fixture(scope="module")
def motions():
    return actor_toys.motions()


def _tc(**kw):
    return T.TrainConfig(**{"steps": 8, "batch_size": 4, "min_frames": 10, "max_frames": 24,
                            "eval_every": 2, **kw})  # fmt: skip


def test_should_stop_needs_patience_validations_without_a_gain():
    kw = dict(patience=2, min_improvement=0.1)
    assert not F.should_stop([5.0, 4.0], **kw)  # too few validations
    assert not F.should_stop([5.0, 4.0, 3.5], **kw)  # 3.5 < 4.0 * 0.9
    assert F.should_stop([5.0, 4.0, 3.9, 3.8], **kw)  # two without a 10 % gain on 4.0
    assert not F.should_stop([5.0, 4.0, 3.9, 3.5], **kw)  # 3.5 clears 3.6
    assert F.should_stop([1.0, 2.0, 3.0], patience=2, min_improvement=0.0)


def _scripted(values):
    """A validate whose criterion for model k at its n-th validation is values[k][n]."""
    calls = []

    def validate(models):
        calls.append(len(models))
        n = len(calls) - 1
        active = [k for k in range(len(values)) if len(values[k]) > n][: len(models)]
        return {"criterion": [values[k][n] for k in active], "seen": [float(k) for k in active]}

    return validate, calls


def test_models_stop_on_their_own_criterion_and_keep_their_best(motions, body, config):
    # model 0 stops after its 3rd validation (best at the 1st); model 1 runs to the cap
    values = [[1.0, 2.0, 3.0], [4.0, 3.0, 2.0, 1.0]]
    validate, calls = _scripted(values)
    keys = [jax.random.key(1), jax.random.key(2)]
    fit = F.fit_actors(motions, body, config, keys,
                       config=_tc(early_stop=True, patience=2, lr_drops=0),
                       validate=validate)  # fmt: skip
    assert calls == [2, 2, 2, 1]  # model 0 left the lockstep after the 3rd validation
    assert fit.steps.tolist() == [6, 8]
    assert fit.best_step.tolist() == [2, 8]
    assert fit.converged.tolist() == [True, False]
    assert fit.curves[0]["step"].tolist() == [2, 4, 6]
    assert fit.curves[1]["seen"].tolist() == [1.0] * 4  # model 1's numbers stay its own
    assert len(fit.history["loss"][0]) == 6 and len(fit.history["loss"][1]) == 8
    assert np.all(fit.curves[0]["kl_per_sample"] > 0)

    # the kept model is the one of step 2: the same as a 2-step run from the same key
    two, _ = T.train_actors(motions, body, config, keys[:1], config=_tc(steps=2))
    y = np.arange(4) % C
    mask = M.lengths_mask(np.full(4, 8), 8)
    a = fit.models[0].generate(y, mask, jax.random.key(5))
    b = two[0].generate(y, mask, jax.random.key(5))
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-5)
    # model 1 trained on alone after model 0 left: as if it had trained alone throughout
    alone, hist = T.train_actors(motions, body, config, keys[1:], config=_tc())
    np.testing.assert_allclose(fit.history["loss"][1], hist["loss"][0], rtol=1e-4)


def test_a_plateau_drops_the_learning_rate_before_it_stops(motions, body, config):
    # fires after the 3rd validation: the rate drops; 0.5 is a new best; fires again after
    # two more without a gain (the count starts at the drop): stopped at step 12 of 20
    values = [[1.0, 2.0, 3.0, 0.5, 0.6, 0.7]]
    validate, calls = _scripted(values)
    tc = _tc(steps=20, early_stop=True, patience=2, lr_drops=1, drop_factor=0.1)
    fit = F.fit_actors(motions, body, config, [jax.random.key(4)], config=tc, validate=validate)
    assert len(calls) == 6 and fit.steps.tolist() == [12] and fit.converged.tolist() == [True]
    assert fit.best_step.tolist() == [8]
    lr = tc.learning_rate
    np.testing.assert_allclose(fit.curves[0]["learning_rate"], [lr] * 3 + [0.1 * lr] * 3,
                               rtol=1e-6)  # fmt: skip


def test_without_early_stop_every_model_trains_to_the_end(motions, body, config):
    validate, calls = _scripted([[1.0, 2.0, 3.0, 4.0]])
    fit = F.fit_actors(motions, body, config, [jax.random.key(3)], config=_tc(patience=1),
                       validate=validate)  # fmt: skip
    assert calls == [1, 1, 1, 1] and fit.converged is None
    assert fit.steps.tolist() == [8] and fit.best_step.tolist() == [8]


def test_fit_refuses_a_validate_without_a_criterion(motions, body, config):
    with pytest.raises(ValueError, match="criterion"):
        F.fit_actors(motions, body, config, [jax.random.key(3)], config=_tc(steps=2),
                     validate=lambda models: {"fid": [0.0] * len(models)})  # fmt: skip


def test_train_config_checks_its_stopping_fields():
    with pytest.raises(ValueError, match="eval_every"):
        T.TrainConfig(steps=10, eval_every=3, early_stop=True)
    with pytest.raises(ValueError, match="min_improvement"):
        T.TrainConfig(min_improvement=1.5)
    with pytest.raises(ValueError, match="patience"):
        T.TrainConfig(patience=0)
    with pytest.raises(ValueError, match="lr_drops"):
        T.TrainConfig(lr_drops=-1)
    with pytest.raises(ValueError, match="drop_factor"):
        T.TrainConfig(drop_factor=1.0)
