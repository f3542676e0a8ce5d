"""Off-screen renders of body meshes as ``[H, W, 3]`` uint8 images.

pyvista (VTK, off-screen through EGL) draws the images; where it cannot start
(no OpenGL), :func:`render_mesh` says so in one warning and draws with
matplotlib instead (:func:`render_mesh_matplotlib`: flat-shaded, painter's
algorithm, slower, but the same camera and so the same silhouette).

Conventions: metres, Y up, the body faces +Z. A view is named (:data:`VIEWS`)
or given as ``(azimuth, elevation)`` in degrees: azimuth 0 looks at the body's
front from +Z, -90 at its right side from -X (so a body walking along +Z
walks left to right), elevation 90 looks down. The camera fits the points it
is given (the vertices, or the corners of ``bounds``), so every image is
framed without tuning, and a filmstrip or GIF fits all its frames at once:
one scale, one camera.

pyvista is imported on first use, not with the module: ``import actionkit``
stays light. One off-screen plotter is created (~0.3 s) and reused; its actors
are removed after each image and it is closed at exit (:func:`close_plotter`).

Used by the notebooks that show bodies; images go to ``plt.imshow`` or
``IPython.display``, and a figure function may return one as is.

| module | what |
|---|---|
| ``camera`` | named views and the camera both backends share (:func:`fit_camera`) |
| ``scene`` | a render's inputs checked, its style, the floor shadow |
| ``pyvista_backend`` | the shared off-screen plotter and the pyvista drawing |
| ``matplotlib_backend`` | the fallback: flat-shaded triangles, painter's algorithm |
| ``backends`` | which backend draws (probed once per process, fallback warned once) |
| ``mesh`` | :func:`render_mesh`, :func:`render_views`: one body, one or more views |
| ``motion`` | :func:`render_filmstrip`, :func:`render_motion_gif`: many frames, one camera |
| ``video`` | :func:`save_gif`, :func:`save_mp4` |
| ``images`` | :func:`crop_whitespace`, :func:`show_images` |
"""

from __future__ import annotations

from .backends import BACKEND_ENV, render_backend_available
from .camera import FOV, VIEWS, Camera, fit_camera, view_angles
from .images import crop_whitespace, show_images
from .mesh import render_mesh, render_mesh_matplotlib, render_views
from .motion import frame_indices, render_filmstrip, render_motion_gif
from .pyvista_backend import close_plotter
from .scene import BONE_COLOR, SHADOW, SKIN
from .video import save_gif, save_mp4, video_available

__all__ = [
    "BACKEND_ENV", "BONE_COLOR", "FOV", "SHADOW", "SKIN", "VIEWS",
    "Camera", "close_plotter", "crop_whitespace", "fit_camera", "frame_indices",
    "render_backend_available", "render_filmstrip", "render_mesh", "render_mesh_matplotlib",
    "render_motion_gif", "render_views", "save_gif", "save_mp4", "show_images",
    "video_available", "view_angles",
]  # fmt: skip
