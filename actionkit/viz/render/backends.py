"""Which backend draws: pyvista where it can render off-screen (probed once per
process, in a child process, :func:`render_backend_available`), else matplotlib,
announced in one warning per process. This module owns the cached probe and the
warned-once flag; the plotter it reads belongs to :mod:`.pyvista_backend`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

from . import pyvista_backend
from .pyvista_backend import _EGL

BACKEND_ENV = "ACTIONKIT_RENDER_BACKEND"  # "matplotlib" forces the fallback


_PROBE = """
import numpy as np, pyvista as pv
pl = pv.Plotter(off_screen=True, window_size=(32, 32))
pl.add_mesh(pv.Sphere(), color="black")
img = pl.screenshot(return_img=True)
pl.close()
assert (img[..., :3] < 128).any(), "the probe render came back blank"
"""


_BACKEND: tuple[bool, str] | None = None  # the cached answer of render_backend_available


def render_backend_available() -> tuple[bool, str]:
    """Whether pyvista can render off-screen here, and why not: ``(ok, reason)``.

    Tried once per process, in a child process: a missing OpenGL can abort the
    process that tries it, and a notebook kernel should survive that. Set
    ``ACTIONKIT_RENDER_BACKEND=matplotlib`` to skip pyvista altogether.
    """
    global _BACKEND
    if _BACKEND is None:
        _BACKEND = _probe()
    return _BACKEND


def _probe() -> tuple[bool, str]:
    if os.environ.get(BACKEND_ENV, "").lower() == "matplotlib":
        return False, f"{BACKEND_ENV}=matplotlib"
    try:
        import importlib.util

        if importlib.util.find_spec("pyvista") is None:
            return False, "pyvista is not installed"
        env = {**_EGL, **os.environ}
        res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                             text=True, timeout=120)  # fmt: skip
    except (OSError, subprocess.SubprocessError) as err:
        return False, f"could not run the pyvista probe: {err}"
    if res.returncode != 0:
        lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
        return False, f"pyvista off-screen render failed: {lines[-1] if lines else res.returncode}"
    return True, "pyvista off-screen rendering works"


def _choose_backend(backend, window_size) -> str:
    """``"pyvista"`` where asked for or where it works, else ``"matplotlib"`` (warned once)."""
    global _BACKEND
    if backend not in (None, "pyvista", "matplotlib"):
        raise ValueError(f"backend: expected 'pyvista', 'matplotlib' or None, got {backend!r}")
    if backend == "matplotlib":
        return backend
    ok, reason = render_backend_available() if backend is None else (True, "")
    if ok:
        try:
            with pyvista_backend._LOCK:
                # make it now, so a failure can still fall back
                if pyvista_backend._PLOTTER is None:
                    pyvista_backend._plotter(window_size)
            return "pyvista"
        except Exception as err:  # the probe passed, yet this process cannot make a plotter
            if backend == "pyvista":
                raise
            ok, reason = _BACKEND = False, f"pyvista failed: {type(err).__name__}: {err}"
    if not _WARNED:
        _WARNED.append(True)
        warnings.warn(f"render: pyvista unavailable ({reason}); drawing with matplotlib",
                      RuntimeWarning, stacklevel=4)  # fmt: skip
    return "matplotlib"


_WARNED: list[bool] = []  # the fallback is announced once per process
