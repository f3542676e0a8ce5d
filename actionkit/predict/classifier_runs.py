"""The inputs of the kit's three action classifiers on CMU, and their cached training runs.

What :mod:`actionkit.predict.recognition` reports on, kept apart from the report's text so
that rewording a table does not retrain a model (a cache entry depends on the source of
the module that computes it):

- :func:`predictor_inputs`: the predictor's windows as its recogniser (the regressor's
  estimates) and its skeleton classifier (true joints, β = 0) read them;
- :func:`actor_inputs`: ACTOR's evaluator's training motions, and every 60-frame crop of
  the validation and test clips as joints (β = 0, cached);
- :func:`trained_probs`: one classifier trained with one seed on a fraction of each
  class's training frames (:func:`actionkit.predict.augment.prefix_lengths`), its
  parameters chosen on the validation split, and its class probabilities of the
  validation and test samples (cached).

:data:`REPORT_PRESETS` size the runs.
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np

from ..actor.evaluate import RecogniserTraining
from . import classifiers as C

DATASET = "cmu"
CLASSIFIERS = ("recogniser", "skeleton", "actor_evaluator")
FRAMES = {"recogniser": 15, "skeleton": 30, "actor_evaluator": 60}
TEST_STRIDE = 5  # ACTOR's test and validation crops: a start every 5th frame


@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """What the report trains.

    Attributes:
      recogniser, skeleton: the predictor's classifiers' :class:`ClassifierConfig`.
      actor: ACTOR's evaluator's :class:`~actionkit.actor.evaluate.RecogniserTraining`.
      actor_per_class: its training crops per class and seed.
      actor_tempo: their tempo range ``[1 / tempo, tempo]`` (:func:`augment.tempo_crops`);
        1: the recorded tempo, ACTOR's own crops (:func:`actionkit.actor.data.eval_crops`).
      seeds: the seeds of the main table (and of the learning curve at fraction 1).
      fractions: the learning curve's fractions of each class's training frames.
      curve_seeds: the seeds of each learning-curve point below fraction 1.
    """

    recogniser: C.ClassifierConfig
    skeleton: C.ClassifierConfig
    actor: RecogniserTraining
    actor_per_class: int = 200
    actor_tempo: float = 1.0
    seeds: tuple[int, ...] = (0, 1, 2)
    fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    curve_seeds: tuple[int, ...] = (0,)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


REPORT_PRESETS = {
    "tiny": ReportConfig(C.CLASSIFIER_PRESETS["tiny"], C.CLASSIFIER_PRESETS["tiny"],
                         RecogniserTraining(steps=100, validate_every=50), actor_per_class=40,
                         seeds=(0, 1), fractions=(0.5, 1.0), curve_seeds=(0,)),
    # chosen on the validation split (recognition.CHOICES, in classifiers_tables_cmu.md);
    # ACTOR's evaluator at half its chapter's batch
    "default": ReportConfig(C.CLASSIFIER_PRESETS["default"], C.CLASSIFIER_PRESETS["default"],
                            RecogniserTraining(steps=1000, batch_size=32)),
}  # fmt: skip


def report_config(preset: str | ReportConfig) -> ReportConfig:
    if isinstance(preset, ReportConfig):
        return preset
    if preset not in REPORT_PRESETS:
        raise ValueError(f"preset: expected one of {sorted(REPORT_PRESETS)}, got {preset!r}")
    return REPORT_PRESETS[preset]


# --- data ---------------------------------------------------------------------------------


def _digest(*arrays) -> str:
    return C._digest(*[np.asarray(a) for a in arrays])


def _sorted_clips(names, clip, frames_of, labels):
    """Clip indices re-ranked in name order, with each ranked clip's frames and class."""
    order = np.argsort(np.asarray(names))
    rank = np.empty(len(names), np.int64)
    rank[order] = np.arange(len(names))
    clip_labels = np.full(len(names), -1, np.int64)
    clip_labels[rank[clip]] = labels
    frames = np.array([frames_of[names[i]] for i in order], np.int64)
    return rank[clip], frames, clip_labels


