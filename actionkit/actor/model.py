"""ACTOR (Petrovich et al., ICCV 2021): an action-conditioned transformer VAE over whole
motions, in flax nnx.

A motion is ``x [B, T, 25, 6]``: 24 joint rotations in 6D (the first two rows of each
matrix) and a 25th row holding the root translation relative to the first frame (its
first three entries; the other three are zero). ``mask [B, T]`` marks the real frames;
a clip shorter than ``T`` is padded after its end, and padded frames are never read.

Encoder: each frame is embedded linearly; two learned tokens per action, ``μ_y`` and
``Σ_y``, go in front; sinusoidal positional encoding; a post-LN transformer encoder.
Its first two outputs are ``μ`` and ``log σ²`` of the posterior, ``z = μ + σ ε``.

Decoder: a single memory token ``z + b_y`` (a learned bias per action); one query per
frame, the positional encoding of that frame; a post-LN transformer decoder (self
attention over the real frames, cross attention to the one token); a linear layer to the
25 × 6 pose; padded frames come out as zeros.

Sizes are :data:`PRESETS` (``tiny`` for notebooks under nbval, ``default`` for the kit's
figures on 2 CPU cores, ``full`` = the reference's 256 / 1024 / 4 heads / 8 layers).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
from flax import nnx

ROWS = 25  # 24 SMPL joints + the translation row
D6 = 6


@dataclasses.dataclass(frozen=True)
class ActorConfig:
    """Sizes of one ACTOR model.

    Attributes:
      num_classes: actions; each has its own μ/Σ tokens and decoder bias.
      max_frames: the longest motion it encodes or generates (the positional table).
      latent: the width of every token, and of ``z``.
      ff: the feed-forward width inside each transformer layer.
      heads: attention heads (``latent`` must divide by it).
      layers: transformer layers, in the encoder and again in the decoder.
      dropout: on the positional encoding, attention weights and residual branches.
    """

    num_classes: int
    max_frames: int = 100
    latent: int = 64
    ff: int = 128
    heads: int = 4
    layers: int = 2
    dropout: float = 0.1

    def __post_init__(self):
        for name in ("num_classes", "max_frames", "latent", "ff", "heads", "layers"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name}: expected a positive int, got {v!r}")
        if self.latent % self.heads:
            raise ValueError(f"heads: expected a divisor of latent={self.latent}, got {self.heads}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout: expected a value in [0, 1), got {self.dropout!r}")


# the reference trains 256 / 1024 / 4 heads / 8 layers with dropout 0.1; on 2 CPU cores
# the figures use `default`, the notebooks `tiny`, both without dropout: a few hundred
# steps underfit, and dropout only slows them further
PRESETS: dict[str, dict] = {
    "tiny": dict(latent=16, ff=32, heads=2, layers=1, dropout=0.0),
    "default": dict(latent=32, ff=64, heads=4, layers=1, dropout=0.0),
    "full": dict(latent=256, ff=1024, heads=4, layers=8, dropout=0.1),
}


def preset_config(preset: str, num_classes: int, max_frames: int = 100) -> ActorConfig:
    if preset not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {preset!r}")
    return ActorConfig(num_classes=num_classes, max_frames=max_frames, **PRESETS[preset])


def positional_encoding(length: int, width: int) -> jax.Array:
    """The sinusoidal table of Vaswani et al.: ``[length, width]``, sines in even columns,
    cosines in odd ones, wavelengths from 2π to 10000·2π."""
    pos = jnp.arange(length, dtype=jnp.float32)[:, None]
    freq = jnp.exp(-math.log(10000.0) * jnp.arange(0, width, 2, dtype=jnp.float32) / width)[None, :]
    table = jnp.zeros((length, width), jnp.float32)
    table = table.at[:, 0::2].set(jnp.sin(pos * freq))
    return table.at[:, 1::2].set(jnp.cos(pos * freq[:, : width // 2]))


def _keys(key, n: int):
    """``n`` dropout keys, or ``n`` Nones in evaluation mode."""
    return [None] * n if key is None else list(jax.random.split(key, n))


def _stream(key):
    """A key as the ``nnx.Rngs`` that attention draws its dropout from (None stays None)."""
    return None if key is None else nnx.Rngs(key)


def _attention_mask(query_valid, key_valid):
    """``[B, Q]``, ``[B, K]`` bools -> ``[B, 1, Q, K]``: a query may attend to valid keys.
    Padded queries get the same row (their outputs are never used, but must not be NaN)."""
    return key_valid[:, None, None, :] & jnp.ones_like(query_valid)[:, None, :, None]


class FeedForward(nnx.Module):
    def __init__(self, config: ActorConfig, *, rngs: nnx.Rngs):
        self.up = nnx.Linear(config.latent, config.ff, rngs=rngs)
        self.down = nnx.Linear(config.ff, config.latent, rngs=rngs)
        self.drop = nnx.Dropout(config.dropout)

    def __call__(self, x, key):
        h = jax.nn.gelu(self.up(x), approximate=False)
        return self.down(self.drop(h, deterministic=key is None, rngs=key))


def _attention(config: ActorConfig, rngs: nnx.Rngs):
    return nnx.MultiHeadAttention(
        config.heads,
        config.latent,
        dropout_rate=config.dropout,
        decode=False,
        rngs=rngs,
        keep_rngs=False,
    )


class EncoderLayer(nnx.Module):
    """Post-LN: ``x = LN(x + SA(x)); x = LN(x + FF(x))``."""

    def __init__(self, config: ActorConfig, *, rngs: nnx.Rngs):
        self.attn = _attention(config, rngs)
        self.ff = FeedForward(config, rngs=rngs)
        self.norm1 = nnx.LayerNorm(config.latent, rngs=rngs)
        self.norm2 = nnx.LayerNorm(config.latent, rngs=rngs)
        self.drop = nnx.Dropout(config.dropout)

    def __call__(self, x, mask, key):
        k = _keys(key, 4)
        det = key is None
        a = self.attn(x, mask=mask, deterministic=det, rngs=_stream(k[0]))
        x = self.norm1(x + self.drop(a, deterministic=det, rngs=k[1]))
        f = self.ff(x, k[2])
        return self.norm2(x + self.drop(f, deterministic=det, rngs=k[3]))


class DecoderLayer(nnx.Module):
    """Post-LN: self attention over the frames, cross attention to the memory, FF."""

    def __init__(self, config: ActorConfig, *, rngs: nnx.Rngs):
        self.self_attn = _attention(config, rngs)
        self.cross_attn = _attention(config, rngs)
        self.ff = FeedForward(config, rngs=rngs)
        self.norms = nnx.List([nnx.LayerNorm(config.latent, rngs=rngs) for _ in range(3)])
        self.drop = nnx.Dropout(config.dropout)

    def __call__(self, x, memory, mask, key):
        k = _keys(key, 6)
        det = key is None
        a = self.self_attn(x, mask=mask, deterministic=det, rngs=_stream(k[0]))
        x = self.norms[0](x + self.drop(a, deterministic=det, rngs=k[1]))
        c = self.cross_attn(x, memory, memory, deterministic=det, rngs=_stream(k[2]))
        x = self.norms[1](x + self.drop(c, deterministic=det, rngs=k[3]))
        f = self.ff(x, k[4])
        return self.norms[2](x + self.drop(f, deterministic=det, rngs=k[5]))


class Posterior(nnx.Module):
    """``q(z | x, y)``: ``(x [B, T, 25, 6], mask [B, T], y [B]) -> (μ, log σ²) [B, latent]``."""

    def __init__(self, config: ActorConfig, *, rngs: nnx.Rngs):
        self.config = config
        d = config.latent
        self.embed = nnx.Linear(ROWS * D6, d, rngs=rngs)
        init = nnx.initializers.normal(1.0)
        self.mu_token = nnx.Param(init(rngs.params(), (config.num_classes, d)))
        self.sigma_token = nnx.Param(init(rngs.params(), (config.num_classes, d)))
        self.layers = nnx.List([EncoderLayer(config, rngs=rngs) for _ in range(config.layers)])
        self.drop = nnx.Dropout(config.dropout)

    def __call__(self, x, mask, y, key=None):
        b, t = mask.shape
        k = _keys(key, self.config.layers + 1)
        frames = self.embed(x.reshape(b, t, ROWS * D6))
        tokens = jnp.stack([self.mu_token[...][y], self.sigma_token[...][y]], axis=1)
        h = jnp.concatenate([tokens, frames], axis=1)  # [B, T + 2, d]
        h = h + positional_encoding(t + 2, self.config.latent)[None]
        h = self.drop(h, deterministic=key is None, rngs=k[0])
        valid = jnp.concatenate([jnp.ones((b, 2), bool), mask], axis=1)
        attn_mask = _attention_mask(valid, valid)
        for layer, kl in zip(self.layers, k[1:]):
            h = layer(h, attn_mask, kl)
        return h[:, 0], h[:, 1]


class Generator(nnx.Module):
    """``p(x | z, y)``: ``(z [B, latent], y [B], mask [B, T]) -> x [B, T, 25, 6]``."""

    def __init__(self, config: ActorConfig, *, rngs: nnx.Rngs):
        self.config = config
        d = config.latent
        self.action_bias = nnx.Param(
            nnx.initializers.normal(1.0)(rngs.params(), (config.num_classes, d))
        )
        self.layers = nnx.List([DecoderLayer(config, rngs=rngs) for _ in range(config.layers)])
        self.out = nnx.Linear(d, ROWS * D6, rngs=rngs)
        self.drop = nnx.Dropout(config.dropout)

    def __call__(self, z, y, mask, key=None):
        b, t = mask.shape
        k = _keys(key, self.config.layers + 1)
        memory = (z + self.action_bias[...][y])[:, None, :]  # [B, 1, d]
        q = jnp.broadcast_to(positional_encoding(t, self.config.latent)[None], (b, t, z.shape[-1]))
        h = self.drop(q, deterministic=key is None, rngs=k[0])
        attn_mask = _attention_mask(mask, mask)
        for layer, kl in zip(self.layers, k[1:]):
            h = layer(h, memory, attn_mask, kl)
        x = self.out(h).reshape(b, t, ROWS, D6)
        return jnp.where(mask[:, :, None, None], x, 0.0)


class Actor(nnx.Module):
    """The VAE: :class:`Posterior` and :class:`Generator` with their shared config."""

    def __init__(self, config: ActorConfig, *, rngs: nnx.Rngs):
        self.config = config
        self.encoder = Posterior(config, rngs=rngs)
        self.decoder = Generator(config, rngs=rngs)

    def __call__(self, x, mask, y, key):
        """Reconstruct: ``(x, mask, y, key) -> (x̂, μ, log σ²)``; ``key`` draws ε and,
        unless it is ``None`` (evaluation: no dropout, ``z = μ``), the dropout masks."""
        k_eps, k_enc, k_dec = jax.random.split(key, 3) if key is not None else (None,) * 3
        mu, logvar = self.encoder(x, mask, y, k_enc)
        z = mu if key is None else reparameterise(mu, logvar, k_eps)
        return self.decoder(z, y, mask, k_dec), mu, logvar

    def generate(self, y, mask, key):
        """Sample: ``z ~ N(0, I)``, decode. ``y [B]``, ``mask [B, T]`` -> ``[B, T, 25, 6]``."""
        z = jax.random.normal(key, (y.shape[0], self.config.latent), jnp.float32)
        return self.decoder(z, y, mask, None)


def reparameterise(mu, logvar, key):
    """``z = μ + exp(log σ² / 2) ε``, ``ε ~ N(0, I)``: a sample whose gradient flows to μ, σ."""
    return mu + jnp.exp(0.5 * logvar) * jax.random.normal(key, mu.shape, mu.dtype)


def kl_divergence(mu, logvar):
    """``KL(N(μ, σ²) || N(0, I))`` per sample, summed over dimensions: ``[B, d] -> [B]``."""
    return 0.5 * jnp.sum(jnp.exp(logvar) + mu**2 - 1.0 - logvar, axis=-1)


def lengths_mask(lengths, max_frames: int):
    """``[B]`` ints -> ``[B, max_frames]`` bools, true on the first ``lengths[i]`` frames."""
    return jnp.arange(max_frames)[None, :] < jnp.asarray(lengths)[:, None]
