"""actionkit: a teaching kit for 3D human motion in JAX.

Importing the package is cheap: the submodules (and JAX, pyvista, ...) load on
first use, e.g. ``actionkit.smpl_forward`` or ``from actionkit.body import rotations``.
One subpackage per chapter: ``body`` (00-01), ``motion`` (02), and ``viz`` for
rendering and viewers that every chapter uses.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "SMPLModel": "body.smpl",
    "SMPLOutput": "body.smpl",
    "ModelFormatError": "body.smpl",
    "smpl_forward": "body.smpl",
    "forward_kinematics": "body.kinematics",
    "load_model": "body.smpl_io",
    "save_model": "body.smpl_io",
    "read_model_arrays": "body.smpl_io",
    "SMPLUnpicklingError": "body.smpl_io",
    "random_model": "body.toy_model",
    "load_body": "body.makehuman.build",
    "SMPL_JOINT_NAMES": "body.skeleton",
    "SMPL_PARENTS": "body.skeleton",
    "export_mesh": "viz.export",
    "load_mesh": "viz.export",
    "MeshFormatError": "viz.export",
}
# subpackages and modules reachable as ``ak.<name>``; the short names of the body
# and viz modules (``ak.rotations``, ``ak.render``, ...) point into their chapter
_SUBMODULES = {
    "body": "body", "motion": "motion", "viz": "viz", "figures": "figures",
    "cache": "cache", "cli": "cli", "safe_npz": "safe_npz", "safe_pickle": "safe_pickle",
    "paths": "paths", "memory": "memory", "estimate": "estimate", "metrics": "metrics",
    "rotations": "body.rotations", "kinematics": "body.kinematics",
    "skeleton": "body.skeleton", "smpl": "body.smpl", "smpl_io": "body.smpl_io",
    "skinning": "body.skinning", "fitting": "body.fitting", "toy_model": "body.toy_model",
    "makehuman": "body.makehuman",
    "render": "viz.render", "viewer": "viz.viewer", "palettes": "viz.palettes",
    "export": "viz.export",
}  # fmt: skip

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    if name in _SUBMODULES:
        return importlib.import_module(f".{_SUBMODULES[name]}", __name__)
    raise AttributeError(f"module 'actionkit' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS) | set(_SUBMODULES))
