"""The motion figures draw from the packaged data and the generator, and the measurements
notebook 02 shows (a jump's free fall, a twist that moves no joint, a mirrored wave) hold."""

import dataclasses

import jax
import numpy as np
import pytest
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


# --- the measurements notebook 02 shows ------------------------------------------------------


def test_free_fall_recovers_gravity_and_a_wrong_rate_shrinks_it():
    fps, g = 120.0, 9.81
    t = np.arange(240) / fps
    lift = np.clip(1.2 * (t - 0.8) - 0.5 * g * (t - 0.8) ** 2, 0.0, None)  # one jump at 0.8 s
    height, feet = 1.0 + lift, 0.03 + lift
    fit = motion_figs.free_fall(height, feet, fps)
    assert_near(
        fit["acceleration"], -g, atol=1e-6, why="an exact parabola, fitted by least squares"
    )
    slow = motion_figs.free_fall(height, feet, fps / 4)
    assert (slow["start"], slow["stop"]) == (fit["start"], fit["stop"])
    assert_near(slow["acceleration"], -g / 16, atol=1e-6, why="time read 4x longer: a / 16")
    assert_near(slow["seconds"], 4 * fit["seconds"], atol=1e-12, why="the same frames")


def test_free_fall_needs_a_flight():
    with pytest.raises(ValueError, match="never leave"):
        motion_figs.free_fall(np.ones(50), np.zeros(50), 120.0)


def test_root_and_feet_of_the_sample_clip():
    from actionkit.motion import bvh, cmu

    root, feet = motion_figs.root_and_feet(bvh.read_bvh(cmu.SAMPLE_BVH), cmu.SCALE)
    assert root.shape == feet.shape == (344,)
    assert 0.8 < np.median(root) < 1.2 and np.all(feet < root)  # metres: hips about 1 m up


def test_twist_bone_moves_no_joint():
    from actionkit.body.makehuman.build import load_body
    from actionkit.body.smpl import smpl_forward

    body = load_body()
    pose = 0.4 * np.asarray(jax.random.normal(jax.random.key(3), (3, 72)), np.float32)
    betas = 0.5 * np.ones(10, np.float32)
    twisted = motion_figs.twist_bone(pose, body, "right_elbow", 70.0, betas)
    assert twisted.shape == pose.shape and twisted.dtype == pose.dtype
    assert np.abs(twisted - pose).max() > 0.1  # the elbow and wrist rotations changed
    before, after = smpl_forward(body, pose, betas), smpl_forward(body, twisted, betas)
    assert_near(np.asarray(after.joints), np.asarray(before.joints), atol=1e-5,
                why="joints are fixed by construction; float32 rotations round-trip")  # fmt: skip
    assert np.abs(np.asarray(after.vertices) - np.asarray(before.vertices)).max() > 0.01
    with pytest.raises(ValueError, match="one child"):
        motion_figs.twist_bone(pose, body, "spine3", 10.0)


def test_wrist_lateral_mirrors_for_a_left_handed_wave():
    from actionkit.body.makehuman.build import load_body
    from actionkit.motion import synthetic
    from actionkit.motion.dataset import clip_joints

    body = load_body()
    right = synthetic.sample_subject(jax.random.key(0), "S1")
    left = dataclasses.replace(right, handedness="left")
    x = {}
    for style, side in ((right, "right"), (left, "left")):
        clip = synthetic.generate_clip(jax.random.key(2), "wave", style, model=body)
        x[side] = motion_figs.wrist_lateral(clip_joints(body, clip), clip.meta["heading"], side)
    assert x["right"].max() < 0 < x["left"].min()  # the right wrist on the right, and mirrored
    why = "mirrored programs; the angle noise (2 degrees per joint) and sway are not mirrored"
    # over keys 0-11 the means differed by up to 0.04 m, at 90 frames as at 120
    assert_near(x["left"].mean(), -x["right"].mean(), atol=0.05, why=why)
    assert_near(x["left"], -x["right"], atol=0.1, why=why + ", and add up along the arm")


def test_skeleton_2d_draws_one_line_per_bone():
    ax = Figure().add_subplot()
    points = np.random.default_rng(0).normal(size=(24, 2))
    visible = np.ones(24, bool)
    visible[5] = False
    motion_figs.plot_skeleton_2d(points, visible=visible, ax=ax, xlabel="x", ylabel="y")
    lines = ax.get_lines()
    assert len(lines) == 23 and ax.get_xlabel() == "x" and ax.get_ylabel() == "y"
    assert sum(line.get_linestyle() == "--" for line in lines) == 2  # knee to hip and ankle
