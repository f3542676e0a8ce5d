"""The motion figures draw from the packaged data and the generator."""

import jax
import numpy as np
from matplotlib.figure import Figure
from numerics import assert_near

from actionkit.cache import Cache
from actionkit.figures import motion_figs
from actionkit.figures.registry import FigureContext, get_figure


def _ctx(tmp_path, seed=0):
    return FigureContext(key=jax.random.key(seed), seed=seed, cache=Cache(tmp_path), force=False)


def test_retarget_error_figure_matches_manifest(tmp_path):
    clips, manifest = motion_figs.load_cmu()
    mean, peak = motion_figs.joint_errors(manifest)
    assert mean.shape == (len(clips), 24) and np.all(peak >= mean)
    rows = manifest["clips"]
    assert_near(
        mean.mean(1),
        [r["mean_mm"] for r in rows],
        atol=0.05,
        why="the manifest rounds per-joint and clip means to 0.01 mm",
    )
    fig = get_figure("retarget_error").func(_ctx(tmp_path))
    assert isinstance(fig, Figure) and len(fig.axes[0].patches) == 24  # one bar per joint


def test_filmstrips_have_one_row_per_clip(tmp_path):
    from actionkit.body.makehuman.build import load_body
    from actionkit.motion import synthetic

    body = load_body()
    subject = synthetic.sample_subject(jax.random.key(0), "S1")
    clips = [synthetic.generate_clip(jax.random.key(i), a, subject, model=body, num_frames=30)
             for i, a in enumerate(["walk", "wave"])]  # fmt: skip
    fig = motion_figs.draw_filmstrips(
        Figure(figsize=(6, 3)), body, clips, frames=3, window=(90, 130)
    )
    images = [ax.get_images()[0].get_array() for ax in fig.axes]
    assert len(images) == 2 and images[0].shape == (130, 270, 3)
    assert (np.asarray(images[0]) < 200).mean() > 0.02  # a body was drawn, not just white
