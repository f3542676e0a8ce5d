"""Which mode the views run in and what static mode shows: :func:`viewer_mode`
(``ACTIONKIT_VIEWER``, or :func:`set_viewer_mode` for this process), PNG bytes,
:class:`StaticView`, and the renderer backend the views ask for, with its one
printed notice where pyvista cannot render. This module owns the mode override
and the notice-once flag.
"""

from __future__ import annotations

import dataclasses
import io
import os

import numpy as np

from .. import render

MODE_ENV = "ACTIONKIT_VIEWER"
MODES = ("interactive", "static", "auto")


_MODE: list[str] = []  # set_viewer_mode's override, if any
_NOTICE: list[bool] = []  # the matplotlib fallback is announced once per process


def set_viewer_mode(mode: str | None) -> None:
    """Force ``"interactive"`` or ``"static"`` for this process; ``"auto"``/``None`` undoes it."""
    if mode is not None and mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES} or None, got {mode!r}")
    _MODE.clear()
    if mode not in (None, "auto"):
        _MODE.append(mode)


def viewer_mode() -> str:
    """``"interactive"`` or ``"static"``: from :func:`set_viewer_mode`, else
    ``ACTIONKIT_VIEWER``, else auto (interactive inside a kernel with ipywidgets)."""
    if _MODE:
        return _MODE[0]
    mode = os.environ.get(MODE_ENV, "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise ValueError(f"{MODE_ENV}: expected one of {MODES}, got {mode!r}")
    if mode != "auto":
        return mode
    return "interactive" if _in_kernel() and _has_ipywidgets() else "static"


def _in_kernel() -> bool:
    """Inside an IPython kernel (Jupyter), not a terminal IPython or plain Python."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    return hasattr(get_ipython(), "kernel")


def _has_ipywidgets() -> bool:
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def _backend() -> str | None:
    """``None`` (pyvista, render's choice) or ``"matplotlib"`` where pyvista cannot render.

    Asking for matplotlib explicitly keeps render's own warning off stderr: the
    notice here is one line on stdout, printed once.
    """
    ok, reason = render.render_backend_available()
    if ok:
        return None
    if not _NOTICE:
        _NOTICE.append(True)
        print(f"3D view: {reason}; drawing with matplotlib instead")
    return "matplotlib"


def png_bytes(image) -> bytes:
    """``[H, W, 3]`` uint8 -> PNG bytes; fast, low compression (for live updates), deterministic."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG", optimize=False,
                                                       compress_level=1)  # fmt: skip
    return buf.getvalue()


@dataclasses.dataclass
class StaticView:
    """What static mode displays: a PNG and an optional line of text under it."""

    image: np.ndarray  # [H, W, 3] uint8
    note: str | None = None

    def display_object(self):
        from IPython.display import Image

        return Image(data=png_bytes(self.image), format="png")

    def _ipython_display_(self):
        from IPython.display import display

        display(self.display_object())
        if self.note:
            print(self.note)
