"""Build the kit's SMPL-format body model from the CC0 MakeHuman assets.

The steps, each a function below (taught in ``notebooks/01_build_smpl.ipynb``):

1. a population of adult bodies from MakeHuman's macro targets (gender, age,
   muscle, weight, height, proportions);
2. each body posed from MakeHuman's arms-down rest pose into a T-pose with its
   own rig (joint positions follow the body) and the rig's skinning weights;
3. the 31 CMU-named bones mapped onto SMPL's 24 joints (weights of merged bones
   summed);
4. decimation to ~6,890 vertices; every per-vertex quantity is carried over by
   barycentric interpolation on the full mesh;
5. template = mean body, shape space = PCA of the population (``beta ~ N(0, I)``);
6. a sparse non-negative joint regressor fitted so joints follow body shape;
7. pose blend shapes fitted so LBS plus correctives approaches dual-quaternion
   skinning on random poses.

Units and axes of the result: metres, Y up, the body faces +Z, T-pose.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax
import numpy as np

from ...paths import DATA_DIR
from ..skeleton import NUM_JOINTS, SMPL_JOINT_NAMES, SMPL_PARENTS
from . import assets, macro
from .assets import mesh_to_blender
from .rig import blender_to_mesh_metres, euler_xyz, pose_bones, skin_vertices

BODY_DIR = DATA_DIR / "body"
BODY_FILE = BODY_DIR / "actionkit_body.npz"
REPORT_FILE = BODY_DIR / "actionkit_body_report.json"

# SMPL joint -> (the CMU bone whose head is the joint, other bones merged into it).
# The hip bones (pelvis -> hip) only carry the pelvis; Neck1 is a second neck
# segment; SMPL's hand joint moves all fingers, thumb included.
SMPL_FROM_CMU: dict[str, tuple[str, tuple[str, ...]]] = {
    "pelvis": ("Hips", ("LHipJoint", "RHipJoint")),
    "left_hip": ("LeftUpLeg", ()),
    "right_hip": ("RightUpLeg", ()),
    "spine1": ("LowerBack", ()),
    "left_knee": ("LeftLeg", ()),
    "right_knee": ("RightLeg", ()),
    "spine2": ("Spine", ()),
    "left_ankle": ("LeftFoot", ()),
    "right_ankle": ("RightFoot", ()),
    "spine3": ("Spine1", ()),
    "left_foot": ("LeftToeBase", ()),
    "right_foot": ("RightToeBase", ()),
    "neck": ("Neck", ("Neck1",)),
    "left_collar": ("LeftShoulder", ()),
    "right_collar": ("RightShoulder", ()),
    "head": ("Head", ()),
    "left_shoulder": ("LeftArm", ()),
    "right_shoulder": ("RightArm", ()),
    "left_elbow": ("LeftForeArm", ()),
    "right_elbow": ("RightForeArm", ()),
    "left_wrist": ("LeftHand", ()),
    "right_wrist": ("RightHand", ()),
    "left_hand": ("LeftFingerBase", ("LeftHandFinger1", "LThumb")),
    "right_hand": ("RightFingerBase", ("RightHandFinger1", "RThumb")),
}


@dataclasses.dataclass(frozen=True)
class BuildConfig:
    """Sizes of the build. ``num_vertices=None`` keeps MakeHuman's full body mesh."""

    num_vertices: int | None = 6890
    num_shapes: int = 300  # population for the shape space and the regressor
    num_betas: int = 10
    num_pose_samples: int = 1500  # random poses for the pose blend shapes
    regressor_supports: tuple[int, ...] = (64, 256, 1024)  # candidates per joint, tried
    test_fraction: float = 0.2  # of the population, held out for the reported errors
    seed: int = 0


PRESETS = {
    "default": BuildConfig(),
    "full": BuildConfig(num_vertices=None),
    "test": BuildConfig(num_vertices=1500, num_shapes=60, num_pose_samples=300),
}


