"""Motion dynamics as memory items: short- and long-term windows of SMPL poses.

Sun et al. 2021 (§3.1.1) describe a class's motion by short stretches of its
poses. With ``Δt`` frames per item and ``θ_t`` the 72 axis-angle values of frame t:

- a **short-term** item is ``s_t = [θ_t, θ_{t+1}, …, θ_{t+Δt-1}]`` (Δt consecutive
  frames, a quarter of a second at 30 fps with Δt = 8);
- a **long-term** item is ``l_t = [θ_t, θ_{t+K}, …, θ_{t+K(Δt-1)}]`` (Δt frames,
  K apart: the same number of values spanning ``K(Δt-1)+1`` frames).

Items start every ``stride`` frames. Both kinds are ``[Δt, 72]`` arrays, compared
by their L1 distance, so before items are cut every pose is made *canonical*:

1. **The axis-angle wrap.** A rotation vector ``θ`` and ``θ + 2π·axis`` (or
   ``-(2π - |θ|)·axis``) are one rotation, yet far apart in L1. Fitted poses (the
   CMU retargeting optimises axis-angle freely) can leave the principal branch,
   so every joint's vector is mapped back to it, ``|θ| <= π``, through its
   rotation matrix.
2. **The heading.** Clips face any direction, and the root's orientation holds
   that heading: the same walk facing north and south would differ by π in the
   root's values. Each item is turned about the vertical (Y) axis so that its
   first frame faces +Z, the kit's forward. (This is a choice of the kit; the
   paper's Human3.6M poses are not described as canonicalised.)

Taught in ``notebooks/03_memory_bank.ipynb``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from ..body.skeleton import NUM_JOINTS

POSE_SIZE = 3 * NUM_JOINTS  # 72


@dataclasses.dataclass(frozen=True)
class ItemSpec:
    """How items are cut: ``dt`` frames each, long-term frames ``k`` apart, a start every
    ``stride`` frames. Defaults: Sun et al.'s Δt = 8 and K = 3; stride 4 (the kit's choice:
    neighbouring items then share half their frames)."""

    dt: int = 8
    k: int = 3
    stride: int = 4

    def __post_init__(self):
        for name, low in (("dt", 2), ("k", 2), ("stride", 1)):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < low:
                raise ValueError(f"{name}: expected an int >= {low}, got {value!r}")

    def span(self, kind: str) -> int:
        """Frames one item covers: ``dt`` (short) or ``k (dt - 1) + 1`` (long)."""
        if kind == "short":
            return self.dt
        if kind == "long":
            return self.k * (self.dt - 1) + 1
        raise ValueError(f"kind: expected 'short' or 'long', got {kind!r}")

    def frame_offsets(self, kind: str) -> np.ndarray:
        """``[dt]`` frame offsets of an item's frames from its start."""
        step = 1 if kind == "short" else self.k
        self.span(kind)  # validates kind
        return np.arange(self.dt) * step


@jax.jit
def _principal(pose):
    # [..., 24, 3] -> the same rotations with |theta| <= pi
    return matrix_to_axis_angle(axis_angle_to_matrix(pose))


def _bucketed(fn, x: np.ndarray) -> np.ndarray:
    """``fn(x)`` for a jitted, row-wise ``fn``, with ``x``'s first axis padded to a power of
    two (at least 64): clips of every length then share a few compiled shapes."""
    n = x.shape[0]
    size = max(64, 1 << max(0, n - 1).bit_length())
    padded = np.zeros((size,) + x.shape[1:], x.dtype)
    padded[:n] = x
    return np.asarray(fn(jnp.asarray(padded)))[:n]


def wrap_axis_angle(pose) -> np.ndarray:
    """``[..., 72]`` poses with every joint's rotation vector on the principal branch
    (``|θ| <= π``): the same rotations, the shortest vectors."""
    pose = np.asarray(pose, np.float32)
    if pose.shape[-1] != POSE_SIZE:
        raise ValueError(f"pose: expected shape [..., {POSE_SIZE}], got {pose.shape}")
    lead = pose.shape[:-1]
    joints = pose.reshape((-1, NUM_JOINTS, 3))
    return _bucketed(_principal, joints).reshape(lead + (POSE_SIZE,))


