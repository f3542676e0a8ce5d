"""Windows for the predictor: 15 observed + 30 future frames, what the frozen regressor
said about them, and the truth they are scored against.

Per window (:class:`Windows`, NumPy, float32 unless said):

- the **observed input**: the regressor's θ, β, Π on the 15 observed frames (out of fold,
  :func:`actionkit.estimate.train.estimates`), θ on the principal axis-angle branch;
- the regressor's estimate of **all 45** frames (the Oracle reads the future ones);
- the **truth**: pose, shape, the body camera (:func:`~actionkit.estimate.regressor.body_camera`),
  the 2D keypoints the regressor saw and their visibility.

Training windows start every ``train_stride`` frames; validation and test windows every
25th frame (Sun et al.'s Human3.6M protocol) on the synthetic data, and every 5th on CMU,
whose held-out splits are too small for the 25-frame protocol (:data:`EVAL_STRIDES`).
Labels index :attr:`Windows.classes`, the bank's class order restricted to the classes
with training windows (CMU ``run`` has no clip of 45 frames and drops out, as
``actionkit.motion.splits`` says).

Windows are cached per dataset (:func:`cached_windows`): the estimates of every clip take
minutes, the windows are a few MB of arrays.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..motion.dataset import WindowConfig

OBSERVED = WindowConfig().observed  # 15
FUTURE = WindowConfig().future  # 30
LENGTH = OBSERVED + FUTURE  # 45
TEST_STRIDE = 25  # Sun et al.: a test window every 25th frame
# CMU's validation and test splits hold 8 and 9 clips: every 25th frame gives only 75 and
# 50 windows, too few for a table, so they start every 5th frame there (stated in the note)
EVAL_STRIDES = {"synthetic": TEST_STRIDE, "cmu": 5}
TRAIN_STRIDE = 5  # the kit's choice: neighbouring training windows share 40 of 45 frames
SPLITS = ("train", "validation", "test")

_ARRAYS = (
    "obs_pose",
    "obs_betas",
    "obs_camera",
    "est_pose",
    "est_betas",
    "est_camera",
    "pose",
    "betas",
    "camera",
    "keypoints2d",
    "visibility",
    "label",
    "clip",
    "start",
)


@dataclasses.dataclass(frozen=True)
class Windows:
    """``N`` windows of one split (see the module docstring).

    Attributes:
      obs_pose, obs_betas, obs_camera: ``[N, 15, 72]``, ``[N, 15, 10]``, ``[N, 15, 3]``
        the regressor's estimate of the observed frames.
      est_pose, est_betas, est_camera: ``[N, 45, ...]`` its estimate of every frame.
      pose: ``[N, 45, 72]`` true pose; betas: ``[N, 10]`` true shape;
      camera: ``[N, 45, 3]`` true body camera.
      keypoints2d: ``[N, 45, 24, 2]``; visibility: ``[N, 45, 24]`` bool.
      label: ``[N]`` int32 index into ``classes``; clip: ``[N]`` int32 index into
        ``clip_names``; start: ``[N]`` int32 first frame in that clip.
      classes: class names in label order; clip_names: the clips windows come from.
    """

    obs_pose: np.ndarray
    obs_betas: np.ndarray
    obs_camera: np.ndarray
    est_pose: np.ndarray
    est_betas: np.ndarray
    est_camera: np.ndarray
    pose: np.ndarray
    betas: np.ndarray
    camera: np.ndarray
    keypoints2d: np.ndarray
    visibility: np.ndarray
    label: np.ndarray
    clip: np.ndarray
    start: np.ndarray
    classes: tuple[str, ...]
    clip_names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.label)

    def subset(self, index) -> Windows:
        """The windows at ``index`` (an int array or a boolean mask)."""
        index = np.asarray(index)
        return dataclasses.replace(self, **{k: getattr(self, k)[index] for k in _ARRAYS})

    def to_arrays(self) -> dict:
        out = {k: getattr(self, k) for k in _ARRAYS}
        out["classes"] = list(self.classes)
        out["clip_names"] = list(self.clip_names)
        return out

    @classmethod
    def from_arrays(cls, arrays, where: str = "windows") -> Windows:
        missing = [k for k in (*_ARRAYS, "classes", "clip_names") if k not in arrays]
        if missing:
            raise ValueError(f"{where}: expected the fields {missing}, they are missing")
        out = cls(
            **{k: np.asarray(arrays[k]) for k in _ARRAYS},
            classes=tuple(arrays["classes"]),
            clip_names=tuple(arrays["clip_names"]),
        )
        n = len(out.label)
        for k in _ARRAYS:
            if getattr(out, k).shape[:1] != (n,):
                raise ValueError(f"{where}: {k}: expected {n} rows, got {getattr(out, k).shape}")
        return out


def window_starts(num_frames: int, stride: int) -> np.ndarray:
    """Start frames of every full window of :data:`LENGTH` frames, ``stride`` apart."""
    if num_frames < LENGTH:
        return np.zeros(0, np.int32)
    return np.arange(0, num_frames - LENGTH + 1, stride, dtype=np.int32)


def make_windows(
    clips: Sequence, estimates: dict, classes: Sequence[str], *, stride: int
) -> Windows:
    """Cut ``clips`` (seen by a camera) into windows with their estimates.

    Args:
      clips: :class:`~actionkit.motion.clip.MotionClip` s with 2D keypoints.
      estimates: clip name -> :class:`~actionkit.estimate.regressor.Estimate`.
      classes: label order; clips of other actions are skipped.
      stride: frames between window starts.
    """
    from ..estimate.regressor import NUM_BETAS, body_camera
    from ..memory.dynamics import wrap_axis_angle

    rows = {k: [] for k in _ARRAYS}
    names = []
    for clip in clips:
        if clip.action not in classes:
            continue
        starts = window_starts(clip.num_frames, stride)
        if len(starts) == 0:
            continue
        est = estimates[clip.name]
        pose, est_pose = wrap_axis_angle(clip.pose), wrap_axis_angle(est.pose)
        cam = body_camera(clip)
        take = starts[:, None] + np.arange(LENGTH)[None]  # [n, 45]
        rows["obs_pose"].append(est_pose[take[:, :OBSERVED]])
        rows["obs_betas"].append(est.betas[take[:, :OBSERVED]])
        rows["obs_camera"].append(est.camera[take[:, :OBSERVED]])
        rows["est_pose"].append(est_pose[take])
        rows["est_betas"].append(est.betas[take])
        rows["est_camera"].append(est.camera[take])
        rows["pose"].append(pose[take])
        rows["betas"].append(np.broadcast_to(clip.betas[:NUM_BETAS], (len(starts), NUM_BETAS)))
        rows["camera"].append(cam[take])
        rows["keypoints2d"].append(np.asarray(clip.keypoints2d, np.float32)[take])
        rows["visibility"].append(np.asarray(clip.visibility, bool)[take])
        rows["label"].append(np.full(len(starts), list(classes).index(clip.action), np.int32))
        rows["clip"].append(np.full(len(starts), len(names), np.int32))
        rows["start"].append(starts)
        names.append(clip.name)
    if not names:
        raise ValueError(
            "clips: expected at least one clip of a listed class with "
            f"{LENGTH} frames or more, got none"
        )
    arrays = {k: np.concatenate(v) for k, v in rows.items()}
    for k in _ARRAYS:
        if arrays[k].dtype.kind == "f":
            arrays[k] = arrays[k].astype(np.float32)
    return Windows(**arrays, classes=tuple(classes), clip_names=tuple(names))


def _observed_clips(dataset: str):
    from ..memory import sources

    clips, plan = sources.dataset_clips(dataset)
    if dataset == "cmu":
        from ..motion.observe import observed_cmu_clips

        clips = plan.pieces(observed_cmu_clips())
    return clips, plan


def predictor_classes(dataset: str, clips=None, plan=None) -> tuple[str, ...]:
    """The classes with at least one training window, in the bank's (sorted) order."""
    if clips is None:
        clips, plan = _observed_clips(dataset)
    have = {
        c.action for c in clips if plan.assignment[c.name] == "train" and c.num_frames >= LENGTH
    }
    return tuple(sorted(have))


