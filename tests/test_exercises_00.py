"""Notebook 00's exercise checks: right answers in several spellings pass, stubs say
"not done", each recognised mistake is named, and no wrong verdict gives the answer."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from actionkit.body import exercises
from actionkit.body.rotations import axis_angle_to_matrix, skew
from actionkit.body.skeleton import SMPL_PARENTS
from actionkit.body.smpl import pose_features
from actionkit.checks import NOT_DONE, RIGHT, WRONG
from actionkit.figures.rotation_figs import textbook_rodrigues
from tests.numerics import assert_close


def stub(*args):
    raise NotImplementedError("your code here")


def returns_none(*args):
    return None


def broken(*args):
    raise RuntimeError("todo")


# --- exercise 1: Rodrigues for angles above zero ---------------------------------------


def _rodrigues_parts(w):
    theta = jnp.linalg.norm(w)
    return theta, skew(w / theta)


def rodrigues_unit_axis(w):
    theta, k = _rodrigues_parts(w)
    return jnp.eye(3) + jnp.sin(theta) * k + (1 - jnp.cos(theta)) * k @ k


def rodrigues_unnormalised(w):  # the same formula with K = skew(w) and divided coefficients
    theta = jnp.linalg.norm(w)
    k = skew(w)
    return jnp.eye(3) + jnp.sin(theta) / theta * k + (1 - jnp.cos(theta)) / theta**2 * (k @ k)


def rodrigues_outer_product(w):  # cos I + sin K + (1 - cos) k k^T
    theta = jnp.sqrt(jnp.sum(w * w))
    k = w / theta
    return (
        jnp.cos(theta) * jnp.eye(3)
        + jnp.sin(theta) * skew(k)
        + (1 - jnp.cos(theta)) * jnp.outer(k, k)
    )


def rodrigues_transposed(w):
    return rodrigues_unit_axis(w).T


def rodrigues_k_of_w(w):
    theta, k = jnp.linalg.norm(w), skew(w)
    return jnp.eye(3) + jnp.sin(theta) * k + (1 - jnp.cos(theta)) * k @ k


def rodrigues_swapped(w):
    theta, k = _rodrigues_parts(w)
    return jnp.eye(3) + (1 - jnp.cos(theta)) * k + jnp.sin(theta) * k @ k


def rodrigues_minus(w):
    theta, k = _rodrigues_parts(w)
    return jnp.eye(3) + jnp.sin(theta) * k - (1 - jnp.cos(theta)) * k @ k


def rodrigues_no_identity(w):
    theta, k = _rodrigues_parts(w)
    return jnp.sin(theta) * k + (1 - jnp.cos(theta)) * k @ k


def rodrigues_numpy(w):  # right values, but JAX cannot trace np.sin
    w = np.asarray(w, np.float64)
    theta = np.linalg.norm(w)
    k = np.asarray(skew(w / theta))
    return np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k


@pytest.mark.parametrize(
    "fn",
    [
        rodrigues_unit_axis,
        rodrigues_unnormalised,
        rodrigues_outer_product,
        textbook_rodrigues,
        axis_angle_to_matrix,
    ],
)
def test_rodrigues_accepts_every_spelling(fn):
    verdict = exercises.check_rodrigues(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(None) is fn


@pytest.mark.parametrize("fn", [stub, returns_none, "not a function"])
def test_rodrigues_stub_is_not_done(fn):
    assert exercises.check_rodrigues(fn).status == NOT_DONE


@pytest.mark.parametrize(
    "fn, words",
    [
        (rodrigues_transposed, "inverse rotation"),
        (rodrigues_k_of_w, "unit axis"),
        (rodrigues_swapped, "swapped"),
        (rodrigues_minus, "wrong sign"),
        (rodrigues_no_identity, "identity is missing"),
        (rodrigues_numpy, "jax.numpy"),
        (lambda w: jnp.eye(4), "[3, 3]"),
        (lambda w: jnp.full((3, 3), jnp.nan), "NaN"),
        (lambda w: 2 * rodrigues_unit_axis(w), "not a rotation"),
        (lambda w: rodrigues_unit_axis(0.5 * w), "not the right one"),
        (broken, "raised RuntimeError"),
    ],
)
def test_rodrigues_names_the_mistake(fn, words):
    verdict = exercises.check_rodrigues(fn)
    assert verdict.status == WRONG and words in verdict.message, verdict


# --- exercise 2: rest offsets ----------------------------------------------------------


def offsets_numpy(joints, parents):
    joints, parents = np.asarray(joints), np.asarray(parents)
    out = joints.copy()
    out[1:] -= joints[parents[1:]]
    return out


def offsets_loop(joints, parents):
    return jnp.stack([joints[j] - (joints[p] if p >= 0 else 0.0) for j, p in enumerate(parents)])


def offsets_list(joints, parents):  # a nested list of floats is an answer too
    return offsets_numpy(joints, parents).tolist()


@pytest.mark.parametrize("fn", [offsets_numpy, offsets_loop, offsets_list, exercises.rest_offsets])
def test_rest_offsets_accepts_every_spelling(fn):
    verdict = exercises.check_rest_offsets(fn)
    assert verdict.status == RIGHT, verdict


def test_rest_offsets_reference_is_the_kits_forward_kinematics():
    # the rest offsets are the translations of forward kinematics' local transforms:
    # with every rotation the identity, G_j's translation is the rest joint again
    from actionkit.body.kinematics import forward_kinematics

    joints = jax.random.normal(jax.random.key(3), (24, 3))
    offsets = exercises.rest_offsets(joints, SMPL_PARENTS)
    chained = np.zeros((24, 3))
    for j, p in enumerate(SMPL_PARENTS):
        chained[j] = offsets[j] + (chained[p] if p >= 0 else 0.0)
    assert_close(chained, joints, scale=8.0)  # sums along chains of up to 8 bones
    world = forward_kinematics(jnp.broadcast_to(jnp.eye(3), (24, 3, 3)), joints, SMPL_PARENTS)
    assert_close(world[:, :3, 3], joints, scale=8.0)


@pytest.mark.parametrize("fn", [stub, returns_none])
def test_rest_offsets_stub_is_not_done(fn):
    assert exercises.check_rest_offsets(fn).status == NOT_DONE


@pytest.mark.parametrize(
    "fn, words",
    [
        (lambda j, p: offsets_numpy(j, p) * np.r_[0, np.ones(23)][:, None], "root"),
        (lambda j, p: np.asarray(j) - np.asarray(j)[np.asarray(p)], "root"),  # p[0] = -1
        (lambda j, p: -offsets_numpy(j, p), "sign"),
        (lambda j, p: np.r_[np.asarray(j)[:1], -offsets_numpy(j, p)[1:]], "sign"),
        (lambda j, p: np.asarray(j) - np.asarray(j)[0], "from the root"),
        (lambda j, p: np.asarray(j)[np.maximum(np.asarray(p), 0)], "parents' positions"),
        (lambda j, p: np.asarray(j)[1:], "one offset per joint"),
        (lambda j, p: np.asarray(j) - np.asarray(j)[np.r_[0, np.arange(23)]], "parents[j]"),
        (broken, "raised"),
    ],
)
def test_rest_offsets_names_the_mistake(fn, words):
    verdict = exercises.check_rest_offsets(fn)
    assert verdict.status == WRONG and words in verdict.message, verdict


# --- exercise 3: the pose feature ------------------------------------------------------


EYE = jnp.eye(3)[None]  # [1, 3, 3]: the tests run with jax_numpy_rank_promotion="raise"


def features_single(r):
    return (r[1:] - EYE).reshape(-1)


def features_numpy(r):
    r = np.asarray(r)
    return np.concatenate([(r[j] - np.eye(3)).ravel() for j in range(1, 24)])


@pytest.mark.parametrize("fn", [pose_features, features_single, features_numpy])
def test_pose_features_accepts_every_spelling(fn):
    verdict = exercises.check_pose_features(fn)
    assert verdict.status == RIGHT, verdict


@pytest.mark.parametrize("fn", [stub, returns_none])
def test_pose_features_stub_is_not_done(fn):
    assert exercises.check_pose_features(fn).status == NOT_DONE


@pytest.mark.parametrize(
    "fn, words",
    [
        (lambda r: (r - EYE).reshape(-1), "216"),
        (lambda r: r[1:].reshape(-1), "identity"),
        (lambda r: jnp.swapaxes(r[1:] - EYE, -1, -2).reshape(-1), "column by column"),
        (lambda r: (r[:-1] - EYE).reshape(-1), "root, joint 0"),
        (lambda r: (EYE - r[1:]).reshape(-1), "sign"),
        (lambda r: (r[1:] - EYE).reshape(23, 9), "flatten"),
        (lambda r: 2 * features_single(r), "row by row"),
        (broken, "raised"),
    ],
)
def test_pose_features_names_the_mistake(fn, words):
    verdict = exercises.check_pose_features(fn)
    assert verdict.status == WRONG and words in verdict.message, verdict


# --- exercise 4: SMPL-H's pose feature size --------------------------------------------

ANSWER = 459  # 51 non-root joints x 9 entries of R_j - I


@pytest.mark.parametrize("value", [ANSWER, 9 * (52 - 1), 459.0, np.int64(459), "459"])
def test_smplh_count_accepts_every_spelling(value):
    verdict = exercises.check_smplh_feature_count(value)
    assert verdict.status == RIGHT, verdict


@pytest.mark.parametrize("value", [None, ...])
def test_smplh_count_stub_is_not_done(value):
    assert exercises.check_smplh_feature_count(value).status == NOT_DONE


@pytest.mark.parametrize(
    "value, words",
    [
        (468, "root"),  # 52 x 9
        (153, "3 numbers per joint"),  # 51 x 3
        (156, "3 numbers per joint"),  # 52 x 3
        (207, "SMPL's count"),
        (216, "SMPL's 24 joints"),
        (477, "not SMPL plus"),  # (24 + 30 - 1) x 9
        (486, "not SMPL plus"),  # (24 + 30) x 9
        (270, "finger joints only"),
        (189, "body joints only"),
        (324, "one hand"),
        (460, "count the joints"),
        ("many", "should be a number"),
    ],
)
def test_smplh_count_names_the_mistake_without_the_answer(value, words):
    verdict = exercises.check_smplh_feature_count(value)
    assert verdict.status == WRONG and words in verdict.message, verdict
    assert str(ANSWER) not in str(verdict)
    assert "51" not in str(verdict)  # nor the joint count that gives it away


def test_no_wrong_verdict_of_any_check_gives_the_answer():
    # the function checks' answers are code, but none may print the count either
    messages = [
        exercises.check_rodrigues(rodrigues_swapped).message,
        exercises.check_rest_offsets(lambda j, p: -offsets_numpy(j, p)).message,
        exercises.check_pose_features(lambda r: (r - EYE).reshape(-1)).message,
    ]
    assert all(str(ANSWER) not in m for m in messages)
