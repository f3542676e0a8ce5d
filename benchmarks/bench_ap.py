"""Affinity Propagation: the kit (JAX, float32 and float64) against scikit-learn,
all measured in this process on the same similarity matrices.

    .venv/bin/python benchmarks/bench_ap.py            # N = 500, 2,000 and 5,000
    .venv/bin/python benchmarks/bench_ap.py --quick    # N = 500 only

Items are motion-like: windows of 8 frames x 72 joint angles (576 values) sliding
along a smooth random walk, as the memory bank clusters them. Both sides get the
same float64 matrix ``S = -cdist(X, X, "cityblock")`` and noise seed, damping 0.9,
``max_iter`` 1000 (scikit-learn's default 0.5 does not converge on such data).

Per N it prints wall times (best of ``--repeats``, taken in turns, so a busy
machine slows both alike; the kit's after a first call that compiles, whose extra
time is shown as compile), the speed-up over scikit-learn, iterations, whether
each converged, and agreement: float64 must find scikit-learn's exemplars and
labels exactly; float32 reports the Jaccard index of the exemplar sets and the
adjusted Rand index of the labels. A second table times the L1 matrix alone
(the kit's jitted blocks vs SciPy's ``cdist``) and the memory AP holds at N:
the ``N x N`` matrices (scikit-learn: S, its copy, A, R, a temporary and the
noise; the kit: S, A, R) and XLA's own count for the compiled loop.
"""

from __future__ import annotations

import argparse
import time
import warnings

import jax
import numpy as np
from scipy.spatial.distance import cdist
from sklearn.cluster import AffinityPropagation
from sklearn.metrics import adjusted_rand_score

from actionkit.memory import affinity
from actionkit.memory.affinity import APConfig, affinity_propagation, l1_similarity
from actionkit.memory.dynamics import random_walk_items

DAMPING, MAX_ITER, SEED = 0.9, 1000, 0


def motion_windows(n: int, seed: int = SEED) -> np.ndarray:
    """``[n, 576]`` windows along a smooth random walk (as in tests/test_affinity.py)."""
    return random_walk_items(jax.random.key(seed), n)


