"""The exercise checks of notebooks 00 and 01 (the body chapter).

Each check runs what the student wrote on fixed inputs, compares it with the
kit's answer numerically (never by its text, so every correct spelling passes),
and returns an :class:`actionkit.checks.Verdict`: right, not done yet (the stub
is still there), or not right yet with the mistake it recognises explained and
the answer kept back. The notebooks then ``.use()`` the verdict, so what the
student wrote drives the cells after it.
"""

from __future__ import annotations

import jax
import numpy as np

# === notebook 00: rotations, the kinematic tree, the forward pass =======================
#
# Each check returns an :class:`actionkit.checks.Verdict` (right / not done / wrong),
# tests the student's function numerically, never by its text, and names the usual
# mistakes without giving the answer away. Tests: ``tests/test_exercises_00.py``.


def _close(a, b, tol: float = 1e-4) -> bool:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * max(1.0, np.abs(b).max())))


def _run(fn, *args, name: str):
    """The student's result, or a verdict: not done (a stub, or ``None`` returned) or
    wrong (it raised). See :func:`actionkit.checks.run_student`."""
    from ..checks import not_done, run_student

    got, verdict = run_student(fn, *args, name=name)
    if verdict is None and got is None:
        verdict = not_done(f"{name} returns None: finish it and return the result")
    return got, verdict


# The checks' test inputs come from NumPy (fixed seeds) and their references are computed in
# float64 NumPy: no XLA program is compiled for them, so a check takes milliseconds.


def _skew(k):
    return np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])


def _rodrigues64(w):
    """Rodrigues' formula in float64 NumPy, for ``|w| > 0``: ``[3] -> [3, 3]``."""
    theta = np.linalg.norm(w)
    k = _skew(w / theta)
    return np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k


def _random_rotations(seed: int, num: int) -> np.ndarray:
    """``[num, 3, 3]`` float64 rotations with angles up to about 2 rad."""
    rng = np.random.default_rng(seed)
    return np.stack([_rodrigues64(0.8 * rng.standard_normal(3) + 1e-3) for _ in range(num)])


