"""Draw the registered figures to PNG files and record them in ``MANIFEST.json``.

``actionkit figures`` calls :func:`make_figures`. Each figure is drawn with the
Agg backend and matplotlib's default style (so a user's matplotlibrc cannot
change the output), written atomically (a failing figure leaves its previous
PNG in place), and listed in the manifest with its drawing function, seed,
wall time, the cached results it used and the library versions that drew it
(per entry, since an ``--only`` run keeps the entries of figures drawn earlier).

The manifest never disagrees with the PNGs on disk: a PNG is renamed into
place and the manifest rewritten together, with SIGINT and SIGTERM held off
between the two; SIGTERM otherwise stops a run as Ctrl-C does. A run killed
harder (SIGKILL) is repaired by the next one, which deletes the killed run's
temporaries and drops manifest entries whose PNG no longer matches its hash.

Figures are drawn cheapest first, by an estimate from the last run's timings
and from which of their cached results are still in the cache; a figure never
timed before is a guess, and the progress bar says so.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import platform
import signal
import statistics
import sys
import threading
import time
import traceback
from collections.abc import Iterable
from pathlib import Path

from .._io import atomic_open, commit_temporary, new_temporary, remove_stale_temporaries
from .registry import FigureContext, FigureSpec, all_figures

MANIFEST = "MANIFEST.json"
MANIFEST_LOCK = ".MANIFEST.lock"  # runs into one folder merge their entries under it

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


class ManifestError(ValueError):
    """A figures manifest is not readable, not strict JSON, or not of the manifest's layout."""


class ManifestWarning(UserWarning):
    """A manifest could not be read and is started afresh (its figures are redrawn)."""


def _manifest_spec():
    """The layout of ``MANIFEST.json`` (:mod:`actionkit.schema`)."""
    from .. import schema as S

    # an entry needs only its id: the rest is what a run measured, each checked when present
    event = S.Obj({"name": S.Str(200), "key": S.Str(200), "compute_s": S.Opt(S.Num(0, 1e9))})
    entry = S.Obj({"id": S.Str(200)}, optional={
        "file": S.Str(200), "function": S.Str(500), "seed": S.Opt(S.Int(0, 2**32 - 1)),
        "title": S.Str(1000), "wall_time_s": S.Num(0, 1e9), "draw_time_s": S.Num(0, 1e9),
        "cache": S.List(event, max_len=1000), "sha256": S.Str(64),
        "versions": S.Dict(S.Str(200), max_len=100)})  # fmt: skip
    return S.Obj({"figures": S.List(entry, max_len=10_000)},
                 optional={"generated_by": S.Str(200)})


def load_manifest(path) -> dict:
    """The manifest in ``path``, checked (a regular file of strict UTF-8 JSON, entries of the
    layout :func:`make_figures` writes); :class:`ManifestError` names the file and the
    problem, :class:`FileNotFoundError` when there is none."""
    from .._io import read_json_file
    from ..schema import check

    doc = read_json_file(path, error=ManifestError, max_bytes=16 * 2**20)
    return check(doc, _manifest_spec(), where=str(path), error=ManifestError)


def read_manifest(out_dir) -> dict:
    """The manifest in ``out_dir``; an empty one when there is none, and, with a
    :class:`ManifestWarning` saying why, when it cannot be read (its figures are then
    redrawn and the manifest rewritten)."""
    import warnings

    path = Path(out_dir) / MANIFEST
    try:
        return load_manifest(path)
    except FileNotFoundError:
        pass
    except (OSError, ManifestError) as err:
        warnings.warn(f"{str(err)[:300]}; starting a new manifest", ManifestWarning, 2)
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


def _save(result, tmp: Path, dpi: int) -> None:
    """Write a Figure or an ``[H, W, 3|4]`` uint8 image to the temporary ``tmp`` as PNG."""
    import matplotlib.figure
    import matplotlib.image
    import numpy as np

    # no "Software" tag (it carries the matplotlib version): same drawing -> same bytes
    metadata = {"Software": None}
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
        raise TypeError(f"expected a matplotlib Figure or an [H, W, 3|4] uint8 array, got {desc}")


