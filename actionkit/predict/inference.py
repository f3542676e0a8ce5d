"""Prediction with a trained predictor: every window's 30 future frames, in evaluation mode,
in chunks of one compiled shape (:func:`predict`). Each window is turned to its heading
frame first and the predicted θ turned back (:mod:`actionkit.predict.losses`)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from . import model as M
from .data import Windows
from .losses import BankArrays, gather_memory, memory_index


@functools.partial(jax.jit, static_argnames=("graphdef", "future"))
def _forward(graphdef, params, rest, obs, memory, label, *, future: int):
    """The forward pass in each window's heading frame, θ turned back to the world's."""
    from .losses import heading_turns, turn_roots

    model = nnx.merge(graphdef, params, rest, copy=True)
    model.eval()
    turn = heading_turns(obs[0])
    out = model(turn_roots(obs[0], turn), *obs[1:], memory, label, future=future)
    return out._replace(pose=turn_roots(out.pose, jnp.swapaxes(turn, -1, -2)))


def predict(
    model: M.Predictor,
    windows: Windows,
    bank: BankArrays | None = None,
    *,
    memory=None,
    label=None,
    chunk: int = 128,
    with_read: bool = False,
):
    """The predicted future frames of every window (evaluation mode).

    Args:
      bank: :func:`bank_arrays` (when the model reads a bank).
      memory: ``[N]`` bank row per window (default: ``label``, or row 0 of an agnostic
        bank); at test time the recogniser's top class.
      label: ``[N]`` the class a one-hot model is fed (default: the true labels).
    Returns:
      ``(pose [N, 30, 72], betas [N, 30, 10], camera [N, 30, 3])`` NumPy (and the read
      weights ``{name: [N, T-1, items]}`` with ``with_read``).
    """
    from .data import FUTURE

    n = len(windows)
    label = windows.label if label is None else np.asarray(label, np.int32)
    if memory is None and bank is not None:
        memory = memory_index(bank, label)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    outs, reads = [], []
    for a in range(0, n, chunk):
        idx = np.arange(a, min(a + chunk, n))
        pad = np.concatenate([idx, np.full(chunk - len(idx), idx[-1])])
        w = windows.subset(pad)
        mem = gather_memory(bank, np.asarray(memory)[pad]) if bank is not None else None
        out = _forward(
            graphdef,
            params,
            rest,
            (w.obs_pose, w.obs_betas, w.obs_camera),
            mem,
            jnp.asarray(label[pad]),
            future=FUTURE,
        )
        outs.append(
            tuple(np.asarray(x[: len(idx), -FUTURE:]) for x in (out.pose, out.betas, out.camera))
        )
        if with_read:
            reads.append({k: np.asarray(v[: len(idx)]) for k, v in out.read.items()})
    result = tuple(np.concatenate([o[i] for o in outs]) for i in range(3))
    if with_read:
        keys = reads[0].keys() if reads else ()
        return result, {k: np.concatenate([r[k] for r in reads]) for k in keys}
    return result