@jax.jit
def _face_forward(items):
    # items [N, dt, 72] -> the root turned about Y so that frame 0 faces +Z
    root = axis_angle_to_matrix(items[:, :, :3])  # [N, dt, 3, 3]
    forward = root[:, 0, :, 2]  # [N, 3]: where the body's +Z points at frame 0
    yaw = jnp.arctan2(forward[:, 0], forward[:, 2])  # [N]
    c, s = jnp.cos(-yaw), jnp.sin(-yaw)
    o, i = jnp.zeros_like(c), jnp.ones_like(c)
    turn = jnp.stack([jnp.stack([c, o, s], -1), jnp.stack([o, i, o], -1),
                      jnp.stack([-s, o, c], -1)], -2)  # fmt: skip  # [N, 3, 3] about Y
    root = jnp.einsum("nab,ntbc->ntac", turn, root)
    return items.at[:, :, :3].set(matrix_to_axis_angle(root))


def cut_items(
    pose, spec: ItemSpec = ItemSpec(), kind: str = "short"
) -> tuple[np.ndarray, np.ndarray]:
    """All items of one clip: ``(items [N, dt, 72] float32, starts [N] int)``.

    Args:
      pose: ``[T, 72]`` axis-angle poses of one clip (any branch, any heading).
      spec: item length, long-term spacing and start stride.
      kind: ``"short"`` or ``"long"``.

    Returns canonical items (principal branch, first frame facing +Z; see the
    module docstring) and the start frame of each; none (``N = 0``) when the clip
    is shorter than an item's span.
    """
    pose = np.asarray(pose, np.float32)
    if pose.ndim != 2 or pose.shape[1] != POSE_SIZE:
        raise ValueError(f"pose: expected shape [T, {POSE_SIZE}], got {pose.shape}")
    span = spec.span(kind)
    starts = np.arange(0, pose.shape[0] - span + 1, spec.stride)
    if starts.size == 0:
        return np.zeros((0, spec.dt, POSE_SIZE), np.float32), starts
    frames = starts[:, None] + spec.frame_offsets(kind)[None, :]  # [N, dt]
    items = wrap_axis_angle(pose)[frames]  # [N, dt, 72]
    return _bucketed(_face_forward, items), starts


def raw_items(pose, spec: ItemSpec = ItemSpec(), kind: str = "short") -> np.ndarray:
    """The same windows as :func:`cut_items` without canonicalisation (for comparison)."""
    pose = np.asarray(pose, np.float32)
    starts = np.arange(0, pose.shape[0] - spec.span(kind) + 1, spec.stride)
    return pose[starts[:, None] + spec.frame_offsets(kind)[None, :]]


def l1_distance(a, b) -> np.ndarray:
    """L1 distance between items: ``[..., dt, 72]`` x ``[..., dt, 72] -> [...]``."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.abs(a - b).sum(axis=(-2, -1))


def random_walk_items(key, n: int, dt: int = 8, dims: int = POSE_SIZE) -> np.ndarray:
    """``[n, dt * dims]`` float64 windows of ``dt`` frames, sliding one frame at a time
    along a smooth random walk in ``dims`` angles (its velocity is itself a random walk,
    steps of 0.002 rad): motion-like items with no action in them, for benchmarks,
    tests and the notebook's damping experiment. ``key``: a ``jax.random`` key."""
    if not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n: expected an int >= 1, got {n!r}")
    steps = np.asarray(jax.random.normal(key, (n + dt - 1, dims), jnp.float32), np.float64)
    pose = np.cumsum(np.cumsum(steps, axis=0) * 0.002, axis=0)
    return pose[np.arange(n)[:, None] + np.arange(dt)].reshape(n, dt * dims)
