"""The one registry that maps each figure's id to the function that draws it.

A figure module decorates its drawing functions::

    @register("kinematic_tree", title="SMPL's kinematic tree")
    def kinematic_tree(ctx: FigureContext) -> matplotlib.figure.Figure: ...

and is listed in :data:`FIGURE_MODULES`, so :func:`all_figures` (and with it
``actionkit figures``) finds it. A drawing function returns a matplotlib
``Figure`` or an ``[H, W, 3|4]`` uint8 image; it takes its randomness from
``ctx.key`` and its expensive results from ``ctx.cache.get_or_compute``.

This module imports neither matplotlib nor JAX.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: keep `import actionkit.figures` light
    from ..cache import Cache

# Modules that register figures, imported by all_figures(); new figure modules append here.
FIGURE_MODULES: list[str] = [
    "actionkit.figures.skeleton_figs",
    "actionkit.figures.rotation_figs",
    "actionkit.figures.body_figs",
    "actionkit.figures.motion_figs",
    "actionkit.figures.memory_figs",
    "actionkit.figures.estimate_figs",
    "actionkit.figures.predict_figs",
    "actionkit.figures.actor_figs",
    "actionkit.figures.classifier_figs",
]

DEFAULT_DPI = 150
_ID = re.compile(r"[a-z][a-z0-9_]*\Z")


@dataclasses.dataclass
class FigureContext:
    """What a drawing function gets.

    Attributes:
      key: ``jax.random.key(seed)``: the figure's only source of randomness.
      seed: the integer behind ``key`` (for numpy-only code).
      cache: where expensive results live (``cache.get_or_compute``).
      force: True under ``--force``: cached results are being recomputed.
      out_dir: the folder the PNGs go to; a figure may write side files there (the
        predictor's tables write ``results/*.json`` and markdown), atomically.
    """

    key: Any
    seed: int
    cache: Cache
    force: bool = False
    out_dir: Any = None


@dataclasses.dataclass(frozen=True)
class FigureSpec:
    """A registered figure: ``func(ctx)`` draws ``filename`` (a PNG in the output folder)."""

    id: str
    func: Callable[[FigureContext], Any]
    seed: int
    filename: str
    title: str
    dpi: int = DEFAULT_DPI
    # () -> bool: True when the figure's expensive results are committed and current, so
    # it draws from figures/results and computes nothing (the time-left estimate uses it)
    reused: Callable[[], bool] | None = None

    @property
    def function_name(self) -> str:
        """``module:qualname`` of the drawing function, as the manifest records it."""
        return f"{self.func.__module__}:{self.func.__qualname__}"


_REGISTRY: dict[str, FigureSpec] = {}  # insertion order is registration order


def register(id: str, *, seed: int = 0, title: str = "", dpi: int = DEFAULT_DPI,
             reused: Callable[[], bool] | None = None):  # fmt: skip
    """Decorator: register ``fn(ctx) -> Figure | image`` as figure ``id`` (drawn to ``id.png``).

    ``reused()``, when given, says whether the figure's expensive results are committed
    and current (it then computes nothing: the time left counts its drawing only).
    Ids are lower_snake_case and unique; registering a second function under
    a taken id raises ``ValueError``. Re-registering the *same* function
    (``importlib.reload`` of its module in a notebook) replaces the entry.
    """
    if not isinstance(id, str) or not _ID.match(id):
        raise ValueError(f"id: expected lower_snake_case like 'kinematic_tree', got {id!r}")

    def decorator(fn):
        spec = FigureSpec(
            id=id, func=fn, seed=int(seed), filename=f"{id}.png", title=title, dpi=int(dpi),
            reused=reused,
        )
        old = _REGISTRY.get(id)
        if old is not None and old.function_name != spec.function_name:
            raise ValueError(
                f"figure id {id!r} is already registered by {old.function_name}; "
                f"cannot register {spec.function_name} under it too"
            )
        _REGISTRY[id] = spec
        return fn

    return decorator


def register_bound(id: str, fn: Callable, *args, namespace: dict, title: str = "", **kw):
    """Register ``fn(ctx, *args)`` as figure ``id``: one drawing function serves a family
    of figures (a table per dataset, say). The bound function is named ``id``, lives in
    ``fn``'s module and is put in ``namespace`` (that module's ``globals()``) under ``id``,
    so ``module:id`` names it in the manifest and a reload re-registers it in place."""

    def draw(ctx: FigureContext):
        return fn(ctx, *args)

    draw.__name__ = draw.__qualname__ = id
    draw.__module__ = fn.__module__
    draw.__doc__ = fn.__doc__
    namespace[id] = register(id, title=title, **kw)(draw)
    return draw


def unregister(id: str) -> None:
    """Remove figure ``id`` (tests register throwaway figures and clean up after)."""
    _REGISTRY.pop(id, None)


def all_figures() -> list[FigureSpec]:
    """Every registered figure, in registration order, after importing :data:`FIGURE_MODULES`."""
    for name in FIGURE_MODULES:
        importlib.import_module(name)
    return list(_REGISTRY.values())


def get_figure(id: str) -> FigureSpec:
    """The spec of figure ``id``; ``KeyError`` listing the known ids otherwise."""
    specs = {s.id: s for s in all_figures()}
    if id not in specs:
        raise KeyError(f"unknown figure id {id!r}; known ids: {', '.join(specs)}")
    return specs[id]
