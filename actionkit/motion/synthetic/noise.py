"""Smooth random signals for per-trial variation: sums of a few slow sinusoids with
random frequencies and phases, so angle noise, root sway and camera drift have no
edges and no drift.
"""

from __future__ import annotations

import jax
import numpy as np


def _slow_noise(key, num_frames, fps, dims, sigma, freqs=(0.15, 1.0), terms=3):
    """Smooth noise ``[T, *dims]``: sums of ``terms`` sinusoids with random
    frequencies in ``freqs`` Hz and phases; std ~``sigma``. No edges, no drift."""
    kf, kp, ka = jax.random.split(key, 3)
    shape = (terms,) + tuple(dims)
    f = np.asarray(jax.random.uniform(kf, shape, minval=freqs[0], maxval=freqs[1]))
    p = np.asarray(jax.random.uniform(kp, shape, maxval=2 * np.pi))
    a = np.asarray(jax.random.normal(ka, shape)) * sigma * np.sqrt(2.0 / terms)
    t = (np.arange(num_frames) / fps).reshape((num_frames, 1) + (1,) * len(dims))
    return np.sum(a[None] * np.sin(2 * np.pi * f[None] * t + p[None]), axis=1)
