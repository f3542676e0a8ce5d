"""The action memory bank: a few representative dynamics per action class.

For each class (an *action-specific* bank) or for all classes pooled (the
*action-agnostic* bank), every short- and long-term item of the training clips
(:mod:`actionkit.memory.dynamics`) is clustered by Affinity Propagation on their
−L1 similarities (:mod:`actionkit.memory.affinity`); the exemplars of clusters
holding at least 1 % of the items become the bank's items (Sun et al. 2021,
§3.1.1). A class with more candidate items than ``max_items`` is subsampled
first, with a key, so every bank's N x N matrices stay small.

:class:`MemoryBank` holds, per class, the short- and long-term items
``[N_i, Δt, 72]``, how many candidates each stood for, where each came from
(clip and start frame), and every setting that made it. It saves to and loads
from ``.npz`` (arrays plus a JSON header; no pickle), refusing a file with a
missing key or a wrong shape by name.

Taught in ``notebooks/03_memory_bank.ipynb``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import jax
import numpy as np

from .._io import save_npz_with_header
from .dynamics import POSE_SIZE, ItemSpec, cut_items

KINDS = ("short", "long")
FORMAT = "actionkit-memory-bank-v1"
# readers and writers of this module's files: out of every fingerprint (actionkit.cache)
FILE_IO = ("BankFormatError", "BankConfig.from_json", "MemoryBank.to_arrays",
           "MemoryBank.from_arrays", "MemoryBank.save", "_checked", "_header_spec",
           "_check_header", "_array_keys", "load_bank")


class BankFormatError(ValueError):
    """A file is not a memory bank, or has a wrong shape or a missing key (names them)."""


@dataclasses.dataclass(frozen=True)
class BankConfig:
    """Everything that decides a bank's contents.

    Attributes:
      items: how items are cut (Δt, K, start stride).
      damping, max_iter, convergence_iter, preference: Affinity Propagation's
        settings (preference ``None`` = the median similarity).
      min_cluster_fraction: clusters with fewer members than this fraction of the
        class's items are dropped (Sun et al.: 1 %).
      max_items: candidates per bank at most (subsampled with the key beyond it);
        the action-agnostic bank pools every class under the same cap.
      dtype: AP's precision, ``"float32"`` (fast) or ``"float64"``.
    """

    items: ItemSpec = ItemSpec()
    damping: float = 0.9
    max_iter: int = 1000
    convergence_iter: int = 15
    preference: float | None = None
    min_cluster_fraction: float = 0.01
    max_items: int = 1500
    dtype: str = "float32"

    def to_json(self) -> dict:
        out = dataclasses.asdict(self)
        out["items"] = dataclasses.asdict(self.items)
        return out

    @classmethod
    def from_json(cls, data: Mapping) -> BankConfig:
        data = dict(data)
        data["items"] = ItemSpec(**data["items"])
        return cls(**data)


@dataclasses.dataclass(frozen=True)
class ClassMemory:
    """One class's items of one kind.

    Attributes:
      items: ``[N, Δt, 72]`` exemplar items (canonical poses, see dynamics).
      counts: ``[N]`` how many candidate items each exemplar's cluster held.
      clips: ``[N]`` index into :attr:`MemoryBank.clip_names` of each item's clip.
      starts: ``[N]`` start frame of each item in its clip.
      candidates: how many candidate items were clustered (after the cap).
      total: how many items the class's training clips had (before the cap).
      n_iter, converged: how Affinity Propagation ended.
      dropped: exemplars dropped by the 1 % rule.
    """

    items: np.ndarray
    counts: np.ndarray
    clips: np.ndarray
    starts: np.ndarray
    candidates: int
    total: int
    n_iter: int
    converged: bool
    dropped: int

    def __len__(self) -> int:
        return len(self.items)


@dataclasses.dataclass(frozen=True)
class MemoryBank:
    """Per-class short- and long-term memory items (see the module docstring).

    Attributes:
      name: what it was built from, e.g. ``"synthetic"`` or ``"cmu"``.
      classes: class names, in label order; ``("all",)`` for an action-agnostic bank.
      short, long: per class, a :class:`ClassMemory`.
      clip_names: the training clips items come from (their :attr:`MotionClip.name`).
      config: the :class:`BankConfig` that made it.
    """

    name: str
    classes: tuple[str, ...]
    short: tuple[ClassMemory, ...]
    long: tuple[ClassMemory, ...]
    clip_names: tuple[str, ...]
    config: BankConfig

    @property
    def agnostic(self) -> bool:
        return self.classes == ("all",)

    def memory(self, cls: str, kind: str = "short") -> ClassMemory:
        """The :class:`ClassMemory` of class ``cls`` and kind ``"short"`` or ``"long"``."""
        if kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
        if cls not in self.classes:
            raise KeyError(f"cls: {cls!r} is not one of {list(self.classes)}")
        return getattr(self, kind)[self.classes.index(cls)]

    def item_clips(self, cls: str, kind: str = "short", *, fps: float = 30.0) -> list:
        """Class ``cls``'s items of ``kind`` as :class:`~actionkit.motion.clip.MotionClip` s
        (for the motion player and the renderers): mean shape, root at the origin. A
        long-term item's frames are ``K`` source frames apart, so it plays at ``fps / K``
        to keep its real speed."""
        from ..motion.clip import MotionClip

        mem = self.memory(cls, kind)
        rate = fps if kind == "short" else fps / self.config.items.k
        out = []
        for i, items in enumerate(mem.items):
            source = self.clip_names[int(mem.clips[i])]
            out.append(MotionClip(
                name=f"memory/{self.name}/{cls}/{kind}/{i}", action=cls, subject="memory",
                fps=rate, pose=items, betas=np.zeros(10, np.float32),
                transl=np.zeros((len(items), 3), np.float32),
                meta={"source": source, "start": int(mem.starts[i]), "count": int(mem.counts[i])},
            ))  # fmt: skip
        return out

    def sizes(self) -> dict[str, dict[str, int]]:
        """``{class: {"short": N, "long": N}}``."""
        return {c: {k: len(self.memory(c, k)) for k in KINDS} for c in self.classes}

    # --- arrays and files ----------------------------------------------------------------

    def to_arrays(self) -> dict:
        """Flat arrays plus a JSON-able header: what :meth:`save` writes and the cache stores."""
        out = {}
        header = {"format": FORMAT, "name": self.name, "classes": list(self.classes),
                  "clip_names": list(self.clip_names), "config": self.config.to_json(),
                  "runs": {}}  # fmt: skip
        for kind in KINDS:
            mems = getattr(self, kind)
            cls = np.concatenate([np.full(len(m), i, np.int32) for i, m in enumerate(mems)])
            out[f"{kind}_items"] = np.concatenate([m.items for m in mems]).astype(np.float32)
            out[f"{kind}_class"] = cls
            for field in ("counts", "clips", "starts"):
                out[f"{kind}_{field}"] = np.concatenate([getattr(m, field) for m in mems]).astype(
                    np.int32
                )
            header["runs"][kind] = [
                {"candidates": m.candidates, "total": m.total, "n_iter": m.n_iter,
                 "converged": m.converged, "dropped": m.dropped} for m in mems
            ]  # fmt: skip
        out["header"] = header
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping, where: str = "bank") -> MemoryBank:
        """The inverse of :meth:`to_arrays`; checks every key and shape first."""
        from .._io import as_float32

        header = arrays.get("header")
        _check_header(header, where)
        try:
            config = BankConfig.from_json(header["config"])
            classes = tuple(str(c) for c in header["classes"])
            clip_names = tuple(str(c) for c in header["clip_names"])
            runs = header["runs"]
        except (KeyError, TypeError, ValueError) as err:
            raise BankFormatError(f"{where}: header: malformed ({err})") from None
        dt = config.items.dt
        kinds = {}
        for kind in KINDS:
            items = _checked(arrays, f"{kind}_items", (None, dt, POSE_SIZE), "f", where)
            items = as_float32(items, f"{where}: {kind}_items", BankFormatError)
            n = items.shape[0]
            fields = {f: _checked(arrays, f"{kind}_{f}", (n,), "iu", where)
                      for f in ("class", "counts", "clips", "starts")}  # fmt: skip
            if n and not (fields["class"].min() >= 0 and fields["class"].max() < len(classes)):
                raise BankFormatError(f"{where}: {kind}_class: expected labels in "
                                      f"[0, {len(classes)}), got out-of-range values")  # fmt: skip
            if n and not (fields["clips"].min() >= 0 and fields["clips"].max() < len(clip_names)):
                raise BankFormatError(f"{where}: {kind}_clips: expected clip indices in "
                                      f"[0, {len(clip_names)})")  # fmt: skip
            kind_runs = runs.get(kind) if isinstance(runs, Mapping) else None
            if not isinstance(kind_runs, list) or len(kind_runs) != len(classes):
                raise BankFormatError(f"{where}: header runs.{kind}: expected one entry per class")
            mems = []
            for i, run in enumerate(kind_runs):
                keep = fields["class"] == i
                mems.append(ClassMemory(
                    items=items[keep], counts=fields["counts"][keep], clips=fields["clips"][keep],
                    starts=fields["starts"][keep], candidates=int(run["candidates"]),
                    total=int(run["total"]), n_iter=int(run["n_iter"]),
                    converged=bool(run["converged"]), dropped=int(run["dropped"]),
                ))  # fmt: skip
            kinds[kind] = tuple(mems)
        return cls(name=str(header.get("name", "")), classes=classes, short=kinds["short"],
                   long=kinds["long"], clip_names=clip_names, config=config)  # fmt: skip

    def save(self, path) -> Path:
        """Write the bank as ``.npz`` (arrays + a JSON header as bytes), atomically."""
        return save_npz_with_header(path, self.to_arrays())


def _checked(arrays, key, shape, kinds, where) -> np.ndarray:
    if key not in arrays:
        raise BankFormatError(f"{where}: {key}: missing")
    a = np.asarray(arrays[key])
    want = "[" + ", ".join("N" if s is None else str(s) for s in shape) + "]"
    if a.ndim != len(shape) or any(s is not None and s != g for s, g in zip(shape, a.shape)):
        raise BankFormatError(f"{where}: {key}: expected shape {want}, got {a.shape}")
    if a.dtype.kind not in kinds:
        raise BankFormatError(f"{where}: {key}: expected dtype kind {kinds}, got {a.dtype}")
    return a


def _header_spec():
    """The layout of a bank file's header (:mod:`actionkit.schema`), sizes bounded well
    above any bank the kit builds (a few dozen classes, Δt = 8, 1,500 candidates)."""
    from .. import schema as S

    items = S.dataclass_spec(ItemSpec, {"dt": S.Int(2, 1000), "k": S.Int(2, 1000),
                                        "stride": S.Int(1, 10**6)})  # fmt: skip
    config = S.dataclass_spec(BankConfig, {
        "items": items, "damping": S.Num(0.0, 1.0), "max_iter": S.Int(1, 10**7),
        "convergence_iter": S.Int(1, 10**7), "min_cluster_fraction": S.Num(0.0, 1.0),
        "max_items": S.Int(1, 10**6), "dtype": S.Str(choices=("float32", "float64"))})  # fmt: skip
    run = S.Obj({"candidates": S.Int(0, 10**9), "total": S.Int(0, 10**9),
                 "n_iter": S.Int(0, 10**7), "converged": S.Bool(), "dropped": S.Int(0, 10**9)})
    runs = S.List(run, max_len=10_000)
    return S.Obj({"format": S.Str(choices=(FORMAT,)), "name": S.Str(1000),
                  "classes": S.List(S.Str(1000), max_len=10_000, min_len=1),
                  "clip_names": S.List(S.Str(1000)), "config": config,
                  "runs": S.Obj(dict.fromkeys(KINDS, runs))})  # fmt: skip


def _check_header(header, where: str) -> None:
    from ..schema import check

    if not isinstance(header, Mapping) or header.get("format") != FORMAT:
        raise BankFormatError(f"{where}: not a memory bank (no {FORMAT!r} header)")
    check(dict(header), _header_spec(), where=where, error=BankFormatError, path="header")


def _array_keys(header, where: str) -> list[str]:
    """The arrays a bank file holds (its header checked first)."""
    _check_header(header, where)
    return [f"{kind}_{field}" for kind in KINDS
            for field in ("items", "class", "counts", "clips", "starts")]  # fmt: skip


def load_bank(path) -> MemoryBank:
    """Read a bank written by :meth:`MemoryBank.save`; :class:`BankFormatError` otherwise."""
    from .._io import load_npz_with_header

    arrays = load_npz_with_header(path, error=BankFormatError, what="memory bank",
                                  keys=lambda header: _array_keys(header, str(path)))  # fmt: skip
    return MemoryBank.from_arrays(arrays, where=str(path))


# --- building -----------------------------------------------------------------------------


def _class_memory(pool, key, config: BankConfig, kind: str) -> ClassMemory:
    """Cluster one class's candidate items (``pool``: items, clips, starts) into exemplars."""
    from .affinity import APConfig, affinity_propagation, l1_similarity

    items, clips, starts = pool
    total = len(items)
    if total == 0:
        empty = np.zeros((0,), np.int32)
        return ClassMemory(np.zeros((0, config.items.dt, POSE_SIZE), np.float32), empty, empty,
                           empty, 0, 0, 0, True, 0)  # fmt: skip
    if total > config.max_items:  # subsample with the key; keep the original order
        pick = np.sort(np.asarray(jax.random.choice(key, total, (config.max_items,),
                                                    replace=False)))  # fmt: skip
        items, clips, starts = items[pick], clips[pick], starts[pick]
    n = len(items)
    if n == 1:
        return ClassMemory(items, np.ones(1, np.int32), clips, starts, 1, total, 0, True, 0)
    sim = l1_similarity(items.reshape(n, -1), dtype=config.dtype)
    ap = APConfig(damping=config.damping, max_iter=config.max_iter,
                  convergence_iter=config.convergence_iter, preference=config.preference,
                  dtype=config.dtype)  # fmt: skip
    result = affinity_propagation(sim, ap, key=jax.random.fold_in(key, 1))
    exemplars = np.asarray(result.exemplars, np.int64)
    counts = np.bincount(np.asarray(result.labels), minlength=len(exemplars))[: len(exemplars)]
    keep = counts >= config.min_cluster_fraction * n
    ex = exemplars[keep]
    return ClassMemory(items=items[ex].astype(np.float32), counts=counts[keep].astype(np.int32),
                       clips=clips[ex].astype(np.int32), starts=starts[ex].astype(np.int32),
                       candidates=n, total=total, n_iter=int(result.n_iter),
                       converged=bool(result.converged), dropped=int((~keep).sum()))  # fmt: skip


