"""ACTOR at a preset: training steps/s (one model, and a seed's eleven in lockstep, each
against the reference step that poses L_V's targets every step), generated frames/s, and the
step's FLOPs against this machine's matmul roofline, all measured in this process.

    .venv/bin/python benchmarks/bench_actor.py                  # default preset
    .venv/bin/python benchmarks/bench_actor.py --preset tiny    # quick

Inputs are random clips of the real shapes (12 classes, 100-frame crops, the L_V vertex
subset of the kit's body), so the numbers need no cache. The roofline is the best float32
FLOP/s of a large square matmul here (XLA's own, jitted); the step's FLOP count is XLA's
cost analysis of the compiled step (sampling, forward, backward, update). Last, where one
model's gradient goes: the transformer alone, L_V (both the prediction's and the target's
vertices) alone, the target's vertices alone, and L_V under the lockstep's vmap over
models, each jitted on the same batch.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as P
from timing import best_time, matmul_roofline

from actionkit.actor import body as B
from actionkit.actor import data as D
from actionkit.actor import model as M
from actionkit.actor import rows as R
from actionkit.actor import train as T
from actionkit.body.makehuman.build import load_body


def random_motions(key, classes: int = 12, per_class: int = 6, frames: int = 120) -> D.Motions:
    pose = np.asarray(0.3 * jax.random.normal(key, (classes * per_class * frames, 72)), np.float32)
    rows = R.motion_rows(pose, np.zeros((len(pose), 3), np.float32))
    clips = [rows[i * frames : (i + 1) * frames] for i in range(classes * per_class)]
    return D.motions_from_rows(clips, np.repeat(np.arange(classes), per_class))


def step_rate(motions, body, mc, tc, k: int, steps: int, precomputed: bool = True):
    """``(seconds per step, FLOPs per step)`` of ``k`` models in lockstep; ``precomputed``:
    L_V's targets gathered from per-frame vertices (what training does), else posed from
    every crop at every step (the reference's way, and the kit's before)."""
    models = [T.init_actor(mc, jax.random.key(i)) for i in range(k)]
    graphdef, _, rest = nnx.split(models[0], nnx.Param, ...)
    params = jax.tree.map(
        lambda *a: jnp.stack(a), *[nnx.split(m, nnx.Param, ...)[1] for m in models]
    )
    tx = T.make_optimizer(tc)
    # replicated as the step returns them (as train_actors does): one compile, not two
    replicated = NamedSharding(T.mesh(), P())
    params = jax.device_put(params, replicated)
    opt = jax.device_put(jax.vmap(tx.init)(params), replicated)
    keys = jax.random.split(jax.random.key(1), k)
    w = jnp.ones((k, 2))
    kw = dict(graphdef=graphdef, tx=tx, config=tc, num_classes=mc.num_classes)
    rows = jnp.broadcast_to(motions.rows, (k,) + motions.rows.shape)
    kw["targets"] = T.stacked_targets(body, rows) if precomputed else None
    compiled = T.train_step.lower(params, opt, rest, motions, rows, body, keys, w, **kw).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list | tuple) else cost
    flops = float(cost.get("flops", float("nan")))
    params, opt, terms = T.train_step(params, opt, rest, motions, rows, body, keys, w, **kw)
    jax.block_until_ready(terms)
    t = time.perf_counter()
    for i in range(steps):
        params, opt, terms = T.train_step(params, opt, rest, motions, rows, body,
                                          jax.random.split(jax.random.key(i), k), w,
                                          **kw)  # fmt: skip
    jax.block_until_ready(terms)
    return (time.perf_counter() - t) / steps, flops


def step_breakdown(motions, body, mc, tc) -> dict[str, float]:
    """Seconds of one model's pieces on one batch: the transformer's gradient (rows loss
    only), L_V's gradient with respect to the predicted rows (targets included), the
    targets' vertices alone, L_V again under a ``vmap`` over a model axis of size 1 (as
    :func:`~actionkit.actor.train.train_step` runs it), and the whole loss's gradient."""
    model = T.init_actor(mc, jax.random.key(1))
    x, mask, y = D.sample_batch(motions, jax.random.key(2), tc.batch_size, tc.max_frames,
                                tc.min_frames, mc.num_classes)  # fmt: skip
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    key = jax.random.key(3)

    def transformer(p):
        xhat, mu, logvar = nnx.merge(graphdef, p, rest, copy=True)(x, mask, y, key)
        return jnp.sum((xhat - x) ** 2) + jnp.sum(M.kl_divergence(mu, logvar))

    def targets():
        return B.to_vertices(body, R.safe_rows(x, mask), translate=False)

    def vertex_loss(xhat):
        v_hat = B.to_vertices(body, R.safe_rows(xhat, mask), translate=False)
        return jnp.sum((v_hat - jax.lax.stop_gradient(targets())) ** 2)

    def whole(p):
        return T.loss(nnx.merge(graphdef, p, rest, copy=True), body, x, mask, y, key)[0]

    pieces = {"transformer (fwd + bwd)": (jax.jit(jax.grad(transformer)), params),
              "L_V (fwd + bwd, targets included)": (jax.jit(jax.grad(vertex_loss)), x),
              "L_V targets alone (fwd)": (jax.jit(lambda _: targets()), x),
              # the lockstep step vmaps over models: the same L_V with a model axis of 1
              "L_V under vmap over models (K = 1)": (jax.jit(jax.vmap(jax.grad(vertex_loss))),
                                                     x[None]),
              "whole loss (fwd + bwd)": (jax.jit(jax.grad(whole)), params)}  # fmt: skip
    return {name: best_time(lambda f=f, a=a: jax.block_until_ready(f(a)), min_time=1.0)
            for name, (f, a) in pieces.items()}  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="default", choices=list(M.PRESETS))
    parser.add_argument("--steps", type=int, default=10)
    args = parser.parse_args()
    mc = M.preset_config(args.preset, 12, 100)
    tc = T.TRAIN_PRESETS[args.preset]
    motions = random_motions(jax.random.key(0))
    body = B.motion_body(load_body())
    one_s, one_flops = step_rate(motions, body, mc, tc, 1, args.steps)
    many_s, many_flops = step_rate(motions, body, mc, tc, 11, max(2, args.steps // 3))
    ref_one_s, _ = step_rate(motions, body, mc, tc, 1, args.steps, precomputed=False)
    ref_many_s, _ = step_rate(motions, body, mc, tc, 11, max(2, args.steps // 3),
                              precomputed=False)  # fmt: skip
    model = T.init_actor(mc, jax.random.key(2))
    labels = np.arange(240, dtype=np.int32) % 12
    gen_s = best_time(
        lambda: jax.block_until_ready(T.generate(model, labels, 60, jax.random.key(3))),
        min_time=0.0,
    )
    peak = matmul_roofline()
    print(f"preset {args.preset!r}: latent {mc.latent}, ff {mc.ff}, {mc.heads} heads, "
          f"{mc.layers} layers; batch {tc.batch_size} x {tc.max_frames} frames; L_V on "
          f"{body.vertices.shape[0]} vertices; {len(jax.local_devices())} device(s): "
          f"{jax.devices()[0].device_kind}")  # fmt: skip
    print(f"training, one model: {1 / one_s:8.2f} steps/s ({ref_one_s / one_s:.2f}x the "
          f"reference step, L_V's targets posed every step: {1 / ref_one_s:.2f})")
    print(
        f"training, 11 models in lockstep (a seed's sweep and sources): {11 / many_s:8.2f} "
        f"model-steps/s ({one_s * 11 / many_s:.2f}x one model's; {ref_many_s / many_s:.2f}x "
        f"the reference step's {11 / ref_many_s:.2f})"
    )
    print(f"generation: {240 * 60 / gen_s:10.0f} frames/s (240 motions of 60 frames)")
    print(f"step FLOPs (XLA cost analysis, one model): {one_flops / 1e9:8.3f} GFLOP")
    print(f"achieved: {one_flops / one_s / 1e9:8.2f} GFLOP/s (one model), "
          f"{many_flops / many_s / 1e9:8.2f} GFLOP/s (eleven); matmul roofline here "
          f"{peak / 1e9:8.1f} GFLOP/s; ratios {one_flops / one_s / peak:.4f}, "
          f"{many_flops / many_s / peak:.4f}")  # fmt: skip
    parts = step_breakdown(motions, body, mc, tc)
    whole = parts["whole loss (fwd + bwd)"]
    print("one model's gradient, piece by piece (jitted alone, same batch):")
    for name, seconds in parts.items():
        print(f"  {name:>36}: {1000 * seconds:7.1f} ms ({seconds / whole:4.0%} of the whole)")


if __name__ == "__main__":
    main()
