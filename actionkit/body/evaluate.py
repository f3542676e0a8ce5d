"""Measurements of a finished body model: how its skinning behaves, what its shapes span.

Nothing here changes a model; every function measures one (the kit's packaged body,
:func:`actionkit.body.makehuman.build.load_body`, or any SMPL-format model) and
returns plain arrays and dicts. Taught in ``notebooks/01_build_smpl.ipynb``.

- :func:`skinnings` skins poses three ways: plain LBS, LBS with the model's pose
  correctives (what :func:`~actionkit.body.smpl.smpl_forward` does) and dual-quaternion
  skinning (DQS, the correctives' target);
- :func:`skinning_errors` gives each method's distance to DQS per body region as a
  95th percentile and a maximum over poses x vertices (a mean is mostly the many
  vertices that one joint moves rigidly, which every method gets right), on poses
  such as :func:`heldout_poses`, the ones the packaged correctives were scored on;
- :func:`swing_twist` splits a joint rotation into its twist about the bone and the
  swing that tilts the bone; :func:`twist_pose` and :func:`bend_pose` pose one joint;
- :func:`twist_sweep` measures the candy wrapper: the cross-section radius around a
  twisted joint (each vertex's :func:`distance_to_line` from the bone), per method;
  :func:`bend_bulge` measures how far the skin around a bent joint moves off the bone;
- :func:`shape_component_sizes`: height and arm span of each shape component at
  -sigma and +sigma.

Units: metres in; every reported distance names its unit in its key (``_mm``,
``_cm``). Axes as everywhere in the kit: Y up, the body faces +Z, T-pose rest.
Shapes: ``N`` points or poses, ``V`` vertices, ``J = 24`` joints, ``A`` angles,
``B`` bins along a bone, ``S`` shape components.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .fitting import REGIONS, sample_poses
from .kinematics import forward_kinematics
from .rotations import axis_angle_to_matrix
from .skeleton import NUM_JOINTS, SMPL_JOINT_NAMES
from .skinning import dual_quaternion_skinning
from .smpl import (
    SMPLModel,
    linear_blend_skinning,
    pose_blend,
    pose_features,
    regress_joints,
    shape_blend,
    skinning_transforms,
)

METHODS = ("lbs", "corrected", "dqs")  # plain LBS, LBS + pose correctives, DQS
METHOD_LABELS = {"lbs": "LBS", "corrected": "LBS + pose correctives", "dqs": "DQS"}


def _joint_index(joint) -> int:
    """A joint given by SMPL name or index, as an index in ``1..23`` (never the root)."""
    if isinstance(joint, str):
        if joint not in SMPL_JOINT_NAMES:
            raise ValueError(f"joint: expected one of SMPL's joint names, got {joint!r}")
        joint = SMPL_JOINT_NAMES.index(joint)
    if not isinstance(joint, (int, np.integer)) or not 1 <= joint < NUM_JOINTS:
        raise ValueError(
            f"joint: expected an SMPL joint name or an index in [1, {NUM_JOINTS}), got {joint!r}"
        )
    return int(joint)


# --- three skinnings of the same pose -----------------------------------------------


@jax.jit
def _skin(model: SMPLModel, poses):
    lead = poses.shape[:-1]
    rotations = axis_angle_to_matrix(poses.reshape(lead + (model.num_joints, 3)))
    rest = regress_joints(model.J_regressor, model.v_template)  # [J, 3]
    rest = jnp.broadcast_to(rest, lead + rest.shape)
    G = forward_kinematics(rotations, rest, model.parents)  # [..., J, 4, 4]
    A = skinning_transforms(G, rest)  # [..., J, 3, 4]
    verts = jnp.broadcast_to(model.v_template, lead + model.v_template.shape)
    corrected = verts + pose_blend(model.posedirs, pose_features(rotations))
    return {
        "lbs": linear_blend_skinning(model.weights, A, verts),
        "corrected": linear_blend_skinning(model.weights, A, corrected),
        "dqs": dual_quaternion_skinning(model.weights, A, verts),
        "joints": G[..., :3, 3],
    }


def skinnings(model: SMPLModel, poses) -> dict[str, np.ndarray]:
    """The template posed by three skinnings with the same joint transforms.

    Args:
      model: an SMPL-format model (its ``posedirs`` are the correctives).
      poses: ``[..., 72]`` axis-angle poses.
    Returns:
      ``{"lbs", "corrected", "dqs": [..., V, 3], "joints": [..., 24, 3]}`` as float64
      NumPy arrays: plain LBS (correctives left out), LBS + pose correctives (equal to
      ``smpl_forward(model, poses).vertices``) and dual-quaternion skinning of the
      template, and the posed joints (the same for all three).
    """
    if not isinstance(model, SMPLModel):
        raise TypeError(f"model: expected an SMPLModel, got {type(model).__name__}")
    poses = jnp.asarray(poses, model.dtype)
    if poses.ndim < 1 or poses.shape[-1] != 3 * model.num_joints:
        raise ValueError(f"poses: expected shape [..., {3 * model.num_joints}], got {poses.shape}")
    return {k: np.asarray(v, np.float64) for k, v in _skin(model, poses).items()}


# --- errors per region on many poses --------------------------------------------------


def heldout_poses(config=None) -> np.ndarray:
    """``[N, 72]`` the poses the packaged pose correctives were *scored* on, never fitted to.

    Replays the build's draw (:func:`~actionkit.body.makehuman.build.build_body` with
    ``config``, default the ``"default"`` preset): its pose key, ``num_pose_samples``
    poses from :func:`~actionkit.body.fitting.sample_poses` at the fit's default scale,
    and the fit's last 20 % held out (``fit_pose_blend_shapes(holdout=0.2)``). A test
    checks that errors on these reproduce the means in the build report.
    """
    from .makehuman.build import PRESETS

    config = PRESETS["default"] if config is None else config
    _, _, k_pose = jax.random.split(jax.random.key(config.seed), 3)
    num = int(config.num_pose_samples)
    poses = np.asarray(sample_poses(k_pose, num, 0.5))
    return poses[num - int(round(0.2 * num)) :]


def region_vertices(model: SMPLModel, regions: Mapping[str, Sequence[str]] = REGIONS):
    """``{region: vertex indices}``: vertices whose dominant joint (largest weight) is
    one of the region's joints (:data:`~actionkit.body.fitting.REGIONS` by default),
    so regions never overlap; ``"body"``, every vertex, comes first."""
    dominant = np.argmax(np.asarray(model.weights), axis=1)
    out = {"body": np.arange(model.num_vertices)}
    for name, joints in regions.items():
        out[name] = np.flatnonzero(np.isin(dominant, [_joint_index(j) for j in joints]))
    return out


def _stats(dist_mm: np.ndarray) -> dict[str, float]:
    if dist_mm.size == 0:
        return {"mean_mm": float("nan"), "p95_mm": float("nan"), "max_mm": float("nan")}
    return {
        "mean_mm": float(dist_mm.mean()),
        "p95_mm": float(np.percentile(dist_mm, 95)),
        "max_mm": float(dist_mm.max()),
    }


def skinning_errors(
    model: SMPLModel, poses, *, regions: Mapping[str, Sequence[str]] = REGIONS, batch: int = 100
) -> dict[str, dict[str, dict[str, float]]]:
    """How far plain LBS and LBS + correctives land from DQS, per region.

    Args:
      model: an SMPL-format model.
      poses: ``[N, 72]`` poses (e.g. :func:`heldout_poses`).
      regions: region name -> joint names (see :func:`region_vertices`).
      batch: poses per jitted step (the last batch is padded with rest poses).
    Returns:
      ``{"lbs" | "corrected": {region: {"mean_mm", "p95_mm", "max_mm"}}}``, statistics
      of the distance to DQS over all ``N`` poses x the region's vertices, for the
      whole ``"body"`` and each region; plus ``{"num_vertices": {region: count},
      "num_poses": N}``.
    """
    poses = np.asarray(poses, np.float32)
    if poses.ndim != 2 or poses.shape[1] != 3 * model.num_joints:
        raise ValueError(f"poses: expected shape [N, {3 * model.num_joints}], got {poses.shape}")
    if len(poses) == 0:
        raise ValueError("poses: expected at least one pose, got none")
    if not isinstance(batch, (int, np.integer)) or batch < 1:
        raise ValueError(f"batch: expected a positive int, got {batch!r}")
    dist = {"lbs": [], "corrected": []}
    for lo in range(0, len(poses), batch):
        chunk = poses[lo : lo + batch]
        padded = np.concatenate([chunk, np.zeros((batch - len(chunk), chunk.shape[1]), np.float32)])
        out = _skin(model, jnp.asarray(padded, model.dtype))
        for k in dist:  # [B, V] distances in mm
            d = jnp.linalg.norm(out[k] - out["dqs"], axis=-1)[: len(chunk)]
            dist[k].append(np.asarray(d, np.float64) * 1e3)
    verts = region_vertices(model, regions)
    report: dict = {}
    for k, parts in dist.items():
        d = np.concatenate(parts)  # [N, V]
        report[k] = {name: _stats(d[:, idx]) for name, idx in verts.items()}
    report["num_vertices"] = {name: int(len(idx)) for name, idx in verts.items()}
    report["num_poses"] = int(len(poses))
    return report


# --- one joint: twist, swing, bend ----------------------------------------------------


def swing_twist(rotvec, axis):
    """Split rotations into a twist about ``axis`` and a swing: ``R = R_swing @ R_twist``.

    The twist turns about the bone itself (it leaves the bone where it is); the swing
    then tilts the bone, about an axis perpendicular to it. With the rotation's unit
    quaternion ``(w, v)``, the twist is ``(w, (v . a) a)`` normalised and the swing is
    what is left, ``q conj(q_twist)``. NumPy, float64 (an analysis tool, not a model op).

    Args:
      rotvec: ``[..., 3]`` axis-angle rotations (radians).
      axis: ``[..., 3]`` the bone's direction (normalised here).
    Returns:
      ``(swing [..., 3] axis-angle, twist [...] signed angle in radians about axis,
      in [-pi, pi])``. A half turn about an axis perpendicular to the bone has no
      defined twist; it is reported as a pure swing.
    """
    rotvec = np.asarray(rotvec, np.float64)
    axis = np.asarray(axis, np.float64)
    if rotvec.shape[-1:] != (3,) or axis.shape[-1:] != (3,):
        raise ValueError(
            f"rotvec, axis: expected shapes [..., 3], got {rotvec.shape} and {axis.shape}"
        )
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(norm == 0) or not np.all(np.isfinite(norm)):
        raise ValueError("axis: expected a finite, non-zero direction")
    a = axis / norm
    # the rotation's quaternion (w, v) = (cos(t/2), sin(t/2) n), with w >= 0 (t <= pi)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    angle = np.remainder(angle + np.pi, 2 * np.pi) - np.pi  # same rotation, |t| <= pi
    n = rotvec / np.where(angle == 0, 1.0, np.linalg.norm(rotvec, axis=-1, keepdims=True))
    w, v = np.cos(0.5 * angle), np.sin(0.5 * angle) * n
    v = np.where(w < 0, -v, v)
    w = np.abs(w)
    along = np.sum(v * a, axis=-1, keepdims=True)
    size = np.hypot(w, along)
    undefined = size < 1e-12  # a half turn about an axis perpendicular to the bone
    t_w = np.where(undefined, 1.0, w / np.where(undefined, 1.0, size))
    t_v = np.where(undefined, 0.0, along / np.where(undefined, 1.0, size)) * a
    twist = 2.0 * np.arctan2(np.sum(t_v * a, axis=-1), t_w[..., 0])
    # swing = q * conj(twist): Hamilton product with (t_w, -t_v)
    s_w = w * t_w + np.sum(v * t_v, axis=-1, keepdims=True)
    s_v = t_w * v - w * t_v - np.cross(v, t_v)
    s_norm = np.linalg.norm(s_v, axis=-1, keepdims=True)
    s_angle = 2.0 * np.arctan2(s_norm, s_w)
    swing = s_v * np.where(s_norm > 0, s_angle / np.where(s_norm > 0, s_norm, 1.0), 2.0)
    return swing, twist


def bone_axis(model: SMPLModel, joint) -> tuple[np.ndarray, np.ndarray]:
    """``(origin [3], direction [3])``: ``joint``'s rest position and the unit direction
    to its only child (elbow -> wrist), from the model's regressed template joints."""
    j = _joint_index(joint)
    children = [c for c, p in enumerate(model.parents) if p == j]
    if len(children) != 1:
        raise ValueError(
            f"joint: {SMPL_JOINT_NAMES[j]} has {len(children)} children, so no single bone "
            "runs from it; pick a joint with one child (e.g. left_elbow)"
        )
    rest = np.asarray(regress_joints(model.J_regressor, model.v_template), np.float64)
    d = rest[children[0]] - rest[j]
    return rest[j], d / np.linalg.norm(d)


