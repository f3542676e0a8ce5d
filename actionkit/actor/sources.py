"""Which clips ACTOR trains and is scored on, from each source, cached per dataset.

The memory-bank chapter's split plans decide the clips (:mod:`actionkit.motion.splits`,
experiment ``"actor"``): ACTOR trains on the training split and is scored on the test split;
a class is kept when both hold a clip of at least :data:`~actionkit.motion.splits.ACTOR_FRAMES`
frames (on CMU, ``run`` has none and drops out). The true poses of the validation split
decide when training stops (:func:`actionkit.actor.runs.validator`); the estimated
sources have no validation split (their models stop on the true poses' criterion).

CMU clips are observed by the synthetic camera model first, so that the estimators have
2D keypoints to work from; the true rows are the same pieces' own poses.
"""

from __future__ import annotations

import dataclasses

from ..motion.splits import ACTOR_FRAMES
from .data import SOURCES, SPLITS, Motions, motions_from_rows
from .rows import estimate_rows, motion_rows


def observed_clips(dataset: str):
    """``(clips, plan)`` with 2D observations (CMU pieces observed first)."""
    from ..memory import sources

    clips, plan = sources.dataset_clips(dataset)
    if dataset == "cmu":
        from ..motion.observe import observed_cmu_clips

        clips = tuple(plan.pieces(observed_cmu_clips()))
    return clips, plan


def actor_classes(dataset: str, clips=None, plan=None) -> tuple[str, ...]:
    """The classes ACTOR keeps on ``dataset``, sorted (the label order of its models)."""
    from ..motion import splits

    if clips is None:
        clips, plan = observed_clips(dataset)
    use = splits.usage(plan, clips, "actor")
    return tuple(a for a in sorted(use) if use[a]["kept"])


TRUE_SPLITS = ("train", "validation", "test")


def split_clips(dataset: str, splits=SPLITS):
    """``(classes, {split: [clip, ...]})``, every clip of a kept class in each of
    ``splits`` (clips shorter than 60 frames still train the shorter durations)."""
    clips, plan = observed_clips(dataset)
    classes = actor_classes(dataset, clips, plan)
    return classes, {
        s: [c for c in clips if plan.assignment[c.name] == s and c.action in classes]
        for s in splits
    }


def _settings(dataset: str) -> dict:
    from ..memory import sources

    return {"dataset": dataset, "frames": ACTOR_FRAMES, "data": sources._data_version(dataset)}


def _load(value, dataset: str, names) -> tuple[tuple[str, ...], dict]:
    classes = tuple(str(c) for c in value["classes"])
    motions = {s: {sp: Motions.from_arrays(value["motions"][s][sp], where=f"{dataset}/{s}/{sp}")
                   for sp in (TRUE_SPLITS if s == "true" else SPLITS)}
               for s in names}  # fmt: skip
    return classes, motions


def true_motions(dataset: str, cache=None) -> tuple[tuple[str, ...], dict]:
    """``(classes, {split: Motions})`` for the splits of :data:`TRUE_SPLITS`: the clips'
    own poses (cheap: no estimator runs)."""
    from .. import cache as cache_module
    from ..memory import sources
    from ..motion import splits

    cache = cache if cache is not None else cache_module.Cache()

    def compute():
        classes, chosen = split_clips(dataset, TRUE_SPLITS)
        out = {sp: motions_from_rows([motion_rows(c.pose, c.transl) for c in clips],
                                     [classes.index(c.action) for c in clips]).to_arrays()
               for sp, clips in chosen.items()}  # fmt: skip
        return {"classes": list(classes), "motions": {"true": out}}

    from . import rows

    value = cache.get_or_compute(f"actor_true_{dataset}", _settings(dataset), compute,
                                 code=[rows, sources, splits, __name__])  # fmt: skip
    classes, motions = _load(value, dataset, ("true",))
    return classes, motions["true"]


def cached_motions(dataset: str, cache=None, preset: str = "default", *,
                   progress: bool = False) -> tuple[tuple[str, ...], dict]:  # fmt: skip
    """``(classes, {source: {split: Motions}})`` for ``dataset``, every source of
    :data:`~actionkit.actor.data.SOURCES`, from the result cache.

    ``preset`` names the regressor whose estimates (and their refinement) are the
    ``"regressor"`` and ``"refinement"`` sources. The refinement of test clips is the one
    :func:`actionkit.estimate.results.test_results` made; training clips are refined here
    with the same settings (minutes: the one expensive step of this chapter's data).
    """
    from .. import cache as cache_module
    from ..estimate import prior, refine, regressor, results, train
    from ..memory import sources
    from ..motion import observe, splits

    cache = cache if cache is not None else cache_module.Cache()
    classes, true = true_motions(dataset, cache)
    settings = {**_settings(dataset), "preset": preset,
                "refine": dataclasses.asdict(results.DEFAULT_REFINE)}  # fmt: skip

    def compute():
        from ..body.makehuman.build import load_body

        names, chosen = split_clips(dataset)
        est = train.estimates(dataset, cache=cache, preset=preset, progress=progress)
        tested = results.test_results(dataset, cache=cache, preset=preset, progress=progress)
        at = {n: i for i, n in enumerate(tested["clips"])}
        off = tested["offsets"]
        out = {s: {} for s in SOURCES[1:]}
        for split, clips in chosen.items():
            labels = [names.index(c.action) for c in clips]
            out["regressor"][split] = [
                estimate_rows(est[c.name].pose, est[c.name].camera) for c in clips
            ]
            if split == "test":
                ref = tested["refined"]
                out["refinement"][split] = [
                    estimate_rows(ref["pose"][off[at[c.name]] : off[at[c.name] + 1]],
                                  ref["camera"][off[at[c.name]] : off[at[c.name] + 1]])
                    for c in clips
                ]  # fmt: skip
            else:
                refined = refine.refine_many(
                    load_body(), prior.cached_prior(dataset, cache=cache), clips,
                    [est[c.name] for c in clips], results.DEFAULT_REFINE, progress=progress,
                )  # fmt: skip
                out["refinement"][split] = [estimate_rows(r.pose, r.camera) for r in refined]
            for s in SOURCES[1:]:
                out[s][split] = motions_from_rows(out[s][split], labels).to_arrays()
        return {"classes": list(names), "motions": out}

    from . import rows

    # this module too: its compute() decides which clip gets which estimate
    code = [rows, prior, refine, regressor, results, train, observe, sources, splits, __name__]
    value = cache.get_or_compute(f"actor_estimated_{dataset}_{preset}", settings, compute,
                                 code=code)  # fmt: skip
    est_classes, motions = _load(value, dataset, SOURCES[1:])
    if est_classes != classes:
        raise ValueError(f"{dataset}: the estimated sources' classes {est_classes} differ from "
                         f"the true ones {classes} (a stale cache entry?)")  # fmt: skip
    return classes, {"true": true, **motions}