def _draw(spec: FigureSpec, out_dir: Path, cache, force: bool) -> tuple[dict, Path]:
    """Draw one figure into a temporary PNG; return its manifest entry and the temporary.

    The caller renames the temporary into place together with the manifest write.
    """
    import jax
    import matplotlib.pyplot as plt

    open_before = set(plt.get_fignums())
    ctx = FigureContext(
        key=jax.random.key(spec.seed),
        seed=spec.seed,
        cache=cache,
        force=force,
        out_dir=Path(out_dir),
    )
    first_event = len(cache.events)
    tmp = new_temporary(out_dir / spec.filename)
    start = time.perf_counter()
    try:
        result = spec.func(ctx)
        _save(result, tmp, spec.dpi)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        # close what the figure opened, also on error: pyplot would keep it alive
        for num in set(plt.get_fignums()) - open_before:
            plt.close(num)
        # and its compiled programs: each holds memory maps, and a whole run's worth
        # exhausts Linux's default 65,530 (LLVM then fails with "Cannot allocate memory")
        jax.clear_caches()
    seconds = time.perf_counter() - start
    events = cache.events[first_event:]
    computed = sum(e["compute_s"] for e in events if not e["hit"])
    entry = {
        "id": spec.id,
        "file": spec.filename,
        "function": spec.function_name,
        "seed": spec.seed,
        "title": spec.title,
        "wall_time_s": round(seconds, 3),
        # the time to draw from cached results, and what computing those costs
        "draw_time_s": round(max(seconds - computed, 0.0), 3),
        "cache": [
            {"name": e["name"], "key": e["key"], "compute_s": e["compute_s"]} for e in events
        ],  # fmt: skip
        "sha256": hashlib.sha256(tmp.read_bytes()).hexdigest(),
    }
    return entry, tmp


# --- signals: SIGTERM stops a run like Ctrl-C; neither splits a PNG from its manifest ------


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """Within, SIGTERM raises KeyboardInterrupt (so temporaries are cleaned as on Ctrl-C)."""
    if not _in_main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def _interrupts_held():
    """Hold SIGINT and SIGTERM until the block is done, then act on them."""
    if not _in_main_thread():
        yield
        return
    caught: list[int] = []
    handlers = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}  # fmt: skip
    try:
        yield
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    if caught:
        raise KeyboardInterrupt(f"signal {caught[0]}, held until the manifest was written")


# --- estimates ---------------------------------------------------------------------------------


def _estimate(entry: dict | None, cache, force: bool, charged: set | None = None,
              produced: frozenset | set = frozenset(),
              reused: bool = False) -> float | None:  # fmt: skip
    """Seconds a figure should take now, from its last entry; ``None`` when unknown.

    A missing cache entry adds its compute time. With ``charged`` (the entries already
    counted for figures drawn before), an entry several figures share counts once: the
    first figure computes it, the others read it. A missing entry whose name is in
    ``produced`` (results this run has computed or read already) adds nothing: the run has
    its current version, and the key the manifest recorded is an older code's, which
    nobody will ask for again. A ``reused`` figure (its results committed and current)
    computes nothing: its drawing time alone."""
    seconds = _draw_estimate(entry)
    if seconds is None or (reused and not force):
        return seconds
    for used in entry.get("cache", []) or []:
        if not isinstance(used, dict):
            return None
        name_key = (str(used.get("name")), str(used.get("key")))
        missing = (force or not cache.has(*name_key)) and name_key[0] not in produced
        if missing and (charged is None or name_key not in charged):
            cost = used.get("compute_s")
            if not isinstance(cost, int | float):
                return None  # it must be computed, and nobody timed that
            seconds += float(cost)
            if charged is not None:
                charged.add(name_key)
    return seconds


def _reuses(spec) -> bool:
    """Whether ``spec`` draws from committed, current results (its ``reused`` hook); a hook
    that fails counts as no (the estimate then includes the computing)."""
    if spec.reused is None:
        return False
    try:
        return bool(spec.reused())
    except Exception:  # noqa: BLE001 - an estimate must not stop the run
        return False


def _draw_estimate(entry: dict | None) -> float | None:
    """The seconds a figure's last run spent drawing (not computing cached results)."""
    if entry is None or not isinstance(entry.get("wall_time_s"), int | float):
        return None
    return float(entry.get("draw_time_s", entry["wall_time_s"]))


