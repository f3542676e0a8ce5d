"""The ``actionkit`` command line.

    actionkit figures [--list] [--only ID ...] [--force] [--out DIR] [--cache DIR]
    actionkit build-body [--preset default|full|test] [--out FILE] [--check]
    actionkit build-cmu [--cmu-dir DIR] [--out FILE]
    actionkit notebooks [--execute] [--only NAME ...]

Each subcommand is a pair of functions in :data:`COMMANDS`: one adds its
arguments to an argparse sub-parser, one runs it and returns the exit status.
Heavy modules are imported inside the run functions so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable


def _figures_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--list", action="store_true", help="list the figure ids and titles, draw nothing"
    )
    p.add_argument("--only", nargs="+", metavar="ID", help="draw only these figures")
    p.add_argument(
        "--force",
        action="store_true",
        help="recompute cached results (trained models, metrics) instead of reusing them",
    )
    p.add_argument(
        "--out",
        default="figures",
        metavar="DIR",
        help="output folder for the PNGs and MANIFEST.json (default: figures)",
    )
    p.add_argument(
        "--cache",
        default=None,
        metavar="DIR",
        help="cache folder (default: $ACTIONKIT_CACHE, else .cache/actionkit in the checkout)",
    )
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def _figures_run(args: argparse.Namespace) -> int:
    from .figures import FigureError, UnknownFigureError, all_figures, make_figures

    if args.list:
        specs = all_figures()
        width = max((len(s.id) for s in specs), default=0)
        for s in specs:
            print(f"{s.id:<{width}}  {s.title}".rstrip())
        return 0
    try:
        manifest = make_figures(
            out_dir=args.out,
            only=args.only,
            force=args.force,
            cache_dir=args.cache,
            progress=args.progress,
        )
    except UnknownFigureError as err:
        print(f"actionkit figures: {err}", file=sys.stderr)
        return 2
    except FigureError as err:  # the runner already printed each traceback
        print(f"actionkit figures: {err}; their previous PNGs are kept", file=sys.stderr)
        return 1
    n = len(set(args.only)) if args.only else len(all_figures())
    print(f"wrote {n} figure(s) and {len(manifest['figures'])}-entry MANIFEST.json to {args.out}")
    return 0


def _build_body_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--preset",
        default="default",
        choices=["default", "full", "test"],
        help="build size: default (~6,890 vertices), full (MakeHuman's 13,380), test (small)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="model file to write (.npz or .pkl; default: the kit's packaged body)",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="rebuild and compare with the packaged body instead of writing it",
    )
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def _build_body_run(args: argparse.Namespace) -> int:
    from .body.makehuman import build

    if args.check and args.out:
        print(
            "actionkit build-body: --check compares with the packaged body; drop --out",
            file=sys.stderr,
        )
        return 2
    result = build.build_body(build.PRESETS[args.preset], progress=args.progress)
    if args.check:
        diff = build.compare_with_packaged(result.model)
        for key, value in diff.items():
            print(f"{key:12s} max |difference| {value:.3g}")
        same = all(v == 0 for v in diff.values())
        print("identical to the packaged body" if same else "differs from the packaged body")
        return 0 if same else 1
    path = build.write_body(result, args.out or build.BODY_FILE)
    print(f"wrote {path} ({result.model.num_vertices} vertices) and its report")
    return 0


def _build_cmu_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--cmu-dir",
        default=None,
        metavar="DIR",
        help="folder of CMU BVH clips with MANIFEST.csv "
        "(default: $ACTIONKIT_CMU_DIR or ../shared/data/cmu)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="clip file (default: the kit's packaged CMU clips)",
    )
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def _build_cmu_run(args: argparse.Namespace) -> int:
    from .motion import cmu

    kwargs = {"progress": args.progress}
    if args.cmu_dir:
        kwargs["root"] = args.cmu_dir
    if args.out:
        kwargs["out"] = args.out
    clips = cmu.build_cmu_dataset(**kwargs)
    print(f"retargeted {len(clips)} CMU clips onto the kit's body")
    return 0


def _notebooks_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--execute",
        action="store_true",
        help="also run the instructor and student copies and store their outputs",
    )
    p.add_argument("--only", nargs="+", metavar="NAME", help="execute only notebooks named so")


def _notebooks_run(args: argparse.Namespace) -> int:
    from . import notebooks

    return notebooks.run(execute=args.execute, only=args.only)


# name -> (help, add arguments, run)
COMMANDS: dict[str, tuple[str, Callable, Callable[[argparse.Namespace], int]]] = {
    "figures": ("draw the registered figures into a folder", _figures_args, _figures_run),
    "build-body": (
        "build the kit's SMPL-format body from the MakeHuman assets",
        _build_body_args,
        _build_body_run,
    ),
    "build-cmu": (
        "retarget the CMU motion-capture clips onto the kit's body",
        _build_cmu_args,
        _build_cmu_run,
    ),
    "notebooks": (
        "make the student notebooks from notebooks/solutions (and run both copies)",
        _notebooks_args,
        _notebooks_run,
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="actionkit", description="The actionkit teaching kit.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_text, add_args, _) in COMMANDS.items():
        add_args(sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``actionkit ARGV``; return the exit status (2 for usage errors)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit:  # --help or a usage error: return, don't exit, for callers
        return exit.code if isinstance(exit.code, int) else (0 if exit.code is None else 2)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    return COMMANDS[args.command][2](args)