def _rodrigues_cases():
    """Rotation vectors with angles in [0.3, 3] rad, and the textbook pieces for each."""
    import jax.numpy as jnp

    rng = np.random.default_rng(0)
    axes = rng.standard_normal((5, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = rng.permutation(np.linspace(0.3, 3.0, 5))
    cases = []
    for axis, theta in zip(axes, angles):
        w = jnp.asarray(theta * axis, jnp.float32)
        w64 = np.asarray(w, np.float64)  # the float32 vector the student's function gets
        theta = float(np.linalg.norm(w64))
        k = _skew(w64 / theta)
        s, c = np.sin(theta), 1.0 - np.cos(theta)
        cases.append((w, _rodrigues64(w64), k, s, c, theta))
    return cases


def _jacobian64(fn, w, h: float = 1e-6) -> np.ndarray:
    """``d fn / d w`` of a float64 NumPy function by central differences: ``[3, 3, 3]``."""
    cols = [(fn(w + h * e) - fn(w - h * e)) / (2 * h) for e in np.eye(3)]
    return np.stack(cols, axis=-1)


def check_rodrigues(fn):
    """Notebook 00, exercise 1: ``fn(w [3]) -> [3, 3]``, Rodrigues' formula for ``|w| > 0``.

    Runs ``fn`` on five rotation vectors (angles 0.3 to 3 rad), compares with
    :func:`actionkit.body.rotations.axis_angle_to_matrix`, and differentiates it
    with JAX, as the notebook does next.
    """
    from ..checks import right, wrong

    eye = np.eye(3)
    for w, want, k, s, c, theta in _rodrigues_cases():
        got, verdict = _run(fn, w, name="my_rodrigues")
        if verdict is not None:
            return verdict
        got = np.asarray(got, np.float64)
        if got.shape != (3, 3):
            return wrong(f"expected a [3, 3] matrix for one rotation vector [3], got {got.shape}")
        if not np.all(np.isfinite(got)):
            return wrong(f"NaN or inf at an angle of {theta:.2f} rad, where the formula is finite")
        if _close(got, want):
            continue
        kw = theta * k  # skew(w) itself, not of the unit axis
        slips = [
            (want.T, "that is the inverse rotation (R transposed): the sign of K is flipped. "
                     "K x must be the cross product k x x, as rotations.skew(k) gives"),
            (eye + s * kw + c * kw @ kw, "K is built from w itself; Rodrigues' K is the "
                                        "cross-product matrix of the unit axis k = w / theta"),
            (eye + c * k + s * k @ k, "the two coefficients are swapped: look again at which "
                                     "one goes with K and which with K squared"),
            (eye + s * k - c * k @ k, "the K-squared term has the wrong sign"),
            (s * k + c * k @ k, "the identity is missing: for a tiny angle R must be close to I"),
        ]  # fmt: skip
        for slip, why in slips:
            if _close(got, slip):
                return wrong(why)
        if not _close(got @ got.T, eye, 1e-3):
            return wrong(f"at an angle of {theta:.2f} rad your matrix is not a rotation "
                         "(R R^T is not I): check K and K squared")  # fmt: skip
        return wrong(f"a rotation, but not the right one at an angle of {theta:.2f} rad: "
                     "check that theta = |w| and that the axis is w / theta")  # fmt: skip
    w = _rodrigues_cases()[0][0]
    try:
        try:  # compiled: one XLA program, fast
            jac = jax.jit(jax.jacfwd(fn))(w)
        except Exception:  # noqa: BLE001 - some code differentiates but does not compile
            jac = jax.jacfwd(fn)(w)
        jac = np.asarray(jac, np.float64)
    except Exception as err:  # noqa: BLE001 - the student's code: report, don't crash
        return wrong("JAX cannot differentiate it (the next cells take its gradient): write it "
                     f"with jax.numpy (jnp.sin, jnp.linalg.norm, ...); {type(err).__name__}: "
                     f"{str(err)[:120]}")  # fmt: skip
    if not _close(jac, _jacobian64(_rodrigues64, np.asarray(w, np.float64)), 1e-3):
        return wrong("the values are right but JAX's gradient of it is not: is something "
                     "computed outside JAX (a Python float, np.*)?")  # fmt: skip
    return right("R = I + sin(theta) K + (1 - cos theta) K^2 with K = skew(w / theta): "
                 "right at every angle above zero", fn)  # fmt: skip


def rest_offsets(rest_joints, parents):
    """The kit's answer to notebook 00's exercise 2 (``forward_kinematics`` computes
    the same inline): ``[J, 3]``, ``J`` parents -> ``[J, 3]``, each joint minus its
    parent, the root keeping its own position."""
    import jax.numpy as jnp

    rest_joints = jnp.asarray(rest_joints)
    parents = np.asarray(parents)
    has_parent = jnp.asarray(parents >= 0)[:, None]
    return rest_joints - jnp.where(has_parent, rest_joints[np.maximum(parents, 0)], 0.0)


def check_rest_offsets(fn):
    """Notebook 00, exercise 2: ``fn(rest_joints [J, 3], parents) -> [J, 3]`` local bone
    offsets (joint minus parent; the root keeps its position)."""
    import jax.numpy as jnp

    from ..checks import right, wrong
    from .skeleton import SMPL_PARENTS

    joints = jnp.asarray(np.random.default_rng(1).standard_normal((24, 3)), jnp.float32)
    j = np.asarray(joints, np.float64)
    parents = np.array(SMPL_PARENTS)
    want = j - np.where(parents[:, None] >= 0, j[np.maximum(parents, 0)], 0.0)
    got, verdict = _run(fn, joints, SMPL_PARENTS, name="my_rest_offsets")
    if verdict is not None:
        return verdict
    got = np.asarray(got, np.float64)
    if got.shape != want.shape:
        return wrong(f"expected shape {want.shape} (one offset per joint), got {got.shape}")
    if _close(got, want):
        return right("each joint relative to its parent; the root keeps its position", fn)
    if _close(got[1:], want[1:]):
        return wrong("the children are right; the root has no parent and keeps its own position")
    if _close(got, -want):
        return wrong("the sign is flipped: the offset points from the parent to the joint")
    if _close(got[1:], -want[1:]):
        return wrong("the sign is flipped for the children: the offset points from the parent "
                     "to the joint")  # fmt: skip
    if _close(got[1:], (j - j[0])[1:]):
        return wrong("those are offsets from the root; each joint is placed relative to its "
                     "own parent")  # fmt: skip
    if _close(got, j[np.maximum(np.array(SMPL_PARENTS), 0)]):
        return wrong("those are the parents' positions; the offset is a difference of two joints")
    return wrong("some offsets are not joint minus parent: check which joint parents[j] names")


def check_pose_features(fn):
    """Notebook 00, exercise 3: ``fn(rotations [24, 3, 3]) -> [207]``, SMPL's pose feature."""
    import jax.numpy as jnp

    from ..checks import right, wrong

    eye = np.eye(3)
    for seed in (10, 11):
        rel = _random_rotations(seed, 24)  # [24, 3, 3] float64
        want = (rel[1:] - eye).reshape(-1)
        got, verdict = _run(fn, jnp.asarray(rel, jnp.float32), name="my_pose_features")
        if verdict is not None:
            return verdict
        got = np.asarray(got, np.float64)
        if got.shape != want.shape:
            hint = ""
            if got.shape[-1:] == (216,) or got.shape[:1] == (24,):
                hint = " (216 = 24 x 9: leave the root out, it only turns the whole body)"
            elif got.shape[:1] == (23,):
                hint = ": flatten the 23 blocks into one vector"
            return wrong(f"expected shape {want.shape}, got {got.shape}{hint}")
        if _close(got, want, 1e-5):
            continue
        slips = [
            (rel[1:].reshape(-1), "subtract the identity: the feature must be zero in the "
                                  "rest pose"),
            (np.swapaxes(rel[1:] - eye, -1, -2).reshape(-1), "each 3x3 block is flattened "
                                                             "column by column; SMPL goes row "
                                                             "by row"),
            ((rel[:-1] - eye).reshape(-1), "that drops the last joint; the one to leave out is "
                                           "the root, joint 0"),
            ((eye - rel[1:]).reshape(-1), "the sign is flipped: R_j minus the identity"),
        ]  # fmt: skip
        for slip, why in slips:
            if _close(got, slip, 1e-5):
                return wrong(why)
        return wrong("the values differ from R_j - I for the non-root joints, row by row")
    return right("R_j - I for joints 1..23, flattened row by row: 207 numbers", fn)


SMPLH_BODY_JOINTS, SMPLH_HAND_JOINTS = 22, 15  # SMPL-H: SMPL's body without its hands, + fingers


def check_smplh_feature_count(value):
    """Notebook 00, exercise 4: how many numbers SMPL-H's pose feature has."""
    from ..checks import check_value

    joints = SMPLH_BODY_JOINTS + 2 * SMPLH_HAND_JOINTS  # 52
    hands = 2 * SMPLH_HAND_JOINTS
    not_plus = ("SMPL-H is not SMPL plus the fingers: it keeps SMPL's first 22 body joints "
                "and replaces the two hand joints by 15 joints per hand")  # fmt: skip
    mistakes = {
        9 * joints: "that counts every joint; the root is left out of the pose feature "
                    "(turning the whole body needs no corrective)",
        3 * (joints - 1): "3 numbers per joint is the axis-angle pose; the feature holds the "
                          "9 entries of R_j - I",
        3 * joints: "3 numbers per joint (that is the axis-angle pose), and the root counted "
                    "too: the feature holds R_j - I, and leaves the root out",
        207: "that is SMPL's count; SMPL-H has more joints",
        216: "that is SMPL's 24 joints with the root; SMPL-H has more joints, and the root "
             "is left out",
        9 * (24 + hands - 1): not_plus,
        9 * (24 + hands): not_plus + "; and the root is left out",
        9 * hands: "that counts the finger joints only; the body joints bend too",
        9 * (SMPLH_BODY_JOINTS - 1): "that counts the body joints only; the finger joints "
                                     "have correctives too",
        9 * (SMPLH_BODY_JOINTS + SMPLH_HAND_JOINTS - 1): "that counts one hand; SMPL-H has two",
    }  # fmt: skip
    return check_value(
        value,
        9 * (joints - 1),
        right_message=f"{joints - 1} non-root joints x 9 entries of R_j - I = {9 * (joints - 1)}",
        hint="count the joints whose rotation enters the feature, and the numbers each one "
        "contributes",
        mistakes=mistakes,
        name="my_answer",
    )


# === notebook 01: building the body ======================================================
#
# These checks return :class:`actionkit.checks.Verdict` (right / not done / wrong); a
# right verdict carries what the student wrote, so ``verdict.use(kit_version)`` puts it
# to work in the cells that follow. No wrong-answer message names the answer.

# the leftover bones of the rig that notebook 01 asks about (the thumbs are given there)
MERGED_BONES_ASKED = ("LHipJoint", "RHipJoint", "Neck1", "LeftHandFinger1", "RightHandFinger1")


def smpl_joint_name(answer) -> str | None:
    """An SMPL joint in any usual spelling, as its name in ``SMPL_JOINT_NAMES``; else ``None``.

    Accepts the kit's names (``"left_hand"``), any case and separator (``"Left Hand"``,
    ``"left-hand"``, ``"LeftHand"``), the official files' ``"L_Hand"`` / ``"Pelvis"``,
    and an index ``0..23``.
    """
    from .skeleton import SMPL_JOINT_NAMES

    if isinstance(answer, (int, np.integer)) and not isinstance(answer, bool):
        return SMPL_JOINT_NAMES[int(answer)] if 0 <= int(answer) < len(SMPL_JOINT_NAMES) else None
    if not isinstance(answer, str):
        return None
    text = answer.strip().lower()
    for sep in (" ", "-", "."):
        text = text.replace(sep, "_")
    for short, side in (("l_", "left_"), ("r_", "right_")):
        if text.startswith(short):
            text = side + text[len(short) :]
    table = {name.replace("_", ""): name for name in SMPL_JOINT_NAMES}
    return table.get(text.replace("_", ""))


def _bone_owner(bone: str):
    """``(SMPL joint, is_primary)`` of a rig bone, or ``None`` for a name the rig lacks."""
    from .makehuman.build import SMPL_FROM_CMU

    for joint, (primary, merged) in SMPL_FROM_CMU.items():
        if bone == primary:
            return joint, True
        if bone in merged:
            return joint, False
    return None


def _mirror(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


def _tail_joints(bone: str) -> set[str]:
    """SMPL joints that sit at ``bone``'s far end: the joints of its child bones."""
    from .makehuman.assets import load_rig

    owners = (_bone_owner(b.name) for b in load_rig().values() if b.parent == bone)
    return {joint for joint, _ in filter(None, owners)}


def _merged_bone_verdict(bone, answer):
    """The verdict for one bone; ``None`` stands for "no answer yet"."""
    from ..checks import is_stub, right, wrong
    from .makehuman.build import SMPL_FROM_CMU

    owner = _bone_owner(bone) if isinstance(bone, str) else None
    if owner is None:
        return wrong(f"{bone!r} is not one of the rig's 31 bones (names like LHipJoint, Neck1; "
                     "see the table above)")  # fmt: skip
    if is_stub(answer):
        return None
    joint, primary = owner
    name = smpl_joint_name(answer)
    if name is None:
        if isinstance(answer, str) and _bone_owner(answer.strip()) is not None:
            return wrong(f"{bone}: {answer!r} is a bone of the rig; answer with the SMPL joint "
                         "(one of SMPL_JOINT_NAMES) that should take its weights")  # fmt: skip
        return wrong(f"{bone}: {answer!r} is not one of SMPL's 24 joints; use a name from "
                     "SMPL_JOINT_NAMES, such as 'left_knee'")  # fmt: skip
    if name == joint:
        parent = SMPL_FROM_CMU[joint][0]
        how = "the bone that starts at this joint" if primary else f"merged into {parent}'s joint"
        return right(f"{bone} -> {joint} ({how})", joint)
    if bone in ("LThumb", "RThumb"):
        return wrong(f"{bone}: not asked here; the text above says where the kit puts the thumbs")
    if name == _mirror(joint) and name != joint:
        return wrong(f"{bone}: that is the other side of the body; the rig's L/Left bones are "
                     "the body's left, as SMPL's left_* joints are")  # fmt: skip
    if name in _tail_joints(bone):
        return wrong(f"{bone}: {name} sits at the far end of the bone (its tail). A bone turns "
                     "about its head, the end nearer the root, so its skin moves with the joint "
                     "that turns its head")  # fmt: skip
    return wrong(f"{bone}: not {name}. Look up the bone's parent in the table above: which SMPL "
                 "joint turns that parent, and so everything hanging from it?")  # fmt: skip


def check_merged_bone(bone: str, answer):
    """Notebook 01: which SMPL joint does rig bone ``bone`` end up in?

    ``answer`` is an SMPL joint in any usual spelling (:func:`smpl_joint_name`).
    Returns a :class:`actionkit.checks.Verdict`; an unknown bone or joint is a
    "wrong" verdict that says what is expected, never an exception.
    """
    from ..checks import not_done

    verdict = _merged_bone_verdict(bone, answer)
    return verdict if verdict is not None else not_done(f"write the SMPL joint that {bone} joins")


def check_merged_bones(merged_into, bone_names=None):
    """Notebook 01: ``merged_into = {bone: SMPL joint}`` for the rig's leftover bones.

    The bones asked are :data:`MERGED_BONES_ASKED`; the thumbs (given in the text) and
    primary bones may be included too. When every answer is right, the verdict's
    answer is the ``[B, 24]`` 0/1 matrix that sums each bone's weights into its joint,
    rows in ``bone_names`` order (default: the rig's order), built from the student's
    mapping: what :func:`actionkit.body.makehuman.build.bone_to_joint_matrix` gives.
    """
    from collections.abc import Mapping

    from ..checks import not_done, right, wrong
    from .makehuman.assets import bone_names as rig_bone_names
    from .skeleton import SMPL_JOINT_NAMES

    if not isinstance(merged_into, Mapping):
        return wrong(f"merged_into should be a dict {{bone: SMPL joint}}, got "
                     f"{type(merged_into).__name__}")  # fmt: skip
    verdicts = {bone: _merged_bone_verdict(bone, merged_into.get(bone))
                for bone in (*MERGED_BONES_ASKED, *merged_into)}  # fmt: skip
    wrongs = [str(v.message) for v in verdicts.values() if v is not None and not v.ok]
    missing = [b for b in MERGED_BONES_ASKED if verdicts[b] is None]
    done = len(MERGED_BONES_ASKED) - len(missing)
    if wrongs:
        return wrong(" | ".join(wrongs))
    if missing:
        if done == 0:
            return not_done("replace each None in merged_into with the SMPL joint whose "
                            "rotation moves that bone")  # fmt: skip
        return not_done(f"{done} of {len(MERGED_BONES_ASKED)} right so far; fill in "
                        + ", ".join(missing))  # fmt: skip
    names = list(rig_bone_names() if bone_names is None else bone_names)
    joint_of = {}
    for bone in names:
        owner = _bone_owner(bone)
        if owner is None:
            return wrong(f"bone_names: {bone!r} is not one of the rig's bones")
        joint_of[bone] = verdicts[bone].answer if verdicts.get(bone) else owner[0]
    merge = np.zeros((len(names), len(SMPL_JOINT_NAMES)))
    for i, bone in enumerate(names):
        merge[i, SMPL_JOINT_NAMES.index(joint_of[bone])] = 1.0
    return right("every leftover bone joins the joint that turns the bone it hangs from; "
                 "summing weights keeps each vertex's row summing to one", merge)  # fmt: skip


def check_shape_scaling(fn):
    """Notebook 01: ``fn(components [K, D], singular_values [K], num_bodies) -> [K, D]``
    shape directions scaled so that ``beta ~ N(0, I)`` reproduces the population.

    Right when it matches on a small random case (any array type, float32 or 64);
    the verdict's answer is ``fn``.
    """
    from ..checks import not_done, right, run_student, wrong

    rng = np.random.default_rng(0)
    comps = np.linalg.qr(rng.normal(size=(12, 4)))[0].T  # [4, 12] orthonormal rows
    sing, n = np.array([9.0, 4.0, 2.0, 1.0]), 50
    std = sing / np.sqrt(n - 1)
    got, failed = run_student(fn, comps, sing, n, name="my_scaling")
    if failed is not None:
        return failed
    if got is None:
        return not_done("my_scaling returns None: return the scaled components")
    try:
        got = np.asarray(got, np.float64)
    except (TypeError, ValueError):
        return wrong(f"my_scaling should return an array, got {type(got).__name__}")
    want = comps * std[:, None]
    if got.shape != want.shape:
        if got.shape == want.T.shape:
            return wrong("the result is transposed: keep one component per row, [K, D]")
        return wrong(f"expected one scaled component per row, shape {want.shape}, got {got.shape}")

    def same(a):
        return np.allclose(got, a, rtol=1e-5, atol=1e-6 * np.abs(a).max())

    if same(want):
        return right("each component times its own standard deviation over the N bodies, "
                     "s_k / sqrt(N - 1): beta_k = 1 is one standard deviation", fn)  # fmt: skip
    mistakes = [
        (comps * (sing / np.sqrt(n))[:, None],
         "almost: you divided by N, the formula for a known mean. The mean here comes from "
         "the same bodies, so the sample variance divides by N - 1"),
        (comps * (sing**2 / (n - 1))[:, None],
         "that scales by the variance, in metres squared; a beta of 1 should move the body by "
         "one standard deviation, in metres"),
        (comps * sing[:, None],
         "a singular value is not a standard deviation: s_k sums over all N bodies, so it "
         "grows like sqrt(N - 1) as bodies are added, while the population's spread does not"),
        (comps / std[:, None],
         "you divided by the spread: a component should get longer where the population "
         "varies more, not shorter"),
        (comps * std[::-1, None],
         "the scales are in reverse order: row k goes with singular value k"),
    ]  # fmt: skip
    for value, why in mistakes:
        if same(value):
            return wrong(why)
    return wrong("scale each component (row) by the standard deviation of the N bodies "
                 "along it; the text above links singular values to the covariance")  # fmt: skip


def check_limb_radius(fn):
    """Notebook 01: ``fn(points [N, 3], start [3], end [3]) -> [N]``, each point's distance
    to the line through ``start`` and ``end`` (a limb's cross-section radius).

    Right when it matches :func:`actionkit.body.evaluate.distance_to_line` on random
    points, some beyond both ends (any array type; ``[N, 1]`` is accepted as ``[N]``);
    the verdict's answer is ``fn``.
    """
    from ..checks import not_done, right, run_student, wrong
    from .evaluate import distance_to_line

    rng = np.random.default_rng(1)
    start, end = np.array([0.1, 0.2, -0.3]), np.array([0.5, 0.1, 0.2])
    t = rng.uniform(-0.5, 1.5, size=20)  # along the bone, past both ends too
    points = start + t[:, None] * (end - start) + 0.05 * rng.normal(size=(20, 3))
    got, failed = run_student(fn, points.copy(), start.copy(), end.copy(), name="limb_radius")
    if failed is not None:
        return failed
    if got is None:
        return not_done("limb_radius returns None: return one distance per point")
    try:
        got = np.asarray(got, np.float64)
    except (TypeError, ValueError):
        return wrong(f"limb_radius should return an array, got {type(got).__name__}")
    if got.size == len(points) and got.ndim <= 2:
        got = got.reshape(-1)
    if got.shape != (len(points),):
        return wrong(f"expected one distance per point, shape ({len(points)},), got "
                     f"{got.shape}: take the norm over the last axis only")  # fmt: skip
    want = distance_to_line(points, start, end)

    def same(a):  # float32 rounding allowed, at the scale of the points (~1 m)
        return np.allclose(got, a, rtol=1e-4, atol=1e-5)

    if same(want):
        return right("the part of p - start across the bone, after removing the part along "
                     "its unit direction: the distance to the bone's line", fn)  # fmt: skip
    d, v = points - start, end - start
    u = v / np.linalg.norm(v)
    seg = np.clip(d @ v / (v @ v), 0.0, 1.0)
    mistakes = [
        (np.linalg.norm(d, axis=1),
         "that is the distance to the joint (start), not to the bone: first remove the part "
         "of p - start that runs along the bone"),
        (d @ u, "that is how far along the bone each point lies; the radius is the other part, "
                "across the bone"),
        (np.abs(d @ u), "that is how far along the bone each point lies; the radius is the "
                        "other part, across the bone"),
        (np.linalg.norm(d - (d @ v)[:, None] * v, axis=1),
         "the direction you project on must have length 1; end - start is a bone's length "
         "long"),
        (want**2, "those are squared distances: take the square root"),
        (np.linalg.norm(d - seg[:, None] * v, axis=1),
         "points past the ends of the bone are measured to an end point: measure to the whole "
         "line through the bone, as a limb's radius is taken straight across it"),
    ]  # fmt: skip
    for value, why in mistakes:
        if same(value):
            return wrong(why)
    return wrong("split p - start into a part along the bone's unit direction and a part "
                 "across it; the radius is the length of the part across")  # fmt: skip


__all__ = [
    "MERGED_BONES_ASKED",
    "check_limb_radius",
    "check_merged_bone",
    "check_merged_bones",
    "check_pose_features",
    "check_rest_offsets",
    "check_rodrigues",
    "check_shape_scaling",
    "check_smplh_feature_count",
    "rest_offsets",
    "smpl_joint_name",
]
