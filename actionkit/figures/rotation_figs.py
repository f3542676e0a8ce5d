"""Figures about rotations (taught in ``notebooks/00_smpl_forward.ipynb``).

- the registered ``rodrigues_gradients`` figure: where the textbook Rodrigues gradient
  breaks (:func:`textbook_rodrigues`), smplx's fix (:func:`smplx_rodrigues`), the kit's;
- :func:`plot_rotation_sweep`: axis-angle and quaternions jump over a full turn, 6D does not;
- :func:`plot_twist_blend`: blending rotations as matrices (LBS) or quaternions (q or -q).

Each plot has a data function beside it (:func:`rodrigues_gradient_errors`,
:func:`rotation_sweep`, :func:`twist_blend`) whose numbers the notebook prints.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..viz import palettes
from .registry import FigureContext, register
from .style import titled_axes

RODRIGUES_TITLE = "Gradient of Rodrigues' formula near the rest pose, in float32"


def textbook_rodrigues(w):
    """Rodrigues' formula as textbooks write it: ``R = I + sin(t) K + (1 - cos t) K^2``
    with ``K = skew(w / t)``, ``t = |w|``. ``[3] -> [3, 3]``.

    Right for ``t > 0``; at ``w = 0`` it divides 0 by 0, so its value and its
    gradient are NaN. (Notebook 00, exercise 1, asks for this function.)
    """
    import jax.numpy as jnp

    from ..body.rotations import skew

    theta = jnp.linalg.norm(w)
    k = skew(w / theta)
    return jnp.eye(3, dtype=k.dtype) + jnp.sin(theta) * k + (1 - jnp.cos(theta)) * (k @ k)


def smplx_rodrigues(w):
    """smplx's ``batch_rodrigues``: the angle is ``|w + 1e-8|``, with 1e-8 added to
    each component of ``w``, so it is never 0. ``[3] -> [3, 3]``.

    At ``w = 0`` the axis ``w / |w + 1e-8|`` is 0: the value is exactly ``I`` and
    the gradient exactly ``skew(e_k)``. For ``w != 0`` it is the textbook formula
    with a slightly wrong angle, and ``1 - cos t`` loses digits the same way.
    """
    import jax.numpy as jnp

    from ..body.rotations import skew

    theta = jnp.linalg.norm(w + 1e-8)
    k = skew(w / theta)
    return jnp.eye(3, dtype=k.dtype) + jnp.sin(theta) * k + (1 - jnp.cos(theta)) * (k @ k)


def _rodrigues_variants():
    """Three float32 Rodrigues implementations: textbook, smplx's epsilon, the kit's."""
    from ..body.rotations import axis_angle_to_matrix

    return {"textbook (axis = w / |w|)": textbook_rodrigues, "|w + 1e-8| (smplx)": smplx_rodrigues,
            "kit (Taylor branch)": axis_angle_to_matrix}  # fmt: skip


def rodrigues_gradient_errors(angles, direction=(0.48, -0.6, 0.64)) -> dict[str, np.ndarray]:
    """Relative error of ``dR/dw`` per variant at each angle, against float64.

    The rotation vectors are ``angle * direction`` (a unit direction). The
    reference is the kit's Jacobian in float64, which the tests check against
    finite differences. NaN marks a NaN gradient. Each variant's Jacobian is
    one jitted, vmapped call over all angles. ``[N] -> {name: [N]}``.
    """
    import jax
    import jax.numpy as jnp

    from ..body.rotations import axis_angle_to_matrix

    direction = np.asarray(direction, np.float64)
    direction /= np.linalg.norm(direction)
    w = np.asarray(angles, np.float64)[:, None] * direction  # [N, 3]
    with jax.enable_x64(True):
        ref = np.asarray(jax.jit(jax.vmap(jax.jacfwd(axis_angle_to_matrix)))(jnp.asarray(w)))
    ref_norm = np.linalg.norm(ref.reshape(len(w), -1), axis=1)
    out = {}
    for name, fn in _rodrigues_variants().items():
        jac = jax.jit(jax.vmap(jax.jacfwd(fn)))(jnp.asarray(w, jnp.float32))  # [N, 3, 3, 3]
        diff = np.asarray(jac, np.float64) - ref
        out[name] = np.linalg.norm(diff.reshape(len(w), -1), axis=1) / ref_norm
    return out


def rodrigues_angles(num: int = 200) -> np.ndarray:
    """The angles :func:`plot_rodrigues_gradients` sweeps: 0, then ``num`` log-spaced
    from 1e-9 to pi. ``[num + 1]``."""
    return np.concatenate([[0.0], np.logspace(-9, np.log10(np.pi), num)])


def plot_rodrigues_gradients(ax: Axes | None = None, num: int = 200, errors=None) -> Axes:
    """Gradient error vs rotation angle for the three Rodrigues variants.

    ``errors``: :func:`rodrigues_gradient_errors` at :func:`rodrigues_angles` (``num``),
    when the caller has computed them already.
    """
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.gca()
    all_angles = rodrigues_angles(num)
    errors = rodrigues_gradient_errors(all_angles) if errors is None else errors
    angles = all_angles[1:]
    colors = palettes.categorical(len(errors), lightness=0.6, chroma=0.14)
    styles = ["-", "--", "-"]
    floor = 1e-10  # errors can be exactly 0 or far below float32 rounding: clip them here
    sizes = iter([90, 30])  # exact-at-zero markers: a ring around a dot, so both show
    for (name, err), color, ls in zip(errors.items(), colors, styles):
        at_zero, err = err[0], err[1:]
        ax.loglog(angles, np.maximum(err, floor), color=color, lw=2, ls=ls, label=name)
        # the rest pose itself, w = 0, as a marker at the left edge (x cannot be 0 on a log axis)
        if np.isnan(at_zero):
            ax.scatter([3e-10], [3.0], marker="x", color=color, s=50, zorder=3,
                       label=f"{name} at w = 0: NaN")  # fmt: skip
        else:
            size = next(sizes, 30)
            face = "none" if size > 30 else color
            what = "exact" if at_zero == 0 else f"{at_zero:.1e}"
            ax.scatter([3e-10], [max(at_zero, floor)], marker="o", s=size, zorder=3,
                       facecolors=face, edgecolors=color, linewidths=1.5,
                       label=f"{name} at w = 0: {what}")  # fmt: skip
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


# --- continuity of the representations, and blending rotations ------------------------


def rotation_sweep(
    num: int = 181, axis=(1.0, 2.0, 3.0)
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One full turn about ``axis`` (angles 0 to 2 pi, ``num`` samples), read back
    in each representation the kit converts to.

    Returns ``(angles [N], {name: [N, k]})`` with axis-angle (``k = 3``, angle in
    [0, pi]), quaternion (``k = 4``, ``w >= 0``) and 6D (``k = 6``, the first two rows).
    """
    import jax
    import jax.numpy as jnp

    from ..body import rotations as rot

    n = np.asarray(axis, np.float64)
    n /= np.linalg.norm(n)
    angles = np.linspace(0.0, 2 * np.pi, num)

    @jax.jit  # one compiled program instead of one per operation
    def read_back(w):
        mats = rot.axis_angle_to_matrix(w)
        return (rot.matrix_to_axis_angle(mats), rot.matrix_to_quaternion(mats),
                rot.matrix_to_rotation_6d(mats))  # fmt: skip

    names = ("axis-angle", "quaternion (w, x, y, z), w >= 0", "6D (first two rows)")
    reps = read_back(jnp.asarray(angles[:, None] * n, jnp.float32))
    return angles, {k: np.asarray(v, np.float64) for k, v in zip(names, reps)}


