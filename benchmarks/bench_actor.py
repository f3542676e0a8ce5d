"""ACTOR at a preset: training model-steps/s of one model and of a seed's eleven in
lockstep, each against the reference step (``reference_actor.py``: the kit's step before
its speed-ups), generated frames/s, and the step's FLOPs against this machine's matmul
roofline, all measured in this process.

    .venv/bin/python benchmarks/bench_actor.py                  # default preset
    .venv/bin/python benchmarks/bench_actor.py --preset tiny    # quick

Inputs are random clips of the real shapes (12 classes, 100-frame crops, the L_V vertex
subset of the kit's body), so the numbers need no cache. The kit's rate is that of
``train_steps`` in the chunks training uses; the reference dispatches every step. The
roofline is the best float32 FLOP/s of a large square matmul here (XLA's own, jitted); the
step's FLOP count is XLA's cost analysis of one compiled step (sampling, forward,
backward, update). Last, where one model's gradient goes: the transformer alone and L_V
alone (the kit's geometry and the reference's), each jitted on the same batch.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
import reference_actor as REF
from flax import nnx
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as P
from timing import best_of_rounds, best_time, matmul_roofline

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


def _stacked(mc, tc, k: int):
    models = [T.init_actor(mc, jax.random.key(i)) for i in range(k)]
    graphdef, _, rest = nnx.split(models[0], nnx.Param, ...)
    params = jax.tree.map(
        lambda *a: jnp.stack(a), *[nnx.split(m, nnx.Param, ...)[1] for m in models]
    )
    tx = T.make_optimizer(tc)
    # replicated as the step returns them (as train_actors does): one compile, not two
    replicated = NamedSharding(T.mesh(), P())
    params = jax.device_put(params, replicated)
    return graphdef, rest, tx, params, jax.device_put(jax.vmap(tx.init)(params), replicated)


def kit_rate(motions, body, mc, tc, k: int, calls: int, chunk: int = 25):
    """``(seconds per step, FLOPs of one step)`` of ``k`` models trained as
    :func:`~actionkit.actor.train.train_actors` does: chunks of ``chunk`` steps a call."""
    graphdef, rest, tx, params, opt = _stacked(mc, tc, k)
    keys = jax.random.split(jax.random.key(1), k)
    w = jnp.ones((k, 2))
    rows = jnp.broadcast_to(motions.rows, (k,) + motions.rows.shape)
    targets = T.stacked_targets(body, rows)
    kw = dict(graphdef=graphdef, tx=tx, config=tc, num_classes=mc.num_classes)
    one = T.train_step.lower(params, opt, rest, motions, rows, body, keys, w, targets, **kw)
    cost = one.compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list | tuple) else cost
    flops = float(cost.get("flops", float("nan")))
    run = lambda p, o, first: T.train_steps(p, o, rest, motions, rows, body, keys, w, targets,  # noqa: E731
                                            first, steps=chunk, **kw)  # fmt: skip
    params, opt, terms = run(params, opt, 0)  # compiles
    jax.block_until_ready(terms)
    t = time.perf_counter()
    for c in range(1, calls + 1):
        params, opt, terms = run(params, opt, c * chunk)
    jax.block_until_ready(terms)
    return (time.perf_counter() - t) / (calls * chunk), flops


def reference_rate(motions, body, mc, tc, k: int, steps: int) -> float:
    """Seconds per step of ``k`` models in the reference step, one dispatch a step."""
    graphdef, rest, tx, params, opt = _stacked(mc, tc, k)
    w = jnp.ones((k, 2))
    kw = dict(graphdef=graphdef, tx=tx, config=tc, num_classes=mc.num_classes)
    params, opt, terms = REF.step(params, opt, rest, motions, body,
                                  jax.random.split(jax.random.key(0), k), w, **kw)  # fmt: skip
    jax.block_until_ready(terms)
    t = time.perf_counter()
    for i in range(steps):
        params, opt, terms = REF.step(params, opt, rest, motions, body,
                                      jax.random.split(jax.random.key(i), k), w, **kw)  # fmt: skip
    jax.block_until_ready(terms)
    return (time.perf_counter() - t) / steps


def step_breakdown(motions, body, mc, tc) -> dict[str, float]:
    """Seconds of one model's pieces on one batch: the transformer's gradient (rows loss
    only), L_V's gradient with respect to the predicted rows in the kit's geometry and in
    the reference's (targets given), and the whole loss's gradient."""
    model = T.init_actor(mc, jax.random.key(1))
    x, mask, y, index, turn = D.sample_crops(
        motions, jax.random.key(2), tc.batch_size, tc.max_frames, tc.min_frames, mc.num_classes
    )
    v_true = T.crop_targets(body, B.frame_vertices(body, motions.rows), index, turn)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    key = jax.random.key(3)

    def transformer(p):
        xhat, mu, logvar = nnx.merge(graphdef, p, rest, copy=True)(x, mask, y, key)
        return jnp.sum((xhat - x) ** 2) + jnp.sum(M.kl_divergence(mu, logvar))

    def vertex_loss(xhat, vertices):
        return jnp.sum(mask[:, :, None, None] * (vertices(R.safe_rows(xhat, mask)) - v_true) ** 2)

    def whole(p):
        return T.loss(nnx.merge(graphdef, p, rest, copy=True), body, x, mask, y, key,
                      v_true=v_true)[0]  # fmt: skip

    kit = lambda r: B.to_vertices(body, r, translate=False)  # noqa: E731
    ref = lambda r: REF.to_vertices(body, r)  # noqa: E731
    pieces = {"transformer (fwd + bwd)": (jax.jit(jax.grad(transformer)), params),
              "L_V (fwd + bwd), kit": (jax.jit(jax.grad(lambda a: vertex_loss(a, kit))), x),
              "L_V (fwd + bwd), reference": (jax.jit(jax.grad(lambda a: vertex_loss(a, ref))), x),
              "whole loss (fwd + bwd)": (jax.jit(jax.grad(whole)), params)}  # fmt: skip
    return {name: best_time(lambda f=f, a=a: jax.block_until_ready(f(a)), min_time=1.0)
            for name, (f, a) in pieces.items()}  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="default", choices=list(M.PRESETS))
    parser.add_argument("--steps", type=int, default=100,
                        help="kit steps timed for one model (a tenth for eleven)")
    parser.add_argument("--rounds", type=int, default=2,
                        help="rounds, each rate timed once a round (best kept)")
    args = parser.parse_args()
    mc = M.preset_config(args.preset, 12, 100)
    tc = T.TRAIN_PRESETS[args.preset]
    motions = random_motions(jax.random.key(0))
    body = B.motion_body(load_body())
    flops = {}

    def one():
        seconds, flops["one"] = kit_rate(motions, body, mc, tc, 1, max(1, args.steps // 25))
        return seconds

    best = best_of_rounds({
        "one": one,
        "many": lambda: kit_rate(motions, body, mc, tc, 11, 1, chunk=max(1, args.steps // 10))[0],
        "ref_one": lambda: reference_rate(motions, body, mc, tc, 1, max(2, args.steps // 5)),
        "ref_many": lambda: reference_rate(motions, body, mc, tc, 11, max(2, args.steps // 25)),
    }, args.rounds)  # fmt: skip
    one_s, many_s, ref_one_s, ref_many_s = (best[k] for k in ("one", "many", "ref_one",
                                                              "ref_many"))  # fmt: skip
    one_flops = flops["one"]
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
    print(f"training, one model: {1 / one_s:8.2f} steps/s = {ref_one_s / one_s:.2f}x the "
          f"reference step's {1 / ref_one_s:.2f}")
    print(f"training, 11 models in lockstep (a seed's sweep and sources): {11 / many_s:8.2f} "
          f"model-steps/s = {ref_many_s / many_s:.2f}x the reference step's "
          f"{11 / ref_many_s:.2f}")  # fmt: skip
    print(f"generation: {240 * 60 / gen_s:10.0f} frames/s (240 motions of 60 frames)")
    print(f"step FLOPs (XLA cost analysis, one model): {one_flops / 1e9:8.3f} GFLOP")
    print(f"achieved: {one_flops / one_s / 1e9:8.2f} GFLOP/s (one model), "
          f"{11 * one_flops / many_s / 1e9:8.2f} GFLOP/s (eleven), reference "
          f"{one_flops / ref_one_s / 1e9:8.2f}; matmul roofline here {peak / 1e9:8.1f} GFLOP/s; "
          f"ratios {one_flops / one_s / peak:.4f}, {11 * one_flops / many_s / peak:.4f}, "
          f"reference {one_flops / ref_one_s / peak:.4f}")  # fmt: skip
    parts = step_breakdown(motions, body, mc, tc)
    whole = parts["whole loss (fwd + bwd)"]
    print("one model's gradient, piece by piece (jitted alone, same batch):")
    for name, seconds in parts.items():
        print(f"  {name:>36}: {1000 * seconds:7.1f} ms ({seconds / whole:4.0%} of the whole)")


if __name__ == "__main__":
    main()
