"""Figures about rotations (taught in ``notebooks/00_smpl_forward.ipynb``)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..viz import palettes
from .registry import FigureContext, register
from .style import titled_axes

RODRIGUES_TITLE = "Gradient of Rodrigues' formula near the rest pose, in float32"


def _rodrigues_variants():
    """Three float32 Rodrigues implementations: textbook, smplx's epsilon, the kit's."""
    import jax.numpy as jnp

    from ..body.rotations import axis_angle_to_matrix, skew

    def textbook(w):  # normalise the axis: 0/0 at w = 0
        theta = jnp.linalg.norm(w)
        k = skew(w / theta)
        return jnp.eye(3) + jnp.sin(theta) * k + (1 - jnp.cos(theta)) * (k @ k)

    def epsilon(w):  # add 1e-8 before the norm, as smplx does
        theta = jnp.linalg.norm(w + 1e-8)
        k = skew(w / theta)
        return jnp.eye(3) + jnp.sin(theta) * k + (1 - jnp.cos(theta)) * (k @ k)

    return {"textbook (axis = w / |w|)": textbook, "|w + 1e-8| (smplx)": epsilon,
            "kit (Taylor branch)": axis_angle_to_matrix}  # fmt: skip


def rodrigues_gradient_errors(angles, direction=(0.48, -0.6, 0.64)) -> dict[str, np.ndarray]:
    """Relative error of ``dR/dw`` per variant at each angle, against float64.

    The reference is the kit's Jacobian in float64, which the tests check
    against finite differences. NaN marks a NaN gradient. ``[N] -> {name: [N]}``.
    """
    import jax
    import jax.numpy as jnp

    from ..body.rotations import axis_angle_to_matrix

    direction = np.asarray(direction, np.float64)
    direction /= np.linalg.norm(direction)
    with jax.enable_x64(True):
        ref = [
            np.asarray(jax.jacfwd(axis_angle_to_matrix)(jnp.asarray(a * direction))) for a in angles
        ]
    out = {}
    for name, fn in _rodrigues_variants().items():
        jac = jax.jit(jax.jacfwd(fn))
        errs = []
        for a, r in zip(angles, ref):
            j = np.asarray(jac(jnp.asarray(a * direction, jnp.float32)), np.float64)
            errs.append(np.linalg.norm(j - r) / np.linalg.norm(r))
        out[name] = np.array(errs)
    return out


def plot_rodrigues_gradients(ax: Axes | None = None, num: int = 200) -> Axes:
    """Gradient error vs rotation angle for the three Rodrigues variants."""
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.gca()
    angles = np.logspace(-9, np.log10(np.pi), num)
    errors = rodrigues_gradient_errors(np.concatenate([[0.0], angles]))
    colors = palettes.categorical(len(errors), lightness=0.6, chroma=0.14)
    styles = ["-", "--", "-"]
    floor = 1e-10  # errors can be exactly 0 or far below float32 rounding: clip them here
    for (name, err), color, ls in zip(errors.items(), colors, styles):
        at_zero, err = err[0], err[1:]
        ax.loglog(angles, np.maximum(err, floor), color=color, lw=2, ls=ls, label=name)
        # the rest pose itself, w = 0, as a marker at the left edge (x cannot be 0 on a log axis)
        if np.isnan(at_zero):
            ax.scatter(
                [3e-10],
                [3.0],
                marker="x",
                color=color,
                s=50,
                zorder=3,
                label=f"{name} at w = 0: NaN",
            )
        else:
            ax.scatter([3e-10], [max(at_zero, floor)], marker="o", color=color, s=30, zorder=3)
    ax.axhline(np.finfo(np.float32).eps, color="0.5", ls=":", lw=1)
    ax.text(2e-9, np.finfo(np.float32).eps * 1.5, "float32 epsilon", color="0.4", fontsize=8)
    ax.text(2e-9, floor * 1.6, "below 1e-10 (clipped)", color="0.4", fontsize=8)
    ax.set_xlabel("rotation angle |w| (radians); markers at the left edge: w = 0")
    ax.set_ylabel("relative error of dR/dw")
    ax.set_ylim(floor / 2, 10)
    ax.set_xlim(1.5e-10, 5)
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    ax.grid(True, which="major", color="#e6e6e6", lw=0.8)
    return ax


@register("rodrigues_gradients", title=RODRIGUES_TITLE)
def rodrigues_gradients(ctx: FigureContext) -> Figure:
    """Where the textbook formula's gradient breaks, and how each fix behaves (8 x 4.5 in)."""
    fig, ax = titled_axes((8, 4.5), RODRIGUES_TITLE, fontsize=12)
    plot_rodrigues_gradients(ax)
    return fig
