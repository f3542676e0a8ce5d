"""quaternion_multiply, and the data behind notebook 00's rotation plots
(the continuity sweep, the twist blend, the textbook and smplx Rodrigues)."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial.transform import Rotation

from actionkit.body import rotations as rot
from actionkit.figures import rotation_figs as rf
from tests.numerics import assert_close


def random_quaternions(key, n):
    q = jax.random.normal(key, (n, 4))
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def test_quaternion_multiply_composes_like_matrices():
    ka, kb = jax.random.split(jax.random.key(0))
    a, b = random_quaternions(ka, 16), random_quaternions(kb, 16)
    ab = rot.quaternion_multiply(a, b)
    want = rot.quaternion_to_matrix(a) @ rot.quaternion_to_matrix(b)
    assert_close(rot.quaternion_to_matrix(ab), want, scale=1.0)
    assert_close(jnp.linalg.norm(ab, axis=-1), np.ones(16), scale=1.0)  # unit stays unit


def test_quaternion_multiply_matches_scipy():
    # scipy stores (x, y, z, w); the kit (w, x, y, z)
    ka, kb = jax.random.split(jax.random.key(1))
    a, b = np.asarray(random_quaternions(ka, 8)), np.asarray(random_quaternions(kb, 8))
    xyzw = lambda q: np.concatenate([q[:, 1:], q[:, :1]], 1)
    want = (Rotation.from_quat(xyzw(a)) * Rotation.from_quat(xyzw(b))).as_quat()
    got = xyzw(np.asarray(rot.quaternion_multiply(a, b)))
    sign = np.sign(np.sum(got * want, axis=1, keepdims=True))  # q and -q: the same rotation
    assert_close(got, sign * want, scale=1.0)


def test_quaternion_multiply_identity_inverse_and_broadcast():
    q = random_quaternions(jax.random.key(2), 5)
    one = jnp.array([1.0, 0.0, 0.0, 0.0])
    assert_close(rot.quaternion_multiply(one, q), q, scale=1.0)  # [4] x [5, 4] broadcasts
    assert_close(rot.quaternion_multiply(q, one), q, scale=1.0)
    conj = q * jnp.array([[1.0, -1.0, -1.0, -1.0]])
    assert_close(rot.quaternion_multiply(q, conj), jnp.broadcast_to(one, q.shape), scale=1.0)
    # i j = k, j i = -k: the product does not commute
    i, j = jnp.array([0.0, 1, 0, 0]), jnp.array([0.0, 0, 1, 0])
    assert_close(rot.quaternion_multiply(i, j), jnp.array([0.0, 0, 0, 1]), scale=1.0)
    assert_close(rot.quaternion_multiply(j, i), jnp.array([0.0, 0, 0, -1]), scale=1.0)


def test_quaternion_multiply_rejects_bad_shapes():
    import pytest

    with pytest.raises(ValueError, match=r"a: expected shape \[\.\.\., 4\], got \(3,\)"):
        rot.quaternion_multiply(jnp.zeros(3), jnp.zeros(4))


def test_textbook_and_smplx_rodrigues():
    w = jnp.array([0.3, -0.2, 0.9])
    assert_close(rf.textbook_rodrigues(w), rot.axis_angle_to_matrix(w), scale=1.0)
    # smplx's angle |w + 1e-8| is off by ~1e-8: below float32 rounding at this angle
    assert_close(rf.smplx_rodrigues(w), rot.axis_angle_to_matrix(w), scale=1.0)
    zero = jnp.zeros(3)
    assert bool(jnp.isnan(rf.textbook_rodrigues(zero)).all())
    np.testing.assert_array_equal(rf.smplx_rodrigues(zero), np.eye(3))
    # at w = 0 smplx's axis is 0 / |1e-8 (1, 1, 1)| = 0 and the gradient is exactly skew(e_k)
    jac = jax.jacfwd(rf.smplx_rodrigues)(zero)
    np.testing.assert_array_equal(jac, jax.jacfwd(rot.axis_angle_to_matrix)(zero))


def test_rotation_sweep_jumps_only_where_it_should():
    angles, reps = rf.rotation_sweep(num=181)
    assert angles[0] == 0 and np.isclose(angles[-1], 2 * np.pi)
    steps = {k: np.linalg.norm(np.diff(v, axis=0), axis=1) for k, v in reps.items()}
    aa, quat, six = steps.values()
    grid_step = angles[1]
    # axis-angle flips from +pi n to -pi n at half a turn: a jump of 2 pi
    assert abs(aa.max() - 2 * np.pi) < 2 * grid_step
    assert 89 <= np.argmax(aa) <= 90  # at 180 degrees
    # the kit's quaternion keeps w >= 0, so it jumps from q to -q there: a jump of 2
    assert abs(quat.max() - 2.0) < grid_step
    # 6D is a smooth function of the matrix: steps of at most ~sqrt(2) x the angle step
    assert six.max() < 2 * grid_step
    assert aa.shape == quat.shape == six.shape == (180,)


def test_twist_blend_shows_the_candy_wrapper():
    # computed in float32, returned as float64: compare at float32 rounding
    close = lambda a, b, scale: assert_close(a, b, scale=scale, dtype=np.float32)
    blend = rf.twist_blend(150.0, num=101)
    half = 50  # weight 0.5
    # averaging the matrices shrinks the circle to |cos(75 deg)|
    close(blend["matrices (LBS) radius"][half], abs(np.cos(np.radians(75))), 1.0)
    # blending quaternions keeps a rotation: the radius stays 1 ...
    close(blend["quaternions, q radius"], np.ones(101), 1.0)
    close(blend["quaternions, -q radius"], np.ones(101), 1.0)
    # ... q goes the short way to 150 degrees, -q (the same rotation) the long way
    close(blend["quaternions, q angle"][[0, half, -1]], [0.0, 75.0, 150.0], 360.0)
    close(blend["quaternions, -q angle"][[0, half, -1]], [0.0, -105.0, -210.0], 360.0)


def test_plot_functions_draw(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 5, figsize=(12, 3))
    rf.plot_rotation_sweep(axes[:3])
    rf.plot_twist_blend(axes[3:])
    assert len(axes[0].lines) == 3 + 1 and len(axes[2].lines) == 6 + 1  # + the 180 line
    assert len(axes[3].lines) == 3
    fig.savefig(tmp_path / "plots.png")
    plt.close(fig)
