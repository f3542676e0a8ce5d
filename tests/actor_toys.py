"""The toy ACTOR problem the ACTOR test files share: one model size, one vertex subset and
one set of clips, so a step compiled by one file's test serves the next file's (a compile
of the lockstep costs seconds; the arithmetic here costs milliseconds)."""

from __future__ import annotations

import functools

import numpy as np

from actionkit.actor import body as B
from actionkit.actor import data as D
from actionkit.actor import model as M
from actionkit.actor import rows as R

C = 3  # classes


@functools.cache
def config() -> M.ActorConfig:
    return M.ActorConfig(num_classes=C, max_frames=24, latent=16, ff=32, heads=2, layers=1)


@functools.cache
def body() -> B.MotionBody:
    from actionkit.body.makehuman.build import load_body

    return B.motion_body(load_body(), num_vertices=32)


@functools.cache
def motions() -> D.Motions:
    """Nine clips of 20-39 frames, three per class: each class a different mean pose."""
    rng = np.random.default_rng(0)
    rows, labels = [], []
    for c in range(C):
        for _ in range(3):
            t = int(rng.integers(20, 40))
            pose = (0.3 * rng.standard_normal((1, 72)) * (c + 1) / C
                    + 0.05 * rng.standard_normal((t, 72))).astype(np.float32)  # fmt: skip
            transl = np.cumsum(0.01 * rng.standard_normal((t, 3)), axis=0).astype(np.float32)
            rows.append(R.motion_rows(pose, transl))
            labels.append(c)
    return D.motions_from_rows(rows, labels)
