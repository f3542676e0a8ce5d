"""The language the action programs are written in: per-joint Euler degrees in the
right-side convention (anatomical helpers such as :func:`hip` and :func:`arm`), pose
specs over the standing rest pose, mirroring for left-handed subjects, smooth
interpolation between key poses, and the conversion to SMPL axis-angle poses
(:func:`pose_from_euler`). Conventions: see :mod:`actionkit.motion.synthetic`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from ...body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES

_J = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}
_LEFT = [i for i, n in enumerate(SMPL_JOINT_NAMES) if n.startswith("left_")]
_MIDLINE = [i for i, n in enumerate(SMPL_JOINT_NAMES) if not n.startswith(("left_", "right_"))]
# index of each joint's mirror image (left <-> right, midline to itself)
_MIRROR = [_J[n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")]
           for n in SMPL_JOINT_NAMES]  # fmt: skip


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


def _mirror(e):
    """Mirror a right-side-convention pose ``[T, 24, 3]`` about x = 0: swap sides;
    midline joints keep x and negate y, z (limb joints are already side-relative)."""
    e = e[:, _MIRROR].copy()
    e[:, _MIDLINE, 1:] *= -1.0
    return e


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
