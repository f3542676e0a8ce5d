"""The SMPL body model (Loper et al. 2015) as small pure JAX functions.

The model is a pytree (:class:`SMPLModel`) passed explicitly to
:func:`smpl_forward`, which runs the steps of the paper in order:

1. shape blend shapes   ``v_shaped = v_template + shapedirs . beta``
2. joint regression      ``J = J_regressor . v_shaped``
3. pose feature          ``f = vec(R_1 - I, ..., R_23 - I)``  (207 values)
4. pose blend shapes     ``v_posed = v_shaped + posedirs . f``
5. rigid transforms      ``G_j`` chained along the kinematic tree
6. linear blend skinning ``v = sum_j w_vj (G_j T(-J_j)) v_posed``, then ``+ transl``

Shapes: ``V`` vertices, ``S`` shape coefficients, ``J = 24`` joints, ``P = 207``
pose features; ``...`` any leading batch dims (broadcast between inputs).
Everything is float32 unless the model was built in another float dtype.

Taught in ``notebooks/00_smpl_forward.ipynb``.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .kinematics import forward_kinematics
from .rotations import axis_angle_to_matrix
from .skeleton import NUM_JOINTS, NUM_POSE_FEATURES, validate_parents

# the file layout: key -> shape, with V, S, F free and J, P fixed
MODEL_KEYS: dict[str, tuple] = {
    "v_template": ("V", 3),
    "shapedirs": ("V", 3, "S"),
    "posedirs": ("V", 3, NUM_POSE_FEATURES),
    "J_regressor": (NUM_JOINTS, "V"),
    "weights": ("V", NUM_JOINTS),
    "kintree_table": (2, NUM_JOINTS),
    "f": ("F", 3),
}
ROOT_PARENT_IN_FILE = 2**32 - 1  # how the official files mark the root in kintree_table[0]


class ModelFormatError(ValueError):
    """A model's arrays do not follow the SMPL layout (names the key and shapes)."""


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SMPLModel:
    """An SMPL-format body model; a JAX pytree (``parents`` is static).

    Attributes:
      v_template: ``[V, 3]`` mean-shape vertices in the rest pose (metres).
      shapedirs: ``[V, 3, S]`` shape blend shapes (one column per beta).
      posedirs: ``[V, 3, 207]`` pose blend shapes (one column per pose feature).
      J_regressor: ``[24, V]`` joint regressor (dense here; sparse in .pkl files).
      weights: ``[V, 24]`` skinning weights, rows sum to 1.
      faces: ``[F, 3]`` int32 triangle vertex indices.
      parents: 24 parent indices, root first with -1.
    """

    v_template: jax.Array
    shapedirs: jax.Array
    posedirs: jax.Array
    J_regressor: jax.Array
    weights: jax.Array
    faces: jax.Array
    parents: tuple[int, ...] = dataclasses.field(metadata=dict(static=True))

    @property
    def num_vertices(self) -> int:
        return self.v_template.shape[0]

    @property
    def num_betas(self) -> int:
        return self.shapedirs.shape[-1]

    @property
    def num_joints(self) -> int:
        return len(self.parents)

    @property
    def dtype(self):
        return self.v_template.dtype

    @classmethod
    def from_arrays(cls, arrays, dtype=jnp.float32) -> SMPLModel:
        """Build a model from arrays in the SMPL file layout (see ``MODEL_KEYS``).

        ``arrays`` maps key to a NumPy / JAX array; ``J_regressor`` may be
        scipy-sparse. Extra keys (``J``, ``bs_type``, ...) are ignored. Raises
        :class:`ModelFormatError` naming the key, the expected and the received
        shape or value (see :func:`validate_model_arrays`).
        """
        arrays = dict(arrays)
        for key in MODEL_KEYS:
            value = arrays.get(key)
            if value is None or hasattr(value, "toarray"):
                continue  # missing: reported below; sparse: densified once its shape is checked
            if not isinstance(value, np.ndarray | jax.Array):
                # lists are not converted: a nested list from a file can be a bomb
                raise ModelFormatError(f"{key}: expected an array, got {type(value).__name__}")
            arrays[key] = np.asarray(value)
        validate_model_layout(arrays)
        if hasattr(arrays["J_regressor"], "toarray"):  # scipy.sparse, size checked above
            arrays["J_regressor"] = np.asarray(arrays["J_regressor"].toarray())
        arrays = {k: arrays[k] for k in MODEL_KEYS}
        validate_model_values(arrays, dtype)
        parents = _parents_from_kintree(arrays["kintree_table"])
        as_float = lambda k: jnp.asarray(arrays[k], dtype=dtype)  # noqa: E731
        return cls(
            v_template=as_float("v_template"),
            shapedirs=as_float("shapedirs"),
            posedirs=as_float("posedirs"),
            J_regressor=as_float("J_regressor"),
            weights=as_float("weights"),
            faces=jnp.asarray(arrays["f"], dtype=jnp.int32),
            parents=parents,
        )

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The model in the SMPL file layout, as NumPy arrays."""
        parents = np.array([ROOT_PARENT_IN_FILE if p < 0 else p for p in self.parents])
        return {
            "v_template": np.asarray(self.v_template),
            "shapedirs": np.asarray(self.shapedirs),
            "posedirs": np.asarray(self.posedirs),
            "J_regressor": np.asarray(self.J_regressor),
            "weights": np.asarray(self.weights),
            "kintree_table": np.stack([parents, np.arange(self.num_joints)]).astype(np.int64),
            "f": np.asarray(self.faces).astype(np.uint32),
        }


# limits on what a model file may declare, checked before its arrays are read
MAX_VERTICES = 500_000  # SMPL has 6,890 vertices, SMPL-X 10,475, the kit's full body 13,380
MAX_BETAS = 1_000  # SMPL-X has 400 shape and expression coefficients
MAX_FACES = 2 * MAX_VERTICES
_FLOAT_KEYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights")
_LIMITS = {"V": MAX_VERTICES, "S": MAX_BETAS, "F": MAX_FACES}
_MINIMA = {"V": 1, "S": 1, "F": 0}  # a model may have no faces (joints only), not no vertices
_SYMBOL_NAMES = {"V": "vertices", "S": "shape components", "F": "faces"}


def validate_model_layout(arrays) -> dict[str, int]:
    """Check keys, dtypes and shapes against the SMPL layout; return ``{V, S, F}``.

    ``arrays`` maps key to anything with ``.shape`` and ``.dtype`` (arrays,
    sparse matrices, or the headers of an unread ``.npz``), so a file can be
    checked before its data is read. Raises :class:`ModelFormatError` naming
    the key, the expected and the received shape, or the limit.
    """
    sizes: dict[str, tuple[int, str]] = {}  # symbol -> (size, key that fixed it)
    for key, spec in MODEL_KEYS.items():
        a = arrays.get(key)
        if a is None:
            raise ModelFormatError(f"{key}: missing; an SMPL model needs {sorted(MODEL_KEYS)}")
        want = "[" + ", ".join(str(d) for d in spec) + "]"
        dtype, shape = np.dtype(a.dtype), tuple(a.shape)
        if dtype.kind not in "biuf":
            raise ModelFormatError(
                f"{key}: expected a real numeric array, got dtype {dtype}"
                + (" (complex values have no meaning in a body model)" if dtype.kind == "c" else "")
            )
        if len(shape) != len(spec):
            raise ModelFormatError(f"{key}: expected shape {want}, got {shape}")
        for axis, (dim, got) in enumerate(zip(spec, shape)):
            if isinstance(dim, int) and got != dim:
                what = "joints" if dim == NUM_JOINTS else "entries"
                raise ModelFormatError(
                    f"{key}: expected shape {want} ({dim} {what} on axis {axis}), got {shape}"
                )
            if isinstance(dim, str):
                if dim in sizes and sizes[dim][0] != got:
                    raise ModelFormatError(
                        f"{key}: expected shape {want} with {dim} = {sizes[dim][0]} "
                        f"(from {sizes[dim][1]}), got {shape}"
                    )
                if not _MINIMA[dim] <= got <= _LIMITS[dim]:
                    raise ModelFormatError(
                        f"{key}: expected shape {want} with {_MINIMA[dim]} <= {dim} <= "
                        f"{_LIMITS[dim]} {_SYMBOL_NAMES[dim]}, got {shape}"
                    )
                sizes.setdefault(dim, (got, key))
    if np.dtype(arrays["f"].dtype).kind not in "iu":
        raise ModelFormatError(f"f: expected integer vertex indices, got dtype {arrays['f'].dtype}")
    return {k: v for k, (v, _) in sizes.items()}


def validate_model_values(arrays, dtype=jnp.float32) -> None:
    """Check the values of a layout-checked model: finite floats that ``dtype``
    can hold, integral ``kintree_table`` forming a tree, faces within range."""
    limit = float(np.finfo(dtype).max)
    for key in _FLOAT_KEYS:
        a = np.asarray(arrays[key])
        if a.dtype.kind == "f":
            bad = ~np.isfinite(a)
            if bad.any():
                where = tuple(int(i) for i in np.argwhere(bad)[0])
                raise ModelFormatError(f"{key}: expected finite values, got {a[where]} at {where}")
        big = float(np.abs(a).max(initial=0))
        if big > limit:
            raise ModelFormatError(
                f"{key}: values up to {big:.3g} do not fit {np.dtype(dtype).name} "
                f"(max {limit:.3g}); load with a wider dtype"
            )
    tree = np.asarray(arrays["kintree_table"])
    if tree.dtype.kind == "f":
        frac = ~np.isfinite(tree) | (tree != np.round(tree))
        if frac.any():
            where = tuple(int(i) for i in np.argwhere(frac)[0])
            raise ModelFormatError(
                f"kintree_table: expected integer joint indices, got {tree[where]} at {where}"
            )
    elif tree.dtype.kind not in "iu":
        raise ModelFormatError(f"kintree_table: expected integers, got dtype {tree.dtype}")
    ids = tree[1].astype(np.float64)
    if not np.array_equal(ids, np.arange(NUM_JOINTS)):
        raise ModelFormatError(
            f"kintree_table[1]: expected the joint ids 0..{NUM_JOINTS - 1} in order, "
            f"got {ids.astype(np.int64).tolist()}"
        )
    _parents_from_kintree(tree)
    faces = np.asarray(arrays["f"])
    num_v = arrays["v_template"].shape[0]
    if faces.size and (faces.min() < 0 or faces.max() >= num_v):
        raise ModelFormatError(
            f"f: expected vertex indices in [0, {num_v}), got [{faces.min()}, {faces.max()}]"
        )


def validate_model_arrays(arrays, dtype=jnp.float32) -> None:
    """Check a model's arrays: layout (:func:`validate_model_layout`) then values
    (:func:`validate_model_values`); raise :class:`ModelFormatError`."""
    validate_model_layout(arrays)
    dense = dict(arrays)
    if hasattr(dense["J_regressor"], "toarray"):
        dense["J_regressor"] = dense["J_regressor"].toarray()
    validate_model_values(dense, dtype)


def _parents_from_kintree(tree) -> tuple[int, ...]:
    """Row 0 of ``kintree_table`` as parent indices; the root is ``2**32 - 1`` or ``-1``."""
    row = np.asarray(tree)[0].astype(np.float64)  # exact for these integers
    parents = np.where((row == ROOT_PARENT_IN_FILE) | (row == -1), -1, row).astype(np.int64)
    try:
        return validate_parents(parents.tolist(), NUM_JOINTS)
    except ValueError as err:
        raise ModelFormatError(f"kintree_table: {err}") from None


class SMPLOutput(NamedTuple):
    """Result of :func:`smpl_forward`.

    Attributes:
      vertices: ``[..., V, 3]`` posed vertices.
      joints: ``[..., 24, 3]`` posed joint positions.
      joint_transforms: ``[..., 24, 4, 4]`` global joint transforms ``G_j``
        (translation column = posed joint, ``transl`` included).
    """

    vertices: jax.Array
    joints: jax.Array
    joint_transforms: jax.Array


# --- the steps, each a pure function -------------------------------------------------


def shape_blend(v_template, shapedirs, betas):
    """``[V, 3]``, ``[V, 3, S]``, ``[..., S'] -> [..., V, 3]``; uses the first ``S'`` dirs."""
    # offset[..., v, c] = sum_s betas[..., s] * shapedirs[v, c, s]
    offsets = jnp.einsum("...s,vcs->...vc", betas, shapedirs[..., : betas.shape[-1]])
    return jnp.broadcast_to(v_template, offsets.shape) + offsets


def regress_joints(J_regressor, vertices):
    """``[J, V]``, ``[..., V, 3] -> [..., J, 3]``: each joint a weighted mean of vertices."""
    return jnp.einsum("jv,...vc->...jc", J_regressor, vertices)


def pose_features(rotations):
    """``[..., 24, 3, 3] -> [..., 207]``: ``R_j - I`` for joints 1..23, row-major.

    The root is left out (it moves the whole body rigidly); subtracting ``I``
    makes the feature, and so the pose correctives, zero in the rest pose.
    """
    rel = rotations[..., 1:, :, :]
    rel = rel - jnp.broadcast_to(jnp.eye(3, dtype=rel.dtype), rel.shape)
    return rel.reshape(rel.shape[:-3] + (-1,))


def pose_blend(posedirs, features):
    """``[V, 3, P]``, ``[..., P] -> [..., V, 3]`` corrective offsets."""
    num_v = posedirs.shape[0]
    # offset[..., n] = sum_p features[..., p] * posedirs[n, p], n = 3 v + c; as one
    # plain matmul against the contiguous [V*3, P] view (the 3-D einsum copies posedirs)
    flat = jnp.einsum("...p,np->...n", features, posedirs.reshape(num_v * 3, -1))
    return flat.reshape(features.shape[:-1] + (num_v, 3))


def skinning_transforms(joint_transforms, rest_joints):
    """``G_j`` with the rest joint taken out: ``A_j = G_j T(-J_j)``.

    ``A_j`` maps a rest-pose vertex (not one expressed in joint j's frame)
    to its posed position under joint j: rotation ``R^G_j``, translation
    ``t^G_j - R^G_j J_j``. ``[..., J, 4, 4]``, ``[..., J, 3] -> [..., J, 3, 4]``.
    """
    rot = joint_transforms[..., :3, :3]
    trans = joint_transforms[..., :3, 3] - jnp.einsum("...ab,...b->...a", rot, rest_joints)
    return jnp.concatenate([rot, trans[..., None]], axis=-1)


def linear_blend_skinning(weights, transforms, vertices):
    """Blend per-joint transforms per vertex and apply them.

    ``[V, J]``, ``[..., J, 3, 4]``, ``[..., V, 3] -> [..., V, 3]``.
    """
    lead = transforms.shape[:-3]
    # T[..., v, 12] = sum_j weights[v, j] * A[..., j, 12]: one matmul, not V*J small ones
    flat = transforms.reshape(lead + (transforms.shape[-3], 12))
    t = jnp.einsum("vj,...jk->...vk", weights, flat)  # [..., V, 12], row-major 3x4
    x, y, z = vertices[..., 0], vertices[..., 1], vertices[..., 2]
    # v'_a = T_a0 x + T_a1 y + T_a2 z + T_a3, written out: XLA fuses it into one
    # pass over memory, where a [..., V, 3, 3] @ [..., V, 3] batched matmul is ~5x slower
    rows = [t[..., 4 * a] * x + t[..., 4 * a + 1] * y + t[..., 4 * a + 2] * z + t[..., 4 * a + 3]
            for a in range(3)]  # fmt: skip
    return jnp.stack(rows, axis=-1)


# --- the forward pass ----------------------------------------------------------------


def _as_input(x, name: str, last: int | None, dtype, max_last: int | None = None):
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        raise TypeError(f"{name}: expected a floating-point array, got dtype {x.dtype}")
    if x.ndim == 0:
        raise ValueError(f"{name}: expected shape [..., {last or 'S'}], got a scalar")
    if last is not None and x.shape[-1] != last:
        raise ValueError(f"{name}: expected shape [..., {last}], got {tuple(x.shape)}")
    if max_last is not None and x.shape[-1] > max_last:
        raise ValueError(
            f"{name}: expected shape [..., S] with S <= {max_last} (the model's shape "
            f"components), got {tuple(x.shape)}"
        )
    return x.astype(dtype)


def smpl_forward(model: SMPLModel, pose, betas=None, transl=None) -> SMPLOutput:
    """Pose and shape an SMPL body.

    Args:
      model: the body model (a pytree; pass it as an argument to jitted functions).
      pose: ``[..., 72]`` axis-angle, 24 joints x 3 in SMPL's joint order; the
        first 3 are the global (root) orientation.
      betas: ``[..., S']`` shape coefficients, ``S' <= S`` (default: zeros, the
        template shape).
      transl: ``[..., 3]`` global translation in metres (default: zeros).
    Leading dims of the three inputs broadcast against each other.

    Returns:
      :class:`SMPLOutput` with ``vertices [..., V, 3]``, ``joints [..., 24, 3]``
      and ``joint_transforms [..., 24, 4, 4]``.
    """
    dtype = model.dtype
    pose = _as_input(pose, "pose", 3 * model.num_joints, dtype)
    betas = (
        jnp.zeros((1,), dtype)
        if betas is None
        else _as_input(betas, "betas", None, dtype, max_last=model.num_betas)
    )
    transl = jnp.zeros((3,), dtype) if transl is None else _as_input(transl, "transl", 3, dtype)
    lead = jnp.broadcast_shapes(pose.shape[:-1], betas.shape[:-1], transl.shape[:-1])
    pose = jnp.broadcast_to(pose, lead + pose.shape[-1:])
    betas = jnp.broadcast_to(betas, lead + betas.shape[-1:])
    transl = jnp.broadcast_to(transl, lead + (3,))

    v_shaped = shape_blend(model.v_template, model.shapedirs, betas)  # [..., V, 3]
    rest_joints = regress_joints(model.J_regressor, v_shaped)  # [..., J, 3]
    rotations = axis_angle_to_matrix(pose.reshape(lead + (model.num_joints, 3)))
    v_posed = v_shaped + pose_blend(model.posedirs, pose_features(rotations))
    G = forward_kinematics(rotations, rest_joints, model.parents)  # [..., J, 4, 4]
    A = skinning_transforms(G, rest_joints)  # [..., J, 3, 4]
    vertices = linear_blend_skinning(model.weights, A, v_posed)

    G = G.at[..., :3, 3].add(transl[..., None, :])
    return SMPLOutput(
        vertices=vertices + transl[..., None, :],
        joints=G[..., :3, 3],
        joint_transforms=G,
    )
