"""One dataset API over :class:`~actionkit.motion.clip.MotionClip` lists.

Every motion source (synthetic, CMU, HumanAct12) yields clips; this module turns
them into what the models eat:

- :class:`MotionDataset` holds clips, a fixed action -> label order and the body
  model, splits by a dataset's plan (:meth:`~MotionDataset.split_by`, the plans of
  :mod:`actionkit.motion.splits`) or by subject, and gives whole-clip arrays
  (:meth:`~MotionDataset.clip_arrays`, for variable-length models such as ACTOR);
- :meth:`MotionDataset.windows` cuts fixed-length windows (Sun et al.'s protocol:
  15 observed + 30 future frames) into a :class:`WindowIndex`, which assembles
  :class:`Batch` es by index or iterates over them in a key-determined order.

Batches hold **NumPy** arrays (host memory; ``jax.jit`` functions take them as
they are, and a :class:`Batch` is a NamedTuple, so a pytree). Shapes: ``B``
windows, ``W = observed + future`` frames, 24 joints, ``S`` betas (10 for every
source in the kit).

Sources without a camera or 2D keypoints (the CMU clips as loaded, HumanAct12) get
the default weak-perspective camera ``(s, tx, ty) = (1, 0, 0)``, keypoints projected
from the SMPL joints with it, all joints visible, and ``has_2d = False`` so a loss can
tell real 2D observations from these stand-ins. The CMU clips seen by the synthetic
camera model (:func:`actionkit.motion.observe.observed_cmu_clips`) have ``has_2d``.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, NamedTuple

import jax
import numpy as np

from ..body.skeleton import NUM_JOINTS
from ..body.smpl import smpl_forward
from .camera import project_weak_perspective  # re-exported: one convention
from .clip import MotionClip

if TYPE_CHECKING:
    from .splits import SplitPlan

DEFAULT_CAMERA = np.array([1.0, 0.0, 0.0], np.float32)  # (s, tx, ty): identity projection
CHUNK = 128  # frames per smpl_forward call: one fixed shape, so one compile per model


@dataclasses.dataclass(frozen=True)
class WindowConfig:
    """Fixed-length windows: ``observed`` frames given, ``future`` to predict.

    ``stride`` is the step between window starts in a clip (1 = every start).
    Defaults follow Sun et al. 2021: 15 observed + 30 future frames.
    """

    observed: int = 15
    future: int = 30
    stride: int = 1

    def __post_init__(self):
        for name, low in (("observed", 1), ("future", 0), ("stride", 1)):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < low:
                raise ValueError(f"{name}: expected an int >= {low}, got {value!r}")

    @property
    def length(self) -> int:
        """``W = observed + future``."""
        return self.observed + self.future


class Batch(NamedTuple):
    """Windows (or parts of windows) stacked on a leading batch axis; NumPy arrays.

    Attributes:
      labels: ``[B]`` int32 action labels (see :attr:`MotionDataset.labels`).
      pose: ``[B, W, 72]`` float32 axis-angle.
      betas: ``[B, S]`` float32 shape.
      transl: ``[B, W, 3]`` float32 root translation, metres.
      camera: ``[B, W, 3]`` float32 weak-perspective ``(s, tx, ty)``.
      joints3d: ``[B, W, 24, 3]`` float32 SMPL joints (``smpl_forward`` on the
        dataset's body model; ``transl`` included).
      keypoints2d: ``[B, W, 24, 2]`` float32.
      visibility: ``[B, W, 24]`` bool.
      has_2d: ``[B]`` bool: True where camera / keypoints2d came from the
        source, False where they are the defaults described in the module doc.
      clip: ``[B]`` int32 clip index in the dataset.
      start: ``[B]`` int32 first frame of each window in its clip.
    """

    labels: np.ndarray
    pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray
    camera: np.ndarray
    joints3d: np.ndarray
    keypoints2d: np.ndarray
    visibility: np.ndarray
    has_2d: np.ndarray
    clip: np.ndarray
    start: np.ndarray


# fields with a frame axis (axis 1 in a Batch, axis 0 in ClipArrays)
_TIME_FIELDS = ("pose", "transl", "camera", "joints3d", "keypoints2d", "visibility")


class ClipArrays(NamedTuple):
    """One whole clip as arrays (``T`` frames); the same fields as :class:`Batch`
    without the batch axis (``label``, ``has_2d`` are scalars)."""

    label: int
    pose: np.ndarray  # [T, 72]
    betas: np.ndarray  # [S]
    transl: np.ndarray  # [T, 3]
    camera: np.ndarray  # [T, 3]
    joints3d: np.ndarray  # [T, 24, 3]
    keypoints2d: np.ndarray  # [T, 24, 2]
    visibility: np.ndarray  # [T, 24]
    has_2d: bool


@jax.jit
def _joints_chunk(model, pose, betas, transl):
    # [CHUNK, 72], [S], [CHUNK, 3] -> [CHUNK, 24, 3]; smpl_forward is batched over
    # leading dims already, so no vmap is needed; XLA drops the unused vertices
    return smpl_forward(model, pose, betas[None, :], transl).joints


def clip_joints(model, clip: MotionClip) -> np.ndarray:
    """``[T, 24, 3]`` SMPL joints of a whole clip, computed in fixed-size chunks.

    Chunks are padded to ``CHUNK`` frames (edge frames repeated) so every clip
    reuses the same compiled function whatever its length.
    """
    t = clip.num_frames
    pad = (-t) % CHUNK
    pose = np.pad(np.asarray(clip.pose, np.float32), ((0, pad), (0, 0)), mode="edge")
    transl = np.pad(np.asarray(clip.transl, np.float32), ((0, pad), (0, 0)), mode="edge")
    betas = np.asarray(clip.betas, np.float32)
    out = [
        np.asarray(_joints_chunk(model, pose[i : i + CHUNK], betas, transl[i : i + CHUNK]))
        for i in range(0, t + pad, CHUNK)
    ]
    return np.concatenate(out)[:t]


class MotionDataset:
    """Clips with a fixed label order and a body model.

    Args:
      clips: the clips (any sources; all with the same number of betas).
      actions: the label order: ``actions[k]`` has label ``k``. Default: the
        sorted unique actions of ``clips``. Pass it explicitly to keep labels
        equal across datasets (a split keeps its parent's order).
      model: the :class:`~actionkit.body.smpl.SMPLModel` joints are computed
        with; default: the kit's body (:func:`actionkit.body.makehuman.build.load_body`),
        loaded the first time joints are needed.

    Per-clip arrays (SMPL joints included) are computed once, on first use, and
    cached; splits share the cache with their parent.
    """

    def __init__(self, clips: Sequence[MotionClip], actions: Sequence[str] | None = None,
                 model=None, *, _cache: dict | None = None):  # fmt: skip
        self.clips: tuple[MotionClip, ...] = tuple(clips)
        if not self.clips:
            raise ValueError("clips: expected at least one MotionClip, got none")
        for i, clip in enumerate(self.clips):
            if not isinstance(clip, MotionClip):
                raise TypeError(f"clips[{i}]: expected a MotionClip, got {type(clip).__name__}")
        present = sorted({c.action for c in self.clips})
        if actions is None:
            actions = present
        actions = tuple(actions)
        if len(set(actions)) != len(actions):
            raise ValueError(f"actions: expected unique names, got {list(actions)}")
        for clip in self.clips:
            if clip.action not in actions:
                raise ValueError(
                    f"actions: clip {clip.name!r} has action {clip.action!r}, "
                    f"which is not in {list(actions)}"
                )
        num_betas = {np.shape(c.betas)[0] for c in self.clips}
        if len(num_betas) > 1:
            raise ValueError(f"clips: expected the same number of betas, got {sorted(num_betas)}")
        self.actions: tuple[str, ...] = actions
        self.labels: dict[str, int] = {a: k for k, a in enumerate(actions)}
        self._model = model
        # id(clip) -> (clip, ClipArrays); the clip is kept so its id stays unique
        self._cache: dict = {} if _cache is None else _cache

    def __len__(self) -> int:
        return len(self.clips)

    def __repr__(self) -> str:
        return (f"MotionDataset({len(self)} clips, {self.num_classes} classes, "
                f"subjects {self.subjects})")  # fmt: skip

    @property
    def num_classes(self) -> int:
        return len(self.actions)

    @property
    def subjects(self) -> list[str]:
        """Sorted unique subject ids."""
        return sorted({c.subject for c in self.clips})

    @property
    def model(self):
        if self._model is None:
            from ..body.makehuman.build import load_body

            self._model = load_body()
        return self._model

    def split(self, subjects: Sequence[str]) -> MotionDataset:
        """The clips whose subject is in ``subjects`` (same label order and model)."""
        if isinstance(subjects, str):
            raise TypeError(
                f"subjects: expected a list of subject ids, got the string {subjects!r}"
            )
        subjects = set(subjects)
        unknown = sorted(subjects - set(self.subjects))
        if unknown:
            raise ValueError(f"subjects: {unknown} not in this dataset (it has {self.subjects})")
        keep = [c for c in self.clips if c.subject in subjects]
        if not keep:
            raise ValueError(f"subjects: expected at least one subject, got {sorted(subjects)}")
        return MotionDataset(keep, self.actions, self._model, _cache=self._cache)

    def split_by(self, plan: SplitPlan, split: str) -> MotionDataset:
        """The clips ``plan`` puts in ``split`` (``"train"``, ``"validation"`` or
        ``"test"``), same label order and model: the split every later chapter uses.

        ``plan`` comes from :func:`~actionkit.motion.splits.synthetic_plan` or
        :func:`~actionkit.motion.splits.cmu_plan` on these clips; a clip it cuts in time
        comes as the piece of that split (``"cmu/punch/02_05[0:278]"``).
        """
        keep = plan.clips(self.clips, split)
        if not keep:
            raise ValueError(f"split: the {plan.dataset} plan puts none of these clips in "
                             f"{split!r}")  # fmt: skip
        return MotionDataset(keep, self.actions, self._model, _cache=self._cache)

    def clip_arrays(self, i: int) -> ClipArrays:
        """Clip ``i`` as whole-clip arrays (variable ``T``), cached."""
        if not isinstance(i, int | np.integer) or not -len(self) <= i < len(self):
            raise IndexError(f"i: expected a clip index in [0, {len(self)}), got {i!r}")
        clip = self.clips[i]
        hit = self._cache.get(id(clip))
        if hit is not None and hit[0] is clip:
            return hit[1]
        t = clip.num_frames
        joints = clip_joints(self.model, clip)
        camera = (np.broadcast_to(DEFAULT_CAMERA, (t, 3)) if clip.camera is None
                  else np.asarray(clip.camera, np.float32))  # fmt: skip
        has_2d = clip.keypoints2d is not None
        keypoints = (np.asarray(clip.keypoints2d, np.float32) if has_2d
                     else project_weak_perspective(joints, camera).astype(np.float32))  # fmt: skip
        visibility = (np.ones((t, NUM_JOINTS), bool) if clip.visibility is None
                      else np.asarray(clip.visibility, bool))  # fmt: skip
        arrays = ClipArrays(
            label=self.labels[clip.action],
            pose=np.asarray(clip.pose, np.float32),
            betas=np.asarray(clip.betas, np.float32),
            transl=np.asarray(clip.transl, np.float32),
            camera=np.ascontiguousarray(camera),
            joints3d=joints,
            keypoints2d=keypoints,
            visibility=visibility,
            has_2d=has_2d,
        )
        self._cache[id(clip)] = (clip, arrays)
        return arrays

    def windows(self, config: WindowConfig = WindowConfig()) -> WindowIndex:
        """Every window of ``config.length`` frames, at starts ``0, stride, ...``.

        A clip of ``T >= W`` frames gives ``(T - W) // stride + 1`` windows;
        shorter clips give none and are listed in :attr:`WindowIndex.skipped`.
        """
        if not isinstance(config, WindowConfig):
            raise TypeError(f"config: expected a WindowConfig, got {type(config).__name__}")
        w = config.length
        clip_ids, starts, skipped = [], [], []
        for i, clip in enumerate(self.clips):
            if clip.num_frames < w:
                skipped.append(i)
                continue
            s = np.arange(0, clip.num_frames - w + 1, config.stride)
            clip_ids.append(np.full(len(s), i))
            starts.append(s)
        if not clip_ids:
            longest = max(c.num_frames for c in self.clips)
            raise ValueError(
                f"config: window length {w} (observed {config.observed} + future "
                f"{config.future}) is longer than every clip (the longest has {longest} frames)"
            )
        return WindowIndex(
            dataset=self,
            config=config,
            clip=np.concatenate(clip_ids).astype(np.int32),
            start=np.concatenate(starts).astype(np.int32),
            skipped=tuple(skipped),
        )


@dataclasses.dataclass(frozen=True, eq=False)
class WindowIndex:
    """The windows of a dataset: ``N`` pairs (clip index, start frame).

    Attributes:
      dataset: the :class:`MotionDataset` the windows come from.
      config: their :class:`WindowConfig`.
      clip: ``[N]`` int32 clip index of each window.
      start: ``[N]`` int32 first frame of each window.
      skipped: indices of clips shorter than ``config.length`` (no windows).
    """

    dataset: MotionDataset
    config: WindowConfig
    clip: np.ndarray
    start: np.ndarray
    skipped: tuple[int, ...] = ()

    def __len__(self) -> int:
        return len(self.clip)

    def batch(self, indices) -> Batch:
        """The windows at ``indices`` (a slice, or a sequence / array of ints)."""
        n = len(self)
        if isinstance(indices, slice):
            indices = np.arange(n)[indices]
        indices = np.asarray(indices)
        if indices.ndim != 1 or not (indices.size == 0 or np.issubdtype(indices.dtype, np.integer)):
            raise TypeError(f"indices: expected a slice or a 1-D sequence of ints, got {indices!r}")
        if indices.size == 0:
            raise ValueError("indices: expected at least one window index, got none")
        bad = indices[(indices < -n) | (indices >= n)]
        if bad.size:
            raise IndexError(f"indices: {bad[:5].tolist()} out of range for {n} windows")
        w = self.config.length
        rows = []
        for k in indices.tolist():
            c, s = int(self.clip[k]), int(self.start[k])
            arrays = self.dataset.clip_arrays(c)
            rows.append((arrays, c, s))
        stack = lambda f: np.stack([getattr(a, f)[s : s + w] for a, _, s in rows])  # noqa: E731
        return Batch(
            labels=np.array([a.label for a, _, _ in rows], np.int32),
            betas=np.stack([a.betas for a, _, _ in rows]),
            has_2d=np.array([a.has_2d for a, _, _ in rows], bool),
            clip=np.array([c for _, c, _ in rows], np.int32),
            start=np.array([s for _, _, s in rows], np.int32),
            **{f: stack(f) for f in _TIME_FIELDS},
        )

    def iterate(self, key, batch_size: int, *, shuffle: bool = True,
                drop_last: bool = False) -> Iterator[Batch]:  # fmt: skip
        """Batches of ``batch_size`` windows, one pass over all windows.

        The order is ``jax.random.permutation(key, N)`` (same key, same order);
        with ``shuffle=False`` it is index order and ``key`` may be None. The
        last batch is smaller unless ``drop_last``.
        """
        if not isinstance(batch_size, int | np.integer) or batch_size < 1:
            raise ValueError(f"batch_size: expected an int >= 1, got {batch_size!r}")
        if shuffle:
            if key is None:
                raise ValueError("key: expected a jax.random key when shuffle=True, got None")
            order = np.asarray(jax.random.permutation(key, len(self)))
        else:
            order = np.arange(len(self))
        stop = len(order) - len(order) % batch_size if drop_last else len(order)
        for i in range(0, stop, batch_size):
            yield self.batch(order[i : i + batch_size])


def split_window(batch: Batch, config: WindowConfig) -> tuple[Batch, Batch]:
    """``(observed, future)``: the first ``config.observed`` frames and the rest.

    Per-window fields (labels, betas, has_2d, clip) are in both; ``start`` of the
    future part is ``start + observed``.
    """
    w = batch.pose.shape[1]
    if w != config.length:
        raise ValueError(
            f"batch: expected windows of {config.length} frames (observed {config.observed} "
            f"+ future {config.future}), got {w}"
        )
    o = config.observed
    past = batch._replace(**{f: getattr(batch, f)[:, :o] for f in _TIME_FIELDS})
    future = batch._replace(start=batch.start + np.int32(o),
                            **{f: getattr(batch, f)[:, o:] for f in _TIME_FIELDS})  # fmt: skip
    return past, future
