"""The memory-guided predictor at a preset: stage-2 training steps/s against the reference
step (``reference_predictor.py``: the kit's step before its speed-ups), predicted
windows/s, and the step's FLOPs against this machine's matmul roofline, all measured in
this process.

    .venv/bin/python benchmarks/bench_predictor.py                  # default preset
    .venv/bin/python benchmarks/bench_predictor.py --preset tiny    # quick

Inputs are random windows of the real shapes (15 + 30 frames, a bank of 12 classes with
up to 80 items of each kind), so the numbers need no cache. The roofline is the best
float32 FLOP/s of a large square matmul here (XLA's own, jitted); the step's FLOP count is
XLA's cost analysis of the compiled step (forward, backward and update). The kit's step,
one call a step and in training's chunks, and the reference are timed in alternating
rounds (best of each), since this machine's speed drifts. The FLOP ratio says
how far from matmul speed the step runs: the LSTM's scan over 44 frames is a chain of
small matrix products, which no CPU runs at peak.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
import reference_predictor as REF
from flax import nnx
from timing import best_of_rounds, best_time, matmul_roofline

from actionkit.body.makehuman.build import load_body
from actionkit.estimate.prior import PriorConfig, fit_prior
from actionkit.estimate.train import joint_basis
from actionkit.predict import model as M
from actionkit.predict import train as T
from actionkit.predict.data import LENGTH, OBSERVED, Windows


def random_windows(key, n: int, classes: int = 12) -> Windows:
    k = jax.random.split(key, 3)
    pose = np.asarray(0.3 * jax.random.normal(k[0], (n, LENGTH, 72)), np.float32)
    betas = np.asarray(jax.random.normal(k[1], (n, 10)), np.float32)
    cam = np.asarray(0.5 + 0.05 * jax.random.normal(k[2], (n, LENGTH, 3)), np.float32)
    return Windows(
        obs_pose=pose[:, :OBSERVED], obs_betas=np.repeat(betas[:, None], OBSERVED, 1),
        obs_camera=cam[:, :OBSERVED], est_pose=pose,
        est_betas=np.repeat(betas[:, None], LENGTH, 1), est_camera=cam, pose=pose, betas=betas,
        camera=cam, keypoints2d=np.zeros((n, LENGTH, 24, 2), np.float32),
        visibility=np.ones((n, LENGTH, 24), bool),
        label=(np.arange(n) % classes).astype(np.int32), clip=np.zeros(n, np.int32),
        start=np.zeros(n, np.int32), classes=tuple(f"c{i}" for i in range(classes)),
        clip_names=("random",))  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="default", choices=list(M.PRESETS))
    parser.add_argument("--steps", type=int, default=50, help="steps a round, per variant")
    parser.add_argument("--rounds", type=int, default=3, help="rounds, each variant timed once")
    args = parser.parse_args()
    config, train_cfg = M.PRESETS[args.preset], T.TRAIN_PRESETS[args.preset]
    train_cfg = dataclasses.replace(train_cfg, action_loss=False)
    bs = train_cfg.batch_size
    windows = random_windows(jax.random.key(1), max(bs, 256))
    items = np.asarray(0.3 * jax.random.normal(jax.random.key(2), (12, 80, 8, 72)), np.float32)
    mask = np.ones((12, 80), bool)
    bank = T.BankArrays(items, mask, items, mask)
    poses = np.asarray(0.3 * jax.random.normal(jax.random.key(3), (2000, 72)), np.float32)
    prior, _ = fit_prior(poses, jax.random.key(4), PriorConfig.tiny())
    raw = T.Frozen(joint_basis(load_body()), bank, prior, None)
    unfactored, frozen = T.replicate(raw), T.replicate(T.prepared(raw))

    model = M.init_predictor(config, jax.random.key(0), batch_axis=T.AXIS)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    tx = T.make_optimizer(train_cfg, 2, 100)
    # a copy each time: every step donates its state
    fresh = lambda: T.replicate(jax.tree.map(  # noqa: E731
        jnp.copy, T.TrainState(params, rest, tx.init(params))))
    batch = T.shard_batch(jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(bs))))
    weights = tuple(sorted(train_cfg.weight.items()))
    kw = dict(graphdef=graphdef, tx=tx, weights=weights, stage=2)
    compiled = T.train_step.lower(fresh(), batch, frozen, **kw).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list | tuple) else cost
    flops = float(cost.get("flops", float("nan")))

    chunk = 25  # what training runs: chunks of steps in one call
    batches = T.stack_batches(windows, np.broadcast_to(np.arange(bs), (chunk, bs)))
    active = np.ones(chunk, bool)
    calls = max(1, args.steps // chunk)
    reference = REF.compile_step(fresh(), batch, unfactored, **kw)

    def one_call(state):
        for _ in range(calls * chunk):
            state, terms = T.train_step(state, batch, frozen, **kw)
        return state, terms

    def chunked(state):
        for _ in range(calls):
            state, terms = T.train_steps(state, batches, active, frozen, **kw)
        return state, terms

    def ref(state):
        for _ in range(calls * chunk):
            state, terms = reference(state, batch, unfactored)
        return state, terms

    # the same loss on the same batch from the same state: the reference computes what the
    # kit does (float32 round-off apart), so the ratio compares two ways of one step
    same = [float(T.train_step(fresh(), batch, frozen, **kw)[1]["loss"].ravel()[0]),
            float(reference(fresh(), batch, unfactored)[1]["loss"].ravel()[0])]
    runs = {"one": one_call, "chunked": chunked, "reference": ref}
    states = {name: f(fresh())[0] for name, f in runs.items()}  # compiles and warms

    def timer(name):
        def seconds_a_step():
            t = time.perf_counter()
            states[name], terms = runs[name](states[name])
            jax.block_until_ready(terms)
            return (time.perf_counter() - t) / (calls * chunk)

        return seconds_a_step

    best = best_of_rounds({name: timer(name) for name in runs}, args.rounds)
    step_s, chunk_s, ref_s = best["one"], best["chunked"], best["reference"]
    state = states["chunked"]

    trained = nnx.merge(graphdef, state.params, state.rest)
    predict_s = best_time(
        lambda: jax.block_until_ready(T.predict(trained, windows, bank)), min_time=0.0
    )
    peak = matmul_roofline()

    print(
        f"preset {args.preset!r}: latents {config.theta_width}/{config.beta_width}/"
        f"{config.camera_width}, C_k = C_v = {config.key_width}, batch {bs}, "
        f"{len(jax.local_devices())} device(s): {jax.devices()[0].device_kind}"
    )
    print(f"loss on one batch from one state: kit {same[0]:.6g}, reference {same[1]:.6g}")
    print(f"stage-2 training, reference step (before the speed-ups): {1 / ref_s:8.2f} steps/s")
    print(f"stage-2 training, one call a step: {1 / step_s:8.2f} steps/s = "
          f"{ref_s / step_s:.2f}x the reference")
    print(f"stage-2 training, {chunk} steps a call (as train_predictor): {1 / chunk_s:8.2f} "
          f"steps/s = {ref_s / chunk_s:.2f}x the reference ({bs / chunk_s:8.0f} windows/s)")
    print(f"prediction: {len(windows) / predict_s:8.0f} windows/s (eval mode, 30 future frames)")
    print(f"step FLOPs (XLA cost analysis): {flops / 1e9:8.3f} GFLOP")
    print(
        f"achieved (chunked): {flops / chunk_s / 1e9:8.2f} GFLOP/s; matmul roofline here "
        f"{peak / 1e9:8.1f} GFLOP/s; ratio {flops / chunk_s / peak:.4f}"
    )


if __name__ == "__main__":
    main()