class _Progress:
    """tqdm bar over the figures: the current id and the time left.

    Figures timed before count at their estimate (:func:`_estimate`); figures
    never timed count at the median of the others (or the mean time so far),
    and the bar says how many are guessed. Once figures are drawn, the estimate
    is scaled by how their times compare with their estimates, so timings from
    a faster or slower machine correct themselves as the run goes: by their
    drawing times alone when ``draw_estimates`` are given (a figure that computes
    a result another figure was charged with must not read as a slow machine),
    and after each figure the rest are re-estimated from what is cached by then.
    """

    def __init__(self, specs: list[FigureSpec], estimates: dict[str, float | None], enabled: bool,
                 draw_estimates: dict[str, float | None] | None = None):  # fmt: skip
        from tqdm import tqdm

        self.ids = [s.id for s in specs]
        self.estimates = {i: estimates.get(i) for i in self.ids}
        self.known = [e for e in self.estimates.values() if e is not None]
        self.times: list[float] = []
        self.draw_estimates = dict(draw_estimates or {})
        self.draws: list[tuple[float, float]] = []  # (drawn in, estimated) per figure
        self.bar = tqdm(
            total=len(specs),
            unit="fig",
            disable=not enabled,
            file=sys.stderr,
            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]",
            dynamic_ncols=True,
        )

    def start(self, i: int) -> None:
        self.bar.set_description_str(self.ids[i], refresh=False)
        self.bar.set_postfix_str(self._left(self.ids[i:]), refresh=False)
        self.bar.refresh()

    PRIOR_S = 5.0  # seconds of drawing believed to go at the manifest's pace before any

    def _pace(self) -> float:
        """How much slower than estimated this run goes (this machine vs the one that
        timed the manifest), from the figures drawn so far that had an estimate.

        The ratio starts from :attr:`PRIOR_S` seconds at pace 1, so that a figure
        estimated at a fraction of a second (it read what another figure computed) and
        taking a few seconds now cannot multiply the rest by 20; a machine that is
        really slower shows it over the first figures of a few seconds."""
        pairs = self.draws or [(t, self.estimates[i]) for i, t in zip(self.ids, self.times)
                               if self.estimates[i]]  # fmt: skip
        drawn, estimated = sum(t for t, _ in pairs), sum(e for _, e in pairs)
        return (drawn + self.PRIOR_S) / (estimated + self.PRIOR_S)

    def _left(self, ids: list[str]) -> str:
        from tqdm import tqdm

        if self.known:
            guess = statistics.median(self.known)
        elif self.times:
            guess = sum(self.times) / len(self.times)
        else:
            return "time left unknown: no figure was timed before"
        unknown = sum(self.estimates[i] is None for i in ids)
        seconds = sum(guess if self.estimates[i] is None else self.estimates[i] for i in ids)
        seconds *= self._pace()
        note = f", {unknown} never timed: a guess" if unknown else ""
        return f"~{tqdm.format_interval(seconds)} left{note}"

    def done(self, seconds: float, draw_seconds: float | None = None,
             estimates: dict[str, float | None] | None = None) -> None:  # fmt: skip
        """A figure finished in ``seconds`` (``draw_seconds`` of them drawing, the rest
        computing cached results); ``estimates``: the remaining figures' new ones."""
        i = self.ids[len(self.times)]
        self.times.append(seconds)
        if draw_seconds is not None and self.draw_estimates.get(i) is not None:
            self.draws.append((draw_seconds, self.draw_estimates[i]))
        if estimates:
            self.estimates.update(estimates)
        self.bar.update(1)

    def write(self, message: str) -> None:
        self.bar.write(message, file=sys.stderr)

    def close(self) -> None:
        self.bar.set_postfix_str("done", refresh=False)
        self.bar.set_description_str("figures", refresh=False)
        self.bar.close()


