"""Shared test set-up: small random models, strict JAX settings."""

import dataclasses

import jax
import numpy as np
import pytest
from hypothesis import settings

# implicit rank broadcasting hides shape bugs; the library must not rely on it
jax.config.update("jax_numpy_rank_promotion", "raise")

# derandomized: the same examples on every run, so CI cannot turn red by chance
# (the database is off too: a clean clone must behave like this tree)
settings.register_profile("kit", max_examples=40, deadline=None, derandomize=True, database=None)
settings.load_profile("kit")


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_code():
    """Drop JAX's compiled executables after each test module. Each one holds a few memory
    maps; the whole suite in one process reached Linux's default limit of 65,530 (the
    compiler then crashes or reports "Cannot allocate memory")."""
    yield
    jax.clear_caches()


@pytest.fixture(scope="session")
def toy_model():
    """A small random-but-valid SMPL-format model (300 vertices, 10 betas)."""
    from actionkit.body.toy_model import random_model

    return random_model(jax.random.key(0), num_vertices=300, num_betas=10)


@pytest.fixture
def stand_in_2d(monkeypatch):
    """CMU clips with stand-in 2D (the routing, not the observation model: no 20 s wait)."""
    observe = pytest.importorskip("actionkit.motion.observe")
    from actionkit.motion.cmu import load_cmu_clips

    def observed(model=None):
        return [dataclasses.replace(c, camera=np.ones((c.num_frames, 3), np.float32),
                                    keypoints2d=np.zeros((c.num_frames, 24, 2), np.float32),
                                    visibility=np.ones((c.num_frames, 24), bool))
                for c in load_cmu_clips()]  # fmt: skip

    monkeypatch.setattr(observe, "observed_cmu_clips", observed)
