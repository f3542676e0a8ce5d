"""One motion clip on the SMPL body, the unit every motion source produces.

CMU retargeting (``actionkit.motion.retarget``), the synthetic generator
(``actionkit.motion.synthetic``) and the HumanAct12 loader all return
:class:`MotionClip` objects; the dataset API (``actionkit.motion.dataset``) cuts
them into windows. Shapes: ``T`` frames, 24 SMPL joints, axis-angle radians,
metres, Y up, 30 fps unless ``fps`` says otherwise.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._io import atomic_open
from ..skeleton import NUM_JOINTS

_ARRAYS = ("pose", "betas", "transl", "camera", "keypoints2d", "visibility")


@dataclasses.dataclass(frozen=True)
class MotionClip:
    """A clip of SMPL parameters with its labels.

    Attributes:
      name: unique id, e.g. ``"cmu/walk/02_01"`` or ``"synthetic/S1/wave/003"``.
      action: class name (``"walk"``, ...).
      subject: subject id (splits are made by subject).
      fps: frames per second.
      pose: ``[T, 72]`` axis-angle, float32.
      betas: ``[10]`` shape, float32.
      transl: ``[T, 3]`` root translation, metres, float32.
      camera: ``[T, 3]`` weak-perspective camera ``(s, tx, ty)`` or ``None``.
      keypoints2d: ``[T, 24, 2]`` projected joints in ``[-1, 1]`` or ``None``.
      visibility: ``[T, 24]`` bool or ``None``.
      meta: free-form JSON-able extras (source file, fit errors, style, ...).
    """

    name: str
    action: str
    subject: str
    fps: float
    pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray
    camera: np.ndarray | None = None
    keypoints2d: np.ndarray | None = None
    visibility: np.ndarray | None = None
    meta: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        t = np.shape(self.pose)[0] if np.ndim(self.pose) == 2 else None
        want = {
            "pose": (t, 3 * NUM_JOINTS),
            "betas": (None,),
            "transl": (t, 3),
            "camera": (t, 3),
            "keypoints2d": (t, NUM_JOINTS, 2),
            "visibility": (t, NUM_JOINTS),
        }
        for key, shape in want.items():
            value = getattr(self, key)
            if value is None:
                if key in ("camera", "keypoints2d", "visibility"):
                    continue
                raise ValueError(f"{self.name}: {key} is required")
            got = np.shape(value)
            if len(got) != len(shape) or any(w is not None and w != g for w, g in zip(shape, got)):
                spec = (
                    "["
                    + ", ".join("T" if w is t else "S" if w is None else str(w) for w in shape)
                    + "]"
                )
                raise ValueError(f"{self.name}: {key} expected shape {spec} (T = {t}), got {got}")
        if not self.fps > 0:
            raise ValueError(f"{self.name}: fps expected > 0, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return int(self.pose.shape[0])

    def slice(self, start: int, stop: int) -> MotionClip:
        """Frames ``[start, stop)`` as a new clip."""
        cut = {k: (None if getattr(self, k) is None else getattr(self, k)[start:stop])
               for k in _ARRAYS if k != "betas"}  # fmt: skip
        return dataclasses.replace(self, **cut)


def save_clips(clips: Sequence[MotionClip], path) -> Path:
    """Write clips to one ``.npz`` (arrays) with a JSON index inside; atomic."""
    path = Path(path)
    arrays, index = {}, []
    for i, clip in enumerate(clips):
        entry = {"name": clip.name, "action": clip.action, "subject": clip.subject,
                 "fps": float(clip.fps), "meta": clip.meta, "arrays": []}  # fmt: skip
        for key in _ARRAYS:
            value = getattr(clip, key)
            if value is not None:
                arrays[f"{i}/{key}"] = np.asarray(value)
                entry["arrays"].append(key)
        index.append(entry)
    arrays["index"] = np.frombuffer(json.dumps(index).encode(), dtype=np.uint8)
    with atomic_open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def load_clips(path) -> list[MotionClip]:
    """Read clips written by :func:`save_clips`."""
    with np.load(path, allow_pickle=False) as data:
        if "index" not in data:
            raise ValueError(f"{path}: not a clip file (no index)")
        index = json.loads(bytes(data["index"]).decode())
        return [
            MotionClip(
                name=e["name"],
                action=e["action"],
                subject=e["subject"],
                fps=e["fps"],
                meta=e["meta"],
                **{k: data[f"{i}/{k}"] for k in e["arrays"]},
            )  # fmt: skip
            for i, e in enumerate(index)
        ]
