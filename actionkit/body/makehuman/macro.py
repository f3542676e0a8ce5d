"""MakeHuman's macro sliders -> shaped hm08 vertices: ``v = v_base + sum_t w_t(params) d_t``.

Six slider values in [0, 1] (:class:`MacroParams`) pick weights ``w_t`` for the
``targets/macrodetails`` shape targets ``d_t`` (sparse vertex offsets), exactly as
``macro.json`` lays out:

* each variable's ``parts`` are intervals ``[lowest, highest]`` with a ``low`` and a
  ``high`` label; a value inside a part gives the high label the weight
  ``t = (value - lowest) / (highest - lowest)`` and the low label ``1 - t``; an empty
  label (``""``: average height, regular proportions) has no target, so its weight
  goes nowhere.
* each ``combination`` (``genderagemuscleweight`` -> ``universal-*``, ``...height`` ->
  ``height/*``, ``...proportions`` -> ``proportions/*``, ``racegenderage`` -> the
  ethnic targets) asks for one target per choice of labels, weighted by the
  product of their weights. The file names join the labels with ``-`` (MakeHuman's
  convention, which macro.json does not state).

This is MPFB2's reading of macro.json (its ``TargetService``), with two choices of
ours: no 0.01 weight cut-off (so the shape is continuous in the sliders), and a
value that falls in a gap between two parts (e.g. height in (0.49, 0.51), muscle in
(0.49998, 0.49999)) uses the nearer part, clamped, instead of dropping the
variable. Because macro.json pads the parts to [-0.01, 1.01], the end values are not
pure: gender 0 is 99% female and 1% male, age 1 is 98% old. (MakeHuman 1.x's
``human.py`` uses unpadded breakpoints instead; the two differ by at most 2%.)

Race is not a slider here: the ethnic targets, when packaged, are mixed in equal
thirds (MakeHuman's default). They carry most of the male/female and young/old
difference, and the rig's joint defaults are those of that default mix; see
:func:`race_targets_available`. ``cupsize``/``firmness`` (breast targets) are
not packaged and stay at their average (no targets).

Shapes: ``N`` mesh vertices (19,158), ``T`` targets, ``B`` bodies. Mesh
coordinates throughout (decimetres, Y up; see :mod:`actionkit.body.makehuman.assets`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math

import numpy as np

from .assets import DECIMETRE, TARGET_DIR, BaseMesh, load_base_mesh, read_target

MACRO_DIR = TARGET_DIR / "macrodetails"
RACES = ("african", "asian", "caucasian")
RACE_MIX = {race: 1.0 / len(RACES) for race in RACES}  # MakeHuman's default, normalised
ADULT_AGE = 0.5  # the age slider at 25 years; younger targets are not packaged

# macro.json combination -> target file, from the joined labels (MakeHuman's naming)
COMBINATION_FILES = {
    "racegenderage": "{}.target.gz",
    "genderagemuscleweight": "universal-{}.target.gz",
    "genderagemuscleweightheight": "height/{}.target.gz",
    "genderagemuscleweightproportions": "proportions/{}.target.gz",
}


@dataclasses.dataclass(frozen=True)
class MacroParams:
    """MakeHuman macro slider values, each in [0, 1]; 0.5 is the average.

    Attributes:
      gender: 0 female, 1 male.
      age: 0.5 is 25 years, 1.0 is 90 years (linear between); only ``age >= 0.5``
        is supported, since only the adult targets are packaged.
      muscle, weight: 0 min, 0.5 average, 1 max.
      height: 0 shortest, 1 tallest (about 1.3 m to 2.4 m; 0.49-0.51 is average).
      proportions: 0 uncommon, 0.5 regular, 1 ideal.
    """

    gender: float = 0.5
    age: float = 0.5
    muscle: float = 0.5
    weight: float = 0.5
    height: float = 0.5
    proportions: float = 0.5

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            try:
                value = float(value)
            except (TypeError, ValueError) as err:
                raise TypeError(
                    f"MacroParams.{field.name}: expected a number, got {value!r}"
                ) from err
            if not 0.0 <= value <= 1.0:  # also rejects NaN
                raise ValueError(f"MacroParams.{field.name}={value} is outside [0, 1]")
            object.__setattr__(self, field.name, value)  # store plain floats (hashable, exact)
        if self.age < ADULT_AGE:
            raise ValueError(
                f"MacroParams.age={self.age} is below {ADULT_AGE} (25 years): only the adult "
                "targets (age 0.5 to 1, 25 to 90 years) are packaged"
            )

    @property
    def age_years(self) -> float:
        """The age in years: 25 at 0.5, 90 at 1.0 (MakeHuman's adult mapping)."""
        return 25.0 + (self.age - 0.5) * 130.0


@functools.cache
def macro_config() -> dict:
    """``macrodetails/macro.json``: ``macrotargets`` (variable -> parts) and ``combinations``."""
    return json.loads((MACRO_DIR / "macro.json").read_text())


def race_targets_available() -> bool:
    """Whether the ethnic ``{race}-{gender}-{young,old}`` targets are packaged.

    Without them every combination that needs them is left out, and the bodies
    differ by sex mainly through muscle/weight/proportions: the ``universal-*``
    average-muscle, average-weight targets are empty and the height targets are
    the same for both sexes.
    """
    names = (
        f"{r}-{g}-{a}.target.gz"
        for r in RACES
        for g in ("female", "male")
        for a in ("young", "old")
    )
    return all((MACRO_DIR / name).exists() for name in names)


def variable_components(variable: str, value: float) -> list[tuple[str, float]]:
    """``(label, weight)`` of one macro variable's targets at ``value`` (see the module doc).

    Labels with no target (``""``) and zero weights are left out, so the weights
    sum to 1 only when both sides of the part have targets.
    """
    parts = macro_config()["macrotargets"][variable]["parts"]
    inside = [p for p in parts if p["lowest"] <= value <= p["highest"]]
    # in a gap between parts: the nearer part, clamped to its end
    part = (
        inside[0]
        if inside
        else min(parts, key=lambda p: min(abs(value - p["lowest"]), abs(value - p["highest"])))
    )
    t = (value - part["lowest"]) / (part["highest"] - part["lowest"])
    t = min(max(t, 0.0), 1.0)
    return [
        (label, w) for label, w in ((part["low"], 1.0 - t), (part["high"], t)) if label and w > 0
    ]


def _components(variable: str, params: MacroParams) -> list[tuple[str, float]]:
    if variable == "race":
        return list(RACE_MIX.items())
    return variable_components(variable, getattr(params, variable))


def _used_combinations() -> dict[str, list[str]]:
    combos = {c: v for c, v in macro_config()["combinations"].items() if c in COMBINATION_FILES}
    if not race_targets_available():
        combos.pop("racegenderage", None)
    return combos


def target_weights(params: MacroParams) -> dict[str, float]:
    """Target file (relative to ``targets/macrodetails``) -> weight, for ``params``.

    Only nonzero weights are listed. For each combination whose variables all have
    targets on both sides (``genderagemuscleweight``, ``racegenderage``) the weights
    over its files sum to 1; for the height and proportions combinations they sum
    to the weight of the non-average side. Never names a missing file: raises
    ``FileNotFoundError`` if one would be needed.
    """
    weights: dict[str, float] = {}
    for combo, variables in _used_combinations().items():
        # one target per choice of a label for each variable; weight = product of theirs
        for choice in itertools.product(*(_components(v, params) for v in variables)):
            name = COMBINATION_FILES[combo].format("-".join(label for label, _ in choice))
            weights[name] = weights.get(name, 0.0) + math.prod(w for _, w in choice)
    missing = [name for name in weights if not (MACRO_DIR / name).exists()]
    if missing:
        raise FileNotFoundError(f"{params}: needs targets that are not packaged: {missing[:3]}")
    return weights


# ------------------------------------------------------------------ the target basis


def _adult_labels(variable: str) -> list[str]:
    """Every label an adult value of ``variable`` can give weight to."""
    lo = ADULT_AGE if variable == "age" else 0.0
    parts = macro_config()["macrotargets"][variable]["parts"]
    labels = [(p["low"], p["high"]) for p in parts if p["highest"] >= lo]
    return list(dict.fromkeys(label for pair in labels for label in pair if label))


@dataclasses.dataclass(frozen=True)
class TargetBasis:
    """All adult macro targets as one dense array, so a shape is one matrix product.

    Attributes:
      names: ``[T]`` target files relative to ``targets/macrodetails``.
      offsets: ``[T, N, 3]`` float32 vertex offsets (decimetres); float32 keeps it at
        ~44 MB and its rounding (1e-6 dm) is far below the files' 3 decimals.
      base: ``[N, 3]`` float64 base mesh vertices.
    """

    names: tuple[str, ...]
    offsets: np.ndarray
    base: np.ndarray

    def weight_vector(self, params: MacroParams) -> np.ndarray:
        """``[T]`` float64 target weights of ``params`` in :attr:`names` order."""
        index = {name: t for t, name in enumerate(self.names)}
        w = np.zeros(len(self.names))
        for name, weight in target_weights(params).items():
            w[index[name]] = weight
        return w

    def shape(self, weights, base_vertices=None) -> np.ndarray:
        """Shaped vertices ``[..., N, 3]`` float64 for target weights ``[..., T]``."""
        weights = np.asarray(weights, dtype=np.float32)
        base = self.base if base_vertices is None else np.asarray(base_vertices, dtype=np.float64)
        T, N, _ = self.offsets.shape
        # disp[..., n, c] = sum_t weights[..., t] * offsets[t, n, c], summed in float32
        # (one BLAS call; ~1e-6 dm rounding), then added to the float64 base
        disp = (weights @ self.offsets.reshape(T, N * 3)).reshape(*weights.shape[:-1], N, 3)
        return base + disp


@functools.cache
def load_target_basis() -> TargetBasis:
    """Read every target an adult can need into a :class:`TargetBasis` (about 1 s; cached)."""
    base = load_base_mesh().vertices
    names = []
    for combo, variables in _used_combinations().items():
        for labels in itertools.product(
            *(RACES if v == "race" else _adult_labels(v) for v in variables)
        ):
            names.append(COMBINATION_FILES[combo].format("-".join(labels)))
    offsets = np.zeros((len(names), *base.shape), dtype=np.float32)
    for t, name in enumerate(names):
        idx, d = read_target(MACRO_DIR / name)  # FileNotFoundError names a missing file
        if idx.size and idx.max() >= len(base):
            raise ValueError(f"{name}: vertex index {idx.max()} beyond the mesh's {len(base)}")
        offsets[t, idx] = d
    offsets.flags.writeable = False
    return TargetBasis(names=tuple(names), offsets=offsets, base=base)


def shape_vertices(params: MacroParams, base_vertices=None) -> np.ndarray:
    """``[N, 3]`` float64 vertices of the body ``params`` describes (mesh coordinates, dm).

    ``v = base + sum_t w_t(params) * offsets_t``, with ``base`` the ``base.obj``
    vertices unless ``base_vertices [N, 3]`` is given.
    """
    basis = load_target_basis()
    return basis.shape(basis.weight_vector(params), base_vertices)


def shape_vertices_batch(params: list[MacroParams], base_vertices=None) -> np.ndarray:
    """``[B, N, 3]`` float64 vertices for a list of ``B`` bodies (one matrix product)."""
    basis = load_target_basis()
    W = (
        np.stack([basis.weight_vector(p) for p in params])
        if params
        else np.zeros((0, len(basis.names)))
    )
    return basis.shape(W, base_vertices)


def stature(vertices, mesh: BaseMesh | None = None) -> np.ndarray:
    """Standing height in metres, ``[...]``: top of the head minus the soles (body group only).

    ``vertices: [..., N, 3]`` in mesh coordinates, rest pose (the body stands along +Y).
    """
    mesh = mesh if mesh is not None else load_base_mesh()
    y = np.asarray(vertices)[..., mesh.body_vertices, 1]
    return (y.max(axis=-1) - y.min(axis=-1)) * DECIMETRE


ADULT_HEIGHT = (0.35, 0.6)  # height-slider range of the sampled population


def sample_adults(key, n: int) -> list[MacroParams]:
    """A deterministic population of ``n`` adults drawn with a ``jax.random`` key.

    Every slider is independent and uniform: gender, muscle, weight and
    proportions in [0, 1] (so both sexes and everything in between are covered
    evenly), age in [0.5, 1] (25 to 90 years), and height in [0.35, 0.6]: the
    height targets are strong (the full slider spans 1.23 m to 2.44 m), and
    this range gives statures of about 1.48-1.66 m for women and 1.62-1.80 m
    for men, roughly the adult spread. The draw is float32 whatever
    ``jax_enable_x64`` says, so the same key gives the same list everywhere.
    """
    import jax  # only here: the rest of the module is numpy

    u = np.asarray(jax.random.uniform(key, (n, 6), dtype=np.float32), dtype=np.float64)
    u[:, 1] = ADULT_AGE + (1.0 - ADULT_AGE) * u[:, 1]
    u[:, 4] = ADULT_HEIGHT[0] + (ADULT_HEIGHT[1] - ADULT_HEIGHT[0]) * u[:, 4]
    return [MacroParams(*row) for row in u.tolist()]
