"""Motion metrics: the joints scored, the alignments, the errors and their
tables, as the Sun et al. 2021 evaluation protocol states them (human_dynamics'
public code; ``shared/FACTS.md``). Every function is pure, batched over leading
dims ``...`` and jit-able, unless its docstring says otherwise.

=================  ==================================================================
``joints``         the 14 LSP joints from an SMPL-format body (13 joints and one
                   head-top vertex, without skinning the mesh)
``procrustes``     similarity Procrustes (scale, rotation with the reflection fixed,
                   translation), weighted by visibility
``errors``         MPJPE (pelvis-aligned), PA-MPJPE and 2D PCK with the protocol's
                   visibility rules and NaN frames; per-frame curves and table rows
``dtw``            dynamic time warping of a prediction onto the ground truth (PHD's
                   "with DTW" numbers, built from the paper text)
=================  ==================================================================

Units: metres in, millimetres out for 3D errors; PCK a fraction in ``[0, 1]``.
"""

from .dtw import (
    accumulated_cost,
    dtw_align,
    dtw_path,
    mean_joint_distance,
    per_target_frame,
)
from .errors import (
    MIN_VISIBLE_2D,
    MIN_VISIBLE_3D,
    TABLE_FRAMES,
    at_frames,
    mean_error,
    mpjpe,
    pa_mpjpe,
    pck,
    per_frame,
    to_pixels,
)
from .joints import LSP_NAMES, SMPL_TO_LSP, head_top_vertex, lsp_from_smpl, lsp_joints
from .procrustes import procrustes_align, procrustes_transform

__all__ = [
    "LSP_NAMES", "MIN_VISIBLE_2D", "MIN_VISIBLE_3D", "SMPL_TO_LSP", "TABLE_FRAMES",
    "accumulated_cost", "at_frames", "dtw_align", "dtw_path", "head_top_vertex",
    "lsp_from_smpl", "lsp_joints", "mean_error", "mean_joint_distance", "mpjpe",
    "pa_mpjpe", "pck", "per_frame", "per_target_frame", "procrustes_align",
    "procrustes_transform", "to_pixels",
]  # fmt: skip