def predictor_inputs(cache=None, *, progress: bool = False) -> dict:
    """The predictor's windows as the recogniser and the skeleton classifier read them.

    ``{"classes", name: {split: (x, labels)}, "clips": {split: [names per sample]},
    "prefix": (clip [N], start [N], clip_frames [K], clip_labels [K])}``: training
    inputs are whole 45-frame windows (crops of 15 / 30 frames are drawn from them);
    validation and test the observed frames' estimates and the future frames' joints.
    """
    from ..body.makehuman.build import load_body
    from ..estimate.train import joint_basis
    from ..memory import sources
    from .data import OBSERVED, cached_windows

    windows = cached_windows(DATASET, cache=cache, progress=progress)
    basis = joint_basis(load_body())
    out = {"classes": tuple(windows["train"].classes), "recogniser": {}, "skeleton": {},
           "clips": {}}  # fmt: skip
    for split, w in windows.items():
        train = split == "train"
        out["recogniser"][split] = (w.est_pose if train else w.obs_pose, w.label)
        pose = w.pose if train else w.pose[:, OBSERVED:]
        out["skeleton"][split] = (C.mean_shape_joints(basis, pose), w.label)
        out["clips"][split] = [w.clip_names[k] for k in w.clip]
    w = windows["train"]
    clips, _ = sources.dataset_clips(DATASET)
    frames_of = {c.name: c.num_frames for c in clips}
    clip, frames, clip_labels = _sorted_clips(list(w.clip_names), w.clip, frames_of, w.label)
    out["prefix"] = (clip, w.start, frames, clip_labels)
    return out


def _motions(clips, classes):
    from ..actor.data import motions_from_rows
    from ..actor.rows import motion_rows

    clips = sorted(clips, key=lambda c: c.name)
    rows = [motion_rows(c.pose, c.transl) for c in clips]
    return motions_from_rows(rows, [classes.index(c.action) for c in clips]), clips


def _every_crop(motions, clips, body, frames: int, stride: int):
    """Every ``frames``-frame crop, a start every ``stride`` th frame, of the clips that
    hold one: ``(joints [n, frames, 24, 3], labels [n], clip names [n])``."""
    import jax.numpy as jnp

    from ..actor.data import crop
    from ..actor.experiments import joints_of

    starts, labels, names = [], [], []
    for k, c in enumerate(clips):
        n = int(motions.lengths[k])
        for s in range(0, n - frames + 1, stride):
            starts.append(int(motions.starts[k]) + s)
            labels.append(int(motions.labels[k]))
            names.append(c.name)
    x, _ = crop(motions, jnp.asarray(starts, jnp.int32),
                jnp.full((len(starts),), frames, jnp.int32), frames)  # fmt: skip
    return joints_of(body, np.asarray(x)), np.asarray(labels, np.int32), names


def actor_inputs(cache=None, dataset: str = DATASET) -> dict:
    """ACTOR's evaluator's data: ``{"classes", "motions": train Motions, "validation"/"test":
    (joints, labels), "validation_clips"/"test_clips": names, "body"}`` (cached).

    The classes are the ACTOR chapter's (:func:`actionkit.actor.sources.actor_classes`:
    a clip of 60 frames in its training and test splits); the validation split, which
    the chapter does not use, gives the model selection its crops. ``dataset``: ``"cmu"``
    (the report's) or ``"synthetic"``.
    """
    from .. import cache as cache_module
    from ..actor import body as body_module
    from ..actor import data as data_module
    from ..actor import rows as rows_module
    from ..actor.body import motion_body
    from ..actor.data import Motions
    from ..actor.sources import actor_classes
    from ..body import kinematics
    from ..body.makehuman.build import load_body
    from ..memory import sources
    from ..motion import splits

    cache = cache if cache is not None else cache_module.Cache()
    body = motion_body(load_body())
    frames = FRAMES["actor_evaluator"]

    def compute():
        clips, plan = sources.dataset_clips(dataset)
        classes = actor_classes(dataset, clips, plan)
        out = {"classes": list(classes)}
        for split in ("train", "validation", "test"):
            chosen = [c for c in clips
                      if plan.assignment[c.name] == split and c.action in classes]  # fmt: skip
            motions, chosen = _motions(chosen, list(classes))
            if split == "train":
                out["motions"] = motions.to_arrays()
            else:
                x, y, names = _every_crop(motions, chosen, body, frames, TEST_STRIDE)
                out[split], out[f"{split}_clips"] = [x, y], names
        return out

    settings = {"dataset": dataset, "frames": frames, "stride": TEST_STRIDE,
                "data": sources._data_version(dataset)}  # fmt: skip
    code = [body_module, kinematics, data_module, rows_module, splits]
    value = cache.get_or_compute(f"classifier_report_actor_inputs_{dataset}", settings, compute,
                                 code=code)  # fmt: skip
    out = dict(value)
    out["classes"] = tuple(value["classes"])
    out["motions"] = Motions.from_arrays(value["motions"])
    for split in ("validation", "test"):
        out[split] = (np.asarray(value[split][0]), np.asarray(value[split][1]))
        out[f"{split}_clips"] = list(value[f"{split}_clips"])
    out["body"] = body
    return out


