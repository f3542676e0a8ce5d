"""Clips and datasets: :func:`generate_clip` runs an action program for a subject,
adds trial noise, puts the body on a root path with its feet on the floor and
observes it; :func:`generate_dataset` makes every subject x action x trial, each
clip's key folded in from names, so adding one leaves the others unchanged
(taught in ``notebooks/02_motion_data.ipynb``).

Clips are :data:`NUM_FRAMES` = 120 frames (4 s at 30 fps) by default: long enough for
every later experiment's samples (:data:`actionkit.motion.splits.EXPERIMENTS`), up to
ACTOR's longest duration, 100 frames, which the 90-frame clips used to miss.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial.transform import Rotation

from ...body.skeleton import NUM_JOINTS
from ...body.smpl import SMPLModel
from ..clip import MotionClip
from .actions import _ACTIONS, ACTIONS, HINGE_LIMIT_DEG, HINGES
from .angles import _J, REST, _mirror, pose_from_euler
from .forward import _default_model, _posed_joints, _rest_body
from .noise import _slow_noise
from .observe import _observe
from .subjects import SUBJECTS, SubjectStyle, sample_subject

NUM_FRAMES = 120  # 4 s: a 100-frame ACTOR crop with 21 shifts, 76 windows of 15 + 30
_CONTACTS = [_J[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]


def generate_clip(key, action: str, subject: SubjectStyle, *, num_frames: int = NUM_FRAMES,
                  fps: float = 30.0, trial: int = 0, model: SMPLModel | None = None,
                  ) -> MotionClip:  # fmt: skip
    """Generate one labelled clip.

    Args:
      key: a ``jax.random`` key; everything random comes from it.
      action: one of :data:`ACTIONS`.
      subject: the subject's style (:func:`sample_subject`).
      num_frames: ``T`` (default :data:`NUM_FRAMES`, 120); keep it fixed across calls so the
        jitted pass compiles once.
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


def _stable_id(name: str) -> int:
    """A fold-in integer for a name that does not depend on any ordering."""
    return zlib.crc32(name.encode()) & 0x7FFFFFFF


def generate_dataset(key, *, actions: Sequence[str] = ACTIONS,
                     subjects: Sequence[str] = SUBJECTS, trials_per_action: int = 3,
                     num_frames: int = NUM_FRAMES, fps: float = 30.0,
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