def cached_windows(
    dataset: str, cache=None, preset: str = "default", *, progress: bool = False
) -> dict[str, Windows]:
    """``{split: Windows}`` for ``dataset`` from the result cache (see the module docstring);
    ``preset`` names the regressor preset whose estimates are the input."""
    from .. import cache as cache_module
    from ..estimate import mixed, regressor, train
    from ..memory import sources
    from ..motion import observe, splits

    cache = cache if cache is not None else cache_module.Cache()
    settings = {
        "dataset": dataset,
        "preset": preset,
        "train_stride": TRAIN_STRIDE,
        "eval_stride": EVAL_STRIDES[dataset],
        "length": LENGTH,
        "data": sources._data_version(dataset),
    }

    def compute():
        clips, plan = _observed_clips(dataset)
        classes = predictor_classes(dataset, clips, plan)
        est = train.estimates(dataset, preset=preset, progress=progress)
        out = {}
        for split in SPLITS:
            chosen = [c for c in clips if plan.assignment[c.name] == split]
            stride = TRAIN_STRIDE if split == "train" else EVAL_STRIDES[dataset]
            out[split] = make_windows(chosen, est, classes, stride=stride).to_arrays()
        return out

    code = [
        regressor,
        train,
        mixed,
        observe,
        splits,
        *sources.synthetic_modules(__import__("actionkit.motion.synthetic", fromlist=["x"])),
    ]
    arrays = cache.get_or_compute(
        f"predictor_windows_{dataset}_{preset}", settings, compute, code=code
    )
    return {s: Windows.from_arrays(arrays[s], where=f"windows {dataset}/{s}") for s in SPLITS}
