"""Load HumanAct12 in the layout ACTOR distributes (``humanact12poses.pkl``).

The file is a pickled dict with

- ``poses``: list of ``[T, 72]`` SMPL axis-angle poses, one per sequence;
- ``joints3D``: list of ``[T, 24, 3]`` joint positions;
- ``y``: list of labels ``0..11`` (:data:`HUMANACT12_ACTIONS`);

and possibly other keys (ignored). It carries no betas, no translation, no
subjects and no official split.

The pickle comes from users, so it is read with the restricted unpickler of
:mod:`actionkit.safe_pickle`: only numeric NumPy arrays and plain Python
containers, never any other class, so loading cannot run code; every pose
must then be a finite ``[T, 72]`` array and every label an int.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np

from ..body.skeleton import NUM_JOINTS
from ..safe_pickle import RestrictedUnpickler, numpy_array_globals, restricted_load
from .clip import MotionClip

HUMANACT12_ACTIONS: tuple[str, ...] = (
    "warm_up", "walk", "run", "jump", "drink", "lift_dumbbell", "sit", "eat",
    "turn steering wheel", "phone", "boxing", "throw",
)  # fmt: skip

# FACTS.md states no frame rate; 20 fps is the rate this kit assumes for ACTOR's
# HumanAct12 release (override with fps=)
HUMANACT12_FPS = 20.0
NUM_BETAS = 10


class HumanAct12UnpicklingError(pickle.UnpicklingError, ValueError):
    """The pickle names a global, or holds content, that the HumanAct12 loader does not admit."""


class HumanAct12FormatError(ValueError):
    """The file is not a HumanAct12 pickle in ACTOR's layout (names the key and index)."""


class _Unpickler(RestrictedUnpickler):
    """NumPy arrays of numeric dtypes and plain dicts / lists / numbers / strings
    (which need no globals at all); see :mod:`actionkit.safe_pickle`."""

    refused_error = HumanAct12UnpicklingError
    format_error = HumanAct12FormatError
    allowed_text = "NumPy arrays of numeric dtypes and plain dicts / lists / numbers"


_ALLOWED = numpy_array_globals()
MAX_SEQUENCES = 100_000  # HumanAct12 has 1,191
MAX_FRAMES = 100_000  # its longest sequence has a few hundred


def _read(path: Path) -> dict:
    data = restricted_load(path, _Unpickler, _ALLOWED, "a pickled HumanAct12 dict")
    if not isinstance(data, dict):
        raise HumanAct12FormatError(f"{path}: expected a pickled dict, got a {type(data).__name__}")
    missing = [k for k in ("poses", "y") if k not in data]
    if missing:
        raise HumanAct12FormatError(
            f"{path}: missing keys {missing} (has {sorted(map(str, data))[:20]})"
        )
    return data


def _sequence(data: dict, key: str, path: Path) -> list:
    """``data[key]`` as a list: a list or tuple of entries, or an array's rows."""
    value = data[key]
    if isinstance(value, np.ndarray) and value.ndim >= 1:
        value = list(value)
    if not isinstance(value, list | tuple):
        raise HumanAct12FormatError(
            f"{path}: {key}: expected a list with one entry per sequence, got "
            f"{type(value).__name__}"
        )
    if len(value) > MAX_SEQUENCES:
        raise HumanAct12FormatError(
            f"{path}: {key}: {len(value)} sequences, over the limit of {MAX_SEQUENCES}"
        )
    return list(value)


def _float_array(value, path: Path, where: str, shape: str, check) -> np.ndarray:
    """A finite real array, or a clear error (never converts lists: they may be bombs)."""
    if not isinstance(value, np.ndarray):
        raise HumanAct12FormatError(
            f"{path}: {where}: expected a NumPy array of shape {shape}, got {type(value).__name__}"
        )
    if value.dtype.kind not in "iuf":
        raise HumanAct12FormatError(
            f"{path}: {where}: expected real numbers, got dtype {value.dtype}"
        )
    if not check(value.shape):
        raise HumanAct12FormatError(f"{path}: {where}: expected shape {shape}, got {value.shape}")
    if value.dtype.kind == "f" and not np.isfinite(value).all():
        frame = int(np.argwhere(~np.isfinite(value))[0][0])
        raise HumanAct12FormatError(f"{path}: {where}: expected finite values, got NaN or inf "
                                    f"in frame {frame}")  # fmt: skip
    if np.abs(value).max(initial=0) > np.finfo(np.float32).max:
        raise HumanAct12FormatError(f"{path}: {where}: values beyond float32 range")
    return value


