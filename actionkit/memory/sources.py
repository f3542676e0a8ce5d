"""The kit's two datasets as the memory chapter uses them, and their cached banks.

:func:`dataset_clips` gives every clip of ``"synthetic"`` (the generator's
default dataset, fixed key) or ``"cmu"`` (the retargeted CMU clips) with its split
plan (:mod:`actionkit.motion.splits`); :func:`training_clips` the training split,
which alone feeds the banks. :func:`cached_bank` builds a bank through the result
cache, keyed by its config, the data and the code, so the figures command and the
notebooks build each bank once.

Taught in ``notebooks/03_memory_bank.ipynb``.
"""

from __future__ import annotations

import functools
import hashlib

import jax

from .bank import BankConfig, MemoryBank, build_bank

DATASETS = ("synthetic", "cmu")
SYNTHETIC_SEED = 0  # the key of the synthetic dataset every chapter uses
BANK_SEED = 0  # the key of the banks' subsampling and tie-breaking noise


def _check(dataset: str) -> None:
    if dataset not in DATASETS:
        raise ValueError(f"dataset: expected one of {DATASETS}, got {dataset!r}")


@functools.lru_cache(maxsize=2)
def dataset_clips(dataset: str):
    """``(clips, plan)``: every clip of ``dataset`` (pieces included) and its split plan."""
    _check(dataset)
    from ..motion import splits

    if dataset == "synthetic":
        from ..motion import synthetic

        clips = synthetic.generate_dataset(jax.random.key(SYNTHETIC_SEED))
        plan = splits.synthetic_plan(clips)
    else:
        from ..motion.cmu import load_cmu_clips

        clips = load_cmu_clips()
        plan = splits.cmu_plan(clips)
    return tuple(plan.pieces(clips)), plan


def training_clips(dataset: str) -> list:
    """The training split of ``dataset`` (the only clips a bank is built from)."""
    clips, plan = dataset_clips(dataset)
    return [c for c in clips if plan.assignment[c.name] == "train"]


def _data_version(dataset: str) -> str:
    """What identifies the data beyond the code: the packaged CMU file's digest."""
    if dataset == "cmu":
        from ..motion.cmu import CLIPS_FILE

        return hashlib.sha256(CLIPS_FILE.read_bytes()).hexdigest()
    return f"synthetic seed {SYNTHETIC_SEED}"


def cached_bank(dataset: str, *, agnostic: bool = False, config: BankConfig | None = None,
                cache=None, progress: bool = False) -> MemoryBank:  # fmt: skip
    """The memory bank of ``dataset``'s training split, from the result cache.

    Args:
      dataset: ``"synthetic"`` or ``"cmu"``.
      agnostic: the action-agnostic bank (all classes pooled) instead of one per class.
      config: the :class:`BankConfig` (default: its defaults).
      cache: an :class:`actionkit.cache.Cache` (default: the default cache folder).
      progress: a progress bar while building.
    """
    _check(dataset)
    config = config if config is not None else BankConfig()
    from .. import cache as cache_module
    from ..motion import splits, synthetic
    from . import affinity, bank, dynamics

    cache = cache if cache is not None else cache_module.Cache()
    settings = {"dataset": dataset, "agnostic": agnostic, "config": config.to_json(),
                "seed": BANK_SEED, "data": _data_version(dataset)}  # fmt: skip

    def compute():
        clips = training_clips(dataset)
        built = build_bank(clips, jax.random.key(BANK_SEED), config, name=dataset,
                           agnostic=agnostic, progress=progress)  # fmt: skip
        return built.to_arrays()

    name = f"memory_bank_{dataset}" + ("_agnostic" if agnostic else "")
    code = [affinity, bank, dynamics, splits, *synthetic_modules(synthetic)]
    arrays = cache.get_or_compute(name, settings, compute, code=code)
    return MemoryBank.from_arrays(arrays, where=f"cache entry {name}")


def synthetic_modules(package):
    """The modules of the synthetic generator (its clips depend on all of them)."""
    import importlib
    import pkgutil

    return [importlib.import_module(f"{package.__name__}.{m.name}")
            for m in pkgutil.iter_modules(package.__path__)]  # fmt: skip
