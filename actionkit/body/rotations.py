"""Rotation representations in pure JAX, batched over any leading dims ``...``.

Conventions: right-handed, radians, matrices act on column vectors (``x' = R x``).

- axis-angle ``[..., 3]``: the rotation vector ``w = angle * axis``.
- matrix ``[..., 3, 3]``.
- 6D ``[..., 6]``: the **first two rows** of the matrix, row-major
  (``R[..., :2, :]`` flattened), as in ACTOR and PyTorch3D. Zhou et al. (2019)
  keep the first two columns instead; for a rotation the two differ by a transpose.
- quaternion ``[..., 4]``: ``(w, x, y, z)``, scalar first.

Taught in ``notebooks/00_smpl_forward.ipynb``.
"""

from __future__ import annotations

import jax.numpy as jnp

# Below this squared angle the Taylor series replaces sin(t)/t. At t = 1e-2 the
# series' first dropped term (t^6 / 5040) is ~2e-16, below float64 rounding.
_SMALL_ANGLE_SQ = 1e-4


def _check_last(x, name: str, dims: tuple[int, ...]):
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        raise TypeError(f"{name}: expected a floating-point array, got dtype {x.dtype}")
    if x.shape[x.ndim - len(dims) :] != dims or x.ndim < len(dims):
        want = ", ".join(["..."] + [str(d) for d in dims])
        raise ValueError(f"{name}: expected shape [{want}], got {tuple(x.shape)}")
    return x


def _sinc_and_half_cosc(theta_sq):
    """Return ``sin(t)/t`` and ``(1 - cos t)/t^2`` for ``t = sqrt(theta_sq)``.

    Both are smooth, even functions of t; written in t^2 with a Taylor branch
    near zero so that values *and* gradients are exact there (no 0/0). The
    ``where`` is applied twice so the unused branch never sees t = 0 either.
    """
    small = theta_sq < _SMALL_ANGLE_SQ
    safe_sq = jnp.where(small, jnp.ones_like(theta_sq), theta_sq)
    t = jnp.sqrt(safe_sq)
    half = 0.5 * t
    sinc = jnp.sin(t) / t
    # 1 - cos t = 2 sin^2(t/2): no cancellation for small t in float32
    half_cosc = 0.5 * jnp.square(jnp.sin(half) / half)
    s = theta_sq
    sinc_series = 1.0 - s / 6.0 + s * s / 120.0
    half_cosc_series = 0.5 - s / 24.0 + s * s / 720.0
    return jnp.where(small, sinc_series, sinc), jnp.where(small, half_cosc_series, half_cosc)


def skew(v):
    """Cross-product matrix: ``skew(v) @ x == cross(v, x)``. ``[..., 3] -> [..., 3, 3]``."""
    v = jnp.asarray(v)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = jnp.zeros_like(x)
    return jnp.stack(
        [jnp.stack([o, -z, y], -1), jnp.stack([z, o, -x], -1), jnp.stack([-y, x, o], -1)], -2
    )


def axis_angle_to_matrix(rotvec):
    """Rodrigues' formula: ``R = I + a K + b K^2`` with ``K = skew(w)``.

    Here ``a = sin(t)/t`` and ``b = (1 - cos t)/t^2`` for ``t = |w|``, so the
    unnormalised ``K`` is used and no axis is ever divided out: at ``w = 0``
    the result is exactly ``I`` and ``dR/dw_k = skew(e_k)``.

    Args:
      rotvec: ``[..., 3]`` rotation vectors (radians).
    Returns:
      ``[..., 3, 3]`` rotation matrices.
    """
    rotvec = _check_last(rotvec, "rotvec", (3,))
    a, b = _sinc_and_half_cosc(jnp.sum(jnp.square(rotvec), axis=-1))
    k = skew(rotvec)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=rotvec.dtype), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def matrix_to_quaternion(matrix):
    """Rotation matrix to unit quaternion ``(w, x, y, z)`` with ``w >= 0``.

    Shepperd's method: of the four algebraically equal formulas, use the one
    whose pivot (``4 w^2``, ``4 x^2``, ...) is largest, so we never divide by
    a number near zero. ``[..., 3, 3] -> [..., 4]``.
    """
    m = _check_last(matrix, "matrix", (3, 3))
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # each candidate is 4 * (w, x, y, z) * (its pivot component)
    cands = jnp.stack(
        [
            jnp.stack([1 + m00 + m11 + m22, m21 - m12, m02 - m20, m10 - m01], -1),
            jnp.stack([m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20], -1),
            jnp.stack([m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21], -1),
            jnp.stack([m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22], -1),
        ],
        -2,
    )  # [..., 4 candidates, 4]
    pivots = jnp.stack([cands[..., i, i] for i in range(4)], -1)  # [..., 4]
    best = jnp.argmax(pivots, axis=-1)
    q = jnp.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    return jnp.where(q[..., :1] < 0, -q, q)


