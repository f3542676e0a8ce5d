"""Notebook 01's checks: right answers in every usual spelling pass and are handed on,
stubs say what to do, unknown inputs get a clear verdict (never an exception), each
recognised mistake is named, and no wrong-answer message gives the answer away."""

import jax.numpy as jnp
import numpy as np
import pytest

from actionkit.body import exercises
from actionkit.body.evaluate import distance_to_line
from actionkit.body.fitting import scale_components
from actionkit.body.makehuman import assets, build
from actionkit.body.skeleton import SMPL_JOINT_NAMES
from actionkit.checks import NOT_DONE, RIGHT, WRONG

ANSWERS = {
    "LHipJoint": "pelvis",
    "RHipJoint": "pelvis",
    "Neck1": "neck",
    "LeftHandFinger1": "left_hand",
    "RightHandFinger1": "right_hand",
}
OFFICIAL = {  # the same, as the official SMPL files spell the joints
    "LHipJoint": "Pelvis",
    "RHipJoint": "Pelvis",
    "Neck1": "Neck",
    "LeftHandFinger1": "L_Hand",
    "RightHandFinger1": "R_Hand",
}


def spellings(name: str) -> set[str]:
    """Ways a message could name a joint."""
    return {name, name.replace("_", " "), name.replace("_", ""), name.replace("_", "-")}


def reveals(message: str, name: str) -> bool:
    text = message.lower()
    return any(s.lower() in text for s in spellings(name))


# --- exercise 1: merged bones -------------------------------------------------------------


@pytest.mark.parametrize("name, want", [
    ("left_hand", "left_hand"), ("Left Hand", "left_hand"), ("left-hand", "left_hand"),
    ("LeftHand", "left_hand"), ("L_Hand", "left_hand"), ("l_hand", "left_hand"),
    (" pelvis ", "pelvis"), ("Pelvis", "pelvis"), ("Spine_1", "spine1"), (22, "left_hand"),
    (np.int64(0), "pelvis"), ("R_Collar", "right_collar"),
    ("hand", None), (24, None), (-1, None), (True, None), (None, None), (2.0, None),
])  # fmt: skip
def test_joint_names_in_every_usual_spelling(name, want):
    assert exercises.smpl_joint_name(name) == want


@pytest.mark.parametrize("answers", [
    ANSWERS,
    OFFICIAL,
    {b: SMPL_JOINT_NAMES.index(j) for b, j in ANSWERS.items()},
    {b: j.replace("_", " ").title() for b, j in ANSWERS.items()},
    {**ANSWERS, "LThumb": "left_hand", "RThumb": "R_Hand", "LeftUpLeg": "left_hip"},
])  # fmt: skip
def test_right_mappings_pass_and_give_the_merge_matrix(answers):
    bones = assets.bone_names()
    verdict = exercises.check_merged_bones(answers, bones)
    assert verdict.status == RIGHT, verdict
    np.testing.assert_array_equal(verdict.answer, build.bone_to_joint_matrix(bones))
    kit = build.bone_to_joint_matrix(bones)
    assert verdict.use(np.zeros_like(kit)) is verdict.answer


def test_the_merge_matrix_follows_the_given_bone_order():
    bones = assets.bone_names()[::-1]
    verdict = exercises.check_merged_bones(ANSWERS, bones)
    np.testing.assert_array_equal(verdict.answer, build.bone_to_joint_matrix(bones))


def test_stubs_and_partial_answers_are_not_done():
    stub = dict.fromkeys(exercises.MERGED_BONES_ASKED)
    verdict = exercises.check_merged_bones(stub)
    assert verdict.status == NOT_DONE and "None" in verdict.message
    verdict = exercises.check_merged_bones({**stub, "LHipJoint": ..., "Neck1": "neck"})
    assert verdict.status == NOT_DONE
    assert "1 of 5" in verdict.message and "LHipJoint" in verdict.message
    assert exercises.check_merged_bones({}).status == NOT_DONE  # keys deleted: nothing yet
    assert exercises.check_merged_bone("Neck1", None).status == NOT_DONE


