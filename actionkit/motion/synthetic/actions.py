"""The 12 action programs: each maps a phase (cycles for walk, run and squat; ``u``
in [0, 1] through rest, ready, action and recover for the one-shot actions) to
Euler angles ``[T, 24, 3]``, with a forward speed, a flight height or a root offset
where the action has one; :data:`ACTIONS` names them, :data:`HINGES` limits the
knees and elbows.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .angles import (
    _J,
    REST,
    _both,
    _bump,
    _keyframes,
    _pose,
    _window,
    ankle,
    arm,
    elbow,
    hip,
    knee,
    trunk,
)

_GRAVITY = 9.81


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
