"""The reference predictor step that ``bench_predictor.py`` measures the kit's against: the
kit's stage-2 step as it stood before its speed-ups, rebuilt here (and only here) so both
run in one process on one machine, on the same batch and the same loss.

Its differences from :func:`actionkit.predict.train.train_steps`, all in how, none in what:

- the pose prior as a :class:`~actionkit.estimate.prior.PosePrior`: its Cholesky factors are
  computed inside every step (the kit computes them once a run, ``train.prepared``);
- every window gets its own copy of its class's bank items
  (:func:`~actionkit.predict.losses.gather_memory`), so the keys and values of the same
  items are mapped once per window, not once per bank row;
- one host dispatch per step (the kit scans chunks of 25 steps in one call).
"""

from __future__ import annotations

import contextlib
import functools

import jax

from actionkit.predict import losses as L
from actionkit.predict import train as T


@contextlib.contextmanager
def _per_window_memory():
    """While tracing: the loss reads the bank through per-window copies of its items."""
    kept = L.row_memory
    L.row_memory = L.gather_memory
    try:
        yield
    finally:
        L.row_memory = kept


def compile_step(state, batch, frozen, **kw):
    """The reference step, compiled for these arguments: ``frozen.prior`` must be the
    unfactored :class:`~actionkit.estimate.prior.PosePrior`. A jit of its own, so that no
    trace of the kit's step is shared with it."""

    @functools.partial(jax.jit, donate_argnums=(0,))
    def step(state, batch, frozen):
        return T.train_step.__wrapped__(state, batch, frozen, **kw)

    with _per_window_memory():
        return step.lower(state, batch, frozen).compile()