def plot_rotation_sweep(axes=None, sweep=None):
    """Each representation's components over one full turn: axis-angle and the
    quaternion jump at pi, 6D does not. ``axes``: three Axes (default: a new row)."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(11, 3), sharex=True)
    angles, reps = rotation_sweep() if sweep is None else sweep
    deg = np.degrees(angles)
    for ax, (name, values) in zip(axes, reps.items()):
        colors = palettes.categorical(values.shape[1], lightness=0.6, chroma=0.14)
        for k, color in enumerate(colors):
            ax.plot(deg, values[:, k], color=color, lw=1.8)
        ax.axvline(180, color="0.6", ls=":", lw=1)
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("rotation angle (degrees)")
        ax.set_xticks([0, 90, 180, 270, 360])
        ax.grid(True, color="#e6e6e6", lw=0.8)
    axes[0].set_ylabel("component value")
    return axes


def twist_blend(twist_degrees: float = 150.0, num: int = 101) -> dict[str, np.ndarray]:
    """Blend the identity with a twist about x, with weight ``t`` from 0 to 1, three ways.

    What skinning does to a vertex skinned to two joints, one of them twisted:
    linear blend skinning averages the matrices; quaternion blending averages
    the quaternions and renormalises (dual-quaternion skinning's rotation part),
    either with the twist's quaternion ``q`` (the same hemisphere as the identity)
    or with ``-q``, the same rotation. Returns ``t [N]`` and, per method, the
    radius a unit circle around the axis keeps (``[N]``) and the twist angle
    it turns by (degrees, ``[N]``).
    """
    import jax
    import jax.numpy as jnp

    from ..body import rotations as rot

    @jax.jit  # one compiled program instead of one per operation
    def blend(t, twist_rad):  # [N, 1], [] -> three [N, 3, 3] (or [N, 9])
        twist = rot.axis_angle_to_matrix(jnp.stack([twist_rad, 0.0 * twist_rad, 0.0 * twist_rad]))
        q_twist = rot.matrix_to_quaternion(twist)[None]
        q_id = jnp.array([[1.0, 0.0, 0.0, 0.0]])
        return ((1 - t) * jnp.eye(3).reshape(1, 9) + t * twist.reshape(1, 9),
                rot.quaternion_to_matrix((1 - t) * q_id + t * q_twist),
                rot.quaternion_to_matrix((1 - t) * q_id - t * q_twist))  # fmt: skip

    t = np.linspace(0.0, 1.0, num)
    p = np.array([0.0, 1.0, 0.0])  # a point on the unit circle around the x axis
    out = {"t": t}
    names = ("matrices (LBS)", "quaternions, q", "quaternions, -q")
    blended = blend(jnp.asarray(t, jnp.float32)[:, None], jnp.float32(np.radians(twist_degrees)))
    for name, mats in zip(names, blended):
        moved = np.asarray(mats, np.float64).reshape(num, 3, 3) @ np.asarray(p)  # [N, 3]
        out[f"{name} radius"] = np.linalg.norm(moved[:, 1:], axis=1)
        angle = np.degrees(np.unwrap(np.arctan2(moved[:, 2], moved[:, 1])))
        out[f"{name} angle"] = angle
    return out


def plot_twist_blend(axes=None, blend=None):
    """Radius and twist angle along a blend of the identity with a twist (two Axes)."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(9, 3))
    blend = twist_blend() if blend is None else blend
    names = [k[: -len(" radius")] for k in blend if k.endswith(" radius")]
    colors = palettes.categorical(len(names), lightness=0.6, chroma=0.14)
    for name, color, ls in zip(names, colors, ["-", "-", "--"]):
        axes[0].plot(blend["t"], blend[f"{name} radius"], color=color, lw=2, ls=ls, label=name)
        axes[1].plot(blend["t"], blend[f"{name} angle"], color=color, lw=2, ls=ls, label=name)
    axes[0].set_ylabel("radius of a unit circle")
    axes[0].set_ylim(0, 1.1)
    axes[1].set_ylabel("twist (degrees)")
    for ax in axes:
        ax.set_xlabel("weight of the twisted joint")
        ax.grid(True, color="#e6e6e6", lw=0.8)
    axes[0].legend(fontsize=8, frameon=False, loc="lower left")
    return axes


@register("rodrigues_gradients", title=RODRIGUES_TITLE)
def rodrigues_gradients(ctx: FigureContext) -> Figure:
    """Where the textbook formula's gradient breaks, and how each fix behaves (8 x 4.5 in)."""
    fig, ax = titled_axes((8, 4.5), RODRIGUES_TITLE, fontsize=12)
    plot_rodrigues_gradients(ax)
    return fig
