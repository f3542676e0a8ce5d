"""The kit's figure house style, in one place."""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.figure import Figure

TITLE_COLOR = "#222222"


def titled_axes(
    figsize: tuple[float, float], title: str, fontsize: float = 12
) -> tuple[Figure, Axes]:
    """A figure with one axes and a left-aligned title (not tied to pyplot)."""
    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.add_subplot()
    ax.set_title(title, fontsize=fontsize, loc="left", color=TITLE_COLOR)
    return fig, ax
