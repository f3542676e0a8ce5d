"""The memory-guided predictor at a preset: training steps/s, predicted windows/s, and the
step's FLOPs against this machine's matmul roofline, all measured in this process.

    .venv/bin/python benchmarks/bench_predictor.py                  # default preset
    .venv/bin/python benchmarks/bench_predictor.py --preset tiny    # quick

Inputs are random windows of the real shapes (15 + 30 frames, a bank of 12 classes with
up to 80 items of each kind), so the numbers need no cache. The roofline is the best
float32 FLOP/s of a large square matmul here (XLA's own, jitted); the step's FLOP count is
XLA's cost analysis of the compiled step (forward, backward and update). Their ratio says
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
from flax import nnx
from timing import best_time, matmul_roofline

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
    parser.add_argument("--steps", type=int, default=50)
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
    frozen = T.replicate(T.prepared(T.Frozen(joint_basis(load_body()), bank, prior, None)))

    model = M.init_predictor(config, jax.random.key(0), batch_axis=T.AXIS)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    tx = T.make_optimizer(train_cfg, 2, 100)
    state = T.replicate(T.TrainState(params, rest, tx.init(params)))
    batch = T.shard_batch(jax.tree.map(jnp.asarray, T.make_batch(windows, np.arange(bs))))
    weights = tuple(sorted(train_cfg.weight.items()))
    kw = dict(graphdef=graphdef, tx=tx, weights=weights, stage=2)
    compiled = T.train_step.lower(state, batch, frozen, **kw).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list | tuple) else cost
    flops = float(cost.get("flops", float("nan")))
    state, terms = T.train_step(state, batch, frozen, **kw)  # the first run compiles
    jax.block_until_ready(terms)
    t = time.perf_counter()
    for _ in range(args.steps):
        state, terms = T.train_step(state, batch, frozen, **kw)
    jax.block_until_ready(terms)
    step_s = (time.perf_counter() - t) / args.steps

    chunk = 25  # what training runs: chunks of steps in one call
    rows = np.broadcast_to(np.arange(bs), (chunk, bs))
    batches = T.stack_batches(windows, rows)
    active = np.ones(chunk, bool)
    state, terms = T.train_steps(state, batches, active, frozen, **kw)  # compiles
    jax.block_until_ready(terms)
    calls = max(1, args.steps // chunk)
    t = time.perf_counter()
    for _ in range(calls):
        state, terms = T.train_steps(state, batches, active, frozen, **kw)
    jax.block_until_ready(terms)
    chunk_s = (time.perf_counter() - t) / (calls * chunk)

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
    print(f"training, one call a step: {1 / step_s:8.2f} steps/s  ({bs / step_s:8.0f} windows/s)")
    print(f"training, {chunk} steps a call (as train_predictor): {1 / chunk_s:8.2f} steps/s  "
          f"({bs / chunk_s:8.0f} windows/s)")
    print(f"prediction: {len(windows) / predict_s:8.0f} windows/s (eval mode, 30 future frames)")
    print(f"step FLOPs (XLA cost analysis): {flops / 1e9:8.3f} GFLOP")
    print(
        f"achieved (chunked): {flops / chunk_s / 1e9:8.2f} GFLOP/s; matmul roofline here "
        f"{peak / 1e9:8.1f} GFLOP/s; ratio {flops / chunk_s / peak:.4f}"
    )


if __name__ == "__main__":
    main()
