"""The regressor that has seen real motion: trained on synthetic *and* CMU training clips,
and the out-of-fold estimates of both datasets it gives.

The regressor of :mod:`actionkit.estimate.train` learns from synthetic clips only, and
on CMU motion (observed by the same camera model) it is more than 3x worse than on
synthetic motion. Here the training set is the union of both training splits, the CMU clips
observed by :func:`actionkit.motion.observe.observed_cmu_clips`:

1. **Folds.** Every training clip belongs to one of two folds, the synthetic ones by
   subject (:data:`~actionkit.estimate.train.FOLDS`), the CMU ones by clip
   (:func:`cmu_folds`: per class in name order, dealt in turn to fold 0, 1, 0, ...,
   the deal running on from class to class; a clip cut in time counts as its clip, so
   its pieces never straddle folds). Fold ``k`` of the mix is synthetic fold ``k`` plus
   CMU fold ``k`` (:func:`training_set`).
2. **Mix.** A batch draws its windows from CMU with probability
   :attr:`MixConfig.cmu_share` and from synthetic clips otherwise; inside CMU a class
   gets a share in proportion to its windows to the power
   :attr:`MixConfig.class_power` (:func:`clip_weights`, fed to
   :func:`~actionkit.estimate.train.train_regressor`'s ``weights``).
3. **Out of fold.** :func:`mixed_estimates`: a training clip of fold ``k`` (synthetic
   or CMU) is estimated by the regressor that holds fold ``k`` out (trained on the
   other fold of both datasets); validation and test clips by the regressor of every
   training clip. Three trainings serve both datasets.

:data:`MIX` and the ``default`` preset's 3600 steps were chosen on the CMU *validation*
split (never on a test split) by :func:`validation_scores`: PA-MPJPE (mm) over its frames
(in brackets: the mean of the 8 classes' means; then synthetic validation), one seed:

======================================  ==================  ==================  ===========
mix (``cmu_share``, ``class_power``)    1200 steps          2400 steps          3600 steps
======================================  ==================  ==================  ===========
synthetic clips only (today's)          115.5 (118) / 31.3
every window alike (CMU's share 0.45)   82.0 (83) / 38.7
0.25, 1                                 86.6 (90) / 33.9
0.5, 1                                  81.5 (83) / 38.3    74.3 (75) / 31.9    71.2 (71) / 30.9
0.75, 1                                 81.4 (82) / 43.6
0.5, 0 (classes alike)                  86.9 (67) / 36.6
0.5, 0.5                                81.6 (73) / 36.5    76.4 (66) / 32.1    71.9 (63) / 30.0
======================================  ==================  ==================  ===========

Half of each batch from CMU is as good as more on CMU and costs synthetic less; the
curve still falls at 3600 steps (the ~4.5 min the preset allows). At 3600 steps the two
class powers tie over frames (0.7 mm apart, one seed each), and 0.5 is 8 mm better over
classes (the climbs fill 63 % of the validation frames: with power 1, run and walk, a
few hundred frames each, stay at 90 and 49 mm, with 0.5 at 49 and 36 mm) and 0.9 mm
better on synthetic: :data:`MIX` is 0.5, 0.5. Seeing each CMU training clip from four
directions (the scene turned about the vertical and observed again) was worse at 1200
steps (85.7 mm against 81.5) and was dropped.

Taught in ``notebooks/04_from_2d_to_3d.ipynb``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import numpy as np

from . import regressor as reg
from . import train
from .regressor import Estimate, Regressor, RegressorConfig

DATASETS = ("synthetic", "cmu")
CMU_FOLDS = 2  # as many as the synthetic FOLDS: fold k of the mix is fold k of each


@dataclasses.dataclass(frozen=True)
class MixConfig:
    """How a mixed training batch draws its windows (:func:`clip_weights`).

    Attributes:
      cmu_share: the probability a window comes from a CMU clip; ``None`` draws every
        window of either dataset alike (CMU's share is then its share of the windows).
      class_power: inside CMU, class ``c`` gets a share of the draws in proportion to
        ``windows_c ** class_power`` (its clips in proportion to their windows): 1, every
        CMU window alike (the long climbs dominate); 0, every class alike.
    """

    cmu_share: float | None = 0.5
    class_power: float = 1.0

    def __post_init__(self):
        if self.cmu_share is not None and not (0.0 <= self.cmu_share <= 1.0):
            raise ValueError(f"cmu_share: expected None or a float in [0, 1], "
                             f"got {self.cmu_share!r}")  # fmt: skip
        if not (0.0 <= self.class_power <= 1.0):
            raise ValueError(f"class_power: expected a float in [0, 1], got {self.class_power!r}")

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


# chosen on the CMU validation split: the module docstring's table (validation_scores)
MIX = MixConfig(cmu_share=0.5, class_power=0.5)


# --- folds --------------------------------------------------------------------------------


def source_clip(name: str) -> str:
    """The clip a piece comes from: ``"cmu/punch/02_05[0:278]"`` -> ``"cmu/punch/02_05"``."""
    return name.split("[", 1)[0]


def cmu_folds(plan, count: int = CMU_FOLDS) -> tuple[tuple[str, ...], ...]:
    """The CMU training clips (plan names, pieces included) in ``count`` disjoint folds.

    Per class in name order, then per source clip in name order (:func:`source_clip`:
    a piece goes where its clip goes), the clips are dealt to folds ``0, 1, ..,
    count - 1, 0, ..``, the deal going on from one class to the next: a class of two or
    more training clips is in every fold, and classes of one clip alternate, so the
    folds differ by at most one clip. Deterministic: it reads only ``plan.assignment``.
    """
    by_class: dict[str, set[str]] = {}
    for name, split in plan.assignment.items():
        if split == "train":
            by_class.setdefault(name.split("/")[1], set()).add(source_clip(name))
    fold_of_source, turn = {}, 0
    for action in sorted(by_class):
        for source in sorted(by_class[action]):
            fold_of_source[source] = turn % count
            turn += 1
    folds = [[] for _ in range(count)]
    for name, split in sorted(plan.assignment.items()):
        if split == "train":
            folds[fold_of_source[source_clip(name)]].append(name)
    return tuple(tuple(f) for f in folds)


def fold_of(clip, folds: Sequence[Sequence[str]]) -> int:
    """The fold of a training clip of either dataset: its subject's
    (:data:`~actionkit.estimate.train.FOLDS`) for a synthetic clip, else the index of
    the CMU fold (:func:`cmu_folds`) that lists its name."""
    if clip.name.startswith("cmu/"):
        for i, fold in enumerate(folds):
            if clip.name in fold:
                return i
        raise ValueError(f"clip: {clip.name!r} is in no CMU fold (not a training clip?)")
    return train.fold_of(clip.subject)


def observed_plan_clips(dataset: str) -> tuple[list, object]:
    """``(clips, plan)`` of ``dataset`` with 2D observations (CMU observed, as pieces)."""
    from ..memory import sources

    clips, plan = sources.dataset_clips(dataset)
    if dataset == "cmu":
        from ..motion.observe import observed_cmu_clips

        clips = plan.pieces(observed_cmu_clips())
    return list(clips), plan


def _cmu_plan():
    from ..memory import sources

    return sources.dataset_clips("cmu")[1]  # the plan alone: no clip is observed


def training_set(held_out: int | None = None) -> tuple[list, list]:
    """``(synthetic clips, CMU clips)`` a mixed regressor trains on: every training clip
    of both datasets, less fold ``held_out`` of each (``None``: none held out). Only
    clips the plans put in ``"train"`` are ever returned."""
    out = []
    folds = cmu_folds(_cmu_plan())
    for dataset in DATASETS:
        clips, plan = observed_plan_clips(dataset)
        chosen = [c for c in clips if plan.assignment[c.name] == "train"]
        if held_out is not None:
            chosen = [c for c in chosen if fold_of(c, folds) != held_out]
        out.append(chosen)
    return out[0], out[1]


def clip_weights(synthetic: Sequence, cmu: Sequence, mix: MixConfig, window: int) -> np.ndarray:
    """``[len(synthetic) + len(cmu)]`` each clip's share of the drawn windows, in the
    order ``[*synthetic, *cmu]`` (the ``weights`` of ``train_regressor``).

    Synthetic clips share ``1 - cmu_share`` in proportion to their windows (``W``-frame
    starts); CMU clips share ``cmu_share``, class ``c`` in proportion to
    ``windows_c ** class_power``, its clips in proportion to their windows.
    ``cmu_share=None``: CMU's share is its share of all windows.
    """
    def windows(clips):
        return np.array([max(0, c.num_frames - window + 1) for c in clips], np.float64)

    syn, real = windows(synthetic), windows(cmu)
    if mix.class_power != 1.0 and real.sum() > 0:
        actions = [c.action for c in cmu]
        per_class = {a: sum(w for w, b in zip(real, actions) if b == a) for a in set(actions)}
        mass = {a: v**mix.class_power if v > 0 else 0.0 for a, v in per_class.items()}
        total = sum(mass.values())
        # clip i of class c: (windows_i / windows_c) x (class c's share), times all windows
        real = np.array([w / per_class[a] * mass[a] / total if per_class[a] > 0 else 0.0
                         for w, a in zip(real, actions)]) * windows(cmu).sum()  # fmt: skip
    if mix.cmu_share is None:
        return np.concatenate([syn, real])
    share = float(mix.cmu_share)
    if real.sum() == 0 or syn.sum() == 0:  # one side has no window: the other takes all
        share = 0.0 if real.sum() == 0 else 1.0
    syn = (1.0 - share) * syn / max(syn.sum(), 1.0)
    real = share * real / max(real.sum(), 1.0)
    return np.concatenate([syn, real])


# --- cached regressors and out-of-fold estimates --------------------------------------------


def _code_modules():
    from ..motion import cmu, observe

    return [train, cmu, observe, *train._code_modules()]


def cached_mixed_regressor(held_out: int | None, config: RegressorConfig | str = "default",
                           mix: MixConfig = MIX, *, cache=None,
                           progress: bool = False) -> Regressor:  # fmt: skip
    """The mixed regressor that holds fold ``held_out`` out (``None``: trained on every
    training clip of both datasets), from the result cache.

    Keyed by the config, the mix, the synthetic subjects and CMU clips it trains on,
    the seed, both datasets' data and the code of the regressor, its training, the
    data generator, the CMU loader and the observation model.
    """
    from .. import cache as cache_module
    from ..memory import sources

    config = reg.resolve_config(config)
    cache = cache if cache is not None else cache_module.Cache()
    folds = cmu_folds(_cmu_plan())
    kept = [k for k in range(CMU_FOLDS) if k != held_out]
    settings = {"datasets": list(DATASETS), "held_out": held_out,
                "synthetic_subjects": sorted(s for k in kept for s in train.FOLDS[k]),
                "cmu_clips": sorted(n for k in kept for n in folds[k]),
                "config": config.to_json(), "mix": mix.to_json(), "seed": train.REGRESSOR_SEED,
                "data": {d: sources._data_version(d) for d in DATASETS}}  # fmt: skip

    def compute():
        synthetic, cmu = training_set(held_out)
        clips = synthetic + cmu
        weights = clip_weights(synthetic, cmu, mix, config.window)
        regressor, history = train.train_regressor(
            clips, jax.random.key(train.REGRESSOR_SEED), config, weights=weights,
            progress=progress,
        )  # fmt: skip
        info = {"held_out": held_out, "synthetic_clips": len(synthetic), "cmu_clips": len(cmu),
                "seconds": history["seconds"], "final_loss": float(history["loss"][-1]),
                "final_mpjpe_mm": float(history["mpjpe_mm"][-1])}  # fmt: skip
        return reg.regressor_to_arrays(regressor, info)

    name = "pose_regressor_mixed" + ("" if held_out is None else f"_holdout{held_out}")
    arrays = cache.get_or_compute(name, settings, compute, code=_code_modules())
    return reg.regressor_from_arrays(arrays, where=f"cache entry {name}")


def mixed_estimates(dataset: str, cache=None, preset: str = "default", mix: MixConfig = MIX, *,
                    progress: bool = False) -> dict[str, Estimate]:  # fmt: skip
    """``{clip name: Estimate}`` for every clip (and piece) of ``dataset``, out of fold: a
    training clip of fold ``k`` (:func:`fold_of`) by the regressor holding fold ``k``
    out, every other clip by the regressor of all training clips."""
    if dataset not in DATASETS:
        raise ValueError(f"dataset: expected one of {DATASETS}, got {dataset!r}")
    clips, plan = observed_plan_clips(dataset)
    folds = cmu_folds(_cmu_plan())
    get = lambda k: cached_mixed_regressor(k, preset, mix, cache=cache,  # noqa: E731
                                           progress=progress)  # fmt: skip
    chosen = {k: get(k) for k in (*range(CMU_FOLDS), None)}
    out = {}
    for clip in clips:
        k = fold_of(clip, folds) if plan.assignment[clip.name] == "train" else None
        out[clip.name] = reg.estimate(chosen[k], clip)
    return out


# --- choosing the mix -----------------------------------------------------------------------


def validation_scores(mix: MixConfig, config: RegressorConfig | str = "default", *, key=None,
                      model=None, progress: bool = False) -> dict:  # fmt: skip
    """Train a mixed regressor on every training clip with ``mix`` (not cached) and score
    it (PA-MPJPE, :func:`~actionkit.estimate.regressor.evaluate`) on the validation splits:
    ``{"cmu", "synthetic"}`` (mean over frames, mm), ``"cmu_per_class"`` ``{action: mm}``
    and ``"seconds"`` (training). ``key`` defaults to the cached regressors' seed.

    ``mix.cmu_share == 0`` trains on synthetic clips only: today's regressor.
    """
    from ..metrics import mean_error

    config = reg.resolve_config(config)
    key = jax.random.key(train.REGRESSOR_SEED) if key is None else key
    if model is None:
        from ..body.makehuman.build import load_body

        model = load_body()
    synthetic, cmu = training_set(None)
    if mix.cmu_share == 0:
        cmu = []
    # synthetic only: uniform draws, as train.cached_regressor's
    weights = clip_weights(synthetic, cmu, mix, config.window) if cmu else None
    regressor, history = train.train_regressor(synthetic + cmu, key, config, weights=weights,
                                               model=model, progress=progress)  # fmt: skip
    out = {"seconds": history["seconds"]}
    for dataset in DATASETS:
        clips, plan = observed_plan_clips(dataset)
        held = [c for c in clips if plan.assignment[c.name] == "validation"]
        result = reg.evaluate(regressor, held, model=model)
        out[dataset] = result["pa_mpjpe_mm"]
        if dataset == "cmu":
            frames = {}
            for clip in held:
                est = reg.estimate(regressor, clip)
                frames.setdefault(clip.action, []).append(reg._padded_errors(model, est, clip))
            out["cmu_per_class"] = {a: float(mean_error(np.concatenate(e)))
                                    for a, e in sorted(frames.items())}  # fmt: skip
    return out
