"""The kit's figures: a registry of drawing functions and the runner that draws them.

``actionkit figures`` (or :func:`make_figures`) draws every registered figure
into ``figures/`` and writes ``figures/MANIFEST.json``. Importing this package
is cheap: matplotlib and JAX load only when a figure is drawn.
"""

from __future__ import annotations

from .registry import FIGURE_MODULES, FigureContext, FigureSpec, all_figures, get_figure, register
from .runner import FigureError, UnknownFigureError, make_figures

__all__ = [
    "FIGURE_MODULES",
    "FigureContext",
    "FigureError",
    "FigureSpec",
    "UnknownFigureError",
    "all_figures",
    "get_figure",
    "make_figures",
    "register",
]