@pytest.mark.parametrize("answers, words", [
    ({**ANSWERS, "LHip": "pelvis"}, "'LHip' is not one of the rig's 31 bones"),
    ({**ANSWERS, 7: "pelvis"}, "7 is not one of the rig's 31 bones"),
    ({**ANSWERS, "Neck1": "nek"}, "'nek' is not one of SMPL's 24 joints"),
    ({**ANSWERS, "Neck1": 3.5}, "3.5 is not one of SMPL's 24 joints"),
    ({**ANSWERS, "Neck1": "Neck"}, None),  # fine: a spelling of neck
    ({**ANSWERS, "LeftHandFinger1": "LeftFingerBase"}, "is a bone of the rig"),
    (["pelvis"], "should be a dict"),
])  # fmt: skip
def test_unknown_inputs_get_a_clear_verdict(answers, words):
    verdict = exercises.check_merged_bones(answers)
    if words is None:
        assert verdict.status == RIGHT, verdict
    else:
        assert verdict.status == WRONG and words in verdict.message, verdict


def test_single_bone_check():
    assert exercises.check_merged_bone("LHipJoint", "pelvis").status == RIGHT
    assert exercises.check_merged_bone("LeftForeArm", "L_Elbow").status == RIGHT
    verdict = exercises.check_merged_bone("NoSuchBone", "pelvis")  # was a bare StopIteration
    assert verdict.status == WRONG and "NoSuchBone" in verdict.message
    assert exercises.check_merged_bone(None, "pelvis").status == WRONG


@pytest.mark.parametrize("bone, answer, words", [
    ("LHipJoint", "left_hip", "far end of the bone"),
    ("Neck1", "head", "far end of the bone"),
    ("LeftForeArm", "left_wrist", "far end of the bone"),
    ("LeftHandFinger1", "right_hand", "other side of the body"),
    ("RightHandFinger1", "left_hand", "other side of the body"),
    ("LeftHandFinger1", "left_wrist", "parent"),
    ("Neck1", "spine3", "parent"),
    ("LThumb", "left_wrist", "the text above says where the kit puts the thumbs"),
])  # fmt: skip
def test_each_recognised_mistake_is_named(bone, answer, words):
    verdict = exercises.check_merged_bones({**ANSWERS, bone: answer})
    assert verdict.status == WRONG and words in verdict.message, verdict
    assert exercises.check_merged_bone(bone, answer).status == WRONG


def test_several_mistakes_are_all_reported():
    verdict = exercises.check_merged_bones({**ANSWERS, "LHipJoint": "left_hip", "Neck1": "head"})
    assert verdict.status == WRONG
    assert "LHipJoint" in verdict.message and "Neck1" in verdict.message


@pytest.mark.parametrize("bone", [*exercises.MERGED_BONES_ASKED, "LeftForeArm", "Head"])
def test_no_wrong_answer_reveals_the_joint(bone):
    right = next(j for j, (p, m) in build.SMPL_FROM_CMU.items() if bone in (p, *m))
    for answer in SMPL_JOINT_NAMES:
        verdict = exercises.check_merged_bone(bone, answer)
        if answer == right:
            assert verdict.status == RIGHT
            continue
        assert verdict.status == WRONG, (answer, verdict)
        message = verdict.message.replace(bone, "<bone>").replace(answer, "<answer>")
        assert not reveals(message, right), (answer, verdict)


# --- exercise 2: scaling the shape components ---------------------------------------------


def right_numpy(c, s, n):
    return c * (s / np.sqrt(n - 1))[:, None]


def right_jax(c, s, n):
    return jnp.asarray(c, jnp.float32) * (jnp.asarray(s, jnp.float32) / jnp.sqrt(n - 1.0))[:, None]


def right_einsum(c, s, n):
    return np.einsum("kd,k->kd", c, s) / np.sqrt(n - 1)


def right_diag(c, s, n):
    return np.diag(s / (n - 1) ** 0.5) @ c


def right_loop(c, s, n):
    return np.stack([row * sk / np.sqrt(n - 1) for row, sk in zip(c, s)])


@pytest.mark.parametrize("fn", [right_numpy, right_jax, right_einsum, right_diag, right_loop,
                                scale_components])  # fmt: skip