def bone_to_joint_matrix(bone_names) -> np.ndarray:
    """``[B, 24]`` 0/1 matrix summing each CMU bone's weights into its SMPL joint."""
    index = {b: i for i, b in enumerate(bone_names)}
    merge = np.zeros((len(bone_names), NUM_JOINTS))
    for j, name in enumerate(SMPL_JOINT_NAMES):
        primary, merged = SMPL_FROM_CMU[name]
        for b in (primary, *merged):
            merge[index[b], j] = 1.0
    missing = [b for b, i in index.items() if merge[i].sum() == 0]
    if missing:
        raise ValueError(f"bones not mapped to any SMPL joint: {missing}")
    return merge


def tpose_body(vertices, mesh, rig, weights, tpose):
    """Pose one MakeHuman body (mesh coordinates) into the T-pose.

    The rig is fitted to *this* body: bone heads and tails are its joint cubes.
    Returns ``(body vertices [Nb, 3], SMPL joints [24, 3])`` in metres, Y up.
    """
    bones = list(rig)
    blender = mesh_to_blender(vertices)
    where = assets.joint_positions(blender, mesh, rig)  # averages: any coordinates work
    heads = {b: where[rig[b].head.name] for b in bones}
    tails = {b: where[rig[b].tail.name] for b in bones}
    skins = pose_bones(
        bones,
        {b: rig[b].parent for b in bones},
        heads,
        tails,
        {b: rig[b].roll for b in bones},
        {b: euler_xyz(r) for b, r in tpose.items()},
    )
    posed = skin_vertices(blender[mesh.body_vertices], weights, np.stack([skins[b] for b in bones]))
    joints = np.stack(
        [skins[SMPL_FROM_CMU[n][0]][:3, :3] @ heads[SMPL_FROM_CMU[n][0]]
         + skins[SMPL_FROM_CMU[n][0]][:3, 3] for n in SMPL_JOINT_NAMES]
    )  # fmt: skip
    return blender_to_mesh_metres(posed), blender_to_mesh_metres(joints)


def triangulate(quads) -> np.ndarray:
    """Split quads ``[Q, 4]`` into triangles ``[2Q, 3]`` along the 0-2 diagonal."""
    quads = np.asarray(quads)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


@dataclasses.dataclass(frozen=True)
class Resampling:
    """Each new vertex as a barycentric point of a triangle of the full mesh.

    ``triangles [V, 3]`` full-mesh vertex indices, ``barycentric [V, 3]``;
    ``faces [F, 3]`` the new mesh's triangles. Applying it to any per-vertex
    array of the full mesh (positions, weights, shape offsets) is linear, so
    blend shapes and weights carry over consistently.
    """

    triangles: np.ndarray
    barycentric: np.ndarray
    faces: np.ndarray

    def apply(self, values):
        """``[..., N, C]`` on the full mesh -> ``[..., V, C]`` on the new one."""
        values = np.asarray(values)
        picked = values[..., self.triangles, :]  # [..., V, 3, C]
        return np.einsum("vk,...vkc->...vc", self.barycentric, picked)


def decimate(vertices, faces, num_vertices: int | None) -> Resampling:
    """Quadric decimation (fast-simplification) to about ``num_vertices`` vertices.

    The simplified vertices are projected back onto the full surface (trimesh)
    to get their barycentric coordinates. ``None`` keeps the mesh as it is.
    """
    import trimesh

    vertices = np.asarray(vertices, np.float64)
    faces = np.asarray(faces)
    if num_vertices is None or num_vertices >= len(vertices):
        eye = np.tile(np.eye(3)[:1], (len(vertices), 1))
        idx = np.repeat(np.arange(len(vertices))[:, None], 3, axis=1)
        return Resampling(idx, eye, faces.copy())
    import fast_simplification

    # a closed-ish surface has about twice as many faces as vertices
    new_v, new_f = fast_simplification.simplify(
        vertices, faces, target_count=2 * num_vertices, agg=7.0
    )
    full = trimesh.Trimesh(vertices, faces, process=False)
    closest, _, tri = trimesh.proximity.closest_point(full, new_v)
    bary = trimesh.triangles.points_to_barycentric(full.triangles[tri], closest)
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(1, keepdims=True)
    return Resampling(faces[tri], bary, np.asarray(new_f, np.int64))