def timed(fn):
    """``(seconds, result)`` of one call of ``fn``."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def sklearn_fit(S):
    model = AffinityPropagation(affinity="precomputed", damping=DAMPING, max_iter=MAX_ITER,
                                random_state=SEED)  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.fit(S)
    converged = not any("did not converge" in str(w.message) for w in caught)
    return model.cluster_centers_indices_, model.labels_, model.n_iter_, converged


def kit_fit(S, dtype):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", affinity.APConvergenceWarning)
        return affinity_propagation(S, APConfig(damping=DAMPING, max_iter=MAX_ITER,
                                                dtype=dtype), seed=SEED)  # fmt: skip


def loop_memory(n: int, dtype: str) -> int:
    """Bytes XLA allocates for the compiled loop at N: arguments, outputs, temporaries."""
    import jax.numpy as jnp

    with affinity._x64(dtype == "float64"):
        S = jax.ShapeDtypeStruct((n, n), jnp.dtype(dtype))
        args = (S, jax.ShapeDtypeStruct((), S.dtype),
                jax.ShapeDtypeStruct((), affinity._BITS[dtype]))  # fmt: skip
        compiled = affinity._iterate.lower(
            *args, max_iter=MAX_ITER, convergence_iter=15
        ).compile()  # fmt: skip
        m = compiled.memory_analysis()
    if m is None:
        return 0
    return (
        m.argument_size_in_bytes
        + m.output_size_in_bytes
        + m.temp_size_in_bytes
        - (m.alias_size_in_bytes)
    )


def measure(n: int, repeats: int, with_sklearn: bool) -> dict:
    X = motion_windows(n)
    row = {"n": n}
    row["cdist"], distances = timed(lambda: cdist(X, X, "cityblock"))
    S = -distances
    l1_similarity(X).block_until_ready()  # compile
    l1_similarity(X, dtype="float64").block_until_ready()
    row["l1_f32"] = min(timed(lambda: l1_similarity(X).block_until_ready())[0] for _ in range(3))
    row["l1_f64"] = min(
        timed(lambda: l1_similarity(X, dtype="float64").block_until_ready())[0] for _ in range(3)
    )

    for dtype in ("float32", "float64"):  # first calls: compile and run
        row[f"first_{dtype}"], row[dtype] = timed(lambda dtype=dtype: kit_fit(S, dtype))
    times = {"sklearn": [], "float32": [], "float64": []}
    for _ in range(repeats):  # in turns
        if with_sklearn:
            seconds, row["sk"] = timed(lambda: sklearn_fit(S))
            times["sklearn"].append(seconds)
        for dtype in ("float32", "float64"):
            seconds, row[dtype] = timed(lambda dtype=dtype: kit_fit(S, dtype))
            times[dtype].append(seconds)
    for name, ts in times.items():
        row[f"t_{name}"] = min(ts) if ts else float("nan")
    for dtype in ("float32", "float64"):
        row[f"compile_{dtype}"] = max(0.0, row[f"first_{dtype}"] - row[f"t_{dtype}"])
        row[f"mem_{dtype}"] = loop_memory(n, dtype)
    return row


def agreement(row) -> tuple[str, str, str]:
    if "sk" not in row:
        return "-", "-", "-"
    exemplars, labels, _, _ = row["sk"]
    f32, f64 = row["float32"], row["float64"]
    jaccard = np.intersect1d(exemplars, f32.exemplars).size / max(
        1, np.union1d(exemplars, f32.exemplars).size
    )
    same = np.array_equal(exemplars, f64.exemplars) and np.array_equal(labels, f64.labels)
    return (
        f"{jaccard:.3f}",
        f"{adjusted_rand_score(labels, f32.labels):.4f}",
        "yes" if same else "NO",
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="N = 500 only")
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 2000, 5000])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per side (best)")
    parser.add_argument("--sklearn-max-n", type=int, default=5000,
                        help="skip scikit-learn above this N (~1 min at 5,000 here)")  # fmt: skip
    args = parser.parse_args(argv)
    sizes = [500] if args.quick else args.sizes

    import sklearn

    print(f"device: {jax.devices()[0].device_kind}, jax {jax.__version__}, "
          f"scikit-learn {sklearn.__version__}, numpy {np.__version__}")  # fmt: skip
    print(f"motion windows, D = 576; damping {DAMPING}, max_iter {MAX_ITER}, seed {SEED}; "
          f"best of {args.repeats}\n")  # fmt: skip
    rows = []
    for n in sizes:
        repeats = args.repeats if n <= 2000 else 1
        rows.append(measure(n, repeats, with_sklearn=n <= args.sklearn_max_n))

    head = (f"{'N':>5} | {'sklearn s':>9} {'it':>4} {'conv':>4} | {'f32 s':>6} {'compile':>7} "
            f"{'x sk':>5} {'it':>4} {'conv':>4} {'Jaccard':>7} {'ARI':>6} | {'f64 s':>6} "
            f"{'compile':>7} {'x sk':>5} {'it':>4} {'same':>4}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        sk_it, sk_conv = (r["sk"][2], "yes" if r["sk"][3] else "NO") if "sk" in r else ("-", "-")
        f32, f64 = r["float32"], r["float64"]
        jaccard, ari, same = agreement(r)
        print(
            f"{r['n']:>5} | {r['t_sklearn']:>9.2f} {sk_it:>4} {sk_conv:>4} | "
            f"{r['t_float32']:>6.2f} {r['compile_float32']:>7.2f} "
            f"{r['t_sklearn'] / r['t_float32']:>5.1f} {f32.n_iter:>4} "
            f"{'yes' if f32.converged else 'NO':>4} {jaccard:>7} {ari:>6} | "
            f"{r['t_float64']:>6.2f} {r['compile_float64']:>7.2f} "
            f"{r['t_sklearn'] / r['t_float64']:>5.1f} {f64.n_iter:>4} {same:>4}"
        )

    print()
    head = (f"{'N':>5} | {'cdist s':>7} {'kit f32 s':>9} {'x':>5} {'kit f64 s':>9} {'x':>5} | "
            f"{'N x N held: sklearn':>19} {'kit f32':>8} {'kit f64':>8} | "
            f"{'XLA loop f32':>12} {'f64':>8}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        n2 = r["n"] ** 2
        print(
            f"{r['n']:>5} | {r['cdist']:>7.3f} {r['l1_f32']:>9.3f} "
            f"{r['cdist'] / r['l1_f32']:>5.1f} "
            f"{r['l1_f64']:>9.3f} {r['cdist'] / r['l1_f64']:>5.1f} | "
            f"{_mb(6 * 8 * n2):>19} {_mb(3 * 4 * n2):>8} {_mb(3 * 8 * n2):>8} | "
            f"{_mb(r['mem_float32']):>12} {_mb(r['mem_float64']):>8}"
        )


def _mb(nbytes: int) -> str:
    return f"{nbytes / 2**20:,.0f} MiB"


if __name__ == "__main__":
    main()