def twist_pose(model: SMPLModel, joint, angle: float) -> np.ndarray:
    """``[72]`` a pose that only twists ``joint``'s bone about itself by ``angle`` radians.

    Every other joint stays at rest, so the joint's local frame is the rest frame and
    the rotation vector is ``angle`` times the bone's direction (:func:`bone_axis`).
    """
    _, direction = bone_axis(model, joint)
    pose = np.zeros((NUM_JOINTS, 3))
    pose[_joint_index(joint)] = float(angle) * direction
    return pose.reshape(-1).astype(np.float32)


def bend_pose(joint, angle: float, axis=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``[72]`` a pose that only turns ``joint`` by ``angle`` radians about ``axis``
    (rest frame; about +Z the T-posed left forearm folds up)."""
    axis = np.asarray(axis, np.float64)
    if axis.shape != (3,) or not np.linalg.norm(axis) > 0:
        raise ValueError(f"axis: expected a non-zero [3] direction, got {axis!r}")
    pose = np.zeros((NUM_JOINTS, 3))
    pose[_joint_index(joint)] = float(angle) * axis / np.linalg.norm(axis)
    return pose.reshape(-1).astype(np.float32)


# --- the candy wrapper, measured --------------------------------------------------------


def distance_to_line(points, start, end) -> np.ndarray:
    """``[N, 3], [3], [3] -> [N]``: each point's distance to the line through ``start``
    and ``end`` (the whole line, past both ends): a limb's cross-section radius when
    the line is its bone. The part of ``p - start`` along the unit direction ``u``
    is removed and the rest measured: ``|(p - s) - ((p - s) . u) u|``."""
    points = np.asarray(points, np.float64)
    start = np.asarray(start, np.float64)
    end = np.asarray(end, np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or start.shape != (3,) or end.shape != (3,):
        raise ValueError(
            f"expected points [N, 3], start [3], end [3], got {points.shape}, "
            f"{start.shape}, {end.shape}"
        )
    u = end - start
    length = np.linalg.norm(u)
    if not length > 0:
        raise ValueError("start and end: expected two different points")
    u = u / length
    d = points - start
    return np.linalg.norm(d - (d @ u)[:, None] * u, axis=1)


@dataclasses.dataclass(frozen=True)
class TwistSweep:
    """Cross-section radius around a twisted joint, per skinning method and angle.

    Attributes:
      joint: the twisted joint's name.
      angles_deg: ``[A]`` twist angles.
      centres_cm: ``[B]`` bin centres along the bone, cm from the joint (negative:
        towards the parent, e.g. the upper arm).
      rest_mm: ``[B]`` mean radius of each bin's vertices in the rest pose.
      radius_mm: ``{method: [A, B]}`` the same, posed (``"lbs"``, ``"corrected"``,
        ``"dqs"``).
      vertices: ``[n]`` the measured vertices (the limb around the joint).
      vertex_rest_mm: ``[n]`` their rest radius; ``vertex_radius_mm``: ``{method:
        [A, n]}`` posed.
    """

    joint: str
    angles_deg: np.ndarray
    centres_cm: np.ndarray
    rest_mm: np.ndarray
    radius_mm: dict[str, np.ndarray]
    vertices: np.ndarray
    vertex_rest_mm: np.ndarray
    vertex_radius_mm: dict[str, np.ndarray]

    def narrowest(self, method: str) -> tuple[np.ndarray, np.ndarray]:
        """``([A] smallest radius / rest radius over the bins, [A] where, cm)``."""
        ratio = self.radius_mm[method] / self.rest_mm[None, :]
        k = np.nanargmin(ratio, axis=1)
        return ratio[np.arange(len(k)), k], self.centres_cm[k]


def twist_sweep(
    model: SMPLModel,
    angles_deg: Sequence[float] = (90.0, 135.0, 180.0),
    *,
    joint="left_elbow",
    span: tuple[float, float] = (-0.12, 0.22),
    bin_width: float = 0.01,
    distance: Callable = distance_to_line,
) -> TwistSweep:
    """Twist ``joint``'s bone about itself and measure the limb's radius along it.

    The measured vertices are those whose dominant joint is ``joint``, its parent or
    its child, lying between ``span[0]`` and ``span[1]`` metres along the bone from the
    joint (in the rest pose; for the left elbow: the end of the upper arm, the elbow
    and the forearm up to the wrist). Each one's radius is its ``distance`` to the
    bone's line (joint to child, posed: a twist leaves that line in place), and the
    radii are averaged in bins of ``bin_width`` metres along the bone.

    Args:
      model: an SMPL-format model.
      angles_deg: twist angles in degrees.
      joint: a joint with one child (see :func:`bone_axis`).
      span, bin_width: where to measure and the bins, in metres.
      distance: ``(points [N, 3], start [3], end [3]) -> [N]``, default
        :func:`distance_to_line` (the notebook passes the student's version).
    """
    j = _joint_index(joint)
    origin, direction = bone_axis(model, j)
    child = next(c for c, p in enumerate(model.parents) if p == j)
    if not span[0] < span[1] or not bin_width > 0:
        raise ValueError(f"span, bin_width: expected span[0] < span[1] and bin_width > 0, "
                         f"got {span}, {bin_width}")  # fmt: skip
    template = np.asarray(model.v_template, np.float64)
    along = (template - origin) @ direction  # [V] metres along the bone, in the rest pose
    dominant = np.argmax(np.asarray(model.weights), axis=1)
    limb = np.isin(dominant, [model.parents[j], j, child])
    verts = np.flatnonzero(limb & (along >= span[0]) & (along < span[1]))
    if len(verts) == 0:
        raise ValueError(f"span: no vertices of the limb around {SMPL_JOINT_NAMES[j]} in {span}")
    edges = np.arange(span[0], span[1] + 0.5 * bin_width, bin_width)
    which = np.clip(np.digitize(along[verts], edges) - 1, 0, len(edges) - 2)

    def radius(points, start, end):
        r = np.asarray(distance(points, start, end), np.float64).reshape(-1)
        if r.shape != (len(points),):
            raise ValueError(f"distance: expected [{len(points)}] radii, got {r.shape}")
        return 1e3 * r

    def binned(r):  # [n] -> [B], NaN for an empty bin
        total = np.bincount(which, r, minlength=len(edges) - 1)
        count = np.bincount(which, minlength=len(edges) - 1)
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)

    rest = regress_joints(model.J_regressor, model.v_template)
    rest = np.asarray(rest, np.float64)
    vertex_rest = radius(template[verts], rest[j], rest[child])
    angles = np.asarray(angles_deg, np.float64).reshape(-1)
    poses = np.stack([twist_pose(model, j, np.radians(a)) for a in angles])
    out = skinnings(model, poses)
    per_vertex = {m: np.stack([radius(out[m][a, verts], out["joints"][a, j],
                                      out["joints"][a, child]) for a in range(len(angles))])
                  for m in METHODS}  # fmt: skip
    return TwistSweep(
        joint=SMPL_JOINT_NAMES[j],
        angles_deg=angles,
        centres_cm=100 * 0.5 * (edges[:-1] + edges[1:]),
        rest_mm=binned(vertex_rest),
        radius_mm={m: np.stack([binned(r) for r in per_vertex[m]]) for m in METHODS},
        vertices=verts,
        vertex_rest_mm=vertex_rest,
        vertex_radius_mm=per_vertex,
    )


def _segment_distance(points, a, b) -> np.ndarray:
    d = b - a
    t = np.clip((points - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def bend_bulge(
    model: SMPLModel,
    angles_deg: Sequence[float] = (60.0, 90.0, 120.0),
    *,
    joint="left_elbow",
    axis=(0.0, 0.0, 1.0),
    min_weight: float = 0.05,
) -> dict[str, dict[str, np.ndarray]]:
    """How far the skin around a bent joint moves off its bones, per method.

    ``joint`` turns by each angle about ``axis`` (:func:`bend_pose`). The measured
    vertices are the blend zone: weight above ``min_weight`` on both ``joint`` and its
    parent. For each, the distance to the posed bones (the two segments parent ->
    joint -> child) is compared with the same distance at rest: positive means the
    skin stands further off the bone than at rest (a bulge), negative that it sank
    towards it (LBS's collapse, or the inside of the bend pressing in).

    Returns:
      ``{method: {"out_mm": [A], "in_mm": [A]}}``: the largest outward and the largest
      inward move over the blend zone (``in_mm`` <= 0), and ``{"num_vertices": n}``.
    """
    j = _joint_index(joint)
    parent = model.parents[j]
    children = [c for c, p in enumerate(model.parents) if p == j]
    if len(children) != 1 or parent < 0:
        raise ValueError(f"joint: expected a joint with a parent and one child, got {joint!r}")
    child = children[0]
    w = np.asarray(model.weights)
    zone = np.flatnonzero((w[:, j] > min_weight) & (w[:, parent] > min_weight))
    if len(zone) == 0:
        raise ValueError(f"min_weight: no vertex is shared by {SMPL_JOINT_NAMES[j]} and its parent")
    chain = [parent, j, child]

    def off_bone(points, joints):
        return np.minimum(_segment_distance(points, joints[0], joints[1]),
                          _segment_distance(points, joints[1], joints[2]))  # fmt: skip

    rest_joints = np.asarray(regress_joints(model.J_regressor, model.v_template), np.float64)
    rest = off_bone(np.asarray(model.v_template, np.float64)[zone], rest_joints[chain])
    angles = np.asarray(angles_deg, np.float64).reshape(-1)
    out = skinnings(model, np.stack([bend_pose(j, np.radians(a), axis) for a in angles]))
    report: dict = {}
    for m in METHODS:
        moved = np.stack([off_bone(out[m][a, zone], out["joints"][a, chain]) - rest
                          for a in range(len(angles))])  # fmt: skip
        report[m] = {"out_mm": 1e3 * moved.max(1), "in_mm": 1e3 * moved.min(1)}
    report["num_vertices"] = int(len(zone))
    return report


# --- the shape space ---------------------------------------------------------------------


def shape_component_sizes(model: SMPLModel, sigma: float = 3.0) -> dict[str, np.ndarray]:
    """Height and arm span change of each shape component, in the T-pose.

    Height is the body's extent along Y, arm span its extent along X (fingertip to
    fingertip in the T-pose), both of the template with ``beta_k = -sigma`` and
    ``+sigma`` (all other betas 0), minus the template's own.

    Returns:
      ``{"height_cm": [S, 2], "arm_span_cm": [S, 2]}`` (columns: -sigma, +sigma) and
      ``{"template_height_cm", "template_arm_span_cm"}`` as floats.
    """
    s = model.num_betas
    betas = jnp.asarray(np.concatenate([-sigma * np.eye(s), sigma * np.eye(s)]), model.dtype)
    v = np.asarray(shape_blend(model.v_template, model.shapedirs, betas), np.float64)  # [2S, V, 3]
    template = np.asarray(model.v_template, np.float64)
    h0, s0 = np.ptp(template[:, 1]), np.ptp(template[:, 0])
    height = (np.ptp(v[..., 1], axis=-1) - h0).reshape(2, s).T
    span = (np.ptp(v[..., 0], axis=-1) - s0).reshape(2, s).T
    return {
        "height_cm": 100 * height,
        "arm_span_cm": 100 * span,
        "template_height_cm": float(100 * h0),
        "template_arm_span_cm": float(100 * s0),
    }


def statures(model: SMPLModel, betas) -> np.ndarray:
    """``[...]`` standing height in metres (extent along Y, T-pose) for ``betas [..., S']``."""
    betas = jnp.asarray(betas, model.dtype)
    v = shape_blend(model.v_template, model.shapedirs, betas)
    return np.asarray(jnp.max(v[..., 1], axis=-1) - jnp.min(v[..., 1], axis=-1), np.float64)


__all__ = [
    "METHODS",
    "METHOD_LABELS",
    "TwistSweep",
    "bend_bulge",
    "bend_pose",
    "bone_axis",
    "distance_to_line",
    "heldout_poses",
    "region_vertices",
    "shape_component_sizes",
    "skinning_errors",
    "skinnings",
    "statures",
    "swing_twist",
    "twist_pose",
    "twist_sweep",
]