def _matching_entries(out_dir: Path) -> dict[str, dict]:
    """The manifest's entries whose PNG is on disk with the recorded hash.

    A run killed between a rename and a manifest write (SIGKILL) leaves one
    entry out of step; it is dropped, so the manifest never describes a file
    that is not there.
    """
    old = {}
    for e in read_manifest(out_dir)["figures"]:
        if not (isinstance(e, dict) and isinstance(e.get("id"), str)):
            continue
        file, sha = e.get("file"), e.get("sha256")
        if isinstance(file, str) and isinstance(sha, str) and "/" not in file:
            try:
                if hashlib.sha256((out_dir / file).read_bytes()).hexdigest() != sha:
                    continue
            except OSError:
                continue
        old[e["id"]] = e
    return old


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
      cache_dir: the cache's folder (default: :func:`actionkit.cache.default_cache_dir`).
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
    remove_stale_temporaries(out_dir)  # left by a run that was killed mid-write
    cache = Cache(cache_dir, force=force)
    old = _matching_entries(out_dir)
    # --force recomputes everything: the committed files are not read, so not checked
    reused = {s.id: not force and _reuses(s) for s in specs}
    estimates = {s.id: _estimate(old.get(s.id), cache, force, reused=reused[s.id])
                 for s in specs}  # fmt: skip
    # cheapest first, so a first run shows most figures early; never-timed ones last
    order = sorted(range(len(specs)), key=lambda i: (estimates[specs[i].id] is None,
                                                     estimates[specs[i].id] or 0.0, i))  # fmt: skip
    specs = [specs[i] for i in order]
    # the time left: in drawing order, a result several figures share is computed once
    charged: set = set()
    estimates = {s.id: _estimate(old.get(s.id), cache, force, charged, reused=reused[s.id])
                 for s in specs}  # fmt: skip

    versions = library_versions()  # per entry: an --only run may mix old and new entries
    entries: dict[str, dict] = {}
    failed: list[tuple[str, BaseException]] = []
    draw_estimates = {s.id: _draw_estimate(old.get(s.id)) for s in specs}
    bar = _Progress(specs, estimates, progress, draw_estimates)
    produced: set = set()  # names of the cached results this run has computed or read
    try:
        with _agg_backend(), _sigterm_as_interrupt():
            for i, spec in enumerate(specs):
                bar.start(i)
                start = time.perf_counter()
                try:
                    entry, tmp = _draw(spec, out_dir, cache, force)
                except Exception as err:  # noqa: BLE001 - reported, re-raised after the rest
                    failed.append((spec.id, err))
                    bar.write(
                        f"figure {spec.id!r} ({spec.function_name}) failed:\n"
                        + "".join(traceback.format_exception(err)).rstrip()
                    )
                else:
                    with _interrupts_held():  # the PNG and its entry land together
                        try:
                            commit_temporary(tmp, out_dir / spec.filename)
                        except BaseException:
                            tmp.unlink(missing_ok=True)
                            raise
                        entries[spec.id] = {**entry, "versions": versions}
                        _write_manifest(out_dir, known, old, entries, keep_others=True)
                # the rest re-estimated: what this figure computed is cached now
                if spec.id in entries:
                    produced.update(str(e["name"]) for e in entries[spec.id]["cache"])
                charged: set = set()
                rest = {s.id: _estimate(old.get(s.id), cache, force, charged, produced,
                                        reused[s.id])
                        for s in specs[i + 1 :]}  # fmt: skip
                drawn = entries[spec.id]["draw_time_s"] if spec.id in entries else None
                bar.done(time.perf_counter() - start, drawn, rest)
    finally:
        bar.close()
    # a complete run drops the entries of figures no longer registered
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
    with _manifest_lock(out_dir):
        # another run into the same folder may have drawn figures since this one started:
        # their entries (PNG on disk, hash matching) win over this run's starting snapshot
        base = {**old, **_matching_entries(out_dir)}
        merged = [entries.get(i, base.get(i)) for i in known if i in entries or i in base]
        if keep_others:
            merged += [e for i, e in base.items() if i not in known]
        manifest = {"generated_by": "actionkit figures", "figures": merged}
        with atomic_open(out_dir / MANIFEST, "w") as fh:
            json.dump(manifest, fh, indent=2)
            fh.write("\n")
    return manifest


@contextlib.contextmanager
def _manifest_lock(out_dir: Path):
    """An exclusive lock on ``out_dir``'s manifest for a read-merge-write (POSIX ``flock``
    on a lock file beside it; where there is none, no lock: one run at a time)."""
    try:
        import fcntl
    except ImportError:  # Windows
        yield
        return
    with open(out_dir / MANIFEST_LOCK, "a+b") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
