"""Draw the registered figures to PNG files and record them in ``MANIFEST.json``.

``actionkit figures`` calls :func:`make_figures`. Each figure is drawn with the
Agg backend and matplotlib's default style (so a user's matplotlibrc cannot
change the output), written atomically (a failing figure leaves its previous
PNG in place), and listed in the manifest with its drawing function, seed,
wall time and the library versions that drew it (per entry, since an
``--only`` run keeps the entries of figures drawn earlier).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import platform
import sys
import time
import traceback
from collections.abc import Iterable
from pathlib import Path

from .._io import atomic_open, atomic_path
from .registry import FigureContext, FigureSpec, all_figures

MANIFEST = "MANIFEST.json"

# (distribution, import name): always recorded, then recorded where installed
_CORE_VERSIONS = [
    ("numpy", "numpy"),
    ("jax", "jax"),
    ("jaxlib", "jaxlib"),
    ("matplotlib", "matplotlib"),
    ("colour-science", "colour"),
]
_OPTIONAL_VERSIONS = [
    ("pyvista", "pyvista"),
    ("vtk", "vtk"),
    ("trimesh", "trimesh"),
    ("flax", "flax"),
    ("optax", "optax"),
    ("scikit-image", "skimage"),
]


class UnknownFigureError(ValueError):
    """``only`` named ids that are not registered."""

    def __init__(self, unknown: list[str], known: list[str]):
        self.unknown, self.known = unknown, known
        super().__init__(
            f"unknown figure id(s): {', '.join(unknown)}; known ids: {', '.join(known)}"
        )


class FigureError(RuntimeError):
    """Some figures raised; ``failed`` lists their ids (the first error is the ``__cause__``)."""

    def __init__(self, failed: list[str]):
        self.failed = failed
        super().__init__(f"{len(failed)} figure(s) failed: {', '.join(failed)}")


def library_versions() -> dict[str, str]:
    """Versions of Python, actionkit and the libraries that draw figures.

    Read from package metadata, so nothing heavy is imported just to ask.
    """
    import importlib.metadata  # ~20 ms: only when a manifest is written
    import importlib.util

    from .. import __version__

    out = {"python": platform.python_version(), "actionkit": __version__}
    for dist, module in _CORE_VERSIONS + _OPTIONAL_VERSIONS:
        try:
            version = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            version = None
        if version is not None and importlib.util.find_spec(module) is not None:
            out[dist] = version
        elif (dist, module) in _CORE_VERSIONS:
            out[dist] = "not installed"
    return out


def read_manifest(out_dir) -> dict:
    """The manifest in ``out_dir``, or an empty one if missing or unreadable."""
    try:
        manifest = json.loads((Path(out_dir) / MANIFEST).read_text())
        if isinstance(manifest, dict) and isinstance(manifest.get("figures"), list):
            return manifest
    except (OSError, ValueError):
        pass
    return {"figures": []}


@contextlib.contextmanager
def _agg_backend():
    """Draw with Agg and default rcParams; restore the caller's backend (a notebook's) after.

    Switching backends closes open pyplot figures (matplotlib does that), so a
    notebook that calls :func:`make_figures` keeps its plots only as rendered output.
    """
    import matplotlib
    import matplotlib.style

    try:  # None while nothing chose one yet; don't resolve it (that may probe GUI toolkits)
        previous = matplotlib.get_backend(auto_select=False)
    except TypeError:  # matplotlib < 3.10
        previous = matplotlib.rcParams._get_backend_or_none()
    restore = previous is not None and previous.lower() != "agg"
    matplotlib.use("Agg", force=True)
    try:
        with matplotlib.style.context("default"):  # backend is not a style key: stays Agg
            yield
    finally:
        if restore:
            try:
                matplotlib.use(previous, force=True)
            except Exception as err:  # noqa: BLE001 - e.g. a GUI backend that went away
                print(f"could not restore matplotlib backend {previous!r}: {err}", file=sys.stderr)


def _save(result, path: Path, dpi: int) -> None:
    """Write a Figure or an ``[H, W, 3|4]`` uint8 image to ``path`` as PNG, atomically."""
    import matplotlib.figure
    import matplotlib.image
    import numpy as np

    # no "Software" tag (it carries the matplotlib version): same drawing -> same bytes
    metadata = {"Software": None}
    with atomic_path(path) as tmp:
        if isinstance(result, matplotlib.figure.Figure):
            result.savefig(tmp, format="png", dpi=dpi, metadata=metadata)
        elif (
            isinstance(result, np.ndarray)
            and result.dtype == np.uint8
            and result.ndim == 3
            and result.shape[-1] in (3, 4)
        ):
            matplotlib.image.imsave(tmp, result, format="png", metadata=metadata)
        else:
            desc = getattr(result, "shape", type(result).__name__)
            raise TypeError(
                f"expected a matplotlib Figure or an [H, W, 3|4] uint8 array, got {desc}"
            )


def _draw(spec: FigureSpec, out_dir: Path, cache, force: bool) -> dict:
    """Draw one figure and return its manifest entry."""
    import jax
    import matplotlib.pyplot as plt

    open_before = set(plt.get_fignums())
    ctx = FigureContext(key=jax.random.key(spec.seed), seed=spec.seed, cache=cache, force=force)
    start = time.perf_counter()
    try:
        result = spec.func(ctx)
        _save(result, out_dir / spec.filename, spec.dpi)
    finally:
        # close what the figure opened, also on error: pyplot would keep it alive
        for num in set(plt.get_fignums()) - open_before:
            plt.close(num)
    seconds = time.perf_counter() - start
    return {
        "id": spec.id,
        "file": spec.filename,
        "function": spec.function_name,
        "seed": spec.seed,
        "title": spec.title,
        "wall_time_s": round(seconds, 3),
        "sha256": hashlib.sha256((out_dir / spec.filename).read_bytes()).hexdigest(),
    }


class _Progress:
    """tqdm bar over the figures: current id, and time left from the last run's wall times.

    Figures the previous manifest timed count at their old wall time; the rest
    at the mean time per figure so far (tqdm's own estimate). With no old
    times at all, tqdm's own ETA is shown.
    """

    def __init__(self, specs: list[FigureSpec], estimates: dict[str, float], enabled: bool):
        from tqdm import tqdm

        self.ids = [s.id for s in specs]
        self.estimates = {i: estimates[i] for i in self.ids if i in estimates}
        self.times: list[float] = []
        own_eta = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]"
        our_eta = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]"  # postfix: ", ..."
        self.bar = tqdm(
            total=len(specs),
            unit="fig",
            disable=not enabled,
            file=sys.stderr,
            bar_format=our_eta if self.estimates else own_eta,
            dynamic_ncols=True,
        )

    def start(self, i: int) -> None:
        self.bar.set_description_str(self.ids[i], refresh=False)
        if self.estimates:
            self.bar.set_postfix_str(self._left(self.ids[i:]), refresh=False)
        self.bar.refresh()

    def _left(self, ids: list[str]) -> str:
        from tqdm import tqdm

        known = self.estimates.values()
        per_figure = (
            (sum(self.times) / len(self.times)) if self.times else (sum(known) / len(known))
        )
        seconds = sum(self.estimates.get(i, per_figure) for i in ids)
        return f"~{tqdm.format_interval(seconds)} left"

    def done(self, seconds: float) -> None:
        self.times.append(seconds)
        self.bar.update(1)

    def write(self, message: str) -> None:
        self.bar.write(message, file=sys.stderr)

    def close(self) -> None:
        if self.estimates:
            self.bar.set_postfix_str("done", refresh=False)
        self.bar.set_description_str("figures", refresh=False)
        self.bar.close()


def make_figures(
    out_dir="figures",
    only: Iterable[str] | None = None,
    force: bool = False,
    cache_dir=None,
    progress: bool = True,
) -> dict:
    """Draw figures into ``out_dir`` and update ``out_dir/MANIFEST.json``; return the manifest.

    Args:
      out_dir: folder for the PNGs and the manifest (created if missing).
      only: ids to draw (default: all). Entries of the other figures in an
        existing manifest are kept.
      force: recompute cached results (``ctx.cache``) instead of reusing them.
      cache_dir: the cache's folder (default ``$ACTIONKIT_CACHE`` or ``.cache/actionkit``).
      progress: show a progress bar on stderr.

    Raises:
      UnknownFigureError: ``only`` names an unregistered id (nothing is drawn).
      FigureError: some figures raised. The others are still drawn and the
        manifest written; a failed figure keeps its previous PNG and entry.
    """
    from ..cache import Cache

    specs = all_figures()
    known = [s.id for s in specs]
    if only is not None:
        only = list(dict.fromkeys(only))  # dedupe, keep order
        unknown = [i for i in only if i not in known]
        if unknown:
            raise UnknownFigureError(unknown, known)
        specs = [s for s in specs if s.id in only]

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cache = Cache(cache_dir, force=force)
    old = {
        e["id"]: e for e in read_manifest(out_dir)["figures"] if isinstance(e, dict) and "id" in e
    }
    estimates = {
        i: float(e["wall_time_s"])
        for i, e in old.items()
        if isinstance(e.get("wall_time_s"), (int, float))
    }

    versions = library_versions()  # per entry: an --only run may mix old and new entries
    entries: dict[str, dict] = {}
    failed: list[tuple[str, BaseException]] = []
    bar = _Progress(specs, estimates, progress)
    try:
        with _agg_backend():
            for i, spec in enumerate(specs):
                bar.start(i)
                start = time.perf_counter()
                try:
                    entries[spec.id] = {**_draw(spec, out_dir, cache, force), "versions": versions}
                except Exception as err:  # noqa: BLE001 - reported, re-raised after the rest
                    failed.append((spec.id, err))
                    bar.write(
                        f"figure {spec.id!r} ({spec.function_name}) failed:\n"
                        + "".join(traceback.format_exception(err)).rstrip()
                    )
                bar.done(time.perf_counter() - start)
    finally:
        bar.close()
        # also after Ctrl-C: the PNGs written so far are then listed with their new hashes
        manifest = _write_manifest(out_dir, known, old, entries, keep_others=only is not None)
    if failed:
        raise FigureError([i for i, _ in failed]) from failed[0][1]
    return manifest


def _write_manifest(out_dir: Path, known, old: dict, entries: dict, keep_others: bool) -> dict:
    """Merge new ``entries`` into the ``old`` ones and write the manifest atomically.

    Registry order first. Old entries of figures not redrawn (``--only``, or a
    failure: their PNG is still the old one) are kept; entries of figures no
    longer registered survive an ``--only`` run but not a full one.
    """
    merged = [entries.get(i, old.get(i)) for i in known if i in entries or i in old]
    if keep_others:
        merged += [e for i, e in old.items() if i not in known]
    manifest = {"generated_by": "actionkit figures", "figures": merged}
    with atomic_open(out_dir / MANIFEST, "w") as fh:
        json.dump(manifest, fh, indent=2)
        fh.write("\n")
    return manifest
