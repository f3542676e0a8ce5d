"""A diversity probe the seed only describes by eye: which side a one-sided action uses.

The synthetic subjects are left-handed with probability 0.2, and a left-handed subject's
one-handed action is the right-handed program mirrored (:mod:`actionkit.motion.synthetic`).
A generator that captured the data's diversity should use the left side about as often.

The probe: pose the motion about its root (no root rotation, no translation: the body
frame), then compare how far the left and the right effector travel (the sum of its
frame-to-frame steps): the wrists, or the ankles for ``kick``. The longer path is the side
used. Two-handed actions (a golf swing) are measured the same way and may go either way.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .body import MotionBody, to_joints
from .rows import IDENTITY_6D

ONE_SIDED = ("wave", "punch", "kick", "throw", "golf_swing", "bowl")  # one_handed programs
EFFECTORS = {"kick": (7, 8)}  # (left, right) SMPL joints; the wrists (20, 21) otherwise
WRISTS = (20, 21)


@jax.jit
def _body_frame_joints(body: MotionBody, x):
    x = x.at[..., 0, :].set(jnp.asarray(IDENTITY_6D)).at[..., 24, :].set(0.0)
    return to_joints(body, x)


def left_sided(body: MotionBody, x, action: str) -> np.ndarray:
    """Rows ``[N, T, 25, 6]`` of ``action`` -> ``[N]`` bools: the left effector travels
    further than the right."""
    x = np.asarray(x, np.float32)
    if x.ndim != 4 or x.shape[2:] != (25, 6):
        raise ValueError(f"x: expected [N, T, 25, 6] rows, got {x.shape}")
    left, right = EFFECTORS.get(action, WRISTS)
    j = np.asarray(_body_frame_joints(body, jnp.asarray(x)))  # [N, T, 24, 3]
    path = np.linalg.norm(np.diff(j, axis=1), axis=-1).sum(axis=1)  # [N, 24]
    return path[:, left] > path[:, right]


def side_shares(dataset: str, config, cache=None, per_class: int = 100) -> dict:
    """``{"actions", "train": [A], "generated": [seeds, A], "per_class"}``: the share of
    left-sided 60-frame training crops and generated samples (the ``(1, 1)`` true-pose model
    of each seed) of each one-sided action of ``dataset``."""
    from ..body.makehuman.build import load_body
    from . import experiments as X
    from . import sources, train
    from .body import motion_body
    from .data import eval_crops

    config = X.preset(config) if isinstance(config, str) else config
    classes, true = sources.true_motions(dataset, cache)
    body = motion_body(load_body())
    actions = [a for a in ONE_SIDED if a in classes]
    c = len(classes)
    x, y = eval_crops(true["train"], jax.random.key(7), per_class, X.EVAL_FRAMES, c)
    train_share = [float(left_sided(body, x[y == classes.index(a)], a).mean()) for a in actions]
    gen = []
    for s in range(config.seeds):
        model = X.seed_models(dataset, s, config, cache)[("true", (1.0, 1.0))]
        labels = np.repeat(np.array([classes.index(a) for a in actions], np.int32), per_class)
        g = train.generate(model, labels, X.EVAL_FRAMES, jax.random.key(30_000 + s))
        gen.append([float(left_sided(body, g[labels == classes.index(a)], a).mean())
                    for a in actions])  # fmt: skip
    return {"actions": actions, "train": train_share, "generated": gen, "per_class": per_class}


def cached_side_shares(dataset: str, config="default", cache=None) -> dict:
    """:func:`side_shares` through the result cache."""
    from .. import cache as cache_module
    from . import experiments as X

    cache = cache if cache is not None else cache_module.Cache()
    cfg = X.preset(config) if isinstance(config, str) else config
    import dataclasses

    return cache.get_or_compute(f"actor_sides_{dataset}", dataclasses.asdict(cfg),
                                lambda: side_shares(dataset, cfg, cache), code=[X])  # fmt: skip
