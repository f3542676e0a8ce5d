"""The predictor's classifiers as arrays, and cached (see :mod:`actionkit.predict.classifiers`).

Models are stored as flat dicts of arrays keyed by their state path (:func:`to_arrays`; no
pickle) and rebuilt from their config (:func:`recogniser_from_arrays`,
:func:`skeleton_from_arrays`); :func:`cached_recogniser` and
:func:`cached_skeleton_classifier` train through the result cache. Every name here is also
reachable as ``actionkit.predict.classifiers.<name>``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping

import jax
import numpy as np
from flax import nnx

from ..nnx_files import merge_checked, state_arrays
from .classifiers import (
    ClassifierConfig,
    Recogniser,
    SkeletonClassifier,
    _check_classes,
    resolve_config,
    train_recogniser,
    train_skeleton_classifier,
)

# --- arrays in, arrays out ----------------------------------------------------------------


def to_arrays(module: Recogniser | SkeletonClassifier) -> dict[str, np.ndarray]:
    """The module's state as a flat dict of arrays keyed by state path
    (``"state/encoder/embed/kernel"``, ...); rebuild with :func:`recogniser_from_arrays` /
    :func:`skeleton_from_arrays` and the same config and class count."""
    return state_arrays(module)


def _from_arrays(cls, arrays: Mapping, config, num_classes, where: str):
    config = resolve_config(config)
    num_classes = _check_classes(num_classes)
    # the layout from abstract shapes: nothing is initialised
    shapes = nnx.eval_shape(lambda: cls(config, num_classes, rngs=nnx.Rngs(0)))
    graphdef, abstract = nnx.split(shapes)

    def check(key, a, want):
        if a.shape != tuple(want.shape):
            raise ValueError(f"{where}: {key}: expected shape {list(want.shape)}, "
                             f"got {list(a.shape)}")  # fmt: skip
        if a.dtype.kind != "f" or not np.isfinite(a).all():
            raise ValueError(f"{where}: {key}: expected finite floats, got {a.dtype}")

    return merge_checked(graphdef, abstract, arrays, check, where=where, error=ValueError,
                         missing="missing (config or num_classes not the model's?)",
                         ignore=())  # fmt: skip


def recogniser_from_arrays(arrays: Mapping, config: ClassifierConfig | str, num_classes: int,
                           where: str = "recogniser") -> Recogniser:  # fmt: skip
    """The inverse of :func:`to_arrays` for a :class:`Recogniser` of ``config`` and
    ``num_classes``; every array checked (key, shape, finite floats), ``ValueError``
    naming ``where`` and the key otherwise."""
    return _from_arrays(Recogniser, arrays, config, num_classes, where)


def skeleton_from_arrays(arrays: Mapping, config: ClassifierConfig | str, num_classes: int,
                         where: str = "skeleton classifier") -> SkeletonClassifier:  # fmt: skip
    """The inverse of :func:`to_arrays` for a :class:`SkeletonClassifier`."""
    return _from_arrays(SkeletonClassifier, arrays, config, num_classes, where)


# --- cached classifiers -------------------------------------------------------------------


def _digest(*arrays) -> str:
    # the training data's identity for the cache key: dtype, shape and bytes of each
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str} {a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _cached(name, build, x, labels, num_classes, key_seed, config, cache, progress):
    from .. import cache as cache_module
    from ..body import rotations

    config = resolve_config(config)
    cache = cache if cache is not None else cache_module.Cache()
    x = np.asarray(x, np.float32)
    labels = np.asarray(labels)
    settings = {"config": config.to_json(), "num_classes": int(num_classes),
                "seed": int(key_seed), "data": _digest(x, labels)}  # fmt: skip

    def compute():
        model = build(x, labels, num_classes, jax.random.key(int(key_seed)), config,
                      progress=progress)  # fmt: skip
        return to_arrays(model)

    return cache.get_or_compute(name, settings, compute, code=[rotations]), config


def cached_recogniser(name: str, obs_pose, labels, num_classes: int, key_seed: int = 0,
                      config: ClassifierConfig | str = "default", *, cache=None,
                      progress: bool = False) -> Recogniser:  # fmt: skip
    """:func:`train_recogniser` with ``jax.random.key(key_seed)``, from the result cache
    (an :class:`actionkit.cache.Cache`, default the default folder); the entry is keyed
    by the config, the seed, the class count and a digest of the training data."""
    arrays, config = _cached(name, train_recogniser, obs_pose, labels, num_classes, key_seed,
                             config, cache, progress)  # fmt: skip
    return recogniser_from_arrays(arrays, config, num_classes, where=f"cache entry {name}")


def cached_skeleton_classifier(name: str, joints, labels, num_classes: int, key_seed: int = 0,
                               config: ClassifierConfig | str = "default", *, cache=None,
                               progress: bool = False) -> SkeletonClassifier:  # fmt: skip
    """:func:`train_skeleton_classifier` with ``jax.random.key(key_seed)``, from the result
    cache (keyed as :func:`cached_recogniser`)."""
    arrays, config = _cached(name, train_skeleton_classifier, joints, labels, num_classes,
                             key_seed, config, cache, progress)  # fmt: skip
    return skeleton_from_arrays(arrays, config, num_classes, where=f"cache entry {name}")
