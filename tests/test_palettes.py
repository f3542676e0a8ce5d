"""Palettes: equal Oklab lightness, evenly spaced hues, in the sRGB gamut."""

import colour
import numpy as np
import pytest
from numerics import assert_near

from actionkit.body.skeleton import SMPL_JOINT_NAMES
from actionkit.viz import palettes

# the kit's own Oklab and sRGB gamut mapping, measured with colour-science's Oklab
LIGHTNESS = "Oklch lightness target, met to 2e-3"


def oklch(rgb):
    """sRGB -> Oklch (hue in degrees), straight from colour-science."""
    return colour.models.Oklab_to_Oklch(colour.XYZ_to_Oklab(colour.sRGB_to_XYZ(rgb)))


def hue_gaps(hues):
    """Differences of consecutive hues, wrapped to (-180, 180]."""
    return (np.diff(hues) + 180.0) % 360.0 - 180.0


@pytest.mark.parametrize("n", [1, 2, 5, 12])
def test_categorical_shape_range_and_distinct(n):
    rgb = palettes.categorical(n)
    assert rgb.shape == (n, 3) and rgb.dtype == np.float64
    assert np.all((rgb >= 0) & (rgb <= 1))
    lab = colour.XYZ_to_Oklab(colour.sRGB_to_XYZ(rgb))
    dist = np.linalg.norm(lab[:, None] - lab[None], axis=-1) + np.eye(n)
    assert dist.min() > 0.015  # well apart, even with 12 colours


@pytest.mark.parametrize("lightness,chroma,offset", [(0.72, 0.12, 0.0), (0.6, 0.08, 40.0)])
def test_categorical_equal_lightness_even_hues(lightness, chroma, offset):
    lch = oklch(palettes.categorical(8, lightness, chroma, hue_offset=offset))
    assert_near(lch[:, 0], lightness, atol=2e-3, why=LIGHTNESS)
    assert_near(
        lch[:, 1],
        chroma,
        atol=2e-3,  # in gamut: chroma kept
        why="in gamut, the Oklch chroma target is kept to < 2e-3",
    )
    assert_near(hue_gaps(lch[:, 2]), 45.0, atol=0.5, why="evenly spaced Oklch hues, to 0.5 degree")
    assert_near(hue_gaps([offset, lch[0, 2]])[0], 0.0, atol=0.5,
                why="the first hue sits at the offset, to 0.5 degree")  # fmt: skip


def test_out_of_gamut_loses_chroma_not_lightness_or_hue():
    want = 0.3  # far outside sRGB at L = 0.85 for most hues
    rgb = palettes.categorical(6, lightness=0.85, chroma=want)
    assert np.all((rgb >= 0) & (rgb <= 1))
    lch = oklch(rgb)
    # hard clipping would move these
    assert_near(lch[:, 0], 0.85, atol=2e-3, why="gamut mapping reduces chroma only: "
                "lightness stays within 2e-3 of its target")  # fmt: skip
    assert_near(
        hue_gaps(lch[:, 2]),
        60.0,
        atol=0.5,
        why="gamut mapping reduces chroma only: hues stay evenly spaced, to 0.5 degree",
    )
    assert np.all(lch[:, 1] <= want + 1e-3) and np.any(lch[:, 1] < want - 0.05)
    # the reduced chroma is the most sRGB holds: a little more goes out of gamut
    more = colour.XYZ_to_sRGB(
        colour.Oklab_to_XYZ(
            colour.models.Oklch_to_Oklab(np.stack([lch[:, 0], lch[:, 1] + 0.01, lch[:, 2]], -1))
        )
    )
    assert np.all(np.any((more < -1e-4) | (more > 1 + 1e-4), axis=-1))


def test_sequential_ramps_lightness_at_one_hue():
    rgb = palettes.sequential(7, hue=250.0, lightness=(0.9, 0.4))
    assert rgb.shape == (7, 3) and np.all((rgb >= 0) & (rgb <= 1))
    lch = oklch(rgb)
    assert_near(lch[:, 0], np.linspace(0.9, 0.4, 7), atol=2e-3, why=LIGHTNESS)
    assert_near(lch[:, 2], 250.0, atol=0.5, why="one Oklch hue for the ramp, to 0.5 degree")


def test_joint_colors_one_hue_family_per_limb():
    rgb = palettes.joint_colors()
    assert rgb.shape == (len(SMPL_JOINT_NAMES), 3) and np.all((rgb >= 0) & (rgb <= 1))
    limbs = palettes.limb_of_joints()
    name = dict(zip(SMPL_JOINT_NAMES, limbs))
    assert name["left_wrist"] == "left arm" and name["right_foot"] == "right leg"
    assert name["head"] == name["pelvis"] == name["spine3"] == "spine and head"
    assert name["left_collar"] == "left arm" and name["left_hip"] == "left leg"
    assert set(limbs) == set(palettes.LIMBS)

    hue = oklch(rgb)[:, 2]
    family = {}
    for limb in palettes.LIMBS:
        h = hue[[j for j, lb in enumerate(limbs) if lb == limb]]
        assert_near(np.ptp(h), 0.0, atol=1.0, err_msg=limb,  # one hue per limb ...
                    why="a limb's joints share one Oklch hue, to 1 degree")  # fmt: skip
        family[limb] = h[0]
    fam = np.array(list(family.values()))
    apart = np.abs((fam[:, None] - fam[None] + 180.0) % 360.0 - 180.0) + 360.0 * np.eye(len(fam))
    assert apart.min() > 30.0  # ... and limbs well apart in hue
    assert len(np.unique(np.round(rgb, 3), axis=0)) == len(rgb)  # every joint its own colour
