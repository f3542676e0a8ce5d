"""Retargeting joint trajectories onto the kit body, and the packaged CMU clips."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics import assert_close, assert_near

from actionkit.body.makehuman.build import load_body
from actionkit.body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES
from actionkit.body.smpl import smpl_forward
from actionkit.motion import cmu
from actionkit.motion import retarget as retarget_module
from actionkit.motion.retarget import RetargetConfig, retarget, unwrap_axis_angle

HAVE_CMU = (cmu.CMU_DIR / "MANIFEST.csv").exists()
needs_cmu = pytest.mark.skipif(not HAVE_CMU, reason=f"no CMU folder at {cmu.CMU_DIR}")
HAVE_PACKAGE = cmu.CLIPS_FILE.exists() and cmu.MANIFEST_FILE.exists()
FAST = RetargetConfig(root_steps=100, steps=400)


@pytest.fixture(scope="module")
def body():
    return load_body()


def test_recovers_known_smpl_motion(body):
    # a smooth, plausible motion: knees and elbows bent the right way, a turned root
    k1, k2, k3 = jax.random.split(jax.random.key(1), 3)
    t = jnp.linspace(0.0, 1.0, 20)[:, None]  # [T, 1]
    pose = 0.2 * jax.random.normal(k1, (1, 72)) + 0.2 * jax.random.normal(k2, (1, 72)) * t
    for j, axis, sign in ((4, 0, 1), (5, 0, 1), (18, 1, -1), (19, 1, 1)):  # knees, elbows
        pose = pose.at[:, 3 * j + axis].set(sign * (0.3 + 0.5 * t[:, 0]))
    pose = pose.at[:, :3].set(jnp.broadcast_to(jnp.array([[0.1, 2.5, 0.0]]), (20, 3)))
    betas = 0.8 * jax.random.normal(k3, (10,))
    transl = jnp.concatenate([t, 0.9 + 0.0 * t, -t], axis=1)
    target = np.asarray(smpl_forward(body, pose, betas, transl).joints)
    _, fit_betas, _, report = retarget(target, body, config=FAST, progress=False)
    assert_near(
        report["mean_mm"],
        0.0,
        atol=10.0,
        err_msg=str(report),
        why="the body's own motion, refitted in the FAST config: mean joint error (mm)",
    )
    assert fit_betas.shape == (10,) and set(report["per_joint_mean_mm"]) == set(SMPL_JOINT_NAMES)


def test_rejects_bad_targets(body):
    with pytest.raises(ValueError, match=r"\[T, 24, 3\]"):
        retarget(np.zeros((5, 23, 3)), body, progress=False)


def test_unwrap_removes_2pi_jumps():
    angles = np.linspace(0.0, 3 * np.pi, 40)  # one turn and a half about y
    canonical = np.stack([np.zeros(40), np.mod(angles + np.pi, 2 * np.pi) - np.pi, np.zeros(40)], 1)
    out = unwrap_axis_angle(canonical)
    # the original turn comes back: no 2 pi jumps, float64 rounding at 3 pi
    want = np.stack([np.zeros(40), angles, np.zeros(40)], 1)
    assert_close(out, want, scale=3 * np.pi)


def test_downsample_120_to_30():
    x = np.arange(343 * 2, dtype=float).reshape(343, 2)  # 02_01 after its T-pose frame
    y = cmu.downsample(x)
    assert y.shape == (85, 2)
    assert_close(y[0], x[:4].mean(0))


def test_asf_names_map_onto_all_smpl_joints():
    asf = ["hip"] + [
        f"{s}{b}" for s in "lr" for b in ("hipjoint", "femur", "tibia", "foot", "toes")
    ]
    asf += ["lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head"]
    asf += [
        f"{s}{b}"
        for s in "lr"
        for b in ("clavicle", "humerus", "radius", "wrist", "hand", "fingers", "thumb")
    ]
    mix = cmu.smpl_mixing(asf)
    assert len(asf) == 31 and mix.shape == (NUM_JOINTS, 31)
    assert_close(mix.sum(1), 1.0, scale=1.0)


@needs_cmu
def test_cmu_frame_counts_and_asf_clip():
    rows = {r["file"]: r for r in cmu.read_manifest()}
    walk = cmu.load_cmu_joints("walk/02_01.bvh")
    assert walk.shape == ((int(rows["walk/02_01.bvh"]["frames"]) - 1) // 4, NUM_JOINTS, 3)
    jump = cmu.load_cmu_joints(rows["jump/16_01_cmunames.bvh"])  # no T-pose frame to drop
    assert jump.shape == (int(rows["jump/16_01_cmunames.bvh"]["frames"]) // 4, NUM_JOINTS, 3)
    # metres, Y up, standing: head well above the ankles
    assert 1.2 < np.mean(jump[:, 15, 1] - jump[:, 7, 1]) < 1.8


@needs_cmu
def test_real_clip_retargets(body):
    target = cmu.load_cmu_joints("walk/02_01.bvh")[:60]
    weights = np.array([cmu.JOINT_WEIGHTS.get(n, 1.0) for n in SMPL_JOINT_NAMES])
    pose, _, transl, report = retarget(target, body, weights=weights, config=FAST, progress=False)
    assert pose.shape == (60, 72) and transl.shape == (60, 3)
    assert_near(
        report["mean_mm"],
        0.0,
        atol=30.0,
        err_msg=str(report),
        why="CMU joints are not SMPL's: mean joint error (mm) of a real clip's fit",
    )


def test_added_clip_reads_and_retargets_from_the_package_alone(body, tmp_path, monkeypatch):
    # walk/07_12 came with the 25 clips added after the first release; its copy ships in
    # the package, so this runs on a machine without the shared clip folder
    monkeypatch.setenv("ACTIONKIT_CMU_DIR", str(tmp_path))  # an empty folder: the package only
    motion = cmu.read_bvh(cmu.sample_bvh("walk/07_12.bvh"))
    assert len(motion.joint_names) == 31 and motion.num_frames == 264
    target = cmu.load_cmu_joints("walk/07_12.bvh")  # T-pose frame dropped, 120 -> 30 fps
    assert target.shape == ((264 - 1) // 4, NUM_JOINTS, 3)
    weights = np.array([cmu.JOINT_WEIGHTS.get(n, 1.0) for n in SMPL_JOINT_NAMES])
    pose, _, transl, report = retarget(target[:40], body, weights=weights, config=FAST,
                                       progress=False)  # fmt: skip
    assert pose.shape == (40, 72) and np.isfinite(pose).all() and np.isfinite(transl).all()
    assert_near(report["mean_mm"], 0.0, atol=30.0, err_msg=str(report),
                why="CMU joints are not SMPL's: mean joint error (mm) of an added clip's fit")


@pytest.mark.skipif(not HAVE_PACKAGE, reason="run `actionkit build-cmu` first")
def test_packaged_dataset():
    clips = cmu.load_cmu_clips()
    manifest = cmu.load_manifest()
    assert len(clips) == len(manifest["clips"]) and len({c.action for c in clips}) == 8
    if HAVE_CMU:  # every clip of the shared folder is packaged, in its manifest's order
        assert [e["file"] for e in manifest["clips"]] == [r["file"] for r in cmu.read_manifest()]
    for clip, entry in zip(clips, manifest["clips"]):
        assert clip.name == entry["name"] and clip.fps == 30 and clip.num_frames == entry["frames"]
        assert clip.pose.dtype == np.float32 and np.all(np.isfinite(clip.pose))
        assert set(entry["per_joint_mean_mm"]) == set(SMPL_JOINT_NAMES)
        assert_near(
            entry["mean_mm"],
            0.0,
            atol=30.0,
            err_msg=entry["file"],
            why="CMU joints are not SMPL's: mean joint error (mm) of the packaged fits",
        )
        assert len(entry["sha256"]) == 64
    # one shape per subject
    by_subject = {}
    for clip in clips:
        by_subject.setdefault(clip.subject, []).append(clip.betas)
    for betas in by_subject.values():
        np.testing.assert_array_equal(betas[0], betas[-1])
    assert "mocap.cs.cmu.edu" in (cmu.DATA_DIR / "LICENSE_PROVENANCE.md").read_text()


# --- watching a fit and scoring any fit (notebook 02 runs one live) ---------------------------

WATCH = RetargetConfig(root_steps=10, steps=20, chunk=10, min_bucket=16)


@pytest.fixture(scope="module")
def watched_fit(body):
    t = jnp.linspace(0.0, 1.0, 12)[:, None]
    pose = jnp.zeros((12, 72)).at[:, 3 * 4].set(0.5 * t[:, 0]).at[:, 3 * 19 + 1].set(0.6)
    transl = jnp.concatenate([t, 0.9 + 0.0 * t, 0.0 * t], axis=1)
    target = np.asarray(smpl_forward(body, pose, jnp.zeros(10), transl).joints)
    calls = []
    fit = retarget(target, body, config=WATCH, progress=False,
                   callback=lambda **kw: calls.append(kw))  # fmt: skip
    return target, fit, calls


def test_callback_sees_every_chunk_and_the_terms_add_up(watched_fit):
    _, (_, _, _, report), calls = watched_fit
    assert [(c["stage"], c["step"]) for c in calls] == [(2, 10), (3, 10), (3, 20)]
    weights = WATCH.term_weights()
    for c in calls:
        assert set(c["terms"]) == set(weights)
        total = sum(weights[k] * v for k, v in c["terms"].items())
        assert_close(total, c["loss"], scale=c["loss"], ulps=64, dtype=np.float32)  # six terms
    assert calls[-1]["loss"] == report["final_loss"] and calls[-1]["terms"] == report["terms"]


def test_evaluate_fit_scores_a_fit_as_retarget_does(watched_fit, body):
    target, (pose, betas, transl, report), _ = watched_fit
    scored = retarget_module.evaluate_fit(target, pose, betas, transl, body, config=WATCH)
    why = "the fit's parameters come back as float32, the pose as canonical axis-angle"
    assert_near(scored["loss"], report["final_loss"], atol=1e-3 * report["final_loss"], why=why)
    assert_near(scored["mean_mm"], report["mean_mm"], atol=0.01, why=why)
    assert set(scored["terms"]) == set(WATCH.term_weights())


def test_evaluate_fit_unwraps_a_root_that_turns_past_pi(body):
    turn = np.linspace(0.0, 3 * np.pi, 16)  # one and a half turns about y
    continuous = np.zeros((16, 72))
    continuous[:, 1] = turn
    canonical = retarget_module.canonical_axis_angle(continuous.reshape(16, 24, 3)).reshape(16, 72)
    assert np.abs(np.diff(canonical[:, 1])).max() > np.pi  # stored poses jump by 2 pi
    transl = np.zeros((16, 3))
    target = np.asarray(smpl_forward(body, jnp.asarray(continuous, jnp.float32), jnp.zeros(10),
                                     jnp.asarray(transl, jnp.float32)).joints)  # fmt: skip
    a = retarget_module.evaluate_fit(target, continuous, np.zeros(10), transl, body)
    b = retarget_module.evaluate_fit(target, canonical, np.zeros(10), transl, body)
    assert_near(b["terms"]["smooth"], a["terms"]["smooth"], atol=1e-4,
                why="the same rotations, made continuous again (float32 round trip)")  # fmt: skip
