"""Latency of one interactive body update: forward pass + render + PNG into the widget.

    .venv/bin/python benchmarks/bench_viewer.py [--updates 50] [--size 360 480]

Times ``BodyView.update(betas=...)`` end to end (jitted forward pass, off-screen
render at ``--size``, PNG encode into the ``ipywidgets.Image``), with the betas
changing every update, and the forward pass alone, in the same process; prints
the median and 90th percentile of each and their ratio. A slider feels live
below ~50 ms per update.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from actionkit.body.makehuman.build import load_body
from actionkit.viz import render, viewer


def percentiles(times) -> tuple[float, float]:
    """Median and 90th percentile, in milliseconds."""
    t = 1e3 * np.asarray(times)
    return float(np.median(t)), float(np.percentile(t, 90))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=50)
    ap.add_argument("--size", type=int, nargs=2, default=(360, 480), metavar=("W", "H"))
    args = ap.parse_args()

    model = load_body()
    viewer.set_viewer_mode("interactive")  # ipywidgets runs without a front-end
    view = viewer.BodyView(model, window_size=tuple(args.size))  # compiles and warms up
    view.widget  # noqa: B018 - build it, so every update also encodes and sends the PNG
    ok, reason = render.render_backend_available()
    betas = np.linspace(-2, 2, args.updates)[:, None] * np.eye(10)[np.arange(args.updates) % 10]

    full, forward = [], []
    for b in betas:
        t0 = time.perf_counter()
        view.update(betas=b)
        full.append(time.perf_counter() - t0)
    for b in betas:
        t0 = time.perf_counter()
        v, _ = viewer._forward(model, view.pose, b.astype(np.float32), view.transl)
        v.block_until_ready()
        np.asarray(v)  # the update copies the vertices to numpy too
        forward.append(time.perf_counter() - t0)

    # a camera drag: each mouse move re-renders without supersampling
    drag = []
    view._on_mouse({"type": "mousedown", "clientX": 0, "clientY": 0})
    for k in range(args.updates):
        t0 = time.perf_counter()
        view._on_mouse({"type": "mousemove", "clientX": 3 * k, "clientY": 0, "buttons": 1})
        drag.append(time.perf_counter() - t0)
    view._on_mouse({"type": "mouseup"})

    (fm, f90), (pm, p90), (dm, d90) = percentiles(full), percentiles(forward), percentiles(drag)
    print(f"backend: {'pyvista' if ok else 'matplotlib'} ({reason})")
    w, h = args.size
    print(f"{model.num_vertices} vertices, {w}x{h} px, {args.updates} updates")
    print(f"update (forward + render + PNG): median {fm:6.1f} ms   p90 {f90:6.1f} ms")
    print(f"forward pass alone:              median {pm:6.2f} ms   p90 {p90:6.2f} ms")
    print(f"drag step (render without SSAA + PNG): median {dm:6.1f} ms   p90 {d90:6.1f} ms")
    print(f"update / forward: {fm / pm:.0f}x (the render is the cost)")


if __name__ == "__main__":
    main()