def build_bank(clips: Sequence, key, config: BankConfig = BankConfig(), *, name: str = "",
               classes: Sequence[str] | None = None, agnostic: bool = False,
               progress: bool = False) -> MemoryBank:  # fmt: skip
    """Build a memory bank from training clips.

    Args:
      clips: the :class:`~actionkit.motion.clip.MotionClip` s to draw from (the
        training split only: the caller picks it, e.g. from a split plan).
      key: ``jax.random`` key (subsampling and AP's tie-breaking noise).
      config: the :class:`BankConfig`.
      name: a label for the bank ("synthetic", "cmu").
      classes: class order (default: sorted actions of ``clips``).
      agnostic: pool every class into one action-agnostic bank (class ``"all"``).
      progress: a tqdm bar over the (class, kind) runs.

    Returns a :class:`MemoryBank`. Deterministic: same clips, key and config give
    the same bank.
    """
    clips = list(clips)
    if not clips:
        raise ValueError("clips: expected at least one training clip, got none")
    names = tuple(c.name for c in clips)
    if classes is None:
        classes = sorted({c.action for c in clips})
    classes = ("all",) if agnostic else tuple(classes)
    pools: dict[tuple[str, str], tuple] = {}
    for kind in KINDS:
        per_class: dict[str, list] = {c: [] for c in classes}
        for i, clip in enumerate(clips):
            target = "all" if agnostic else clip.action
            if target not in per_class:
                continue
            items, starts = cut_items(clip.pose, config.items, kind)
            if len(items):
                per_class[target].append((items, np.full(len(items), i), starts))
        for c, parts in per_class.items():
            if parts:
                pools[(c, kind)] = tuple(np.concatenate(p) for p in zip(*parts))
            else:
                pools[(c, kind)] = (np.zeros((0, config.items.dt, POSE_SIZE), np.float32),
                                    np.zeros(0, np.int64), np.zeros(0, np.int64))  # fmt: skip
    runs = [(c, k) for k in KINDS for c in classes]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(runs), desc=f"memory bank {name}".strip(), unit="run")
    built: dict[tuple[str, str], ClassMemory] = {}
    for j, (c, kind) in enumerate(runs):
        built[(c, kind)] = _class_memory(pools[(c, kind)], jax.random.fold_in(key, j), config,
                                         kind)  # fmt: skip
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return MemoryBank(name=name, classes=classes,
                      short=tuple(built[(c, "short")] for c in classes),
                      long=tuple(built[(c, "long")] for c in classes),
                      clip_names=names, config=config)  # fmt: skip
