"""actionkit: a teaching kit for 3D human motion in JAX.

Importing the package is cheap: the submodules (and JAX, pyvista, ...) load on
first use, e.g. ``actionkit.smpl_forward`` or ``from actionkit import rotations``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "SMPLModel": "body_model",
    "SMPLOutput": "body_model",
    "ModelFormatError": "body_model",
    "smpl_forward": "body_model",
    "forward_kinematics": "kinematics",
    "load_model": "smpl_io",
    "save_model": "smpl_io",
    "read_model_arrays": "smpl_io",
    "SMPLUnpicklingError": "smpl_io",
    "export_mesh": "export",
    "load_mesh": "export",
    "MeshFormatError": "export",
    "random_model": "toy_model",
    "load_body": "makehuman.build",
    "SMPL_JOINT_NAMES": "skeleton",
    "SMPL_PARENTS": "skeleton",
}
_SUBMODULES = {
    "body_model", "kinematics", "rotations", "skeleton", "smpl_io", "toy_model",
    "cache", "figures", "palettes", "cli", "makehuman", "render", "export", "skinning",
    "fitting", "exercises", "safe_npz", "safe_pickle", "motion",
}  # fmt: skip

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'actionkit' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS) | _SUBMODULES)