def _label(value, path: Path, i: int) -> int:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    if not ok or not 0 <= int(value) < len(HUMANACT12_ACTIONS):
        got = value if isinstance(value, int | np.integer) else type(value).__name__
        raise HumanAct12FormatError(
            f"{path}: y[{i}]: expected an int in [0, {len(HUMANACT12_ACTIONS)}), got {got}"
        )
    return int(value)


def load_humanact12(path, *, fps: float = HUMANACT12_FPS, transl: str = "root") -> list[MotionClip]:
    """Read a HumanAct12 pickle into clips.

    Args:
      path: ``humanact12poses.pkl`` (or a file in its layout).
      fps: frame rate to record on the clips (default 20, see ``HUMANACT12_FPS``).
      transl: ``"root"``: the root joint's path relative to frame 0,
        ``joints3D[:, 0] - joints3D[0, 0]`` (ACTOR's translation), in the file's
        axes (not checked against the kit's Y-up convention); ``"zeros"``: no
        translation. ``"root"`` needs ``joints3D``.

    Returns:
      One :class:`MotionClip` per sequence: name ``"humanact12/0007"``,
      action from :data:`HUMANACT12_ACTIONS`, subject ``"unknown"`` (the file
      has none, so split by other means), ``pose [T, 72]``, zero
      ``betas [10]``, ``transl [T, 3]``, no camera / 2D. ``joints3D`` is not
      kept (the dataset recomputes joints with SMPL); ``meta`` records the
      source file, sequence index, label and ``has_joints3d``.

    Raises:
      HumanAct12UnpicklingError: the pickle names a class other than NumPy's,
        or holds an array of a non-numeric dtype.
      HumanAct12FormatError: (a ValueError) wrong layout or values: not a dict
        of lists, a pose that is not a finite ``[T, 72]`` array, a label that is
        not an int in ``[0, 12)``, a size over a limit; naming the key and index.
    """
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive finite number, got {fps!r}")
    if transl not in ("root", "zeros"):
        raise ValueError(f"transl: expected 'root' or 'zeros', got {transl!r}")
    path = Path(path)
    data = _read(path)
    poses = _sequence(data, "poses", path)
    labels = _sequence(data, "y", path)
    joints = _sequence(data, "joints3D", path) if data.get("joints3D") is not None else None
    if transl == "root" and joints is None:
        raise ValueError(f"{path}: transl='root' needs the key 'joints3D'; pass transl='zeros'")
    for key, seq in (("y", labels), ("joints3D", joints)):
        if seq is not None and len(seq) != len(poses):
            raise HumanAct12FormatError(
                f"{path}: {key}: expected {len(poses)} entries (as poses), got {len(seq)}"
            )
    clips = []
    for i, pose in enumerate(poses):
        pose = _float_array(pose, path, f"poses[{i}]", f"[T, {3 * NUM_JOINTS}], 1 <= T <= "
                            f"{MAX_FRAMES}", lambda s: len(s) == 2 and 1 <= s[0] <= MAX_FRAMES
                            and s[1] == 3 * NUM_JOINTS)  # fmt: skip
        t = pose.shape[0]
        label = _label(labels[i], path, i)
        root = np.zeros((t, 3), np.float32)
        if joints is not None:
            j = _float_array(joints[i], path, f"joints3D[{i}]", f"[{t}, 24, 3] (T from poses)",
                             lambda s, t=t: s == (t, NUM_JOINTS, 3))  # fmt: skip
            if transl == "root":
                root = (j[:, 0] - j[0, 0]).astype(np.float32)
        clips.append(
            MotionClip(
                name=f"humanact12/{i:04d}",
                action=HUMANACT12_ACTIONS[label],
                subject="unknown",
                fps=float(fps),
                pose=pose.astype(np.float32),
                betas=np.zeros(NUM_BETAS, np.float32),
                transl=root,
                meta={
                    "source": path.name,
                    "index": i,
                    "label": label,
                    "has_joints3d": joints is not None,
                    "transl": transl,
                },  # fmt: skip
            )
        )
    return clips
