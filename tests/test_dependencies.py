"""pyproject.toml and environment.yml name the same packages with the same pins."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# PyPI name -> conda-forge name, where they differ
CONDA_NAMES = {"matplotlib": "matplotlib-base"}


def _split(requirement: str) -> tuple[str, str]:
    """``"numpy>=1.26,<3  # why"`` -> ``("numpy", ">=1.26,<3")``."""
    requirement = requirement.split("#", 1)[0].strip()
    name, spec = re.match(r"([A-Za-z0-9_.\-]+)\s*(.*)", requirement).groups()
    return name.lower().replace("_", "-"), spec.replace(" ", "")


def pyproject_requirements() -> dict[str, str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"]) + list(project["optional-dependencies"]["test"])
    return dict(_split(r) for r in reqs)


def environment_requirements() -> dict[str, str]:
    """The conda and pip entries of environment.yml (a flat list; no YAML library needed)."""
    out = {}
    text = (ROOT / "environment.yml").read_text()
    for line in text.split("\ndependencies:", 1)[1].splitlines():
        item = re.match(r"\s*-\s+(?!-e\b)([^#:]+?)\s*(#.*)?$", line)
        if item and item.group(1) not in ("pip",):
            name, spec = _split(item.group(1))
            out[name] = spec
    return out


def test_same_packages_and_pins():
    want = {CONDA_NAMES.get(k, k): v for k, v in pyproject_requirements().items()}
    have = environment_requirements()
    have.pop("python", None)
    missing = sorted(set(want) - set(have))
    extra = sorted(set(have) - set(want))
    assert not missing, f"environment.yml lacks {missing}"
    assert not extra, f"environment.yml has packages pyproject.toml does not: {extra}"
    differ = {k: (want[k], have[k]) for k in want if want[k] != have[k]}
    assert not differ, f"pins differ (pyproject, environment.yml): {differ}"


def test_python_versions_agree():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    env = (ROOT / "environment.yml").read_text()
    assert f"python{project['requires-python']}" in env.replace(" ", "")
