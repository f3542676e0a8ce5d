"""The refinement: its prior term is the prior's, it lowers its loss, it is deterministic,
batched equals one by one, and it beats the regressor it starts from on held-out clips."""

from types import SimpleNamespace

import jax
import numpy as np
import pytest
from numerics import assert_close, assert_near

import actionkit as ak
from actionkit.estimate import refine, regressor, train
from actionkit.estimate.prior import PriorConfig, fit_prior
from actionkit.estimate.results import score
from actionkit.memory import sources


@pytest.fixture(scope="module")
def body():
    return ak.load_body()


@pytest.fixture(scope="module")
def prior():
    poses = np.concatenate([c.pose for c in sources.training_clips("synthetic")])
    return fit_prior(poses, jax.random.key(0), PriorConfig.tiny())[0]


@pytest.fixture(scope="module")
def held_out():
    clips, plan = sources.dataset_clips("synthetic")
    val = [c for c in clips if plan.assignment[c.name] == "validation"]
    return val[::12][:3]


@pytest.fixture(scope="module")
def small_regressor(body):
    return train.train_regressor(sources.training_clips("synthetic"), jax.random.key(0), "test",
                                 model=body)[0]  # fmt: skip


def test_prior_term_is_the_priors_nll(prior):
    pose = np.asarray(prior.sample(jax.random.key(1), 5))
    got = refine._nll(refine._prior_factors(prior), pose)
    want = prior.nll(pose)
    assert_close(got, want, scale=float(np.abs(want).max()), ulps=512)


def test_geman_mcclure_is_bounded_and_quadratic_near_zero():
    e = np.array([0.0, 1e-6, 1.0, 1e6])
    rho = np.asarray(refine.geman_mcclure(e, 0.1))
    assert rho[0] == 0 and rho[-1] <= 0.01 and np.all(np.diff(rho) > 0)
    assert_near(rho[1], 1e-6, atol=1e-9, why="rho(e) = e - e^2 / sigma^2 + ...: off by 1e-10")


def test_rest_joint_basis_is_the_models_regressor(body):
    betas = np.linspace(-1, 1, body.num_betas).astype(np.float32)
    joints = refine.joints_of(np.zeros((1, 72), np.float32), betas, refine.rest_joint_basis(body),
                              tuple(body.parents))  # fmt: skip
    want = np.asarray(ak.smpl_forward(body, np.zeros(72, np.float32), betas).joints)
    assert_close(joints[0], want, scale=2.0, ulps=64)


def test_refinement_beats_the_regressor_it_starts_from(body, prior, held_out, small_regressor):
    ests = [regressor.estimate(small_regressor, c) for c in held_out]
    refined = refine.refine_many(body, prior, held_out, ests, batch=4)
    before = np.mean(
        [np.nanmean(score(body, e.pose, e.betas, c)[0]) for c, e in zip(held_out, ests)]
    )
    after = np.mean(
        [np.nanmean(score(body, r.pose, r.betas, c)[0]) for c, r in zip(held_out, refined)]
    )
    assert after < 0.9 * before, (before, after)
    for r in refined:
        assert r.history[-1] < r.history[0]
        assert np.all(r.betas == r.betas[0])  # one shape per clip


def test_deterministic_and_batched_equals_one_by_one(body, prior, held_out, small_regressor):
    clip = held_out[0]
    est = regressor.estimate(small_regressor, clip)
    config = refine.RefineConfig(steps=20)
    a = refine.refine(body, prior, clip, est, config)
    b = refine.refine(body, prior, clip, est, config)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    (c,) = refine.refine_many(body, prior, [clip], [est], config, batch=2)
    assert_close(c.pose, a.pose, scale=np.pi, ulps=4096)


def test_bad_inputs(body, prior, held_out):
    clip = held_out[0]
    no_2d = clip.__class__(**{**clip.__dict__, "keypoints2d": None, "visibility": None,
                              "camera": None})  # fmt: skip
    est = SimpleNamespace(pose=clip.pose, betas=np.zeros((clip.num_frames, 10)),
                          camera=np.ones((clip.num_frames, 3)))  # fmt: skip
    with pytest.raises(ValueError, match="no 2D keypoints"):
        refine.refine(body, prior, no_2d, est)
    short = SimpleNamespace(pose=clip.pose[:5], betas=est.betas, camera=est.camera)
    with pytest.raises(ValueError, match=r"estimate.pose: expected shape \[120, 72\]"):
        refine.refine(body, prior, clip, short)
    with pytest.raises(ValueError, match="one per clip"):
        refine.refine_many(body, prior, [clip], [])
    with pytest.raises(ValueError, match="RefineConfig.steps"):
        refine.RefineConfig(steps=0)
    with pytest.raises(ValueError, match="RefineConfig.pose_prior"):
        refine.RefineConfig(pose_prior=-1.0)
