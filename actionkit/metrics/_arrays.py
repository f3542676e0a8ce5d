"""Input checks shared by the metrics: each names the argument, the expected and
the received shape, before any arithmetic runs."""

from __future__ import annotations

import jax.numpy as jnp


def floats(x, name: str, tail: tuple) -> jnp.ndarray:
    """``x`` as a float array of shape ``[..., *tail]``; ``tail`` holds ints (fixed
    sizes) or strings (free sizes, named in the message). Integers become float32."""
    x = jnp.asarray(x)
    if not (jnp.issubdtype(x.dtype, jnp.floating) or jnp.issubdtype(x.dtype, jnp.integer)):
        raise TypeError(f"{name}: expected a real numeric array, got dtype {x.dtype}")
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.float32)
    want = "[" + ", ".join(["..."] + [str(d) for d in tail]) + "]"
    fixed = [(i, d) for i, d in enumerate(tail) if isinstance(d, int)]
    if x.ndim < len(tail) or any(x.shape[x.ndim - len(tail) + i] != d for i, d in fixed):
        raise ValueError(f"{name}: expected shape {want}, got {tuple(x.shape)}")
    return x


def mask(x, name: str, size: int) -> jnp.ndarray:
    """``x`` as a bool array ``[..., size]`` (non-zero numbers count as True)."""
    x = jnp.asarray(x)
    if x.ndim < 1 or x.shape[-1] != size:
        raise ValueError(f"{name}: expected shape [..., {size}], got {tuple(x.shape)}")
    return x if x.dtype == jnp.bool_ else x != 0


def broadcast(named: dict, tails: dict) -> tuple:
    """Broadcast the leading dims of several arrays (each keeps its own trailing
    ``tails[name]`` dims); name the arguments when they cannot broadcast."""
    leads = {k: v.shape[: v.ndim - tails[k]] for k, v in named.items()}
    try:
        lead = jnp.broadcast_shapes(*leads.values())
    except ValueError:
        got = ", ".join(f"{k} {tuple(v.shape)}" for k, v in named.items())
        raise ValueError(f"leading dims must broadcast: got {got}") from None
    return tuple(jnp.broadcast_to(v, lead + v.shape[v.ndim - tails[k] :]) for k, v in named.items())