def test_shape_scaling_accepts_every_correct_spelling(fn):
    verdict = exercises.check_shape_scaling(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(None) is fn


def stub(c, s, n):
    raise NotImplementedError("your code here")


def test_shape_scaling_stubs():
    assert exercises.check_shape_scaling(stub).status == NOT_DONE
    assert exercises.check_shape_scaling(lambda c, s, n: None).status == NOT_DONE
    assert exercises.check_shape_scaling(None).status == NOT_DONE
    verdict = exercises.check_shape_scaling(lambda c, s, n: 1 / 0)
    assert verdict.status == WRONG and "ZeroDivisionError" in verdict.message


SCALING_MISTAKES = {
    "divided by N": lambda c, s, n: c * (s / np.sqrt(n))[:, None],
    "variance": lambda c, s, n: c * (s**2 / (n - 1))[:, None],
    "not a standard deviation": lambda c, s, n: c * s[:, None],
    "divided by the spread": lambda c, s, n: c / (s / np.sqrt(n - 1))[:, None],
    "reverse order": lambda c, s, n: c * (s[::-1] / np.sqrt(n - 1))[:, None],
    "transposed": lambda c, s, n: right_numpy(c, s, n).T,
    "one scaled component per row": lambda c, s, n: right_numpy(c, s, n)[:2],
    "should return an array": lambda c, s, n: {"a": 1},
    "standard deviation of the N bodies": lambda c, s, n: c * s.mean(),  # the general hint
}


@pytest.mark.parametrize("words", sorted(SCALING_MISTAKES))
def test_each_scaling_mistake_is_named_without_the_formula(words):
    verdict = exercises.check_shape_scaling(SCALING_MISTAKES[words])
    assert verdict.status == WRONG and words in verdict.message, verdict
    for formula in ("s_k / sqrt(N - 1)", "/ sqrt(N - 1)", "divide by sqrt", "times s_k"):
        assert formula not in verdict.message, verdict


# --- exercise 3: a limb's radius ----------------------------------------------------------


def radius_projection(p, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    d = p - a
    return np.linalg.norm(d - np.outer(d @ u, u), axis=1)


def radius_cross(p, a, b):
    return np.linalg.norm(np.cross(p - a, b - a), axis=1) / np.linalg.norm(b - a)


def radius_jax(p, a, b):
    p, a, b = (jnp.asarray(x, jnp.float32) for x in (p, a, b))
    u = (b - a) / jnp.linalg.norm(b - a)
    d = p - a[None, :]  # explicit: the tests forbid implicit rank promotion
    return jnp.sqrt(jnp.sum(d * d, axis=-1) - (d @ u) ** 2)


def radius_column(p, a, b):
    return radius_projection(p, a, b)[:, None]  # [N, 1]: accepted as [N]


def radius_list(p, a, b):
    return radius_projection(p, a, b).tolist()


@pytest.mark.parametrize("fn", [radius_projection, radius_cross, radius_jax, radius_column,
                                radius_list, distance_to_line])  # fmt: skip
def test_limb_radius_accepts_every_correct_spelling(fn):
    verdict = exercises.check_limb_radius(fn)
    assert verdict.status == RIGHT, verdict
    assert verdict.use(None) is fn


def test_limb_radius_stubs_and_errors():
    assert exercises.check_limb_radius(stub).status == NOT_DONE
    assert exercises.check_limb_radius(lambda p, a, b: None).status == NOT_DONE
    verdict = exercises.check_limb_radius(lambda p, a, b: p @ np.ones((2, 2)))
    assert verdict.status == WRONG and "raised ValueError" in verdict.message


def _unit(a, b):
    return (b - a) / np.linalg.norm(b - a)


RADIUS_MISTAKES = {
    "distance to the joint": lambda p, a, b: np.linalg.norm(p - a, axis=1),
    "how far along the bone": lambda p, a, b: (p - a) @ _unit(a, b),
    "length 1": lambda p, a, b: np.linalg.norm(
        (p - a) - np.outer((p - a) @ (b - a), b - a), axis=1
    ),
    "squared": lambda p, a, b: radius_projection(p, a, b) ** 2,
    "whole line": lambda p, a, b: np.linalg.norm(
        (p - a) - np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)[:, None] * (b - a),
        axis=1,
    ),
    "one distance per point": lambda p, a, b: np.linalg.norm(p - a),
    "should return an array": lambda p, a, b: object(),
    "part across": lambda p, a, b: np.linalg.norm(p - b, axis=1),  # the general hint
}


@pytest.mark.parametrize("words", sorted(RADIUS_MISTAKES))
def test_each_radius_mistake_is_named_without_the_formula(words):
    verdict = exercises.check_limb_radius(RADIUS_MISTAKES[words])
    assert verdict.status == WRONG and words in verdict.message, verdict
    for code in ("cross(", "np.", "@", "((p - s) . u) u", "sqrt"):
        assert code not in verdict.message, verdict
