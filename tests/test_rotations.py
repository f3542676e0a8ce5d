"""Rotation conversions: exact values, round trips, gradients at zero."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numerics import assert_close, assert_near, is_close
from scipy.spatial.transform import Rotation

from actionkit.body import rotations as rot

finite = st.floats(-4.0, 4.0, allow_nan=False, width=32)
rotvecs = arrays(np.float32, (5, 3), elements=finite)


def _is_rotation(m):
    """``R R^T = I`` and ``det R = 1`` to float32 rounding (entries are at most 1)."""
    m = np.asarray(m, np.float64)  # a float32 matrix, checked in float64
    eye = np.broadcast_to(np.eye(3), m.shape)
    assert_close(m @ np.swapaxes(m, -1, -2), eye, scale=1.0, dtype=np.float32)
    assert_close(np.linalg.det(m), 1.0, scale=1.0, dtype=np.float32)


@given(rotvecs)
def test_axis_angle_matches_scipy_and_is_orthonormal(w):
    m = rot.axis_angle_to_matrix(w)
    _is_rotation(m)
    # sin and cos of a float32 angle t round at the size of t (up to 4 sqrt 3), not of R
    angle = max(1.0, float(np.linalg.norm(w, axis=-1).max()))
    assert_close(m, Rotation.from_rotvec(w.astype(np.float64)).as_matrix(), scale=angle)


def test_exact_values():
    m = rot.axis_angle_to_matrix(jnp.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]]))
    np.testing.assert_array_equal(m[0], np.eye(3))
    # 2 ulp of 1.0 (cos(float32(pi / 2)) alone is -4.4e-8)
    assert_close(m[1], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], scale=1.0, ulps=2)
    # half-turn about x
    assert_close(
        rot.axis_angle_to_matrix(jnp.array([np.pi, 0.0, 0.0])),
        np.diag([1.0, -1.0, -1.0]),
        scale=np.pi,  # t = float32(pi) is off by half an ulp of pi: sin(t) = -8.7e-8
        ulps=4,
    )


@given(rotvecs)
def test_axis_angle_round_trip(w):
    # wrap into angle <= pi so the round trip is unique
    ref = Rotation.from_rotvec(w.astype(np.float64)).as_rotvec().astype(np.float32)
    back = rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(ref))
    # row by row: angles are at most pi, and the round trip rounds at that size
    same = np.array([is_close(b, r, scale=np.pi) for b, r in zip(back, ref)])
    # at pi, w and -w coincide: the round trip may return either
    near_pi = np.abs(np.linalg.norm(ref, axis=-1) - np.pi) < 1e-3
    assert np.all(same | near_pi), (ref, back)
    _is_rotation(rot.axis_angle_to_matrix(back))


@given(arrays(np.float32, (4, 6), elements=finite))
@example(
    np.array([[-3.0, 0.015625, 0.015625, -1.0, 0.015625, 0.015625]] * 4, np.float32)
)  # near-parallel halves
def test_6d_maps_to_rotation_and_round_trips(d6):
    a1, a2 = d6[:, :3], d6[:, 3:]
    norms = np.linalg.norm(a1, axis=-1) * np.linalg.norm(a2, axis=-1)
    sin_angle = np.linalg.norm(np.cross(a1, a2), axis=-1) / np.maximum(norms, 1e-30)
    d6 = d6[(sin_angle > 1e-3) & (norms > 1e-4)]  # halves far enough from parallel
    if len(d6) == 0:
        return
    m = rot.rotation_6d_to_matrix(d6)
    _is_rotation(m)
    # the first row keeps a1's direction: 6D = first two rows
    a1n = d6[:, :3] / np.linalg.norm(d6[:, :3], axis=-1, keepdims=True)
    assert_close(m[:, 0, :], a1n, scale=1.0)
    assert_close(rot.rotation_6d_to_matrix(rot.matrix_to_rotation_6d(m)), m, scale=1.0)


def test_6d_keeps_first_two_rows():
    m = rot.axis_angle_to_matrix(jnp.array([0.3, -0.5, 0.9]))
    np.testing.assert_array_equal(rot.matrix_to_rotation_6d(m), np.asarray(m)[:2].reshape(6))


@given(rotvecs)
def test_quaternion_round_trip(w):
    m = rot.axis_angle_to_matrix(w)
    q = rot.matrix_to_quaternion(m)
    assert np.all(np.asarray(q)[:, 0] >= 0)
    assert_close(np.linalg.norm(q, axis=-1), 1.0, scale=1.0, dtype=np.float32)
    assert_close(rot.quaternion_to_matrix(q), m, scale=1.0)
    scipy_q = Rotation.from_matrix(np.asarray(m, np.float64)).as_quat(scalar_first=True)
    scipy_q *= np.sign(scipy_q[:, :1] + 1e-12)
    assert_close(q, scipy_q, scale=1.0, dtype=np.float32)


def test_gradient_at_zero_is_exact():
    # dR/dw_k at w = 0 is skew(e_k), and no NaN anywhere in the chain
    jac = jax.jacfwd(rot.axis_angle_to_matrix)(jnp.zeros(3))  # [3, 3, 3(k)]
    for k in range(3):
        np.testing.assert_array_equal(jac[..., k], rot.skew(jnp.eye(3)[k]))
    jac_rev = jax.jacrev(rot.axis_angle_to_matrix)(jnp.zeros(3))
    np.testing.assert_array_equal(jac_rev, jac)
    g = jax.grad(lambda w: rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(w)).sum())(
        jnp.zeros(3)
    )
    assert_close(g, np.ones(3), scale=1.0)


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-4, 9.9e-3, 1e-2, 1.01e-2, 0.3, 3.0])
def test_gradient_matches_finite_differences(angle):
    # in float64, across the small-angle switch, so the two branches join smoothly
    with jax.enable_x64(True):
        axis = np.array([0.48, -0.6, 0.64])
        w = jnp.asarray(angle * axis, jnp.float64)
        f = lambda w: rot.axis_angle_to_matrix(w)  # noqa: E731
        jac = np.asarray(jax.jacfwd(f)(w))
        eps = 1e-6
        fd = np.stack(
            [
                (np.asarray(f(w + eps * e)) - np.asarray(f(w - eps * e))) / (2 * eps)
                for e in np.eye(3)
            ],
            axis=-1,
        )
        assert_near(jac, fd, atol=1e-8,
                    why="central differences, h = 1e-6 in float64: ~1e-10 cancellation and "
                        "O(h^2) truncation")  # fmt: skip
        if angle > 0:
            jac_inv = np.asarray(jax.jacfwd(rot.matrix_to_axis_angle)(f(w)))
            # d(log)/dR composed with d(exp)/dw is the identity on rotation vectors
            # float64 rounding, except where the log's small-angle series (below 2e-2)
            # drops its (s/c)^6 / 7 term: its derivative is ~3e-14 at the switch
            assert_near(np.einsum("iab,abj->ij", jac_inv, jac), np.eye(3), atol=1e-13,
                        why="log's truncated small-angle series, ~3e-14 near 2e-2")  # fmt: skip


def test_float32_gradients_finite_near_zero():
    for scale in [0.0, 1e-30, 1e-12, 1e-6, 1e-3]:
        w = jnp.full((3,), scale, jnp.float32)
        for fn in (
            rot.axis_angle_to_matrix,
            lambda w: rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(w)),
        ):
            assert np.all(np.isfinite(jax.jacrev(fn)(w)))


def test_leading_batch_dims():
    w = jax.random.normal(jax.random.key(1), (2, 3, 4, 3))
    assert rot.axis_angle_to_matrix(w).shape == (2, 3, 4, 3, 3)
    assert rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(w)).shape == (2, 3, 4, 3)
    assert rot.rotation_6d_to_matrix(jnp.broadcast_to(jnp.arange(6.0), (2, 3, 6))).shape == (
        2,
        3,
        3,
        3,
    )


def test_bad_input_errors():
    with pytest.raises(ValueError, match=r"rotvec: expected shape \[\.\.\., 3\], got \(4, 2\)"):
        rot.axis_angle_to_matrix(jnp.zeros((4, 2)))
    with pytest.raises(TypeError, match="rotvec: expected a floating-point array, got dtype int32"):
        rot.axis_angle_to_matrix(jnp.zeros((4, 3), jnp.int32))
    with pytest.raises(ValueError, match=r"d6: expected shape \[\.\.\., 6\]"):
        rot.rotation_6d_to_matrix(jnp.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"matrix: expected shape \[\.\.\., 3, 3\], got \(3,\)"):
        rot.matrix_to_axis_angle(jnp.zeros(3))


def test_rodrigues_figure_data():
    # what the rodrigues_gradients figure shows: the textbook gradient is NaN at
    # the rest pose, the kit's stays within float32 rounding everywhere
    from actionkit.figures.rotation_figs import rodrigues_gradient_errors

    errors = rodrigues_gradient_errors(np.array([0.0, 1e-6, 1e-4, 1e-2, 1.0, 3.0]))
    textbook, epsilon, kit = errors.values()
    assert np.isnan(textbook[0]) and np.all(np.isfinite(textbook[1:]))
    assert_close(kit, np.zeros_like(kit), scale=1.0, ulps=2, dtype=np.float32)  # relative errors
    assert epsilon[2] > 100 * kit[2]  # 1 - cos(t) cancels in float32 near 1e-4