# --- training -----------------------------------------------------------------------------


def _subset(prefix, length: int, fraction: float) -> np.ndarray:
    from .augment import prefix_mask

    clip, start, frames, clip_labels = prefix
    return prefix_mask(clip_labels[clip], clip, start, length, frames, clip_labels, fraction)


def _train_predictor_classifier(name, data, config, seed, fraction):
    x, y = data[name]["train"]
    keep = _subset(data["prefix"], x.shape[1], fraction)
    train = C.train_recogniser if name == "recogniser" else C.train_skeleton_classifier
    model = train(x[keep], y[keep], len(data["classes"]), jax.random.key(seed), config,
                  frames=FRAMES[name], validation=data[name]["validation"])  # fmt: skip
    predict = C.recognise if name == "recogniser" else C.classify
    return {s: predict(model, data[name][s][0]) for s in ("validation", "test")}


def _train_actor(data, config: ReportConfig, seed, fraction):
    from ..actor import evaluate as E
    from ..actor.data import Motions, eval_crops
    from ..actor.experiments import joints_of
    from .augment import prefix_lengths, tempo_crops

    m, frames, c = data["motions"], FRAMES["actor_evaluator"], len(data["classes"])
    kept = prefix_lengths(np.asarray(m.lengths), np.asarray(m.labels), fraction, need=frames)
    use = kept >= 1
    motions = Motions.from_arrays({"rows": m.rows, "starts": np.asarray(m.starts)[use],
                                   "lengths": kept[use], "labels": np.asarray(m.labels)[use]})
    k_crop, k_train = jax.random.split(jax.random.key(seed))
    if config.actor_tempo > 1:
        x, y = tempo_crops(motions, k_crop, config.actor_per_class, frames, c, config.actor_tempo)
    else:
        x, y = eval_crops(motions, k_crop, config.actor_per_class, frames, c)
    rec = E.train_recogniser(joints_of(data["body"], x), y, c, k_train, training=config.actor,
                             validation=data["validation"])  # fmt: skip
    return {s: np.asarray(jax.nn.softmax(E.features_and_logits(rec, data[s][0])[1], -1))
            for s in ("validation", "test")}  # fmt: skip


def trained_probs(name: str, data: dict, config: ReportConfig, seed: int, fraction: float = 1.0,
                  cache=None) -> dict:  # fmt: skip
    """Classifier ``name`` (:data:`CLASSIFIERS`) trained with ``seed`` on ``fraction`` of
    each class's training frames, from the result cache: ``{"validation", "test": probs
    [N, C], "seconds"}``. The entry is keyed by the config, the seed, the fraction and a
    digest of the inputs."""
    from .. import cache as cache_module
    from ..actor import evaluate as E
    from . import augment

    cache = cache if cache is not None else cache_module.Cache()
    if name == "actor_evaluator":
        m = data["motions"]
        digest = _digest(m.rows, m.starts, m.lengths, m.labels, *data["validation"],
                         *data["test"])  # fmt: skip
        settings = {"training": dataclasses.asdict(config.actor),
                    "per_class": config.actor_per_class, "tempo": config.actor_tempo}
    else:
        digest = _digest(*data[name]["train"], *data[name]["validation"], *data[name]["test"],
                         *data["prefix"])  # fmt: skip
        settings = {"config": getattr(config, name).to_json()}
    settings = {**settings, "classifier": name, "seed": int(seed), "fraction": float(fraction),
                "classes": list(data["classes"]), "data": digest}  # fmt: skip

    def compute():
        t0 = time.perf_counter()
        if name == "actor_evaluator":
            out = _train_actor(data, config, seed, fraction)
        else:
            out = _train_predictor_classifier(name, data, getattr(config, name), seed, fraction)
        return {**out, "seconds": time.perf_counter() - t0}

    from ..body import kinematics
    from ..estimate import train as estimate_train
    from . import action_features

    return cache.get_or_compute(f"classifier_report_{DATASET}", settings, compute,
                                code=[C, action_features, augment, E, kinematics,
                                      estimate_train])  # fmt: skip
