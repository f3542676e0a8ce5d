"""The memory-guided motion predictor of Sun et al. 2021 (§3.1), in flax nnx.

Three branches, one per body representation: θ (72 axis-angle), β (10), Π (3). Each is
an *encoder* (3 stacked FC-ReLU-BN blocks: frame -> latent ``B``), a *temporal model*
over the latents (an LSTM; a causal temporal convolution for the PHD-style baseline) and
a *decoder* (3 FC-ReLU-BN blocks and a linear read-out: latent -> frame). Only the θ
branch reads the action memory bank:

- **prediction with the bank** (Eq. 3-4): at frame ``t`` the query is
  ``q_t = W_q B_(t-Δt/2, t]``, the last ``Δt/2 = 4`` latents concatenated (frames before
  the first are the first latent repeated); keys ``K = W_k S^f`` and values
  ``V = W_v S^l`` come from the former and latter half of every item of the predicted
  class; ``o_t = V softmax(Kᵀ q_t)``. Short- and long-term memories each have their
  own ``W_q, W_k, W_v``; ``[B_t, o_t^short, o_t^long]`` is the LSTM's input.
- **decoding with the bank** (Eq. 5): separate ``W^dec``, keys and values from whole
  items, the query from the last ``Δt = 8`` predicted latents; the decoder sees
  ``[B̂_t, o_t^short,dec, o_t^long,dec]``.

**What the queries see.** The temporal model runs over frames 1…44 and predicts the
latent of the next frame, ``B̂_2 … B̂_45``. On observed frames (1…15) its input and its
query window are the encoded observations (teacher forcing on what was seen); from
frame 16 on, its input is its own previous prediction and the query window slides over
observed latents followed by predicted ones, so after 4 rolled-out frames the queries
see predictions only. The decoder's queries slide over ``[B_1, B̂_2, …, B̂_45]``.

Variants (:class:`PredictorConfig`): no bank (Table 2's baseline), bank in prediction
only, a one-hot action label in place of the memory read-outs (Table 3), short-term
memory only (Table 5), and ``temporal="conv"`` (the PHD-style autoregressive baseline:
a causal convolution over the last latents predicts the next one).

Widths are scaled down from the paper's (1024 / 256 / 64, ``C_k = C_v = 512``, the
``full`` preset) for a CPU; see :data:`PRESETS`.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import nnx

POSE_SIZE, BETA_SIZE, CAMERA_SIZE = 72, 10, 3
DELTA_T = 8  # frames per memory item
TEMPORALS = ("lstm", "conv")


@dataclasses.dataclass(frozen=True)
class PredictorConfig:
    """The architecture (training settings live in :class:`~actionkit.predict.train.TrainConfig`).

    Attributes:
      theta_width, beta_width, camera_width: latent sizes ``C_B`` of the three branches
        (the LSTMs' hidden sizes are the same, as in the paper).
      key_width: ``C_k = C_v``.
      bank_predict: read the bank while predicting latents (Eq. 3-4).
      bank_decode: read the bank while decoding (Eq. 5).
      long_term: use the long-term memory too (else short-term only).
      onehot: feed a one-hot action label instead of memory read-outs.
      temporal: ``"lstm"`` (Sun et al.) or ``"conv"`` (the PHD-style baseline).
      conv_layers: causal convolution layers (kernel 3) of the ``"conv"`` model.
      num_classes: size of the one-hot label (0 unless ``onehot``).
      theta_residual: predict θ as the last observed estimate plus the decoded change since
        that frame, ``θ̂_t = θ_T + D(B̂_t) - D(B̂_T)`` (the kit's option; Sun et al. decode
        θ itself). The present is then reproduced exactly and an error in where the
        decoder puts the body cancels; stage 1 is unchanged (the decoder decodes poses).
    """

    theta_width: int = 128
    beta_width: int = 32
    camera_width: int = 16
    key_width: int = 64
    bank_predict: bool = True
    bank_decode: bool = True
    long_term: bool = True
    onehot: bool = False
    temporal: str = "lstm"
    conv_layers: int = 3
    num_classes: int = 0
    theta_residual: bool = False

    def __post_init__(self):
        for name in ("theta_width", "beta_width", "camera_width", "key_width", "conv_layers"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: expected a positive int, got {value!r}")
        if self.temporal not in TEMPORALS:
            raise ValueError(f"temporal: expected one of {TEMPORALS}, got {self.temporal!r}")
        if self.onehot and (self.bank_predict or self.bank_decode):
            raise ValueError(
                "onehot: the one-hot label replaces the bank; expected "
                "bank_predict = bank_decode = False with onehot = True"
            )
        if self.onehot and self.num_classes < 1:
            raise ValueError(f"num_classes: expected >= 1 with onehot, got {self.num_classes}")

    @property
    def uses_bank(self) -> bool:
        return self.bank_predict or self.bank_decode

    @property
    def kinds(self) -> tuple[str, ...]:
        return ("short", "long") if self.long_term else ("short",)


PRESETS: dict[str, PredictorConfig] = {
    "tiny": PredictorConfig(theta_width=32, beta_width=8, camera_width=8, key_width=16),
    "default": PredictorConfig(theta_width=96, beta_width=24, camera_width=12, key_width=48),
    "full": PredictorConfig(theta_width=1024, beta_width=256, camera_width=64, key_width=512),
}


class Memory(NamedTuple):
    """The bank items of each window's (predicted) class, padded to a common count.

    Attributes:
      short, long: ``[B, N, Δt, 72]`` items (zeros where padded).
      short_mask, long_mask: ``[B, N]`` bool, True for real items.
      rows: ``None``, or ``[B]`` ints: then ``short`` ... ``long_mask`` hold the bank's
        rows (``[R, N, ...]``, one per class) and window ``b`` reads row ``rows[b]``. The
        same reads; keys and values are computed once per row, not once per window.
    """

    short: jax.Array
    short_mask: jax.Array
    long: jax.Array
    long_mask: jax.Array
    rows: jax.Array | None = None


class Output(NamedTuple):
    """Everything a forward pass predicts, for frames 2…T (``T - 1`` of them).

    Attributes:
      pose, betas, camera: ``[B, T-1, 72]``, ``[B, T-1, 10]``, ``[B, T-1, 3]``.
      latents: ``(B̂^θ, B̂^β, B̂^Π)``, each ``[B, T-1, C]``.
      read: per memory read (``"short"``, ``"long"``, ``"short_dec"``, ``"long_dec"``) its
        weights over items, ``[B, T-1, N]`` (empty dict without a bank).
    """

    pose: jax.Array
    betas: jax.Array
    camera: jax.Array
    latents: tuple
    read: dict


class FCBlocks(nnx.Module):
    """``n`` blocks of Linear -> ReLU -> BatchNorm over the last axis (frames are batch)."""

    def __init__(
        self,
        in_features: int,
        width: int,
        *,
        rngs: nnx.Rngs,
        n: int = 3,
        batch_axis: str | None = None,
    ):
        sizes = [in_features] + [width] * n
        self.linears = nnx.List([nnx.Linear(a, b, rngs=rngs) for a, b in zip(sizes, sizes[1:])])
        # batch_axis: the mesh axis a data-parallel step splits windows over, so that the
        # statistics are those of the whole batch (inside shard_map only)
        self.norms = nnx.List(
            [nnx.BatchNorm(width, momentum=0.9, axis_name=batch_axis, rngs=rngs) for _ in range(n)]
        )

    def __call__(self, x):
        lead = x.shape[:-1]
        x = x.reshape((-1, x.shape[-1]))  # BatchNorm's statistics over every frame
        for linear, norm in zip(self.linears, self.norms):
            x = norm(jax.nn.relu(linear(x)))
        return x.reshape(lead + (x.shape[-1],))


class Decoder(nnx.Module):
    """3 FC-ReLU-BN blocks, then a linear read-out to the body parameters."""

    def __init__(
        self,
        in_features: int,
        width: int,
        out_features: int,
        *,
        rngs: nnx.Rngs,
        batch_axis: str | None = None,
    ):
        self.blocks = FCBlocks(in_features, width, rngs=rngs, batch_axis=batch_axis)
        self.out = nnx.Linear(width, out_features, rngs=rngs)

    def __call__(self, x):
        return self.out(self.blocks(x))


class MemoryRead(nnx.Module):
    """One query-read over one kind of memory (Eq. 3-4, or Eq. 5 with ``whole=True``).

    Keys and values are linear maps of flattened item frames: the former and latter
    half for prediction, the whole item for decoding.
    """

    def __init__(
        self, latent: int, query_frames: int, key_width: int, *, whole: bool, rngs: nnx.Rngs
    ):
        self.whole = whole
        self.query_frames = query_frames
        part = DELTA_T if whole else DELTA_T // 2
        self.w_q = nnx.Linear(latent * query_frames, key_width, use_bias=False, rngs=rngs)
        self.w_k = nnx.Linear(part * POSE_SIZE, key_width, use_bias=False, rngs=rngs)
        self.w_v = nnx.Linear(part * POSE_SIZE, key_width, use_bias=False, rngs=rngs)

    def keys_values(self, items):
        """``[B, N, Δt, 72]`` -> keys, values ``[B, N, C]``."""
        b, n = items.shape[:2]
        if self.whole:
            former = latter = items.reshape((b, n, -1))
        else:
            half = DELTA_T // 2
            former = items[:, :, :half].reshape((b, n, -1))
            latter = items[:, :, half:].reshape((b, n, -1))
        return self.w_k(former), self.w_v(latter)

    def read(self, window, keys, values, mask):
        """``window [B, F, C_B]`` (the last ``F`` latents), keys/values ``[B, N, C]``,
        ``mask [B, N]`` -> ``(o [B, C], weights [B, N])``."""
        q = self.w_q(window.reshape((window.shape[0], -1)))  # q_t = W_q B_(t-F, t]
        sim = jnp.einsum("bnc,bc->bn", keys, q)  # Eq. 3: Kᵀ q
        sim = jnp.where(mask, sim, -jnp.inf)
        weights = jax.nn.softmax(sim, axis=-1)  # over the class's items
        return jnp.einsum("bn,bnc->bc", weights, values), weights  # Eq. 4


def sliding(seq, frames: int):
    """``[B, T, C]`` -> ``[B, T, frames, C]``: at each t the latents ``(t - frames, t]``,
    frames before the first being the first repeated."""
    t = seq.shape[1]
    index = jnp.clip(jnp.arange(t)[:, None] + jnp.arange(1 - frames, 1)[None], 0, None)
    return seq[:, index]


class LSTMTemporal(nnx.Module):
    """An LSTM whose hidden state is read out linearly as the next frame's latent."""

    def __init__(self, in_features: int, hidden: int, out: int, *, rngs: nnx.Rngs):
        self.hidden = hidden
        self.cell = nnx.OptimizedLSTMCell(in_features, hidden, rngs=rngs)
        self.out = nnx.Linear(hidden, out, rngs=rngs)

    def init_carry(self, batch: int, in_features: int):
        zeros = jnp.zeros((batch, self.hidden))
        return (zeros, zeros)

    def step(self, carry, x):
        carry, h = self.cell(carry, x)
        return carry, self.out(h)


class ConvTemporal(nnx.Module):
    """The PHD-style autoregressive model: causal 1-D convolutions (kernel 3, residual)
    over the last ``R`` inputs predict the next latent; ``R`` is the receptive field.

    Each convolution is written as one matmul over three shifted copies of the sequence
    (XLA's CPU convolutions are slow at these sizes).
    """

    def __init__(self, in_features: int, hidden: int, out: int, *, layers: int, rngs: nnx.Rngs):
        self.inp = nnx.Linear(in_features, hidden, rngs=rngs)
        self.convs = nnx.List([nnx.Linear(3 * hidden, hidden, rngs=rngs) for _ in range(layers)])
        self.norms = nnx.List([nnx.LayerNorm(hidden, rngs=rngs) for _ in range(layers)])
        self.out = nnx.Linear(hidden, out, rngs=rngs)
        self.receptive = 2 * layers + 1

    def init_carry(self, batch: int, in_features: int):
        return jnp.zeros((batch, self.receptive, in_features))

    def step(self, buffer, x):
        buffer = jnp.concatenate([buffer[:, 1:], x[:, None]], axis=1)
        h = self.inp(buffer)  # [B, R, H]
        for conv, norm in zip(self.convs, self.norms):
            a = jax.nn.relu(norm(h))
            pad = jnp.concatenate([jnp.zeros_like(a[:, :2]), a], axis=1)
            h = h + conv(jnp.concatenate([pad[:, :-2], pad[:, 1:-1], a], axis=-1))  # t-2, t-1, t
        return buffer, self.out(h[:, -1])


class Branch(nnx.Module):
    """Encoder, temporal model and decoder of one representation (no bank)."""

    def __init__(
        self,
        size: int,
        width: int,
        config: PredictorConfig,
        *,
        extra_in: int = 0,
        extra_dec: int = 0,
        rngs: nnx.Rngs,
        batch_axis: str | None = None,
    ):
        self.encoder = FCBlocks(size, width, rngs=rngs, batch_axis=batch_axis)
        self.in_features = width + extra_in
        if config.temporal == "lstm":
            self.temporal = LSTMTemporal(self.in_features, width, width, rngs=rngs)
        else:
            self.temporal = ConvTemporal(
                self.in_features, width, width, layers=config.conv_layers, rngs=rngs
            )
        self.decoder = Decoder(width + extra_dec, width, size, rngs=rngs, batch_axis=batch_axis)


class Predictor(nnx.Module):
    """The predictor (see the module docstring); :meth:`__call__` is the forward pass."""

    def __init__(self, config: PredictorConfig, *, rngs: nnx.Rngs, batch_axis: str | None = None):
        self.config = config
        c = config
        ax = {"batch_axis": batch_axis}
        reads = len(c.kinds) * c.key_width
        label = c.num_classes if c.onehot else 0
        self.theta = Branch(
            POSE_SIZE,
            c.theta_width,
            c,
            rngs=rngs,
            extra_in=(reads if c.bank_predict else 0) + label,
            extra_dec=(reads if c.bank_decode else 0) + label,
            **ax,
        )
        self.beta = Branch(BETA_SIZE, c.beta_width, c, rngs=rngs, **ax)
        self.camera = Branch(CAMERA_SIZE, c.camera_width, c, rngs=rngs, **ax)
        if c.bank_predict:
            self.reads = nnx.Dict(
                {
                    k: MemoryRead(c.theta_width, DELTA_T // 2, c.key_width, whole=False, rngs=rngs)
                    for k in c.kinds
                }
            )
        if c.bank_decode:
            self.dec_reads = nnx.Dict(
                {
                    k: MemoryRead(c.theta_width, DELTA_T, c.key_width, whole=True, rngs=rngs)
                    for k in c.kinds
                }
            )

    # --- pieces -------------------------------------------------------------------------

    def _kv(self, reads, memory: Memory):
        out = {}
        for k in self.config.kinds:
            kv = (*reads[k].keys_values(getattr(memory, k)), getattr(memory, f"{k}_mask"))
            out[k] = kv if memory.rows is None else tuple(a[memory.rows] for a in kv)
        return out

    def _read_all(self, reads, kv, window):
        outs, weights = [], {}
        for k in self.config.kinds:
            o, w = reads[k].read(window, *kv[k])
            outs.append(o)
            weights[k] = w
        return jnp.concatenate(outs, axis=-1), weights

    def encode(self, pose, betas, camera):
        """Frames ``[B, T, 72 | 10 | 3]`` -> latents ``(B^θ, B^β, B^Π)``."""
        return (self.theta.encoder(pose), self.beta.encoder(betas), self.camera.encoder(camera))

    def decode(self, latents, memory: Memory | None = None, label=None, *, start=None):
        """Latents ``[B, T, C]`` each -> ``(pose, betas, camera, read weights)``.

        ``start``: the latent ``[B, C_B^θ]`` that precedes the first one (the decoder's
        query window looks back over it); default: none (the first repeated).
        """
        b_theta, b_beta, b_cam = latents
        parts, read = [b_theta], {}
        if self.config.bank_decode:
            seq = b_theta if start is None else jnp.concatenate([start[:, None], b_theta], 1)
            windows = sliding(seq, DELTA_T)[:, -b_theta.shape[1] :]  # [B, T, Δt, C]
            kv = self._kv(self.dec_reads, memory)
            step = jax.vmap(lambda w: self._read_all(self.dec_reads, kv, w), in_axes=1, out_axes=1)
            o, w = step(windows)  # Eq. 5, every frame at once
            parts.append(o)
            read = {f"{k}_dec": v for k, v in w.items()}
        if self.config.onehot:
            parts.append(jnp.broadcast_to(label[:, None], b_theta.shape[:2] + label.shape[-1:]))
        pose = self.theta.decoder(jnp.concatenate(parts, axis=-1))
        return pose, self.beta.decoder(b_beta), self.camera.decoder(b_cam), read

    def autoencode(self, pose, betas, camera, memory: Memory | None = None, label=None):
        """Stage 1 of the training (no temporal models): decode the encoded frames."""
        pose, betas, camera, _ = self.decode(
            self.encode(pose, betas, camera), memory, self._onehot(label)
        )
        return pose, betas, camera

    def _onehot(self, label):
        if not self.config.onehot:
            return None
        return jax.nn.one_hot(label, self.config.num_classes)

    def __call__(
        self, pose, betas, camera, memory: Memory | None = None, label=None, *, future: int = 30
    ) -> Output:
        """Predict ``future`` frames after the observed ones.

        Args:
          pose, betas, camera: ``[B, T_obs, 72]``, ``[B, T_obs, 10]``, ``[B, T_obs, 3]``
            the observed frames (the regressor's estimates).
          memory: the bank items of each window's class (:class:`Memory`), when the
            config reads the bank.
          label: ``[B]`` int class indices, when the config is ``onehot``.
          future: frames to predict.
        Returns:
          :class:`Output` for frames ``2 … T_obs + future``: the last ``future`` are the
          prediction, the others one-step predictions of observed frames.
        """
        c = self.config
        if c.uses_bank and memory is None:
            raise ValueError(
                "memory: expected the bank items of each window's class (a Memory), got None"
            )
        if c.onehot and label is None:
            raise ValueError("label: expected [B] class indices for a one-hot model, got None")
        if pose.ndim != 3 or pose.shape[-1] != POSE_SIZE:
            raise ValueError(f"pose: expected [B, T, {POSE_SIZE}], got {pose.shape}")
        onehot = self._onehot(label)
        observed = self.encode(pose, betas, camera)
        b, t_obs = pose.shape[:2]
        steps = t_obs + future - 1
        kv = self._kv(self.reads, memory) if c.bank_predict else None
        q_frames = DELTA_T // 2
        branches = (self.theta, self.beta, self.camera)

        def theta_input(latent, window):
            parts, w = [latent], {}
            if c.bank_predict:
                o, w = self._read_all(self.reads, kv, window)
                parts.append(o)
            if c.onehot:
                parts.append(onehot)
            return jnp.concatenate(parts, axis=-1), w

        # xs: the observed latents of frames 1 … steps (zeros past the observation)
        pad = (
            lambda x: jnp.concatenate(  # noqa: E731
                [x, jnp.zeros((b, steps - t_obs) + x.shape[2:], x.dtype)], axis=1
            )[:, :steps]
        )
        xs = tuple(jnp.swapaxes(pad(x), 0, 1) for x in observed)  # [steps, B, C]
        seen = jnp.arange(steps) < t_obs

        first = observed[0][:, :1]
        carry0 = (
            tuple(br.temporal.init_carry(b, br.in_features) for br in branches),
            jnp.repeat(first, q_frames, axis=1),  # query window (t - Δt/2, t]
            tuple(x[:, 0] for x in observed),  # the previous prediction (unused at t = 1)
        )

        def body(carry, inputs):
            states, window, previous = carry
            is_seen, *obs = inputs
            latent = tuple(jnp.where(is_seen, o, p) for o, p in zip(obs, previous))
            window = jnp.concatenate([window[:, 1:], latent[0][:, None]], axis=1)
            x_theta, w = theta_input(latent[0], window)
            ins = (x_theta, latent[1], latent[2])
            new_states, outs = [], []
            for br, s, x in zip(branches, states, ins):
                s, y = br.temporal.step(s, x)
                new_states.append(s)
                outs.append(y)
            return (tuple(new_states), window, tuple(outs)), (tuple(outs), w)

        _, (preds, weights) = jax.lax.scan(body, carry0, (seen, *xs))
        latents = tuple(jnp.swapaxes(p, 0, 1) for p in preds)  # [B, steps, C]: frames 2 …
        read = {k: jnp.swapaxes(v, 0, 1) for k, v in weights.items()}
        pose_hat, betas_hat, cam_hat, dec_read = self.decode(
            latents, memory, onehot, start=observed[0][:, 0]
        )
        if c.theta_residual:
            # the decoded change since the last observed frame, added to its estimate:
            # frame T_obs (output t_obs - 2, as outputs start at frame 2) is then the
            # observation itself
            at_last = pose_hat[:, t_obs - 2 : t_obs - 1]
            pose_hat = pose[:, -1:] + (pose_hat - at_last)
        return Output(pose_hat, betas_hat, cam_hat, latents, {**read, **dec_read})


def init_predictor(config: PredictorConfig, key, *, batch_axis: str | None = None) -> Predictor:
    """A freshly initialised :class:`Predictor` from a ``jax.random`` key (``batch_axis``:
    see :class:`FCBlocks`; the same parameters whatever it is)."""
    return Predictor(config, rngs=nnx.Rngs(params=key), batch_axis=batch_axis)
