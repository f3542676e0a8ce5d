"""Action-labelled synthetic motion on the kit's body model.

Each action is a *joint-angle program*: a function of phase that returns
per-joint Euler angles, turned into SMPL axis-angle poses, posed with forward
kinematics, put on a root path with the feet on the floor, and seen by a
drifting weak-perspective camera. Periodic actions (walk, run, squat) run on a
phase ``phi`` in cycles; one-shot actions run on ``u in [0, 1]`` through a
rest -> ready -> action -> recover envelope of key poses.

Conventions, stated once:

- Body frame: metres, Y up, the body faces +Z, left = +x (the kit's body).
- Angles in programs are Euler degrees ``(x, y, z)`` per joint with
  ``R = Rx @ Ry @ Rz`` (z applied first), in SMPL's rest frames and written
  **for the right side**; a left joint given the same numbers does the mirrored
  motion (mirroring about x = 0 keeps x and negates y and z). So
  ``hip(flex=30)`` swings either leg forward. A left-handed subject's one-handed
  action is the right-handed program mirrored (left/right joints swapped).
- Floor: the lowest vertex of the subject's shaped rest body (``floor_height``).
  Each frame the root is shifted vertically so the lowest *contact point* sits
  on it, where a contact point is an ankle or foot joint minus its rest-pose
  height above the floor (so the rest pose stands exactly on the floor); jump
  and run add a flight height on top.
- Camera: weak perspective ``(s, tx, ty)``, looking along -Z from +Z;
  ``keypoints2d = s * X[:, :2] + (tx, ty)``, normalised image coordinates in
  about ``[-1, 1]`` with **+x right and +y up** (not pixel rows). Hidden
  keypoints keep their noise-free projection; mask them with ``visibility``.

Per subject (:class:`SubjectStyle`): betas, tempo, amplitude, handedness. Per
trial (from the key): phase offset or start jitter, amplitude and tempo jitter,
smooth angle noise (sums of slow sinusoids), heading and path curvature, camera.
Splits are by subject, as in Human3.6M (:data:`SPLITS`).

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import dataclasses
import functools
import zlib
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial.transform import Rotation

from ..body.kinematics import forward_kinematics
from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES, SMPL_PARENTS
from ..body.smpl import SMPLModel, regress_joints, shape_blend
from .camera import project_weak_perspective
from .clip import MotionClip

SPLITS: dict[str, tuple[str, ...]] = {
    "train": ("S1", "S6", "S7", "S8"),
    "validation": ("S5",),
    "test": ("S9", "S11"),
}
SUBJECTS: tuple[str, ...] = ("S1", "S5", "S6", "S7", "S8", "S9", "S11")

_J = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}
_LEFT = [i for i, n in enumerate(SMPL_JOINT_NAMES) if n.startswith("left_")]
_MIDLINE = [i for i, n in enumerate(SMPL_JOINT_NAMES) if not n.startswith(("left_", "right_"))]
# index of each joint's mirror image (left <-> right, midline to itself)
_MIRROR = [_J[n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")]
           for n in SMPL_JOINT_NAMES]  # fmt: skip
_CONTACTS = [_J[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
_TORSO = [_J[n] for n in ("pelvis", "left_hip", "right_hip", "spine1", "spine2", "spine3",
                          "neck", "left_collar", "right_collar", "left_shoulder",
                          "right_shoulder")]  # fmt: skip
_GRAVITY = 9.81
KEYPOINT_NOISE = 0.01  # 0.5% of the 2-unit-wide image
DROPOUT = 0.02


# --- anatomical helpers: Euler (x, y, z) degrees, right-side convention ---------------
# Signs were checked with forward kinematics (see tests/test_synthetic.py).


def hip(flex=0.0, abd=0.0):
    """Thigh forward (flexion) about -x; abduction (leg outwards) about -z."""
    return (-flex, 0.0, -abd)


def knee(flex=0.0):
    """Knee flexion about +x (the heel goes backwards)."""
    return (flex, 0.0, 0.0)


def ankle(plantar=0.0):
    """Plantarflexion (toes down) about +x."""
    return (plantar, 0.0, 0.0)


def arm(down=0.0, across=0.0, fwd=0.0):
    """Shoulder: lower from the T-pose (about +z), then swing the horizontal arm
    forwards (about +y), then flex forwards about -x (for a lateral arm this
    last one is a twist about its long axis: ``fwd=90`` turns the elbow's
    flexion upwards, as in a wave)."""
    return (-fwd, across, down)


def elbow(flex=0.0):
    """Elbow flexion about +y (the forearm comes forwards in the T-pose)."""
    return (0.0, flex, 0.0)


def trunk(bend=0.0, twist=0.0, side=0.0):
    """Spine or root: bend forwards (+x), twist the right shoulder forwards (+y),
    bend sideways to the right (+z)."""
    return (bend, twist, side)


def _both(side_name: str, value) -> dict:
    """The same (mirrored) value for the left and right joint ``side_name``."""
    return {f"left_{side_name}": value, f"right_{side_name}": value}


REST_SPEC = {**_both("shoulder", arm(down=75)), **_both("elbow", elbow(10))}


def _pose(spec: dict) -> np.ndarray:
    """``spec`` (joint -> Euler, ``"spine"`` split over spine1..3) -> ``[24, 3]`` degrees.

    Joints not named keep the standing rest pose (arms lowered 75 degrees).
    """
    out = np.zeros((NUM_JOINTS, 3))
    for name, value in {**REST_SPEC, **spec}.items():
        if name == "spine":
            for s in ("spine1", "spine2", "spine3"):
                out[_J[s]] = np.asarray(value, float) / 3.0
        else:
            out[_J[name]] = value
    return out


REST = _pose({})


def pose_from_euler(euler) -> np.ndarray:
    """Right-side-convention Euler degrees ``[..., 24, 3]`` (or a spec dict) -> ``[..., 72]``.

    Left joints are mirrored into SMPL's frames (y and z negated), then each
    ``R = Rx Ry Rz`` becomes an axis-angle vector; float32.
    """
    e = _pose(euler) if isinstance(euler, dict) else np.array(euler, float)
    e[..., _LEFT, 1:] *= -1.0
    lead = e.shape[:-2]
    # scipy's lowercase "zyx" is extrinsic: z first, then y, then x, i.e. R = Rx Ry Rz
    rot = Rotation.from_euler("zyx", e.reshape(-1, 3)[:, ::-1], degrees=True)
    return rot.as_rotvec().reshape(lead + (3 * NUM_JOINTS,)).astype(np.float32)


# --- interpolation and periodic shapes --------------------------------------------------


def _keyframes(u, keys: Sequence[tuple[float, dict]]) -> np.ndarray:
    """Smoothstep between key poses: ``u [T]`` in [0, 1] -> Euler ``[T, 24, 3]``.

    Smoothstep (zero velocity at each key) gives the hold-and-go timing of
    motion-capture key poses and keeps the result C1.
    """
    times = np.array([k[0] for k in keys])
    poses = np.stack([_pose(k[1]) for k in keys])  # [K, 24, 3]
    i = np.clip(np.searchsorted(times, u, side="right") - 1, 0, len(keys) - 2)
    f = np.clip((u - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)
    f = f * f * (3.0 - 2.0 * f)
    return poses[i] + (poses[i + 1] - poses[i]) * f[:, None, None]


def _bump(phi, centre, width):
    """Periodic Gaussian bump on the unit circle of phase: ``[T]`` in [0, 1]."""
    d = (phi - centre + 0.5) % 1.0 - 0.5
    return np.exp(-0.5 * (d / width) ** 2)


def _window(u, start, stop, ramp=0.05):
    """1 inside ``[start, stop]``, smooth ramps outside: ``[T]``."""
    a = np.clip((u - start + ramp) / ramp, 0, 1)
    b = np.clip((stop + ramp - u) / ramp, 0, 1)
    return np.minimum(a * a * (3 - 2 * a), b * b * (3 - 2 * b))


# --- the action programs ------------------------------------------------------------------


class _Motion(NamedTuple):
    euler: np.ndarray  # [T, 24, 3] right-side-convention degrees
    speed: float = 0.0  # forward speed along the path, m/s
    lift: np.ndarray | None = None  # [T] flight height above the pinned pose, m
    offset: np.ndarray | None = None  # [T, 3] root offset in the body frame, m


def _stride_speed(hip_flex, leg_length, period):
    """Forward speed tied to stride: each step the hip passes over the stance foot,
    from ``sin(max flex)`` ahead to ``sin(max extension)`` behind; two steps a cycle."""
    a = np.deg2rad(hip_flex)
    return 2.0 * leg_length * (np.sin(a.max()) - np.sin(a.min())) / period


def _locomotion(phi, amp, leg, period, run: bool) -> _Motion:
    e = np.repeat(REST[None], len(phi), axis=0)
    c = dict(hip=(8, 20), knee_swing=55, knee_stance=12, arm=15, elbow=15, bend=3)
    if run:
        c = dict(hip=(15, 32), knee_swing=95, knee_stance=25, arm=35, elbow=85, bend=10)
    for side, p in (("right", phi), ("left", phi + 0.5)):  # legs in anti-phase
        flex = c["hip"][0] + amp * c["hip"][1] * np.cos(2 * np.pi * p)  # max at heel strike
        swing = 0.70 if not run else 0.62
        kflex = 5 + amp * (c["knee_stance"] * _bump(p, 0.12, 0.07)
                           + c["knee_swing"] * _bump(p, swing, 0.11))  # fmt: skip
        plantar = 15 * _bump(p, swing - 0.1, 0.06) - 8 * _bump(p, 0.95, 0.08)
        e[:, _J[f"{side}_hip"]] = np.stack([-flex, 0 * p, 0 * p + (-3)], -1)
        e[:, _J[f"{side}_knee"], 0] = kflex
        e[:, _J[f"{side}_ankle"], 0] = plantar
        # the arm swings with the opposite leg: forwards when this leg is back
        e[:, _J[f"{side}_shoulder"]] = np.stack(
            [amp * c["arm"] * np.cos(2 * np.pi * p), 0 * p, 0 * p + 75], -1
        )
        e[:, _J[f"{side}_elbow"], 1] = c["elbow"] + 10 * (1 - np.cos(2 * np.pi * p)) / 2
        if side == "right":
            right_flex = flex
    twist = amp * 6 * np.cos(2 * np.pi * phi)
    # the pelvis turns with the forward leg, the shoulders counter-rotate
    e[:, _J["pelvis"]] = np.stack([0 * phi + c["bend"], twist, 0 * phi], -1)
    e[:, [_J["spine1"], _J["spine2"], _J["spine3"]]] = np.stack(
        [0 * phi, -0.5 * twist, 0 * phi], -1
    )[:, None]
    lift = None
    if run:  # flight halfway between the two stances
        lift = 0.05 * amp * np.clip(np.sin(4 * np.pi * (phi - 0.3)), 0, None) ** 2
    return _Motion(e, _stride_speed(right_flex, leg, period), lift)


def _walk(phi, amp, leg, period):
    return _locomotion(phi, amp, leg, period, run=False)


def _run(phi, amp, leg, period):
    return _locomotion(phi, amp, leg, period, run=True)


def _squat(phi, amp, leg, period):
    d = amp * (1 - np.cos(2 * np.pi * phi)) / 2  # depth 0..1, standing at phi = 0
    pose = _pose({"pelvis": trunk(bend=35), **_both("hip", hip(flex=105)),
                  **_both("knee", knee(115)), **_both("shoulder", arm(down=78, fwd=85)),
                  "spine": trunk(bend=10)})  # fmt: skip
    return _Motion(REST[None] + d[:, None, None] * (pose - REST)[None])


_STANCE = {**_both("knee", knee(10)), **_both("hip", hip(flex=5))}
_GUARD = {**_STANCE, **_both("shoulder", arm(down=65, fwd=45)), **_both("elbow", elbow(120))}


def _jump(u, amp, leg, duration):
    crouch = {"pelvis": trunk(bend=25), **_both("hip", hip(flex=70)), **_both("knee", knee(95)),
              **_both("shoulder", arm(down=75, fwd=-40)), "spine": trunk(bend=15)}  # fmt: skip
    e = _keyframes(u, [
        (0.0, {}), (0.12, {}), (0.3, crouch),
        (0.4, {**_both("ankle", ankle(35)), **_both("shoulder", arm(down=70, fwd=150))}),
        (0.5, {**_both("hip", hip(flex=25)), **_both("knee", knee(40)), **_both("ankle", ankle(10)),
               **_both("shoulder", arm(down=70, fwd=110))}),
        (0.62, {**crouch, "pelvis": trunk(bend=15), **_both("hip", hip(flex=55)),
                **_both("knee", knee(75)), **_both("shoulder", arm(down=70, fwd=40))}),
        (0.85, {}), (1.0, {}),
    ])  # fmt: skip
    # ballistic flight between take-off (u = 0.4) and landing (u = 0.6)
    t0, t1 = 0.4, 0.6
    flight = (t1 - t0) * duration
    f = np.clip((u - t0) / (t1 - t0), 0, 1)
    lift = 4.0 * (_GRAVITY * flight**2 / 8.0) * f * (1 - f)
    return _Motion(e, lift=lift)


def _sit_down(u, amp, leg, duration):
    seated = {"pelvis": trunk(bend=10), **_both("hip", hip(flex=90)), **_both("knee", knee(90)),
              **_both("shoulder", arm(down=80, fwd=40)), **_both("elbow", elbow(40))}  # fmt: skip
    e = _keyframes(u, [
        (0.0, {}), (0.15, {}),
        (0.5, {"pelvis": trunk(bend=35), **_both("hip", hip(flex=75)), **_both("knee", knee(75)),
               **_both("shoulder", arm(down=75, fwd=35)), "spine": trunk(bend=10)}),
        (0.75, seated), (1.0, seated),
    ])  # fmt: skip
    back = np.clip((u - 0.15) / 0.6, 0, 1)
    offset = np.zeros((len(u), 3))
    offset[:, 2] = -0.25 * back * back * (3 - 2 * back)  # the hips go back onto the seat
    return _Motion(e, offset=offset)


def _bow(u, amp, leg, duration):
    bowed = {"pelvis": trunk(bend=30), **_both("hip", hip(flex=30)), "spine": trunk(bend=35),
             "neck": trunk(bend=10), **_both("shoulder", arm(down=80, fwd=10))}  # fmt: skip
    return _Motion(_keyframes(u, [(0.0, {}), (0.2, {}), (0.45, bowed), (0.65, bowed),
                                  (0.9, {}), (1.0, {})]))  # fmt: skip


def _wave(u, amp, leg, duration):
    up = {"right_shoulder": arm(down=-10, fwd=90), "right_elbow": elbow(90),
          "head": trunk(twist=-10)}  # fmt: skip
    e = _keyframes(u, [(0.0, {}), (0.1, {}), (0.25, up), (0.8, up), (0.95, {}), (1.0, {})])
    # the wave itself: the forearm wags in the frontal plane, about 2.5 Hz
    wag = 25 * np.sin(2 * np.pi * 2.5 * duration * (u - 0.25)) * _window(u, 0.27, 0.78)
    e[:, _J["right_elbow"], 1] += wag
    return _Motion(e)


def _punch(u, amp, leg, duration):
    hit = {**_GUARD, "right_shoulder": arm(down=5, across=85), "right_elbow": elbow(5),
           "spine": trunk(twist=25), "pelvis": trunk(twist=10)}  # fmt: skip
    return _Motion(_keyframes(u, [(0.0, {}), (0.22, _GUARD), (0.42, _GUARD), (0.55, hit),
                                  (0.68, _GUARD), (0.85, _GUARD), (1.0, {})]))  # fmt: skip


def _kick(u, amp, leg, duration):
    ready = {**_GUARD, "left_knee": knee(15)}
    chamber = {**ready, "right_hip": hip(flex=75), "right_knee": knee(100), "spine": trunk(-8)}
    strike = {**chamber, "right_hip": hip(flex=80), "right_knee": knee(8),
              "right_ankle": ankle(30), "spine": trunk(-15)}  # fmt: skip
    e = _keyframes(u, [(0.0, {}), (0.2, ready), (0.38, chamber), (0.5, strike), (0.62, chamber),
                       (0.78, {**ready, "right_hip": hip(flex=10), "right_knee": knee(20)}),
                       (1.0, {})])  # fmt: skip
    return _Motion(e)


def _throw(u, amp, leg, duration):
    windup = {"right_shoulder": arm(down=-30, across=-40, fwd=90), "right_elbow": elbow(90),
              "left_shoulder": arm(down=10, across=80), "spine": trunk(bend=-5, twist=-35),
              "left_hip": hip(flex=25), "left_knee": knee(15), "right_knee": knee(15)}  # fmt: skip
    release = {"right_shoulder": arm(down=-20, across=50, fwd=30), "right_elbow": elbow(20),
               "left_shoulder": arm(down=70, fwd=-20), "spine": trunk(bend=20, twist=35),
               "left_hip": hip(flex=30), "left_knee": knee(30), "right_knee": knee(20)}  # fmt: skip
    follow = {**release, "right_shoulder": arm(down=50, across=80), "right_elbow": elbow(30),
              "spine": trunk(bend=30, twist=40)}  # fmt: skip
    return _Motion(_keyframes(u, [(0.0, {}), (0.1, {}), (0.4, windup), (0.55, release),
                                  (0.68, follow), (0.8, follow), (1.0, {})]))  # fmt: skip


def _bowl(u, amp, leg, duration):
    ready = {"right_shoulder": arm(down=80, fwd=30), "right_elbow": elbow(20),
             "left_shoulder": arm(down=80, fwd=30), "left_elbow": elbow(60)}  # fmt: skip
    back = {"right_shoulder": arm(down=80, fwd=-60), "right_elbow": elbow(5),
            "left_shoulder": arm(down=50, fwd=10), "spine": trunk(bend=20),
            "left_hip": hip(flex=30), "left_knee": knee(30), "right_knee": knee(20)}  # fmt: skip
    release = {**back, "right_shoulder": arm(down=80, fwd=50), "spine": trunk(bend=35),
               "pelvis": trunk(bend=10), "left_hip": hip(flex=60), "left_knee": knee(55),
               "right_hip": hip(flex=-10), "right_knee": knee(30)}  # fmt: skip
    follow = {**release, "right_shoulder": arm(down=75, fwd=100)}
    e = _keyframes(u, [(0.0, {}), (0.15, ready), (0.42, back), (0.6, release), (0.72, follow),
                       (0.82, follow), (1.0, {})])  # fmt: skip
    step = np.clip((u - 0.3) / 0.35, 0, 1)
    offset = np.zeros((len(u), 3))
    offset[:, 2] = 0.4 * step * step * (3 - 2 * step)  # the approach step
    return _Motion(e, offset=offset)


def _golf_swing(u, amp, leg, duration):
    address = {"pelvis": trunk(bend=30), **_both("hip", hip(flex=25)), **_both("knee", knee(15)),
               **_both("shoulder", arm(down=95, fwd=25)), **_both("elbow", elbow(5)),
               "spine": trunk(bend=10)}  # fmt: skip
    top = {**address, "spine": trunk(bend=10, twist=-75), "pelvis": trunk(bend=30, twist=-20),
           "right_shoulder": arm(down=80, fwd=95), "right_elbow": elbow(90),
           "left_shoulder": arm(down=100, fwd=80)}  # fmt: skip
    finish = {**address, "spine": trunk(bend=-5, twist=80), "pelvis": trunk(bend=10, twist=35),
              "left_shoulder": arm(down=80, fwd=110), "left_elbow": elbow(90),
              "right_shoulder": arm(down=100, fwd=100), "right_knee": knee(25)}  # fmt: skip
    return _Motion(_keyframes(u, [(0.0, {}), (0.15, address), (0.3, address), (0.5, top),
                                  (0.6, {**address, "spine": trunk(bend=10, twist=10)}),
                                  (0.75, finish), (0.88, finish), (1.0, {})]))  # fmt: skip


class _Action(NamedTuple):
    program: Callable  # (phase [T], amp, leg length, period or duration) -> _Motion
    periodic: bool
    seconds: float  # period (periodic) or duration (one-shot) at tempo 1
    one_handed: bool  # mirrored for left-handed subjects
    locomotion: bool  # follows a path; no flat-foot correction
    flat_feet: tuple[str, ...] = ("left", "right")  # sides whose feet stay flat


_ACTIONS: dict[str, _Action] = {
    "walk": _Action(_walk, True, 1.1, False, True, ()),
    "run": _Action(_run, True, 0.7, False, True, ()),
    "jump": _Action(_jump, False, 1.8, False, False),
    "squat": _Action(_squat, True, 2.4, False, False),
    "wave": _Action(_wave, False, 2.2, True, False),
    "punch": _Action(_punch, False, 1.4, True, False),
    "kick": _Action(_kick, False, 1.8, True, False, ("left",)),
    "throw": _Action(_throw, False, 1.8, True, False),
    "golf_swing": _Action(_golf_swing, False, 2.4, True, False),
    "bow": _Action(_bow, False, 2.2, False, False),
    "sit_down": _Action(_sit_down, False, 2.4, False, False),
    "bowl": _Action(_bowl, False, 2.2, True, False),
}
ACTIONS: tuple[str, ...] = tuple(_ACTIONS)

# hinge joints: (index, axis, sign so that flexion is positive in SMPL's frame)
HINGES = tuple((_J[f"{s}_{j}"], ax, sg) for j, ax in (("knee", 0), ("elbow", 1))
               for s, sg in (("left", 1.0 if j == "knee" else -1.0), ("right", 1.0)))  # fmt: skip
HINGE_LIMIT_DEG = 145.0


# --- subjects --------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SubjectStyle:
    """One synthetic subject: shape and movement style.

    Attributes:
      subject: id, e.g. ``"S1"``.
      betas: ``[10]`` shape coefficients (a tuple, so the dataclass stays hashable).
      tempo: speed factor, ~0.8-1.25 (higher = faster).
      amplitude: scale of joint excursions, ~0.8-1.2.
      handedness: ``"right"`` or ``"left"``; one-handed actions mirror.
    """

    subject: str
    betas: tuple[float, ...]
    tempo: float = 1.0
    amplitude: float = 1.0
    handedness: str = "right"


def sample_subject(key, subject_id: str) -> SubjectStyle:
    """Draw a subject: ``betas ~ 0.8 N(0, I)``, log-uniform tempo in [0.8, 1.25],
    amplitude in [0.8, 1.2], left-handed with probability 0.2."""
    kb, kt, ka, kh = jax.random.split(key, 4)
    return SubjectStyle(
        subject=subject_id,
        betas=tuple(float(b) for b in 0.8 * np.asarray(jax.random.normal(kb, (10,)))),
        tempo=float(np.exp(jax.random.uniform(kt, minval=np.log(0.8), maxval=np.log(1.25)))),
        amplitude=float(jax.random.uniform(ka, minval=0.8, maxval=1.2)),
        handedness="left" if bool(jax.random.bernoulli(kh, 0.2)) else "right",
    )


def split_of(subject: str) -> str:
    """The split (``"train"``, ``"validation"`` or ``"test"``) that holds ``subject``."""
    for split, members in SPLITS.items():
        if subject in members:
            return split
    raise KeyError(f"subject {subject!r} is in no split; expected one of {SUBJECTS}")


# --- body: the jitted forward pass ---------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _default_model() -> SMPLModel:
    from ..body.makehuman.build import load_body

    return load_body()


@jax.jit
def _rest_body(model: SMPLModel, betas):
    """``betas [10]`` -> rest joints ``[24, 3]`` and the floor height (lowest vertex y)."""
    v = shape_blend(model.v_template, model.shapedirs, betas)  # [V, 3]
    return regress_joints(model.J_regressor, v), jnp.min(v[:, 1])


@functools.partial(jax.jit, static_argnames="parents")
def _posed_joints(pose, rest_joints, parents=SMPL_PARENTS):
    """``pose [T, 72]``, ``rest_joints [24, 3]`` -> joints ``[T, 24, 3]`` (no transl).

    The same joints as :func:`~actionkit.body.smpl.smpl_forward` (SMPL regresses
    joints from the shaped, unposed mesh, so pose correctives never move them),
    without skinning 7k vertices per frame: forward kinematics batched over T.
    """
    rot = axis_angle_to_matrix(pose.reshape(pose.shape[0], NUM_JOINTS, 3))  # [T, 24, 3, 3]
    rest = jnp.broadcast_to(rest_joints, (pose.shape[0],) + rest_joints.shape)
    return forward_kinematics(rot, rest, parents)[..., :3, 3]


def floor_height(betas, model: SMPLModel | None = None) -> float:
    """The floor for a subject: the lowest vertex of the shaped rest body (metres)."""
    model = _default_model() if model is None else model
    return float(_rest_body(model, jnp.asarray(betas, model.dtype))[1])


# --- one clip -------------------------------------------------------------------------------


def _slow_noise(key, num_frames, fps, dims, sigma, freqs=(0.15, 1.0), terms=3):
    """Smooth noise ``[T, *dims]``: sums of ``terms`` sinusoids with random
    frequencies in ``freqs`` Hz and phases; std ~``sigma``. No edges, no drift."""
    kf, kp, ka = jax.random.split(key, 3)
    shape = (terms,) + tuple(dims)
    f = np.asarray(jax.random.uniform(kf, shape, minval=freqs[0], maxval=freqs[1]))
    p = np.asarray(jax.random.uniform(kp, shape, maxval=2 * np.pi))
    a = np.asarray(jax.random.normal(ka, shape)) * sigma * np.sqrt(2.0 / terms)
    t = (np.arange(num_frames) / fps).reshape((num_frames, 1) + (1,) * len(dims))
    return np.sum(a[None] * np.sin(2 * np.pi * f[None] * t + p[None]), axis=1)


def _mirror(e):
    """Mirror a right-side-convention pose ``[T, 24, 3]`` about x = 0: swap sides;
    midline joints keep x and negate y, z (limb joints are already side-relative)."""
    e = e[:, _MIRROR].copy()
    e[:, _MIDLINE, 1:] *= -1.0
    return e


def generate_clip(key, action: str, subject: SubjectStyle, *, num_frames: int = 90,
                  fps: float = 30.0, trial: int = 0, model: SMPLModel | None = None,
                  ) -> MotionClip:  # fmt: skip
    """Generate one labelled clip.

    Args:
      key: a ``jax.random`` key; everything random comes from it.
      action: one of :data:`ACTIONS`.
      subject: the subject's style (:func:`sample_subject`).
      num_frames: ``T``; keep it fixed across calls so the jitted pass compiles once.
      fps: frames per second.
      trial: only names the clip (``"synthetic/S1/wave/003"``).
      model: the body (default: the kit's, ``load_body()``).

    Returns:
      a :class:`~actionkit.motion.clip.MotionClip` with ``pose [T, 72]``,
      ``betas [10]``, ``transl [T, 3]``, ``camera [T, 3]``, ``keypoints2d
      [T, 24, 2]``, ``visibility [T, 24]`` and the floor height and style in
      ``meta``.
    """
    if action not in _ACTIONS:
        raise ValueError(f"action: expected one of {ACTIONS}, got {action!r}")
    spec = _ACTIONS[action]
    model = _default_model() if model is None else model
    k_trial, k_noise, k_path, k_cam, k_vis = jax.random.split(key, 5)
    jit = np.asarray(jax.random.normal(k_trial, (4,)))
    t = np.arange(num_frames) / fps  # [T] seconds
    clip_len = num_frames / fps
    tempo = subject.tempo * (1.0 + 0.03 * jit[0])
    amp = subject.amplitude * (1.0 + 0.05 * jit[1])

    betas = jnp.asarray(subject.betas, model.dtype)
    rest_joints, floor = _rest_body(model, betas)
    rest_np = np.asarray(rest_joints, float)
    leg = float(rest_np[_J["right_hip"], 1] - rest_np[_J["right_ankle"], 1])

    # 1. the joint-angle program, in time units of this trial
    seconds = spec.seconds / tempo
    if spec.periodic:
        phase = t / seconds + (jit[2] % 1.0)  # random phase offset, in cycles
    else:  # centre the action in the clip, jittered by ~0.1 s
        start = 0.5 * (clip_len - seconds) + 0.1 * jit[2]
        phase = np.clip((t - start) / seconds, 0.0, 1.0)
    motion = spec.program(phase, amp, leg, seconds)
    e = motion.euler
    if not spec.locomotion:  # locomotion amplitude is already inside its program
        e = REST[None] + amp * (e - REST[None])
    for side in spec.flat_feet:  # keep the sole level: cancel the chain's pitch
        chain = [_J["pelvis"], _J[f"{side}_hip"], _J[f"{side}_knee"]]
        e[:, _J[f"{side}_ankle"], 0] -= e[:, chain, 0].sum(-1)
    mirrored = spec.one_handed and subject.handedness == "left"
    offset = np.zeros((num_frames, 3)) if motion.offset is None else motion.offset
    if mirrored:
        e, offset = _mirror(e), offset * np.array([-1.0, 1.0, 1.0])
    e = e + _slow_noise(k_noise, num_frames, fps, (NUM_JOINTS, 3), sigma=2.0)
    for j, axis, _ in HINGES:  # hinges: one axis only, flexing one way
        keep = e[:, j, axis].clip(0.0, HINGE_LIMIT_DEG)
        e[:, j] = 0.0
        e[:, j, axis] = keep

    # 2. heading and root path (body frame faces +Z at heading 0)
    kh, kc, ks = jax.random.split(k_path, 3)
    if spec.locomotion:
        heading0 = float(jax.random.uniform(kh, minval=-np.pi, maxval=np.pi))
        turn = 0.15 * float(jax.random.normal(kc))  # rad/s: straight or gently curving
    else:  # lab subjects roughly face the camera
        heading0, turn = 0.5 * float(jax.random.normal(kh)), 0.0
    heading = heading0 + turn * t  # [T]
    pose = pose_from_euler(e)  # [T, 72]
    root = Rotation.from_euler("y", heading[:, None]) * Rotation.from_rotvec(
        pose[:, :3].astype(float)
    )
    pose[:, :3] = root.as_rotvec()
    sway = _slow_noise(ks, num_frames, fps, (3,), sigma=0.01, freqs=(0.1, 0.5))
    sway[:, 1] = 0.0
    local = offset + (0.0 if spec.locomotion else sway)  # [T, 3] body-frame offset
    cos, sin = np.cos(heading), np.sin(heading)
    transl = np.stack([cos * local[:, 0] + sin * local[:, 2], local[:, 1],
                       -sin * local[:, 0] + cos * local[:, 2]], -1)  # fmt: skip
    if spec.locomotion:  # integrate the speed along the heading
        step = motion.speed / fps
        transl[:, 0] += np.concatenate([[0.0], np.cumsum(step * sin[:-1])])
        transl[:, 2] += np.concatenate([[0.0], np.cumsum(step * cos[:-1])])

    # 3. feet on the floor: shift each frame so the lowest contact point touches it
    joints = np.asarray(_posed_joints(jnp.asarray(pose), rest_joints), float)  # [T, 24, 3]
    floor = float(floor)
    clearance = rest_np[_CONTACTS, 1] - floor  # [4] rest height of each contact point
    contact = np.min(joints[:, _CONTACTS, 1] - clearance[None], axis=1)  # [T]
    lift = np.zeros(num_frames) if motion.lift is None else motion.lift
    transl[:, 1] = floor - contact + lift
    joints = joints + transl[:, None, :]

    # 4. camera, keypoints, visibility
    camera, keypoints, visible = _observe(k_cam, k_vis, joints, t, fps)
    return MotionClip(
        name=f"synthetic/{subject.subject}/{action}/{trial:03d}",
        action=action,
        subject=subject.subject,
        fps=float(fps),
        pose=pose.astype(np.float32),
        betas=np.asarray(subject.betas, np.float32),
        transl=transl.astype(np.float32),
        camera=camera.astype(np.float32),
        keypoints2d=keypoints.astype(np.float32),
        visibility=visible,
        meta={
            "source": "synthetic",
            "floor_height": floor,
            "trial": int(trial),
            "tempo": float(tempo),
            "amplitude": float(amp),
            "mirrored": bool(mirrored),
            "heading": float(heading0),
            "speed": float(motion.speed),
            "style": dataclasses.asdict(subject),
        },  # fmt: skip
    )


def project(camera, joints):
    """Weak perspective (:mod:`actionkit.motion.camera`): ``s * (X_xy + (tx, ty))``.

    ``camera [..., 3]``, ``joints [..., J, 3]`` -> ``[..., J, 2]`` (+x right, +y up).
    """
    return project_weak_perspective(joints, camera)


def _observe(k_cam, k_vis, joints, t, fps):
    """A slowly drifting camera that follows the subject, noisy keypoints, visibility.

    ``joints [T, 24, 3]`` world, ``t [T]`` seconds -> camera ``[T, 3]``,
    keypoints ``[T, 24, 2]``, visibility ``[T, 24]`` bool.
    """
    num_frames = len(t)
    ks, kd = jax.random.split(k_cam)
    s0 = float(jax.random.uniform(ks, minval=0.45, maxval=0.6))  # ~1.7 m body -> ~0.9 units
    drift = _slow_noise(kd, num_frames, fps, (3,), sigma=1.0, freqs=(0.05, 0.25))
    s = s0 * (1.0 + 0.05 * drift[:, 0])
    # the camera pans with the subject: a straight-line fit of the pelvis, so it stays smooth
    pelvis = joints[:, 0, :2]
    a = np.stack([np.ones_like(t), t - t.mean()], -1)
    fit = a @ np.linalg.lstsq(a, pelvis, rcond=None)[0]  # [T, 2]
    centre = fit + np.array([0.0, 0.1]) * np.ones((num_frames, 1))  # the chest, roughly
    # (tx, ty) is a world offset in metres (translate, then scale): it brings the
    # chest to the image centre, give or take ~8 cm of drift
    tx = -centre[:, 0] + 0.08 * drift[:, 1]
    ty = -centre[:, 1] + 0.08 * drift[:, 2]
    camera = np.stack([s, tx, ty], -1)
    clean = project(camera, joints)  # [T, 24, 2]

    # occlusion: behind the torso (more than 10 cm farther from the camera, which
    # sits at +Z) and inside the torso's 2D box
    kd2, kn = jax.random.split(k_vis)
    torso = clean[:, _TORSO]  # [T, 11, 2]
    lo, hi = torso.min(1, keepdims=True), torso.max(1, keepdims=True)
    inside = np.all((clean >= lo) & (clean <= hi), axis=-1)  # [T, 24]
    behind = joints[..., 2] < joints[:, _TORSO, 2].mean(1, keepdims=True) - 0.10
    hidden = inside & behind
    hidden[:, _TORSO] = False  # the torso is the occluder, not occluded
    dropped = np.asarray(jax.random.bernoulli(kd2, DROPOUT, (num_frames, NUM_JOINTS)))
    visible = ~hidden & ~dropped
    noise = KEYPOINT_NOISE * np.asarray(jax.random.normal(kn, clean.shape))
    keypoints = clean + noise * visible[..., None]
    return camera, keypoints, visible


# --- datasets ------------------------------------------------------------------------------


def _stable_id(name: str) -> int:
    """A fold-in integer for a name that does not depend on any ordering."""
    return zlib.crc32(name.encode()) & 0x7FFFFFFF


def generate_dataset(key, *, actions: Sequence[str] = ACTIONS,
                     subjects: Sequence[str] = SUBJECTS, trials_per_action: int = 3,
                     num_frames: int = 90, fps: float = 30.0,
                     model: SMPLModel | None = None) -> list[MotionClip]:  # fmt: skip
    """All clips for ``subjects x actions x trials``, deterministic by ``key``.

    Each subject's style comes from ``fold_in(fold_in(key, 0), id(subject))``
    and each clip from ``fold_in(fold_in(fold_in(fold_in(key, 1), id(subject)),
    id(action)), trial)`` with ``id`` a CRC32 of the name, so adding an action or
    a subject leaves every other clip unchanged.
    """
    model = _default_model() if model is None else model
    k_style, k_clip = jax.random.fold_in(key, 0), jax.random.fold_in(key, 1)
    clips = []
    for sid in subjects:
        style = sample_subject(jax.random.fold_in(k_style, _stable_id(sid)), sid)
        k_subject = jax.random.fold_in(k_clip, _stable_id(sid))
        for action in actions:
            k_action = jax.random.fold_in(k_subject, _stable_id(action))
            for trial in range(trials_per_action):
                clips.append(generate_clip(jax.random.fold_in(k_action, trial), action, style,
                                           num_frames=num_frames, fps=fps, trial=trial,
                                           model=model))  # fmt: skip
    return clips
