"""Perceptually uniform colour palettes, made in Oklch with colour-science.

Oklch is Oklab (a perceptual colour space) in polar form: lightness ``L`` in
[0, 1], chroma ``C`` (colourfulness, ~0-0.37) and hue ``h``. Colours that share
``L`` and ``C`` and differ only in ``h`` look equally light and equally vivid,
which sRGB palettes such as ``tab10`` do not: there yellow shouts and blue
whispers. Hues here are in degrees.

Not every (L, C, h) is displayable; a colour outside the sRGB gamut keeps its
lightness and hue and loses chroma until it fits (clipping the RGB values
instead would shift both).

``colour`` is imported inside the functions: it takes ~1 s to import.
"""

from __future__ import annotations

import numpy as np

from ..body.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS, chain, depth

_GAMUT_EPS = 1e-6


def _oklch_to_srgb(lch: np.ndarray) -> np.ndarray:
    """``[..., 3]`` Oklch (hue in degrees) -> ``[..., 3]`` gamma-encoded sRGB, unclipped."""
    import colour

    # explicit path: colour.convert() would need networkx, which the kit does not install
    return colour.XYZ_to_sRGB(colour.Oklab_to_XYZ(colour.models.Oklch_to_Oklab(lch)))


def srgb_to_oklch(rgb) -> np.ndarray:
    """``[..., 3]`` sRGB in [0, 1] -> ``[..., 3]`` Oklch (L, C, hue in degrees)."""
    import colour

    rgb = np.asarray(rgb, np.float64)
    return colour.models.Oklab_to_Oklch(colour.XYZ_to_Oklab(colour.sRGB_to_XYZ(rgb)))


def _in_gamut(rgb: np.ndarray) -> np.ndarray:
    return np.all((rgb >= -_GAMUT_EPS) & (rgb <= 1 + _GAMUT_EPS), axis=-1)


def oklch_to_srgb(lightness, chroma, hue) -> np.ndarray:
    """Oklch -> ``[N, 3]`` sRGB in [0, 1], reducing chroma per colour to fit the gamut.

    Args:
      lightness, chroma, hue: ``[N]`` (or broadcastable); hue in degrees.
    """
    lightness, chroma, hue = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(a, np.float64)) for a in (lightness, chroma, hue))
    )
    if np.any((lightness < 0) | (lightness > 1)):
        raise ValueError(f"lightness: expected values in [0, 1], got {lightness}")
    if np.any(chroma < 0):
        raise ValueError(f"chroma: expected values >= 0, got {chroma}")
    lch = np.stack([lightness, chroma, np.mod(hue, 360.0)], axis=-1)
    rgb = _oklch_to_srgb(lch)
    out = ~_in_gamut(rgb)
    if out.any():
        # bisect the largest in-gamut chroma for each out-of-gamut colour (C = 0 is grey: in gamut)
        lo, hi = np.zeros(out.sum()), lch[out, 1].copy()
        for _ in range(40):  # 2**-40 of the chroma: far below 8-bit steps
            mid = 0.5 * (lo + hi)
            ok = _in_gamut(_oklch_to_srgb(np.stack([lch[out, 0], mid, lch[out, 2]], -1)))
            lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
        lch[out, 1] = lo
        rgb = _oklch_to_srgb(lch)
    return np.clip(rgb, 0.0, 1.0)  # only removes the bisection's ~1e-6 overshoot


def categorical(
    n: int, lightness: float = 0.72, chroma: float = 0.12, hue_offset: float = 0.0
) -> np.ndarray:
    """``n`` colours of equal lightness with evenly spaced hues: ``[n, 3]`` sRGB in [0, 1].

    Args:
      n: number of colours, at least 1.
      lightness: Oklab ``L`` shared by all colours.
      chroma: Oklch ``C`` wanted; lowered per colour where sRGB cannot show it.
      hue_offset: hue of the first colour in degrees; the rest follow every
        ``360 / n`` degrees.
    """
    if n < 1:
        raise ValueError(f"n: expected at least 1, got {n}")
    hue = hue_offset + 360.0 * np.arange(n) / n
    return oklch_to_srgb(lightness, chroma, hue)


