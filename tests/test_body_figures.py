"""The body-model figures: each draws a Figure, renders to a non-blank PNG of the
expected size, and the random gallery is a pure function of its seed."""

import jax
import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure
from numerics import assert_close, is_close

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


@pytest.fixture(scope="module")
def sweep():
    from actionkit.body.evaluate import twist_sweep

    return twist_sweep(body_figs._body(), (90.0, 180.0))


def test_candy_wrapper_colours_show_the_collapse(sweep):
    model = body_figs._body()
    lost = {m: body_figs.twist_render_colors(sweep, m, model.num_vertices) for m in sweep.radius_mm}
    assert lost["lbs"].shape == (model.num_vertices,) and lost["lbs"].min() >= 0
    assert lost["lbs"].max() > 20, "a half turn costs the elbow centimetres of radius under LBS"
    assert lost["dqs"].max() < 0.01, "DQS turns every vertex rigidly about the bone"
    unmeasured = np.setdiff1d(np.arange(model.num_vertices), sweep.vertices)
    assert not lost["lbs"][unmeasured].any()


def test_radius_profiles_plot_every_angle_and_say_the_narrowest(sweep):
    ax = body_figs.plot_radius_profiles(sweep, "lbs")
    curves = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
    assert len(curves) == 1 + len(sweep.angles_deg)  # the rest pose, then each angle
    ratio, _ = sweep.narrowest("lbs")
    assert f"narrowest {100 * ratio[-1]:.0f}%" in ax.get_title()


def test_pose_blend_figure_draws_a_given_sweep(sweep):
    fig = body_figs.draw_pose_blend_shapes(Figure(figsize=body_figs.POSE_BLEND_SIZE), sweep)
    titles = [ax.get_title() for ax in fig.axes]
    assert sum("narrowest" in t for t in titles) == 3
    assert any("no radius lost" in t for t in titles)  # DQS


def test_shape_components_of_another_model(toy_model):
    fig = body_figs.draw_shape_components(
        Figure(figsize=(6, 3)), model=toy_model, variance=np.full(toy_model.num_betas, 0.1)
    )
    assert len([ax for ax in fig.axes if ax.get_images()]) == 2 * toy_model.num_betas
    labels = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert sum("height" in t and "span" in t for t in labels) == toy_model.num_betas


def test_gallery_labels_every_beta_and_the_stature():
    fig = body_figs.draw_gallery(Figure(figsize=(6, 4)), jax.random.key(0), num=2, ncols=2)
    bars = [ax for ax in fig.axes if ax.patches]
    assert len(bars) == 2 and all(len(ax.patches) == 10 for ax in bars)
    assert_close(bars[0].get_ylim(), (-3.0, 3.0))  # one beta scale for every body
    titles = [ax.get_title() for ax in fig.axes if ax.get_images()]
    assert all(t.startswith("stature ") and t.endswith(" cm") for t in titles)