def shape_space(bodies, num_betas: int):
    """PCA of ``[N, V, 3]`` bodies: mean ``[V, 3]``, shapedirs ``[V, 3, S]``, variance ratios.

    Components are scaled by their standard deviation, so ``beta ~ N(0, I)``
    draws bodies with the population's spread, as in SMPL.
    """
    n, v, _ = bodies.shape
    flat = bodies.reshape(n, -1)
    mean = flat.mean(0)
    centred = flat - mean
    # through the small N x N Gram matrix: same components as an SVD, N << 3V
    eigval, eigvec = np.linalg.eigh(centred @ centred.T)
    order = np.argsort(eigval)[::-1][: n - 1]  # centring leaves rank N - 1
    sing = np.sqrt(np.clip(eigval[order], 0.0, None))
    comps = (eigvec[:, order].T @ centred) / sing[:, None]
    std = sing / np.sqrt(n - 1)
    # fix each component's sign (arbitrary in any decomposition): largest entry positive
    signs = np.sign(comps[np.arange(len(comps)), np.abs(comps).argmax(1)])
    comps = comps * signs[:, None]
    dirs = (comps[:num_betas] * std[:num_betas, None]).T.reshape(v, 3, num_betas)
    ratio = sing**2 / np.sum(sing**2)
    return mean.reshape(v, 3), dirs, ratio


@dataclasses.dataclass(frozen=True)
class BuildResult:
    model: object  # SMPLModel
    report: dict


def build_body(config: BuildConfig = PRESETS["default"], *, progress: bool = True) -> BuildResult:
    """Run the whole build; deterministic for a given config (``config.seed``)."""
    from tqdm import tqdm

    from ..fitting import fit_pose_blend_shapes
    from ..smpl import SMPLModel

    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        timings[name] = round(now - clock, 2)
        clock = now

    k_pop, k_reg, k_pose = jax.random.split(jax.random.key(config.seed), 3)
    mesh = assets.load_base_mesh()
    rig = assets.load_rig()
    bone_names, weights = assets.load_weights(mesh)
    tpose = assets.load_tpose()
    bones = list(rig)
    weights = weights[np.asarray(mesh.body_vertices)][:, [bone_names.index(b) for b in bones]]

    # 1-2. the population, each body T-posed by its own rig
    people = macro.sample_adults(k_pop, config.num_shapes)
    bodies, joints = [], []
    for params in tqdm(people, desc="T-posing the population", disable=not progress):
        verts = macro.shape_vertices(params)
        b, j = tpose_body(verts, mesh, rig, weights, tpose)
        bodies.append(b)
        joints.append(j)
    bodies, joints = np.stack(bodies), np.stack(joints)  # [N, Nb, 3], [N, 24, 3]
    lap("population")

    # 3-4. SMPL's joints, and decimation of the mean body
    local = np.full(len(mesh.vertices), -1)
    local[np.asarray(mesh.body_vertices)] = np.arange(len(mesh.body_vertices))
    full_faces = local[triangulate(mesh.body_quads)]
    resample = decimate(bodies.mean(0), full_faces, config.num_vertices)
    bodies = resample.apply(bodies)
    skin = resample.apply(weights @ bone_to_joint_matrix(bones))
    skin = np.where(skin < 1e-6, 0.0, skin)
    skin /= skin.sum(1, keepdims=True)
    lap("decimation")

    # 5. template and shape space
    template, shapedirs, variance = shape_space(bodies, config.num_betas)
    lap("shape space")

    # 6. joint regressor: support picked on a validation split of the fitting
    # bodies, errors reported on held-out test bodies never used for either
    regressor, reg_report = fit_regressor(bodies, joints, config, k_reg)
    lap("joint regressor")

    parents = np.array([2**32 - 1] + list(SMPL_PARENTS[1:]))
    arrays = {
        "v_template": template,
        "shapedirs": shapedirs,
        "posedirs": np.zeros(template.shape + (9 * (NUM_JOINTS - 1),)),
        "J_regressor": regressor,
        "weights": skin,
        "kintree_table": np.stack([parents, np.arange(NUM_JOINTS)]),
        "f": resample.faces,
    }
    # 7. pose blend shapes against dual-quaternion skinning
    posedirs, pose_report = fit_pose_blend_shapes(
        SMPLModel.from_arrays(arrays), k_pose, num_poses=config.num_pose_samples
    )
    arrays["posedirs"] = np.asarray(posedirs, np.float64)
    lap("pose blend shapes")

    model = SMPLModel.from_arrays(arrays)
    report = {
        "config": dataclasses.asdict(config),
        "num_vertices": int(model.num_vertices),
        "num_faces": int(len(resample.faces)),
        "shape_space": {
            "explained_variance": [float(r) for r in variance[: config.num_betas]],
            "explained_total": float(variance[: config.num_betas].sum()),
        },
        "joint_regressor": _plain(reg_report),
        "pose_blend_shapes": _plain(pose_report),
        "timings_s": timings,
    }
    return BuildResult(model, report)


