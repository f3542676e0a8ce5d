"""What the benchmarks share: a best-of-repeats wall clock and this machine's matmul roofline.

The scripts run as ``python benchmarks/bench_*.py``, so this file is importable as
``timing`` from beside them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np


def best_time(fn, *, min_time: float = 0.5, min_reps: int = 3, max_reps: int = 200) -> float:
    """Best wall time (s) of ``fn()``, which must block until done, after one warm-up call.

    Repeats until ``min_time`` seconds are spent and ``min_reps`` calls made, or
    ``max_reps`` calls.
    """
    fn()
    best, spent, reps = np.inf, 0.0, 0
    while (spent < min_time or reps < min_reps) and reps < max_reps:
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best, spent, reps = min(best, dt), spent + dt, reps + 1
    return best


def matmul_roofline(n: int = 2048) -> float:
    """float32 FLOP/s of a jitted ``n x n`` matmul here: the rate a step is held to."""
    a = jax.random.normal(jax.random.key(0), (n, n), jnp.float32)
    b = jax.random.normal(jax.random.key(1), (n, n), jnp.float32)
    mm = jax.jit(jnp.matmul)
    return 2.0 * n**3 / best_time(lambda: mm(a, b).block_until_ready())


def best_of_rounds(timers: Mapping[str, Callable[[], float]], rounds: int) -> dict[str, float]:
    """Best result of each timer (a call that times something and returns its seconds),
    the timers run in turn ``rounds`` times: a drift in this machine's speed then reaches
    every variant alike instead of whichever happened to run during it."""
    best = dict.fromkeys(timers, float("inf"))
    for _ in range(rounds):
        for name, timer in timers.items():
            best[name] = min(best[name], timer())
    return best
