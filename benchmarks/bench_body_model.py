"""Throughput of the SMPL forward pass: JAX (jitted) vs plain NumPy, and vs this
machine's own fp32 matmul rate (the roofline), all measured in this process.

    python3 tasks.py bench            # or: .venv/bin/python benchmarks/bench_body_model.py

Prints bodies/s for forward and forward+grad at batch 1, 64 and 1024 on a
6,890-vertex model, compile times, the JAX / NumPy ratio, and the forward pass
as a fraction of the roofline. One body costs about
2 V (3*207 + 3*S + 24*12 + 12) FLOP: pose and shape blend shapes, blending 24
joint transforms, applying the blend.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from timing import best_time, matmul_roofline

from actionkit.body.smpl import smpl_forward
from actionkit.body.toy_model import random_model


def flop_per_body(num_vertices: int, num_betas: int) -> float:
    return 2.0 * num_vertices * (3 * 207 + 3 * num_betas + 24 * 12 + 12)


# --- the same forward pass in plain NumPy (float32, vectorised, BLAS matmuls) ----


def numpy_forward(arrays, parents, pose, betas):
    bsz = pose.shape[0]
    num_v = arrays["v_template"].shape[0]
    v_shaped = arrays["v_template"] + (betas @ arrays["shapedirs_2d"].T).reshape(bsz, num_v, 3)
    joints = np.einsum("jv,bvc->bjc", arrays["J_regressor"], v_shaped, optimize=True)
    w = pose.reshape(bsz, 24, 3)
    theta = np.linalg.norm(w, axis=-1, keepdims=True)
    axis = w / np.maximum(theta, 1e-8)
    k = np.zeros((bsz, 24, 3, 3), np.float32)
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -axis[..., 2], axis[..., 1], -axis[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    s, c = np.sin(theta)[..., None], np.cos(theta)[..., None]
    rot = np.eye(3, dtype=np.float32) + s * k + (1 - c) * (k @ k)
    feature = (rot[:, 1:] - np.eye(3, dtype=np.float32)).reshape(bsz, 207)
    v_posed = v_shaped + (feature @ arrays["posedirs_2d"].T).reshape(bsz, num_v, 3)
    local = np.zeros((bsz, 24, 4, 4), np.float32)
    local[..., :3, :3], local[..., 3, 3] = rot, 1.0
    local[:, 0, :3, 3] = joints[:, 0]
    local[:, 1:, :3, 3] = joints[:, 1:] - joints[:, parents[1:]]
    world = [local[:, 0]]
    for j in range(1, 24):
        world.append(world[parents[j]] @ local[:, j])
    world = np.stack(world, 1)
    a = world[..., :3, :].copy()
    a[..., 3] -= np.einsum("njab,njb->nja", world[..., :3, :3], joints)
    blended = (arrays["weights"] @ a.reshape(bsz, 24, 12)).reshape(bsz, num_v, 3, 4)
    return np.einsum("nvab,nvb->nva", blended[..., :3], v_posed) + blended[..., 3]


def measure(model, arrays, forward, forward_grad, batch: int) -> dict[str, float]:
    """Seconds per call at one batch size: compile, forward, forward+grad, NumPy."""
    key = jax.random.key(batch)
    pose = 0.5 * jax.random.normal(key, (batch, 72), jnp.float32)
    betas = jax.random.normal(jax.random.fold_in(key, 1), (batch, model.num_betas), jnp.float32)
    pose_np, betas_np = np.asarray(pose), np.asarray(betas)
    parents = np.array(model.parents)
    row = {}

    t0 = time.perf_counter()
    forward(model, pose, betas).block_until_ready()
    row["compile_fwd"] = time.perf_counter() - t0
    row["fwd"] = best_time(lambda: forward(model, pose, betas).block_until_ready())

    t0 = time.perf_counter()
    jax.block_until_ready(forward_grad(model, pose, betas))
    row["compile_grad"] = time.perf_counter() - t0
    row["grad"] = best_time(lambda: jax.block_until_ready(forward_grad(model, pose, betas)))

    # the two implementations must agree before their speeds mean anything
    ref = numpy_forward(arrays, parents, pose_np, betas_np)
    np.testing.assert_allclose(ref, forward(model, pose, betas), atol=1e-4)
    row["numpy"] = best_time(lambda: numpy_forward(arrays, parents, pose_np, betas_np), max_reps=20)
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--vertices", type=int, default=6890)
    parser.add_argument("--betas", type=int, default=10)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024])
    args = parser.parse_args(argv)

    model = random_model(jax.random.key(0), num_vertices=args.vertices, num_betas=args.betas)
    model = jax.device_put(model)
    arrays = {k: np.asarray(v, np.float32) for k, v in model.to_arrays().items() if k != "f"}
    arrays["shapedirs_2d"] = arrays["shapedirs"].reshape(-1, args.betas)
    arrays["posedirs_2d"] = arrays["posedirs"].reshape(-1, 207)

    forward = jax.jit(lambda m, p, b: smpl_forward(m, p, b).vertices)

    def loss(m, p, b):
        return jnp.mean(jnp.square(smpl_forward(m, p, b).vertices))

    forward_grad = jax.jit(jax.value_and_grad(loss, argnums=(1, 2)))

    rate = matmul_roofline()
    flop = flop_per_body(args.vertices, args.betas)
    print(f"device: {jax.devices()[0].device_kind}, jax {jax.__version__}, numpy {np.__version__}")
    print(f"fp32 matmul roofline (2048^3, jitted): {rate / 1e9:.1f} GFLOP/s")
    print(f"model: V = {args.vertices}, S = {args.betas}; {flop / 1e6:.1f} MFLOP per body\n")
    head = (
        f"{'batch':>6} {'compile s':>9} {'fwd bodies/s':>13} {'roofline':>8} "
        f"{'numpy bodies/s':>15} {'jax/numpy':>9} {'fwd+grad compile s':>18} "
        f"{'fwd+grad bodies/s':>17}"
    )
    print(head)
    print("-" * len(head))
    for batch in args.batches:
        row = measure(model, arrays, forward, forward_grad, batch)
        fwd_rate = batch / row["fwd"]
        print(
            f"{batch:>6} {row['compile_fwd']:>9.2f} {fwd_rate:>13,.0f} "
            f"{fwd_rate * flop / rate:>8.1%} {batch / row['numpy']:>15,.0f} "
            f"{row['numpy'] / row['fwd']:>9.1f} {row['compile_grad']:>18.2f} "
            f"{batch / row['grad']:>17,.0f}"
        )


if __name__ == "__main__":
    main()