def sequential(
    n: int, hue: float = 250.0, lightness: tuple[float, float] = (0.92, 0.35), chroma: float = 0.1
) -> np.ndarray:
    """``n`` colours of one hue ramping evenly in lightness: ``[n, 3]`` sRGB in [0, 1].

    Args:
      hue: Oklch hue in degrees (250 is blue, 30 red, 145 green).
      lightness: ``(first, last)`` Oklab ``L``; the default runs light to dark.
      chroma: Oklch ``C`` wanted; lowered per colour where sRGB cannot show it.
    """
    if n < 1:
        raise ValueError(f"n: expected at least 1, got {n}")
    return oklch_to_srgb(np.linspace(*lightness, n), chroma, hue)


# SMPL's limb chains, named by the joint that starts each one; everything else
# (pelvis, spine, neck, head) is the trunk. Hues: left warm, right cool.
LIMBS: dict[str, str | None] = {
    "left leg": "left_hip",
    "right leg": "right_hip",
    "spine and head": None,
    "left arm": "left_collar",
    "right arm": "right_collar",
}
_LIMB_HUES = {
    "left leg": 30.0,
    "right leg": 255.0,
    "spine and head": 145.0,
    "left arm": 75.0,
    "right arm": 205.0,
}


def limb_of_joints(names=SMPL_JOINT_NAMES, parents=SMPL_PARENTS) -> list[str]:
    """The :data:`LIMBS` name of each joint: the limb whose first joint is on its chain."""
    starts = {names.index(first): limb for limb, first in LIMBS.items() if first is not None}
    trunk = next(limb for limb, first in LIMBS.items() if first is None)
    out = []
    for j in range(len(parents)):
        on_chain = [starts[i] for i in chain(j, parents) if i in starts]
        out.append(on_chain[-1] if on_chain else trunk)
    return out


def limb_colors(lightness: float = 0.62, chroma: float = 0.13) -> dict[str, np.ndarray]:
    """One representative sRGB colour ``[3]`` per limb (for legends)."""
    rgb = oklch_to_srgb(lightness, chroma, [_LIMB_HUES[limb] for limb in LIMBS])
    return dict(zip(LIMBS, rgb))


def joint_colors(lightness: tuple[float, float] = (0.5, 0.78), chroma: float = 0.13) -> np.ndarray:
    """A colour per SMPL joint, one hue family per limb: ``[24, 3]`` sRGB in [0, 1].

    Within a limb the lightness ramps from ``lightness[0]`` at its first joint
    to ``lightness[1]`` at its extremity, so neighbouring joints stay apart.
    """
    limbs = np.array(limb_of_joints())
    d = np.array(depth(SMPL_PARENTS), np.float64)
    depth_in_limb = np.zeros(len(limbs))  # 0 at the limb's first joint, 1 at its deepest
    for limb in LIMBS:
        m = limbs == limb
        span = d[m].max() - d[m].min()
        depth_in_limb[m] = (d[m] - d[m].min()) / span if span > 0 else 0.0
    light = lightness[0] + (lightness[1] - lightness[0]) * depth_in_limb
    hue = [_LIMB_HUES[limb] for limb in limbs]
    return oklch_to_srgb(light, chroma, hue)


# --- action classes and per-vertex scalars -------------------------------------------


def action_colors(
    names, lightness: float = 0.66, chroma: float = 0.13, hue_offset: float = 25.0
) -> dict[str, np.ndarray]:
    """One colour per action class, in the order given: ``{name: [3] sRGB in [0, 1]}``.

    Up to 8 classes share one lightness (:func:`categorical`); with more, equal
    lightness cannot keep neighbouring hues apart, so consecutive classes
    alternate between a darker and a lighter level around ``lightness``.
    """
    names = [str(n) for n in names]
    if not names:
        raise ValueError("names: expected at least one action name")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"names: expected distinct names, got repeats {dup}")
    n = len(names)
    hue = hue_offset + 360.0 * np.arange(n) / n
    light = np.full(n, lightness)
    if n > 8:
        light = light + np.where(np.arange(n) % 2 == 0, -0.08, 0.08)
    return dict(zip(names, oklch_to_srgb(light, chroma, hue)))


