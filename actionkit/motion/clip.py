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
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._io import atomic_open
from ..body.skeleton import NUM_JOINTS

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
        if not (isinstance(self.fps, int | float | np.number) and 0 < self.fps < math.inf):
            raise ValueError(f"{self.name}: fps expected a finite number > 0, got {self.fps!r}")

    @property
    def num_frames(self) -> int:
        return int(self.pose.shape[0])

    def slice(self, start: int, stop: int) -> MotionClip:
        """Frames ``[start, stop)`` as a new clip."""
        cut = {k: (None if getattr(self, k) is None else getattr(self, k)[start:stop])
               for k in _ARRAYS if k != "betas"}  # fmt: skip
        return dataclasses.replace(self, **cut)


def save_clips(clips: Sequence[MotionClip], path) -> Path:
    """Write clips to one ``.npz`` (arrays) with a JSON index inside; atomic.

    Refuses (``ValueError``, nothing written) what :func:`load_clips` would refuse:
    non-finite arrays, a ``meta`` that is not JSON.
    """
    path = Path(path)
    arrays, index = {}, []
    for i, clip in enumerate(clips):
        entry = {"name": clip.name, "action": clip.action, "subject": clip.subject,
                 "fps": float(clip.fps), "meta": clip.meta, "arrays": []}  # fmt: skip
        for key in _ARRAYS:
            value = getattr(clip, key)
            if value is not None:
                value = np.asarray(value)
                if value.dtype.kind == "f" and not np.isfinite(value).all():
                    # load_clips refuses these: refuse them here, before writing anything
                    raise ValueError(f"{clip.name}: {key}: expected finite values, got NaN or inf")
                arrays[f"{i}/{key}"] = value
                entry["arrays"].append(key)
        index.append(entry)
    try:
        text = json.dumps(index, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise ValueError(f"clips: meta must be JSON (finite numbers, str keys): {err}") from None
    arrays["index"] = np.frombuffer(text.encode(), dtype=np.uint8)
    with atomic_open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


class ClipFormatError(ValueError):
    """A clip file is malformed (names the file, the clip and the key)."""


MAX_INDEX_BYTES = 64 * 2**20  # the 60-clip CMU index is ~20 kB
_FLOAT_ARRAYS = ("pose", "betas", "transl", "camera", "keypoints2d")


def _index_entries(raw: np.ndarray, path: Path) -> list[dict]:
    if raw.ndim != 1 or raw.dtype != np.uint8 or raw.size > MAX_INDEX_BYTES:
        raise ClipFormatError(
            f"{path}: index: expected at most {MAX_INDEX_BYTES} bytes of JSON as uint8, "
            f"got {raw.dtype} {raw.shape}"
        )
    try:
        index = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise ClipFormatError(f"{path}: index: not valid JSON ({str(err)[:200]})") from None
    if not isinstance(index, list):
        raise ClipFormatError(
            f"{path}: index: expected a list of clips, got {type(index).__name__}"
        )
    fields = {"name": str, "action": str, "subject": str, "fps": (int, float), "meta": dict,
              "arrays": list}  # fmt: skip
    for i, entry in enumerate(index):
        if not isinstance(entry, dict):
            raise ClipFormatError(
                f"{path}: index[{i}]: expected a dict, got {type(entry).__name__}"
            )
        for key, kind in fields.items():
            if not isinstance(entry.get(key), kind) or isinstance(entry.get(key), bool):
                raise ClipFormatError(
                    f"{path}: index[{i}].{key}: expected {getattr(kind, '__name__', 'a number')}, "
                    f"got {type(entry.get(key)).__name__}"
                )
        unknown = [k for k in entry["arrays"] if k not in _ARRAYS]
        if unknown or len(set(entry["arrays"])) != len(entry["arrays"]):
            raise ClipFormatError(
                f"{path}: index[{i}].arrays: expected distinct names from {_ARRAYS}, "
                f"got {entry['arrays'][:10]}"
            )
    return index


def load_clips(path) -> list[MotionClip]:
    """Read clips written by :func:`save_clips`.

    The archive is read with :class:`actionkit.safe_npz.NpzReader` (headers and
    sizes checked before any data, no pickle); the JSON index must name each
    clip's fields and arrays, and every array must be finite (``visibility``
    bool) with the shapes :class:`MotionClip` expects. Anything else raises
    :class:`ClipFormatError` naming the file, the clip and the key.
    """
    from ..safe_npz import NpzReader

    path = Path(path)
    with NpzReader(path, error=ClipFormatError) as data:
        if "index" not in data:
            raise ClipFormatError(f"{path}: not a clip file (no index)")
        index = _index_entries(data.read("index"), path)
        clips = []
        for i, e in enumerate(index):
            arrays = {}
            for k in e["arrays"]:
                if f"{i}/{k}" not in data:
                    raise ClipFormatError(f"{path}: {e['name']}: {k}: listed but not stored")
                a = data.read(f"{i}/{k}")
                want = "b" if k == "visibility" else "iuf"
                if a.dtype.kind not in want or (a.dtype.kind == "f" and not np.isfinite(a).all()):
                    raise ClipFormatError(
                        f"{path}: {e['name']}: {k}: expected finite "
                        f"{'booleans' if k == 'visibility' else 'real numbers'}, got {a.dtype}"
                        + (" with NaN or inf" if a.dtype.kind == "f" else "")
                    )
                arrays[k] = a
            try:
                clips.append(MotionClip(name=e["name"], action=e["action"],
                                        subject=e["subject"], fps=e["fps"], meta=e["meta"],
                                        **arrays))  # fmt: skip
            except (ValueError, TypeError) as err:
                raise ClipFormatError(f"{path}: {err}") from None
        return clips
