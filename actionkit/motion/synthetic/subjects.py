"""Synthetic subjects: a :class:`SubjectStyle` (betas, tempo, amplitude, handedness)
drawn from a key by :func:`sample_subject`, and the train, validation and test
splits by subject, as in Human3.6M (:data:`SPLITS`).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

SPLITS: dict[str, tuple[str, ...]] = {
    "train": ("S1", "S6", "S7", "S8"),
    "validation": ("S5",),
    "test": ("S9", "S11"),
}
SUBJECTS: tuple[str, ...] = ("S1", "S5", "S6", "S7", "S8", "S9", "S11")


@dataclasses.dataclass(frozen=True)
class SubjectStyle:
    """One synthetic subject: shape and movement style.

    Attributes:
      subject: id, e.g. ``"S1"``.
      betas: ``[10]`` shape coefficients (a tuple, so the dataclass stays hashable).
      tempo: speed factor, ~0.8-1.25 (higher = faster).
      amplitude: scale of joint excursions, ~0.8-1.2.
      handedness: ``"right"`` or ``"left"``; one-handed actions mirror.
    """

    subject: str
    betas: tuple[float, ...]
    tempo: float = 1.0
    amplitude: float = 1.0
    handedness: str = "right"


def sample_subject(key, subject_id: str) -> SubjectStyle:
    """Draw a subject: ``betas ~ 0.8 N(0, I)``, log-uniform tempo in [0.8, 1.25],
    amplitude in [0.8, 1.2], left-handed with probability 0.2."""
    kb, kt, ka, kh = jax.random.split(key, 4)
    return SubjectStyle(
        subject=subject_id,
        betas=tuple(float(b) for b in 0.8 * np.asarray(jax.random.normal(kb, (10,)))),
        tempo=float(np.exp(jax.random.uniform(kt, minval=np.log(0.8), maxval=np.log(1.25)))),
        amplitude=float(jax.random.uniform(ka, minval=0.8, maxval=1.2)),
        handedness="left" if bool(jax.random.bernoulli(kh, 0.2)) else "right",
    )


def split_of(subject: str) -> str:
    """The split (``"train"``, ``"validation"`` or ``"test"``) that holds ``subject``."""
    for split, members in SPLITS.items():
        if subject in members:
            return split
    raise KeyError(f"subject {subject!r} is in no split; expected one of {SUBJECTS}")
