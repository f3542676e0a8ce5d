"""The body-model figures: each draws a Figure, renders to a non-blank PNG of the
expected size, and the random gallery is a pure function of its seed."""

import jax
import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure
from numerics import assert_close, assert_near, is_close

from actionkit.cache import Cache
from actionkit.figures import FigureContext, body_figs, get_figure, make_figures

IDS = {
    "body_template_joints": body_figs.TEMPLATE_SIZE,
    "body_skinning_weights": body_figs.WEIGHTS_SIZE,
    "body_shape_components": body_figs.SHAPES_SIZE,
    "body_pose_blend_shapes": body_figs.POSE_BLEND_SIZE,
    "body_gallery": body_figs.GALLERY_SIZE,
}


@pytest.mark.parametrize("fig_id", sorted(IDS))
def test_figure_functions_return_figures(fig_id, tmp_path):
    spec = get_figure(fig_id)
    ctx = FigureContext(key=jax.random.key(spec.seed), seed=spec.seed, cache=Cache(tmp_path))
    fig = spec.func(ctx)
    assert isinstance(fig, Figure)
    images = [im for ax in fig.axes for im in ax.get_images()]
    assert images, "every panel is an imshow of a render"
    assert_close(fig.get_size_inches(), IDS[fig_id])


def _draw(out_dir, ids, cache_dir):
    make_figures(out_dir=out_dir, only=ids, cache_dir=cache_dir, progress=False)
    return {i: (out_dir / f"{i}.png") for i in ids}


def test_pngs_are_nonblank_and_sized(tmp_path):
    ids = ["body_template_joints", "body_gallery"]
    paths = _draw(tmp_path / "a", ids, tmp_path / "cache")
    for fig_id, path in paths.items():
        img = matplotlib.image.imread(path)
        w, h = IDS[fig_id]
        dpi = get_figure(fig_id).dpi
        assert img.shape[:2] == (round(h * dpi), round(w * dpi))
        rgb = img[..., :3]
        # mostly white page, but a good share of it is body: not blank
        not_white = (rgb < 0.95).any(-1).mean()
        assert 0.03 < not_white < 0.9, (fig_id, not_white)


def test_gallery_is_deterministic(tmp_path):
    first = _draw(tmp_path / "a", ["body_gallery"], tmp_path / "cache")["body_gallery"]
    second = _draw(tmp_path / "b", ["body_gallery"], tmp_path / "cache")["body_gallery"]
    assert first.read_bytes() == second.read_bytes()


def test_gallery_bodies_follow_the_key():
    v1, b1 = body_figs.gallery_bodies(jax.random.key(0), num=2)
    v2, b2 = body_figs.gallery_bodies(jax.random.key(1), num=2)
    assert v1.shape == (2, 6892, 3) and b1.shape == (2, 10)
    assert not is_close(b1, b2)
    # every body stands on the shared floor: shifted down by its lowest point
    assert_close(v1[..., 1].min(axis=1), 0.0, scale=np.abs(v1[..., 1]).max(), dtype=v1.dtype)


def test_pose_blend_comparison_is_consistent():
    model = body_figs._body()
    out = body_figs.skinning_comparison(model, body_figs.arm_stress_pose())
    # the three skinnings agree away from the bent joints (the head, bound to one joint)
    head = np.argmax(np.asarray(model.weights), axis=1) == body_figs.SMPL_JOINT_NAMES.index("head")
    for k in ("lbs", "lbs_blend"):
        assert_near(out[k][head], out["dqs"][head], atol=2e-3, err_msg=k,
                    why="head vertices are skinned (almost) to one joint only, and "
                        "its pose correctives are small: within 2 mm")  # fmt: skip
    assert np.abs(out["lbs"] - out["dqs"]).max() > 5e-3  # but the stressed arm differs
