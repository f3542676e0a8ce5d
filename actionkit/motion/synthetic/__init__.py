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
  ``keypoints2d = s * (X[:, :2] + (tx, ty))``: translate by ``(tx, ty)`` in metres,
  then scale (the one convention, :mod:`actionkit.motion.camera`), to normalised
  image coordinates in about ``[-1, 1]`` with **+x right and +y up** (not pixel
  rows). Hidden keypoints keep their noise-free projection; mask them with
  ``visibility``.

Per subject (:class:`SubjectStyle`): betas, tempo, amplitude, handedness. Per
trial (from the key): phase offset or start jitter, amplitude and tempo jitter,
smooth angle noise (sums of slow sinusoids), heading and path curvature, camera.
Clips are 120 frames (4 s at 30 fps) by default (:data:`NUM_FRAMES`): every later
experiment's samples fit, ACTOR's longest (100 frames) included, and the slowest
subject's longest one-shot action (about 3 s) has rest on both sides. Splits are by
subject, as in Human3.6M (:data:`SPLITS`); :func:`actionkit.motion.splits.synthetic_plan`
makes them the plan every later chapter uses.

Taught in ``notebooks/02_motion_data.ipynb``.

| module | what |
|---|---|
| ``angles`` | the programs' language: anatomical Euler helpers, key poses, mirroring, axis-angle |
| ``actions`` | the 12 joint-angle programs (:data:`ACTIONS`) and the hinge limits |
| ``subjects`` | :class:`SubjectStyle`, :func:`sample_subject`, the splits by subject |
| ``forward`` | the default body, its rest joints and floor, posed joints (jitted) |
| ``noise`` | smooth per-trial noise: sums of slow sinusoids |
| ``observe`` | the drifting weak-perspective camera, 2D keypoints, visibility |
| ``generate`` | :func:`generate_clip` and :func:`generate_dataset` |
"""

from __future__ import annotations

from .actions import ACTIONS, HINGE_LIMIT_DEG, HINGES
from .angles import REST, REST_SPEC, ankle, arm, elbow, hip, knee, pose_from_euler, trunk
from .forward import floor_height
from .generate import NUM_FRAMES, generate_clip, generate_dataset
from .observe import DROPOUT, KEYPOINT_NOISE, project
from .subjects import SPLITS, SUBJECTS, SubjectStyle, sample_subject, split_of

__all__ = [
    "ACTIONS", "DROPOUT", "HINGES", "HINGE_LIMIT_DEG", "KEYPOINT_NOISE", "NUM_FRAMES", "REST",
    "REST_SPEC", "SPLITS", "SUBJECTS", "SubjectStyle", "ankle", "arm", "elbow", "floor_height",
    "generate_clip", "generate_dataset", "hip", "knee", "pose_from_euler", "project",
    "sample_subject", "split_of", "trunk",
]  # fmt: skip
