"""Load HumanAct12 in the layout ACTOR distributes (``humanact12poses.pkl``).

The file is a pickled dict with

- ``poses``: list of ``[T, 72]`` SMPL axis-angle poses, one per sequence;
- ``joints3D``: list of ``[T, 24, 3]`` joint positions;
- ``y``: list of labels ``0..11`` (:data:`HUMANACT12_ACTIONS`);

and possibly other keys (ignored). It carries no betas, no translation, no
subjects and no official split.

The pickle comes from users, so it is read with a restricted unpickler: only
NumPy arrays / dtypes / scalars and plain Python containers, never any other
class, so loading cannot run code.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from ..skeleton import NUM_JOINTS
from ..smpl_io import numpy_array_globals
from .clip import MotionClip

HUMANACT12_ACTIONS: tuple[str, ...] = (
    "warm_up", "walk", "run", "jump", "drink", "lift_dumbbell", "sit", "eat",
    "turn steering wheel", "phone", "boxing", "throw",
)  # fmt: skip

# FACTS.md states no frame rate; 20 fps is the rate this kit assumes for ACTOR's
# HumanAct12 release (override with fps=)
HUMANACT12_FPS = 20.0
NUM_BETAS = 10


class HumanAct12UnpicklingError(pickle.UnpicklingError):
    """The pickle names a global that the HumanAct12 loader does not admit."""


# NumPy arrays only; containers (dict, list) need no global
_ALLOWED = numpy_array_globals()


class _Unpickler(pickle.Unpickler):
    """Resolves only the globals in ``_ALLOWED``; dicts, lists, tuples, str, numbers
    need no globals at all."""

    def __init__(self, file, path):
        super().__init__(file, encoding="latin1")
        self._path = path

    def find_class(self, module, name):
        if (module, name) in _ALLOWED:
            return _ALLOWED[(module, name)]
        raise HumanAct12UnpicklingError(
            f"{self._path}: refused to load {module}.{name} from the pickle; a HumanAct12 "
            "file may only hold NumPy arrays and plain dicts / lists / numbers"
        )

    def persistent_load(self, pid):
        raise HumanAct12UnpicklingError(f"{self._path}: refused a persistent id")


def _read(path: Path) -> dict:
    with open(path, "rb") as fh:
        try:
            data = _Unpickler(fh, path).load()
        except HumanAct12UnpicklingError:
            raise
        except pickle.UnpicklingError as err:  # smpl_io's helpers refusing an argument
            raise HumanAct12UnpicklingError(f"{path}: {err}") from None
        except (EOFError, ValueError, TypeError, KeyError, IndexError, AttributeError) as err:
            raise ValueError(
                f"{path}: expected a pickled HumanAct12 dict, could not unpickle it "
                f"({type(err).__name__}: {err})"
            ) from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a pickled dict, got a {type(data).__name__}")
    missing = [k for k in ("poses", "y") if k not in data]
    if missing:
        raise ValueError(f"{path}: missing keys {missing} (has {sorted(map(str, data))})")
    return data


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
      HumanAct12UnpicklingError: the pickle names a class other than NumPy's.
      ValueError: wrong layout, naming the key and sequence index.
    """
    if transl not in ("root", "zeros"):
        raise ValueError(f"transl: expected 'root' or 'zeros', got {transl!r}")
    path = Path(path)
    data = _read(path)
    poses, labels, joints = data["poses"], data["y"], data.get("joints3D")
    if transl == "root" and joints is None:
        raise ValueError(f"{path}: transl='root' needs the key 'joints3D'; pass transl='zeros'")
    for key, seq in (("poses", poses), ("y", labels), ("joints3D", joints)):
        if seq is not None and len(seq) != len(poses):
            raise ValueError(
                f"{path}: {key}: expected {len(poses)} entries (as poses), got {len(seq)}"
            )
    clips = []
    for i, pose in enumerate(poses):
        pose = np.asarray(pose)
        if pose.ndim != 2 or pose.shape[1] != 3 * NUM_JOINTS or pose.shape[0] < 1:
            raise ValueError(f"{path}: poses[{i}]: expected shape [T, 72], got {pose.shape}")
        t = pose.shape[0]
        label = np.asarray(labels[i])
        if (
            label.size != 1
            or not np.issubdtype(label.dtype, np.integer)
            or not (0 <= int(label) < len(HUMANACT12_ACTIONS))
        ):
            raise ValueError(f"{path}: y[{i}]: expected an int in [0, 12), got {labels[i]!r}")
        label = int(label)
        root = np.zeros((t, 3), np.float32)
        if joints is not None:
            j = np.asarray(joints[i])
            if j.shape != (t, NUM_JOINTS, 3):
                raise ValueError(
                    f"{path}: joints3D[{i}]: expected shape [{t}, 24, 3] (T from poses), "
                    f"got {j.shape}"
                )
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
