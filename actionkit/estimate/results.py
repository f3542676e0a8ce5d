"""The estimation stage's results on a dataset's test split, cached: the frozen regressor,
the refinement, and the mean-pose baseline, scored per frame and per joint.

:func:`test_results` is what the figures, the notebook and the later chapters' tables
read. Per test clip (CMU clips observed by the synthetic camera model first):

- the regressor's estimate (:func:`actionkit.estimate.train.estimates`: by default the
  regressor trained on the synthetic and CMU training clips, ``training="synthetic"``
  the first release's, trained on synthetic clips only; neither saw a test clip);
- the refinement of that estimate (:func:`actionkit.estimate.refine.refine_many`) with
  the pose prior of the same dataset's training split;
- PA-MPJPE and MPJPE per frame (mm, 14 LSP joints, NaN where 6 or fewer are visible;
  MPJPE with the pelvis, the hips' midpoint, moved onto the truth's and no other
  alignment) of both and of the baseline that answers the mean training pose every
  frame, and the error of every joint after the Procrustes alignment.

Taught in ``notebooks/04_from_2d_to_3d.ipynb``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .refine import RefineConfig

METHODS = ("regressor", "refinement", "mean_pose")


def test_clips(dataset: str) -> list:
    """The test split of ``dataset`` with 2D observations (CMU clips observed first)."""
    from ..memory import sources

    clips, plan = sources.dataset_clips(dataset)
    if dataset == "cmu":
        from ..motion.observe import observed_cmu_clips

        clips = plan.pieces(observed_cmu_clips())
    return [c for c in clips if plan.assignment[c.name] == "test"]


@jax.jit
def _scores(model, pose, betas, true_pose, true_betas, visible):
    """``[T, 72]`` x2, ``[T, B]`` x2, ``[T, 14]`` -> PA-MPJPE ``[T]``, per joint ``[T, 14]``,
    MPJPE ``[T]``."""
    from ..metrics import lsp_joints, mpjpe, pa_mpjpe, procrustes_align

    pred = lsp_joints(model, pose, betas, None)
    target = lsp_joints(model, true_pose, true_betas, None)
    aligned = procrustes_align(pred, target, visible.astype(pred.dtype))
    per_joint = 1000.0 * jnp.linalg.norm(aligned - target, axis=-1)
    counted = jnp.sum(visible, axis=-1) > 6
    return (pa_mpjpe(pred, target, visible), jnp.where(counted[:, None], per_joint, jnp.nan),
            mpjpe(pred, target, visible))  # fmt: skip


def score(model, pose, betas, clip, *, with_mpjpe: bool = False):
    """PA-MPJPE ``[T]`` and per-joint errors ``[T, 14]`` (mm) of ``pose [T, 72]``,
    ``betas [T, B]`` against ``clip``'s true body, frames padded to share compiled shapes;
    ``with_mpjpe``: MPJPE ``[T]`` (pelvis-aligned, no Procrustes) as a third array."""
    from .regressor import bucket, lsp_visibility

    t = clip.num_frames
    pad = bucket(t) - t

    def rows(a):
        a = np.asarray(a, np.float32)
        a = np.broadcast_to(a, (t, a.shape[-1])) if a.ndim == 1 else a
        return np.pad(a, ((0, pad), (0, 0)), mode="edge")

    vis = np.pad(lsp_visibility(clip.visibility), ((0, pad), (0, 0)), mode="edge")
    err, joints, root = _scores(model, rows(pose), rows(betas), rows(clip.pose),
                                rows(clip.betas), vis)  # fmt: skip
    out = np.asarray(err, np.float64)[:t], np.asarray(joints, np.float64)[:t]
    return (*out, np.asarray(root, np.float64)[:t]) if with_mpjpe else out


DEFAULT_REFINE = RefineConfig()


def test_results(dataset: str, *, cache=None, preset: str = "default",
                 refine_config: RefineConfig = DEFAULT_REFINE, training: str = "mixed",
                 progress: bool = False) -> dict:  # fmt: skip
    """The cached results on ``dataset``'s test split (see the module docstring).

    ``training`` picks the regressor (:data:`actionkit.estimate.train.TRAININGS`); the
    mean pose is that of the same regressor's training clips.

    Returns a dict: ``clips`` (names), ``offsets`` ``[n + 1]`` (clip i's frames are
    ``offsets[i]:offsets[i+1]`` of every per-frame array), ``errors`` ``{method: [F]}``
    (PA-MPJPE), ``mpjpe`` ``{method: [F]}``, ``joint_errors`` ``{method: [F, 14]}``
    (regressor and refinement), ``refined``
    ``{"pose", "betas", "camera"}`` and ``estimate`` likewise, ``[F, ...]`` each, and
    ``seconds`` ``{"regressor", "refinement"}`` (wall time of the computation).
    """
    from .. import cache as cache_module
    from . import mixed, prior, refine, regressor, train

    if training not in train.TRAININGS:
        raise ValueError(f"training: expected one of {train.TRAININGS}, got {training!r}")
    from ..memory import sources

    cache = cache if cache is not None else cache_module.Cache()
    # the data of both datasets: the mixed regressor learns from both
    settings = {"dataset": dataset, "preset": preset, "training": training,
                "refine": dataclasses.asdict(refine_config),
                "data": {d: sources._data_version(d) for d in sources.DATASETS}}  # fmt: skip

    def compute():
        import time

        from ..body.makehuman.build import load_body

        model = load_body()
        clips = test_clips(dataset)
        t0 = time.perf_counter()
        ests = train.estimates(dataset, cache=cache, preset=preset, training=training,
                               progress=progress)  # fmt: skip
        ests = [ests[c.name] for c in clips]
        t1 = time.perf_counter()
        pose_prior = prior.cached_prior(dataset, cache=cache)
        refined = refine.refine_many(model, pose_prior, clips, ests, refine_config,
                                     progress=progress)  # fmt: skip
        t2 = time.perf_counter()
        if training == "mixed":
            everyone = mixed.cached_mixed_regressor(None, preset, cache=cache)
        else:
            everyone = train.cached_regressor(f"pose_regressor_{preset}", train.TRAIN_SUBJECTS,
                                              preset, cache=cache)  # fmt: skip
        mean = regressor.mean_estimate(everyone, 1)
        out = {m: [] for m in METHODS}
        root = {m: [] for m in METHODS}
        joints = {m: [] for m in METHODS[:2]}
        for clip, est, ref in zip(clips, ests, refined):
            t = clip.num_frames
            answers = {
                "regressor": (est.pose, est.betas),
                "refinement": (ref.pose, ref.betas),
                "mean_pose": (np.repeat(mean.pose, t, 0), np.repeat(mean.betas, t, 0)),
            }
            for method, (pose, betas) in answers.items():
                err, per_joint, root_err = score(model, pose, betas, clip, with_mpjpe=True)
                out[method].append(err)
                root[method].append(root_err)
                if method in joints:
                    joints[method].append(per_joint)
        cat = np.concatenate
        return {
            "clips": [c.name for c in clips],
            "offsets": np.cumsum([0] + [c.num_frames for c in clips]).astype(np.int64),
            "errors": {m: cat(v) for m, v in out.items()},
            "mpjpe": {m: cat(v) for m, v in root.items()},
            "joint_errors": {m: cat(v) for m, v in joints.items()},
            "estimate": {
                k: cat([np.asarray(getattr(e, k), np.float32) for e in ests])
                for k in ("pose", "betas", "camera")
            },  # fmt: skip
            "refined": {
                k: cat([np.asarray(getattr(r, k), np.float32) for r in refined])
                for k in ("pose", "betas", "camera")
            },  # fmt: skip
            "seconds": {"regressor": t1 - t0, "refinement": t2 - t1},
        }

    from ..motion import cmu, observe, splits

    code = [cmu, mixed, prior, refine, regressor, train, observe, splits, sources]
    name = f"estimation_{dataset}_{preset}" + ("" if training == "mixed" else f"_{training}")
    return cache.get_or_compute(name, settings, compute, code=code)


def summary(results: dict) -> dict[str, float]:
    """``{method: mean PA-MPJPE mm}`` over every scored frame."""
    from ..metrics import mean_error

    return {m: float(mean_error(e)) for m, e in results["errors"].items()}