# ramp end points in Oklch: sequential runs dark violet -> blue -> green -> light
# yellow (viridis' path, made with lightness exactly linear); diverging runs blue
# -> near white -> red with equal lightness at equal distance from the middle
_SEQUENTIAL = dict(lightness=(0.30, 0.93), chroma=(0.12, 0.16), hue=(295.0, 100.0))
_DIVERGING = dict(end_lightness=0.48, mid_lightness=0.97, chroma=0.14, hues=(255.0, 30.0))


def ramp(kind: str = "sequential", n: int = 256) -> np.ndarray:
    """A perceptually uniform colour ramp: ``[n, 3]`` sRGB in [0, 1].

    ``"sequential"``: Oklab lightness rises linearly from dark to light while
    the hue turns violet -> blue -> green -> yellow (for magnitudes: skinning
    weights, errors, speeds). ``"diverging"``: two hues meet at a near-white
    middle, lightness linear in the distance from it (for signed values).
    """
    if n < 2:
        raise ValueError(f"n: expected at least 2, got {n}")
    t = np.linspace(0.0, 1.0, n)
    if kind == "sequential":
        (l0, l1), (c0, c1), (h0, h1) = (_SEQUENTIAL[k] for k in ("lightness", "chroma", "hue"))
        return oklch_to_srgb(l0 + (l1 - l0) * t, c0 + (c1 - c0) * t, h0 + (h1 - h0) * t)
    if kind == "diverging":
        d = _DIVERGING
        s = np.abs(2 * t - 1)  # 0 in the middle, 1 at both ends
        light = d["mid_lightness"] + (d["end_lightness"] - d["mid_lightness"]) * s
        hue = np.where(t < 0.5, d["hues"][0], d["hues"][1])
        return oklch_to_srgb(light, d["chroma"] * s, hue)
    raise ValueError(f"kind: expected 'sequential' or 'diverging', got {kind!r}")


_RAMPS: dict[str, np.ndarray] = {}  # kind -> [256, 3]: ramps are made once per process


def scalar_colors(values, cmap="sequential", vmin=None, vmax=None) -> np.ndarray:
    """Colour ``[N]`` scalars through a ramp: ``[N, 3]`` sRGB in [0, 1].

    Args:
      values: ``[N]`` numbers; NaN comes out mid grey.
      cmap: ``"sequential"``, ``"diverging"`` (see :func:`ramp`) or ``[n, 3]`` colours.
      vmin, vmax: the values mapped to the ramp's ends (clipped beyond). The
        default is the values' range; for ``"diverging"`` it is symmetric about
        0, so 0 lands on the neutral middle.
    """
    x = np.asarray(values, np.float64)
    if x.ndim != 1:
        raise ValueError(f"values: expected [N], got {x.shape}")
    if isinstance(cmap, str):
        if cmap not in _RAMPS:
            _RAMPS[cmap] = ramp(cmap)
        colors = _RAMPS[cmap]
    else:
        colors = np.asarray(cmap, np.float64)
        if colors.ndim != 2 or colors.shape[1] != 3 or len(colors) < 2:
            raise ValueError(
                f"cmap: expected a ramp name or [n >= 2, 3] colours, got {colors.shape}"
            )
    finite = x[np.isfinite(x)]
    if cmap == "diverging" and vmin is None and vmax is None:
        m = np.abs(finite).max() if finite.size else 1.0
        vmin, vmax = -m, m
    vmin = (finite.min() if finite.size else 0.0) if vmin is None else float(vmin)
    vmax = (finite.max() if finite.size else 1.0) if vmax is None else float(vmax)
    t = np.clip((x - vmin) / (vmax - vmin), 0, 1) if vmax > vmin else np.full_like(x, 0.5)
    pos = np.nan_to_num(t, nan=0.0) * (len(colors) - 1)
    # linear interpolation between neighbouring ramp entries, per channel
    out = np.stack([np.interp(pos, np.arange(len(colors)), colors[:, c]) for c in range(3)], -1)
    out[~np.isfinite(x)] = 0.5
    return out


def matplotlib_cmap(kind: str = "sequential"):
    """:func:`ramp` as a matplotlib ``ListedColormap`` (for colour bars beside renders)."""
    from matplotlib.colors import ListedColormap

    return ListedColormap(ramp(kind), name=f"actionkit_{kind}")
