"""The camera both backends share: named views, and a camera fitted to the points it
must frame (orthographic or perspective), with the projection the matplotlib
fallback draws through. Metres, Y up, the body facing +Z; see :mod:`actionkit.viz.render`
for the view angles.
"""

from __future__ import annotations

import dataclasses

import numpy as np

# named views: (azimuth, elevation) in degrees, see the module docstring
VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, 0.0),
    "side": (-90.0, 0.0),
    "back": (180.0, 0.0),
    "top": (0.0, 90.0),
    "three_quarter": (-40.0, 15.0),
}


FOV = 30.0  # vertical field of view of the perspective camera, degrees


@dataclasses.dataclass(frozen=True)
class Camera:
    """Where the camera looks from, fitted to a set of points.

    Attributes:
      center: ``[3]`` focal point (the middle of the framed points, on screen).
      direction: ``[3]`` unit vector from ``center`` towards the camera.
      up: ``[3]`` unit screen-up vector, orthogonal to ``direction``.
      half_height: half the visible height at the focal plane, metres.
      depth: half the points' extent along ``direction``.
      aspect: image width / height.
      projection: ``"orthographic"`` or ``"perspective"``.
    """

    center: np.ndarray
    direction: np.ndarray
    up: np.ndarray
    half_height: float
    depth: float
    aspect: float
    projection: str = "orthographic"

    @property
    def right(self) -> np.ndarray:
        return np.cross(self.up, self.direction)

    @property
    def distance(self) -> float:
        """Camera-to-centre distance; perspective puts the nearest points on the fitted plane."""
        if self.projection == "orthographic":
            return 4.0 * (self.depth + self.half_height) + 1.0  # far enough to clip nothing
        return self.depth + self.half_height / np.tan(np.radians(FOV) / 2)

    @property
    def position(self) -> np.ndarray:
        return self.center + self.distance * self.direction

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """``[..., 3]`` -> (``[..., 2]`` screen coordinates in [-1, 1] inside the image
        (x right, y up), ``[...]`` depth towards the camera)."""
        p = np.asarray(points, np.float64) - self.center
        x, y, z = p @ self.right, p @ self.up, p @ self.direction
        if self.projection == "perspective":
            # the fitted plane (at distance - depth... ) shows half_height at its top edge
            s = 1.0 / ((self.distance - z) * np.tan(np.radians(FOV) / 2))
        else:
            s = 1.0 / self.half_height
        return np.stack([x * s / self.aspect, y * s], axis=-1), z


def view_angles(view) -> tuple[float, float]:
    """A named view or ``(azimuth, elevation)`` -> ``(azimuth, elevation)`` in degrees."""
    if isinstance(view, str):
        if view not in VIEWS:
            raise ValueError(f"view: expected one of {sorted(VIEWS)} or (azimuth, elevation), "
                             f"got {view!r}")  # fmt: skip
        return VIEWS[view]
    az, el = (float(a) for a in view)
    return az, el


def fit_camera(
    points, view="front", window_size=(600, 800), *, projection="orthographic", margin=0.05
) -> Camera:
    """A camera looking from ``view`` that fits ``points [N, 3]`` into the image.

    ``margin`` is the fraction of the image left free on the tighter side.
    """
    if projection not in ("orthographic", "perspective"):
        raise ValueError(
            f"projection: expected 'orthographic' or 'perspective', got {projection!r}"
        )
    points = np.asarray(points, np.float64).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise ValueError("points: expected finite coordinates")
    az, el = np.radians(view_angles(view))
    direction = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    # d(direction)/d(elevation): screen-up that stays defined looking straight down
    up = np.array([-np.sin(el) * np.sin(az), np.cos(el), -np.sin(el) * np.cos(az)])
    right = np.cross(up, direction)
    coords = points @ np.stack([right, up, direction], axis=1)  # [N, 3]
    lo, hi = coords.min(0), coords.max(0)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    aspect = window_size[0] / window_size[1]
    half_height = max(half[1], half[0] / aspect, 1e-3) / (1.0 - 2 * margin)
    center = mid[0] * right + mid[1] * up + mid[2] * direction
    return Camera(center, direction, up, float(half_height), float(half[2]), aspect, projection)
