#!/usr/bin/env python3
"""The kit's two quick-start commands, with nothing needed but Python >= 3.11.

    python3 tasks.py figures   # regenerate every figure into figures/
    python3 tasks.py test      # unit tests + strict nbval over notebooks/
    python3 tasks.py lab       # JupyterLab with live widgets (installs the extras)
    python3 tasks.py notebooks # instructors: student copies from notebooks/solutions, run both

Each creates a virtual environment in ``.venv`` when it is missing (override
with ``ACTIONKIT_VENV``), installs the kit into it in editable mode with its
test extra, and reinstalls only when ``pyproject.toml`` changes. Arguments after
the command go to ``actionkit figures`` or to pytest. ``python3 tasks.py bench``
runs the benchmarks under ``benchmarks/``. ``ACTIONKIT_EXTRAS`` picks the extras to
install (default ``test``; CI adds ``browser`` for the end-to-end browser test).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("ACTIONKIT_VENV", ROOT / ".venv"))
EXTRAS = os.environ.get("ACTIONKIT_EXTRAS", "test")


def _venv_python() -> Path:
    sub = ("Scripts", "python.exe") if os.name == "nt" else ("bin", "python")
    return VENV.joinpath(*sub)


def _run(cmd, **kwargs) -> int:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    return subprocess.call([str(c) for c in cmd], **kwargs)


def ensure_env(extras: str = EXTRAS) -> Path:
    """Create or update the virtual environment; return its python."""
    if sys.version_info < (3, 11):  # noqa: UP036 - this script may run on any python3
        sys.exit(f"actionkit needs Python >= 3.11, this is {sys.version.split()[0]}")
    py = _venv_python()
    stamp = VENV / ".actionkit-installed"
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + extras.encode()).hexdigest()
    if py.exists() and stamp.exists() and stamp.read_text().strip() == want:
        return py
    if not py.exists():
        print(f"creating a virtual environment in {VENV}", flush=True)
        try:
            venv.create(VENV, with_pip=True, clear=VENV.exists())
        except Exception as err:  # e.g. Debian without python3-venv
            sys.exit(f"could not create {VENV} ({err}); on Debian/Ubuntu: apt install python3-venv")
    quiet = ["-q"] if os.environ.get("CI") else []
    if _run([py, "-m", "pip", "install", *quiet, "--upgrade", "pip"]) != 0:
        sys.exit("pip upgrade failed")
    if _run([py, "-m", "pip", "install", *quiet, "-e", f"{ROOT}[{extras}]"]) != 0:
        sys.exit("installing actionkit failed")
    stamp.write_text(want + "\n")
    return py


def compile_cache_env() -> dict:
    """The environment with JAX's persistent compilation cache in ``.cache/jax``: a
    notebook's kernel, the figures and the tests compile the same steps again and again
    (every student notebook repeats its solution's), and a compile of a training step
    costs seconds. The compiled programs are the same, so are the numbers."""
    env = dict(os.environ)
    env.setdefault("JAX_COMPILATION_CACHE_DIR", str(ROOT / ".cache" / "jax"))
    env.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
    return env


# one pytest worker per core; a notebook's cells, and a test module's tests, stay together on
# one worker (loadscope), in order, sharing their kernel and module fixtures. They are handed
# out in the order given (notebooks first: they are the longest, and a long one left for the
# end would run alone), not by their number of tests. ``-n 0`` runs all in this process
PARALLEL = ["-n", "auto", "--dist", "loadscope", "--no-loadscope-reorder"]


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("figures", "test", "bench", "env", "lab", "notebooks"):
        print(__doc__)
        return 2
    command, rest = argv[0], argv[1:]
    if command == "lab":
        py = ensure_env(",".join(sorted(set(EXTRAS.split(",")) | {"interactive"})))
        return _run([py, "-m", "jupyter", "lab", str(ROOT / "notebooks"), *rest], cwd=ROOT,
                    env=compile_cache_env())  # fmt: skip
    py = ensure_env()
    if command == "env":
        print(py)
        return 0
    if command in ("figures", "notebooks"):
        return _run([py, "-m", "actionkit", command, *rest], cwd=ROOT, env=compile_cache_env())
    if command == "bench":
        status = 0
        for script in sorted((ROOT / "benchmarks").glob("bench_*.py")):
            status |= _run([py, script, *rest], cwd=ROOT)
        return status
    # notebooks under nbval show static images: the same cells give live widgets in a lab
    env = {**compile_cache_env(), "ACTIONKIT_VIEWER": "static"}
    return _run(
        [py, "-m", "pytest", "notebooks", "tests", "--nbval", "--nbval-current-env",
         "--nbval-sanitize-with", "notebooks/sanitize.cfg", "--nbval-cell-timeout", "900",
         *PARALLEL, *rest],
        cwd=ROOT, env=env,
    )  # fmt: skip


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