def quaternion_to_matrix(quat):
    """Unit quaternion ``(w, x, y, z)`` to rotation matrix. ``[..., 4] -> [..., 3, 3]``.

    The input is normalised first, so any non-zero quaternion is accepted.
    """
    q = _check_last(quat, "quat", (4,))
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def quaternion_multiply(a, b):
    """Hamilton product ``a b`` of quaternions ``(w, x, y, z)``. ``[..., 4], [..., 4] -> [..., 4]``.

    For unit quaternions it composes rotations like the matrix product:
    ``quaternion_to_matrix(a b) == quaternion_to_matrix(a) @ quaternion_to_matrix(b)``
    (``b`` acts first). Leading dims broadcast.
    """
    a, b = jnp.broadcast_arrays(_check_last(a, "a", (4,)), _check_last(b, "b", (4,)))
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - jnp.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + jnp.cross(av, bv)
    return jnp.concatenate([w, v], axis=-1)


def quaternion_to_axis_angle(quat):
    """Unit quaternion to rotation vector with angle in ``[0, pi]``. ``[..., 4] -> [..., 3]``.

    ``w = 2 atan2(|v|, q_w) v / |v|``, with ``atan2(s, c)/s`` taken by its series
    near ``s = 0`` so the identity maps to exactly zero with finite gradients.
    """
    q = _check_last(quat, "quat", (4,))
    q = jnp.where(q[..., :1] < 0, -q, q)  # same rotation, angle <= pi
    v = q[..., 1:]
    s_sq = jnp.sum(jnp.square(v), axis=-1)
    c = q[..., 0]
    small = s_sq < _SMALL_ANGLE_SQ
    safe_sq = jnp.where(small, jnp.ones_like(s_sq), s_sq)
    s = jnp.sqrt(safe_sq)
    ratio = jnp.arctan2(s, c) / s
    # atan(s/c)/s = (1/c)(1 - (s/c)^2/3 + (s/c)^4/5) for small s, c ~ 1
    safe_c = jnp.where(small, c, jnp.ones_like(c))
    u = s_sq / jnp.square(safe_c)
    series = (1.0 - u / 3.0 + u * u / 5.0) / safe_c
    return (2.0 * jnp.where(small, series, ratio))[..., None] * v


def matrix_to_axis_angle(matrix):
    """Inverse of :func:`axis_angle_to_matrix`, angle in ``[0, pi]``. ``[..., 3, 3] -> [..., 3]``.

    Goes through the quaternion, which stays well conditioned near ``pi`` where
    the direct ``arccos((tr R - 1) / 2)`` formula loses the axis.
    """
    return quaternion_to_axis_angle(matrix_to_quaternion(matrix))


def rotation_6d_to_matrix(d6):
    """6D representation (first two rows) to rotation matrix, by Gram-Schmidt.

    Row 1 is ``a1 / |a1|``; row 2 is ``a2`` minus its component along row 1,
    normalised; row 3 is their cross product. Any 6-vector whose two halves are
    not parallel maps to a valid rotation. ``[..., 6] -> [..., 3, 3]``.

    Row 2 is computed as ``n x b1`` with ``n = normalise(b1 x a2)``, which is
    the same vector (``(b1 x a2) x b1 = a2 - (b1 . a2) b1``) but stays
    orthogonal to row 1 to float rounding even when ``a1`` and ``a2`` are
    nearly parallel, where the subtraction loses digits.
    """
    d6 = _check_last(d6, "d6", (6,))
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = a1 / jnp.linalg.norm(a1, axis=-1, keepdims=True)
    n = jnp.cross(b1, a2)
    b3 = n / jnp.linalg.norm(n, axis=-1, keepdims=True)
    b2 = jnp.cross(b3, b1)
    return jnp.stack([b1, b2, b3], axis=-2)


def matrix_to_rotation_6d(matrix):
    """Keep the first two rows of a rotation matrix. ``[..., 3, 3] -> [..., 6]``."""
    m = _check_last(matrix, "matrix", (3, 3))
    return m[..., :2, :].reshape(m.shape[:-2] + (6,))
