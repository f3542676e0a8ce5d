"""Action-class colours and the colour ramps for per-vertex scalars."""

import colour
import numpy as np
import pytest
from numerics import assert_close, assert_near

from actionkit.viz import palettes

# the kit's own Oklab and sRGB gamut mapping, measured with colour-science's Oklab
LIGHTNESS = "Oklch lightness target, met to 2e-3"


def oklab(rgb):
    return colour.XYZ_to_Oklab(colour.sRGB_to_XYZ(np.asarray(rgb)))


def test_action_colors_order_distinct_and_equally_light():
    names = ["walk", "run", "jump", "sit", "wave"]
    cols = palettes.action_colors(names)
    assert list(cols) == names
    rgb = np.stack(list(cols.values()))
    assert rgb.shape == (5, 3) and np.all((rgb >= 0) & (rgb <= 1))
    lab = oklab(rgb)
    assert_near(lab[:, 0], 0.66, atol=2e-3, why=LIGHTNESS)
    assert (np.linalg.norm(lab[:, None] - lab[None], axis=-1) + np.eye(5)).min() > 0.05
    with pytest.raises(ValueError, match="distinct"):
        palettes.action_colors(["walk", "walk"])


def test_many_actions_alternate_lightness_and_stay_apart():
    lab = oklab(np.stack(list(palettes.action_colors([f"a{i}" for i in range(12)]).values())))
    assert np.all(np.abs(np.diff(lab[:, 0])) > 0.1)  # neighbours differ in lightness
    assert (np.linalg.norm(lab[:, None] - lab[None], axis=-1) + np.eye(12)).min() > 0.04


def test_sequential_ramp_lightness_is_linear():
    rgb = palettes.ramp("sequential", 64)
    assert rgb.shape == (64, 3) and np.all((rgb >= 0) & (rgb <= 1))
    light = oklab(rgb)[:, 0]
    assert_near(light, np.linspace(0.30, 0.93, 64), atol=2e-3, why=LIGHTNESS)


def test_diverging_ramp_is_symmetric_in_lightness():
    rgb = palettes.ramp("diverging", 65)
    lab = oklab(rgb)
    assert_near(
        lab[:, 0],
        lab[::-1, 0],
        atol=2e-3,
        why="mirrored Oklch lightness targets, each met to the palettes' 2e-3",
    )
    assert lab[32, 0] > 0.95  # a neutral near white
    assert_near(np.hypot(*lab[32, 1:]), 0.0, atol=1e-3,
                why="the middle is a neutral: Oklab chroma < 1e-3")  # fmt: skip
    assert lab[0, 2] < 0 < lab[-1, 1]  # blue (b < 0) to red (a > 0)
    with pytest.raises(ValueError, match="kind"):
        palettes.ramp("rainbow")


def test_scalar_colors_mapping():
    seq = palettes.ramp("sequential")
    out = palettes.scalar_colors(np.array([2.0, 4.0, 3.0, np.nan]))
    assert_close(out[0], seq[0])
    assert_close(out[1], seq[-1])
    assert_close(out[3], 0.5)  # NaN is grey
    div = palettes.scalar_colors(np.array([-1.0, 0.0, 3.0]), cmap="diverging")
    mid = palettes.ramp("diverging")[127:129].mean(0)
    assert_close(div[1], mid)  # 0 on the neutral middle
    clipped = palettes.scalar_colors(np.array([-5.0, 0.5, 5.0]), vmin=0, vmax=1)
    assert_close(clipped[[0, 2]], seq[[0, -1]])
    two = palettes.scalar_colors(np.array([0.0, 1.0]), cmap=[[0, 0, 0], [1, 1, 1]])
    assert_close(two, [[0, 0, 0], [1, 1, 1]])


def test_matplotlib_cmap():
    cmap = palettes.matplotlib_cmap("diverging")
    assert cmap.N == 256
    assert_close(cmap(1.0)[:3], palettes.ramp("diverging")[-1])