def fit_regressor(bodies, joints, config: BuildConfig, key):
    """Fit the joint regressor; return it and a report with held-out test errors (mm)."""
    from ..fitting import fit_joint_regressor

    n = len(bodies)
    k_split, k_val = jax.random.split(key)
    order = np.asarray(jax.random.permutation(k_split, n))
    num_test = max(1, int(round(config.test_fraction * n)))
    test, fit = order[:num_test], order[num_test:]
    validation = {}
    for support in config.regressor_supports:
        _, rep = fit_joint_regressor(
            bodies[fit], joints[fit], support=support, holdout=0.25, key=k_val
        )
        validation[support] = rep["holdout_mean_mm"]
    best = min(validation, key=validation.get)
    regressor, rep = fit_joint_regressor(bodies[fit], joints[fit], support=best, holdout=0.0)
    err = 1000 * np.linalg.norm(
        np.einsum("jv,nvc->njc", regressor, bodies[test]) - joints[test], axis=-1
    )
    return regressor, {
        "support": int(best),
        "validation_mean_mm": {str(k): float(v) for k, v in validation.items()},
        "num_fit": int(len(fit)),
        "num_test": int(num_test),
        "test_mean_mm": float(err.mean()),
        "test_max_mm": float(err.max()),
        "test_joint_mean_mm": dict(zip(SMPL_JOINT_NAMES, err.mean(0).round(2).tolist())),
        "test_joint_max_mm": dict(zip(SMPL_JOINT_NAMES, err.max(0).round(2).tolist())),
        "nonzeros_per_joint": dict(zip(SMPL_JOINT_NAMES, (regressor > 0).sum(1).tolist())),
        "train_mean_mm": float(rep["train_mean_mm"]),
    }


def _plain(obj):
    """A report as JSON-able Python values."""
    if dataclasses.is_dataclass(obj):
        obj = dataclasses.asdict(obj)
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def write_body(result: BuildResult, path=BODY_FILE) -> Path:
    """Save the model (SMPL layout) and its build report beside it, atomically."""
    from ..._io import atomic_open
    from ..smpl_io import save_model

    path = Path(path)
    save_model(result.model, path)
    with atomic_open(path.with_name(path.stem + "_report.json")) as fh:
        json.dump(result.report, fh, indent=2)
        fh.write("\n")
    return path


def compare_with_packaged(model, path=BODY_FILE) -> dict[str, float]:
    """Largest absolute difference per array between ``model`` and the file at ``path``."""
    from ..smpl_io import load_model

    shipped = load_model(path, dtype=model.dtype).to_arrays()
    mine = model.to_arrays()
    return {
        k: float(np.max(np.abs(mine[k].astype(np.float64) - shipped[k].astype(np.float64))))
        if mine[k].shape == shipped[k].shape
        else float("inf")
        for k in mine
    }


def load_body(dtype=None):
    """The kit's packaged body model (an :class:`~actionkit.body.smpl.SMPLModel`).

    Built by ``actionkit build-body`` from the CC0 MakeHuman assets; metres,
    Y up, facing +Z, T-pose, 24 SMPL joints, 10 shape components.
    """
    import jax.numpy as jnp

    from ..smpl_io import load_model

    if not BODY_FILE.exists():
        raise FileNotFoundError(f"{BODY_FILE} is missing; run `actionkit build-body` to build it")
    return load_model(BODY_FILE, dtype=jnp.float32 if dtype is None else dtype)


def load_report(path=BODY_FILE) -> dict:
    """The build report stored beside the body file (errors, variances, timings)."""
    return json.loads(Path(path).with_name(Path(path).stem + "_report.json").read_text())
