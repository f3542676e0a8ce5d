"""The CMU motion-capture clips, retargeted onto the kit's SMPL body.

Source: the BVH clips (60 in the shared folder) of the CMU Graphics Lab Motion Capture Database (see
``MANIFEST.csv`` and ``LICENSE_PROVENANCE.md`` in the CMU folder). Facts used
here: 120 fps (even where a header says 30), positions x 0.056444 = metres,
Y up, the subjects face +Z with left = +x like the kit body, and frame 0 of the
cgspeed files is a synthetic T-pose (skipped). Two files use the original CMU
ASF joint names; :data:`ASF_TO_CGSPEED` renames them.

Pipeline: BVH joints -> 24 SMPL joint targets (:data:`SMPL_TARGETS`) -> 30 fps
(mean of 4-frame blocks: a box low-pass, then every 4th sample) ->
:func:`~actionkit.motion.retarget.retarget`, one shape per CMU subject fitted
jointly on all of that subject's clips -> :class:`MotionClip` s.

Taught in ``notebooks/02_motion_data.ipynb``.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np

from .._io import atomic_open
from ..body.skeleton import NUM_JOINTS, SMPL_JOINT_NAMES
from ..paths import DATA_DIR as PACKAGE_DATA
from ..paths import REPO_ROOT
from .bvh import bvh_positions, read_bvh
from .clip import MotionClip, save_clips
from .retarget import RetargetConfig, joint_model, posed_joints, retarget

DATA_DIR = PACKAGE_DATA / "cmu"
CLIPS_FILE = DATA_DIR / "cmu_clips.npz"
MANIFEST_FILE = DATA_DIR / "MANIFEST.json"
SCALE = 0.056444  # CMU length unit -> metres
SOURCE_FPS = 120
FPS = 30

# the original CMU ASF names (amc2bvh export) -> the cgspeed BVH names
ASF_TO_CGSPEED = {
    "hip": "Hips", "root": "Hips", "lowerback": "LowerBack", "upperback": "Spine",
    "thorax": "Spine1", "lowerneck": "Neck", "upperneck": "Neck1", "head": "Head",
}  # fmt: skip
for _s, _side in (("l", "Left"), ("r", "Right")):
    ASF_TO_CGSPEED.update({
        f"{_s}hipjoint": f"{_s.upper()}HipJoint", f"{_s}femur": f"{_side}UpLeg",
        f"{_s}tibia": f"{_side}Leg", f"{_s}foot": f"{_side}Foot", f"{_s}toes": f"{_side}ToeBase",
        f"{_s}clavicle": f"{_side}Shoulder", f"{_s}humerus": f"{_side}Arm",
        f"{_s}radius": f"{_side}ForeArm", f"{_s}wrist": f"{_side}Hand",
        f"{_s}hand": f"{_side}FingerBase", f"{_s}fingers": f"{_side}HandIndex1",
        f"{_s}thumb": f"{_s.upper()}Thumb",
    })  # fmt: skip

# SMPL joint -> the BVH joints whose mean position is its target. This starts
# from build.SMPL_FROM_CMU (the CMU bone whose head is the joint) but several
# CMU heads coincide in the BVH where the MakeHuman rig spreads them out
# (LowerBack = Hips, Neck = LeftShoulder = Spine1, FingerBase = Hand: zero
# OFFSETs), so those joints take the nearest distinct BVH point instead:
# the CMU root sits ~10 cm above the hip joints, where SMPL's spine1 is; the
# pelvis lies between root and hips; SMPL's neck is near Neck1; the hand near
# the index base.
SMPL_TARGETS: dict[str, tuple[str, ...]] = {
    "pelvis": ("Hips", "LeftUpLeg", "RightUpLeg"),
    "spine1": ("Hips",), "spine2": ("Spine",), "spine3": ("Spine1",),
    "neck": ("Neck1",), "head": ("Head",),
    "left_collar": ("LeftShoulder",), "right_collar": ("RightShoulder",),
    "left_hip": ("LeftUpLeg",), "right_hip": ("RightUpLeg",),
    "left_knee": ("LeftLeg",), "right_knee": ("RightLeg",),
    "left_ankle": ("LeftFoot",), "right_ankle": ("RightFoot",),
    "left_foot": ("LeftToeBase",), "right_foot": ("RightToeBase",),
    "left_shoulder": ("LeftArm",), "right_shoulder": ("RightArm",),
    "left_elbow": ("LeftForeArm",), "right_elbow": ("RightForeArm",),
    "left_wrist": ("LeftHand",), "right_wrist": ("RightHand",),
    "left_hand": ("LeftHandIndex1",), "right_hand": ("RightHandIndex1",),
}  # fmt: skip

# data weights: the CMU collar and spine points are where the two skeletons
# disagree most (the CMU torso is short), so they guide rather than dominate
JOINT_WEIGHTS = {
    "left_collar": 0.25,
    "right_collar": 0.25,
    "spine1": 0.5,
    "spine2": 0.5,
    "spine3": 0.5,
}
ACKNOWLEDGEMENT = ("The data used in this project was obtained from mocap.cs.cmu.edu. "
                   "The database was created with funding from NSF EIA-0196217.")  # fmt: skip


def cmu_dir(path=None) -> Path:
    """The folder of CMU BVH files: ``path``, else ``$ACTIONKIT_CMU_DIR``, else
    ``../shared/data/cmu`` beside the repository."""
    if path is not None:
        return Path(path)
    return Path(os.environ.get("ACTIONKIT_CMU_DIR", REPO_ROOT.parent / "shared" / "data" / "cmu"))


CMU_DIR = cmu_dir()
# a few clips ship with the kit (same licence), so notebook 02 runs on a machine that has
# only the repository: the clip's name in the CMU folder -> its file in data/cmu/bvh
SAMPLES = {
    "walk/02_01.bvh": "walk_02_01.bvh",  # a walk: the BVH walkthrough, the live retargeting
    "jump/02_04.bvh": "jump_02_04.bvh",  # a jump with a true 120 fps header
    "jump/16_01_cmunames.bvh": "jump_16_01_cmunames.bvh",  # ASF names, header says 30 fps
    "jump/16_02_cmunames.bvh": "jump_16_02_cmunames.bvh",
    "walk/07_12.bvh": "walk_07_12.bvh",  # a clip of the second release: its smoke test
}
SAMPLE_BVH = DATA_DIR / "bvh" / SAMPLES["walk/02_01.bvh"]


def sample_bvh(name: str) -> Path:
    """The packaged copy of CMU clip ``name`` (e.g. ``"jump/02_04.bvh"``, see :data:`SAMPLES`)."""
    if name not in SAMPLES:
        raise ValueError(f"name: expected one of {sorted(SAMPLES)}, got {name!r}")
    return DATA_DIR / "bvh" / SAMPLES[name]


def read_manifest(root=None) -> list[dict]:
    """Rows of ``MANIFEST.csv`` (all values strings), in file order."""
    with open(cmu_dir(root) / "MANIFEST.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def manifest_row(path, root=None) -> dict:
    """The manifest row of clip ``path`` (e.g. ``"jump/02_04.bvh"``): from the CMU folder's
    ``MANIFEST.csv``, or, where that folder is absent, from the packaged samples' own
    ``SAMPLES.csv`` (:data:`SAMPLES`). ``KeyError`` when neither lists it."""
    return _row(str(path), root)


def _row(path_row, root) -> dict:
    if isinstance(path_row, dict):
        return path_row
    rel = Path(path_row)
    rel = rel.relative_to(cmu_dir(root)) if rel.is_absolute() else rel
    folder = cmu_dir(root)
    if not (folder / "MANIFEST.csv").exists():
        if rel.as_posix() not in SAMPLES:
            raise FileNotFoundError(
                f"{rel.as_posix()}: not a packaged sample ({sorted(SAMPLES)}), and {folder} "
                "has no MANIFEST.csv (pass the CMU folder, or set ACTIONKIT_CMU_DIR)"
            )
        folder = DATA_DIR / "bvh"  # only the repository: the shipped samples' own rows
    with open(folder / ("MANIFEST.csv" if folder == cmu_dir(root) else "SAMPLES.csv"),
              newline="") as fh:  # fmt: skip
        for row in csv.DictReader(fh):
            if row["file"] == rel.as_posix():
                return row
    raise KeyError(f"{path_row}: not in {folder}")


def _clip_path(row, root) -> Path:
    """The BVH file of a manifest row: in the CMU folder, or the shipped sample copy."""
    path = cmu_dir(root) / row["file"]
    if not path.exists() and row["file"] in SAMPLES:
        return sample_bvh(row["file"])
    return path


def smpl_mixing(joint_names) -> np.ndarray:
    """``[24, B]`` matrix averaging BVH joints (any naming) into SMPL joint targets.

    Raises ``KeyError`` naming the SMPL joint whose BVH joint is missing.
    """
    names = [ASF_TO_CGSPEED.get(n, n) for n in joint_names]
    mix = np.zeros((NUM_JOINTS, len(names)))
    for j, smpl in enumerate(SMPL_JOINT_NAMES):
        for b in SMPL_TARGETS[smpl]:
            if b not in names:
                raise KeyError(f"{smpl}: BVH joint {b!r} not found in {sorted(names)}")
            mix[j, names.index(b)] = 1.0 / len(SMPL_TARGETS[smpl])
    return mix


def downsample(x, factor: int = SOURCE_FPS // FPS):
    """Mean of consecutive ``factor``-frame blocks: ``[T, ...] -> [T // factor, ...]``.

    A box low-pass then decimation, so 120 fps jitter does not alias into the
    30 fps clip; an incomplete last block is dropped.
    """
    x = np.asarray(x)
    n = len(x) // factor
    return x[: n * factor].reshape((n, factor) + x.shape[1:]).mean(axis=1)


def load_cmu_joints(path_row, root=None) -> np.ndarray:
    """SMPL joint targets of one clip: ``[T, 24, 3]`` metres, Y up, 30 fps.

    ``path_row`` is a manifest row or a path relative to the CMU folder. The
    cgspeed T-pose frame 0 is dropped where the manifest note says so; the true
    rate is 120 fps whatever the header says.
    """
    row = _row(path_row, root)
    motion = read_bvh(_clip_path(row, root))
    positions = bvh_positions(motion, scale=SCALE)  # [T, B, 3]
    if "frame 0 is a synthetic T-pose" in row.get("note", ""):
        positions = positions[1:]
    joints = np.einsum("jb,tbc->tjc", smpl_mixing(motion.joint_names), positions)
    return downsample(joints)


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def build_cmu_dataset(out=CLIPS_FILE, *, root=None, config: RetargetConfig = RetargetConfig(),  # noqa: B008 - frozen
                      progress: bool = True) -> list[MotionClip]:  # fmt: skip
    """Retarget every clip of the CMU manifest and write the packaged dataset.

    One shape per CMU subject: the subject's clips are fitted in one call
    (:func:`retarget` with ``segments``), so bone lengths agree across clips.
    Writes ``out`` (float32 clips), ``MANIFEST.json`` (per clip: source file,
    sha256, action, subject, frames, per-joint and overall errors in mm) and a
    copy of ``LICENSE_PROVENANCE.md`` beside it. Deterministic.
    """
    import jax

    from ..body.makehuman.build import load_body

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model = load_body()
    rows = read_manifest(root)
    weights = np.array([JOINT_WEIGHTS.get(n, 1.0) for n in SMPL_JOINT_NAMES])
    by_subject: dict[str, list[dict]] = {}
    for row in rows:
        by_subject.setdefault(row["subject"], []).append(row)

    fitted, entries, start = {}, {}, time.time()
    for s, (subject, subject_rows) in enumerate(
        sorted(by_subject.items(), key=lambda kv: int(kv[0]))
    ):
        targets = [load_cmu_joints(r, root) for r in subject_rows]
        segments = np.concatenate([np.full(len(t), i) for i, t in enumerate(targets)])
        pose, betas, transl, _ = retarget(
            np.concatenate(targets), model, key=jax.random.key(s), weights=weights,
            segments=segments, config=config, progress=progress)  # fmt: skip
        stops = np.cumsum([len(t) for t in targets])
        for r, t, a, b in zip(subject_rows, targets, stops - [len(t) for t in targets], stops):
            err = _errors(model, pose[a:b], betas, transl[a:b], t)
            fitted[r["file"]] = (pose[a:b], betas, transl[a:b], err)
        if progress:
            print(f"subject {subject}: {len(subject_rows)} clips, {len(segments)} frames, "
                  f"{time.time() - start:.0f} s")  # fmt: skip

    clips = []
    for row in rows:  # manifest order
        pose, betas, transl, err = fitted[row["file"]]
        name = "cmu/" + row["file"].removesuffix(".bvh")
        entry = {"file": row["file"], "name": name, "action": row["action"],
                 "cmu_description": row["cmu_description"], "subject": row["subject"],
                 "trial": row["trial"], "frames": len(pose), "fps": FPS,
                 "sha256": _sha256(cmu_dir(root) / row["file"]), **err}  # fmt: skip
        entries[row["file"]] = entry
        clips.append(MotionClip(
            name=name, action=row["action"], subject=f"cmu{int(row['subject']):02d}", fps=FPS,
            pose=pose, betas=betas, transl=transl,
            meta={"source": row["file"], "sha256": entry["sha256"],
                  "mean_error_mm": err["mean_mm"], "max_error_mm": err["max_mm"]},
        ))  # fmt: skip
    save_clips(clips, out)
    manifest = {
        "description": "CMU mocap clips retargeted onto the actionkit SMPL body "
                       "(actionkit.motion.cmu.build_cmu_dataset)",
        "fps": FPS, "joint_targets": {k: list(v) for k, v in SMPL_TARGETS.items()},
        "acknowledgement": ACKNOWLEDGEMENT, "clips": list(entries.values()),
    }  # fmt: skip
    with atomic_open(out.parent / MANIFEST_FILE.name, "w") as fh:
        json.dump(manifest, fh, indent=1)
    with atomic_open(out.parent / "LICENSE_PROVENANCE.md", "w") as fh:
        fh.write(licence_text(root))
    return clips


def licence_text(root=None) -> str:
    """The CMU licence and provenance, plus what this folder holds and the acknowledgement."""
    source = (cmu_dir(root) / "LICENSE_PROVENANCE.md").read_text()
    return (
        source + f"\n## 5. This folder\n`cmu_clips.npz` holds all {len(read_manifest(root))} "
        "clips above, retargeted "
        "onto the actionkit SMPL body (30 fps, one shape per subject) by "
        "`actionkit.motion.cmu.build_cmu_dataset`; errors per clip in `MANIFEST.json`.\n"
        f"{ACKNOWLEDGEMENT}\n"
        "\n## 6. The sample BVH files\nThese clips are unmodified copies, shipped so that "
        "notebook 02 runs without the full clip folder:\n"
        + "".join(
            f"- `bvh/{file}` is `{name}` (sha256 "
            f"{hashlib.sha256((DATA_DIR / 'bvh' / file).read_bytes()).hexdigest()})\n"
            for name, file in SAMPLES.items()
        )
    )


def _errors(model, pose, betas, transl, target) -> dict:
    """Joint errors in mm of a fitted clip against its targets (all 24 joints)."""
    import jax.numpy as jnp

    # joints only (no vertices): the same forward kinematics the fit used
    j0, dirs = joint_model(model)
    params = {"pose": jnp.asarray(pose).reshape(-1, NUM_JOINTS, 3), "betas": jnp.asarray(betas),
              "transl": jnp.asarray(transl)}  # fmt: skip
    joints = np.asarray(posed_joints(j0, dirs, params, tuple(model.parents)))
    err = np.linalg.norm(joints - target, axis=-1) * 1000.0  # [T, 24]
    return {
        "per_joint_mean_mm": {n: round(float(e), 2) for n, e in zip(SMPL_JOINT_NAMES, err.mean(0))},
        "per_joint_max_mm": {n: round(float(e), 2) for n, e in zip(SMPL_JOINT_NAMES, err.max(0))},
        "mean_mm": round(float(err.mean()), 2),
        "max_mm": round(float(err.max()), 2),
    }


def load_cmu_clips(path=CLIPS_FILE) -> list[MotionClip]:
    """The packaged retargeted CMU clips (built by :func:`build_cmu_dataset`)."""
    from .clip import load_clips

    if not Path(path).exists():
        raise FileNotFoundError(f"{path} is missing; run `actionkit build-cmu` to build it")
    return load_clips(path)


def load_manifest(path=MANIFEST_FILE) -> dict:
    """The packaged ``MANIFEST.json`` (per-clip sources and errors)."""
    return json.loads(Path(path).read_text())
