"""Tools for rendered images: crop the background away (:func:`crop_whitespace`) and
show several side by side in a notebook (:func:`show_images`).
"""

from __future__ import annotations

import numpy as np

from .scene import _rgb


def crop_whitespace(img, pad: int = 8, background=None) -> np.ndarray:
    """Crop ``img [H, W, C]`` to what differs from ``background`` (default: its top-left
    pixel), leaving ``pad`` pixels around where the image has them. A blank image is
    returned whole."""
    img = np.asarray(img)
    bg = img[0, 0] if background is None else np.round(_rgb(background) * 255)
    mask = np.any(img[..., : len(bg)] != np.asarray(bg, img.dtype), axis=-1)
    if not mask.any():
        return img
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, img.shape[0])
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, img.shape[1])
    return img[r0:r1, c0:c1]


def show_images(images, titles=None, *, ncols: int | None = None, width: float = 3.2, fig=None):
    """Show rendered images side by side with matplotlib (for notebooks).

    ``images``: a sequence of ``[H, W, 3]`` uint8; ``titles``: one string each.
    Returns the matplotlib Figure (pyplot's, so notebooks display it inline).
    """
    import matplotlib.pyplot as plt

    images = list(images)
    ncols = ncols or len(images)
    nrows = -(-len(images) // ncols)
    aspect = images[0].shape[0] / images[0].shape[1]
    if fig is None:
        fig = plt.figure(figsize=(width * ncols, width * aspect * nrows + 0.3 * nrows))
    for i, img in enumerate(images):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        ax.imshow(img)
        ax.set_axis_off()
        if titles is not None:
            ax.set_title(titles[i], fontsize=10)
    fig.tight_layout()
    return fig
