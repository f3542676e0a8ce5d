"""Interactive 3D views of bodies and motions in notebooks: drag to turn, sliders to shape.

The view is rendered on the server: each change re-poses the body with a
jitted forward pass, renders it off-screen with :func:`actionkit.viz.render.render_mesh`
(the same function that draws every figure) and sends the PNG to an
``ipywidgets.Image``; mouse drags on the image (``ipyevents``) turn the camera
and the wheel zooms. Why not a WebGL widget: this needs no WebGL, no trame
server and no JupyterLab extension beyond ipywidgets, works on remote and
headless kernels, and shows exactly the pixels of the figures.

Modes (:func:`viewer_mode`): ``"interactive"`` shows widgets, ``"static"`` a
PNG (a filmstrip for motions), so a notebook re-run outside a live kernel
gives the same deterministic output. ``ACTIONKIT_VIEWER`` = ``interactive`` /
``static`` / ``auto`` (default) picks it; ``auto`` is interactive only inside
an IPython kernel with ipywidgets installed. The notebook tests (strict nbval)
run with ``ACTIONKIT_VIEWER=static``. :func:`set_viewer_mode` overrides both
for this process.

Where pyvista cannot render (no OpenGL, or ``ACTIONKIT_RENDER_BACKEND=matplotlib``)
the views draw with matplotlib and say so in one printed line per process.

One update of a 6,892-vertex body (forward + render + PNG) takes ~35 ms at
360 x 480 with pyvista (``benchmarks/bench_viewer.py``). Neither pyvista nor
ipywidgets is imported with this module.

Used by ``notebooks/01_build_smpl.ipynb`` (:func:`body_explorer`) and the
motion notebooks (:class:`MotionPlayer`, :class:`SideBySidePlayer`).

| module | what |
|---|---|
| ``mode`` | interactive or static (:func:`viewer_mode`), :class:`StaticView`, the fallback notice |
| ``forward`` | the jitted forward pass; a clip's bodies in chunks (:func:`clip_vertices`) |
| ``viewport`` | :class:`Frame` (one camera scale) and the draggable viewport every view shares |
| ``body_view`` | :class:`BodyView`: one body, re-posed on every update |
| ``controls`` | shape and pose sliders (:func:`shape_pose_controls`), :func:`body_explorer` |
| ``players`` | :class:`MotionPlayer`, :class:`SideBySidePlayer` |
"""

from __future__ import annotations

from .body_view import BodyView
from .controls import DEFAULT_JOINTS, JOINT_AXES, body_explorer, shape_pose_controls
from .forward import CHUNK, clip_vertices
from .forward import _forward as _forward  # private: benchmarks/bench_viewer.py times it
from .mode import MODE_ENV, MODES, StaticView, png_bytes, set_viewer_mode, viewer_mode
from .players import MotionPlayer, SideBySidePlayer
from .viewport import DRAG_DEG_PER_PX, ZOOM_RANGE, Frame

__all__ = [
    "CHUNK", "DEFAULT_JOINTS", "DRAG_DEG_PER_PX", "JOINT_AXES", "MODES", "MODE_ENV",
    "ZOOM_RANGE", "BodyView", "Frame", "MotionPlayer", "SideBySidePlayer", "StaticView",
    "body_explorer", "clip_vertices", "png_bytes", "set_viewer_mode", "shape_pose_controls",
    "viewer_mode",
]  # fmt: skip
