"""The figure registry, the runner, the manifest and the ``actionkit figures`` command."""

import contextlib
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from actionkit import cli
from actionkit.figures import FigureError, all_figures, make_figures, register
from actionkit.figures.registry import unregister

ROOT = Path(__file__).resolve().parents[1]
MANIFEST_FIELDS = {"id", "file", "function", "seed", "title", "wall_time_s", "versions"}


@contextlib.contextmanager
def registered(fig_id, fn, **kwargs):
    """Register a throwaway figure for one test and always remove it again."""
    register(fig_id, **kwargs)(fn)
    try:
        yield
    finally:
        unregister(fig_id)


def run(tmp_path, **kwargs):
    kwargs.setdefault("cache_dir", tmp_path / "cache")
    return make_figures(out_dir=tmp_path / "out", progress=False, **kwargs)


def leftovers(folder):
    """Temp files that an atomic write left behind (there should be none)."""
    return [p.name for p in Path(folder).rglob("*") if ".tmp" in p.name]


def test_list_prints_ids(capsys):
    assert cli.main(["figures", "--list"]) == 0
    out = capsys.readouterr().out
    ids = [line.split()[0] for line in out.splitlines()]
    assert ids == [s.id for s in all_figures()]
    assert "kinematic_tree" in ids


def test_list_as_a_module_subprocess():
    res = subprocess.run(
        [sys.executable, "-m", "actionkit", "figures", "--list"],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "kinematic_tree" in res.stdout


def test_import_is_light():
    code = (
        "import json, sys, time\n"
        "t = time.perf_counter()\n"
        "import actionkit, actionkit.cli, actionkit.cache, actionkit.figures\n"
        "t = time.perf_counter() - t\n"
        "heavy = sorted(m for m in ('jax', 'matplotlib', 'colour') if m in sys.modules)\n"
        "print(json.dumps([t, heavy]))\n"
    )
    start = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    wall = time.perf_counter() - start
    seconds, heavy = json.loads(res.stdout)
    assert heavy == []
    assert seconds < 2.0 and wall < 2.0


def test_register_rejects_duplicates_and_bad_ids():
    def first(ctx): ...

    def second(ctx): ...

    with registered("test_dup", first), pytest.raises(ValueError, match="already registered"):
        register("test_dup")(second)
    with pytest.raises(ValueError, match="snake_case"):
        register("Not An Id")


def test_kinematic_tree_png_and_manifest(tmp_path):
    manifest = run(tmp_path, only=["kinematic_tree"])
    png = tmp_path / "out" / "kinematic_tree.png"
    img = matplotlib.image.imread(png)
    assert img.shape[:2] == (900, 1500)  # 10 x 6 inches at 150 dpi
    rgb = img[..., :3].reshape(-1, 3)
    assert rgb.std() > 0.05 and len(np.unique(rgb, axis=0)) > 100  # drawn, and in colour

    on_disk = json.loads((tmp_path / "out" / "MANIFEST.json").read_text())
    assert on_disk == manifest
    (entry,) = on_disk["figures"]
    assert set(entry) >= MANIFEST_FIELDS
    assert entry["id"] == "kinematic_tree" and entry["file"] == "kinematic_tree.png"
    assert entry["function"] == "actionkit.figures.skeleton_figs:kinematic_tree"
    assert entry["seed"] == 0 and "kinematic tree" in entry["title"]
    assert 0 < entry["wall_time_s"] < 60
    assert entry["sha256"] == hashlib.sha256(png.read_bytes()).hexdigest()
    versions = entry["versions"]
    for lib in ("python", "actionkit", "numpy", "jax", "jaxlib", "matplotlib", "colour-science"):
        assert versions[lib] and versions[lib] != "not installed", lib
    assert leftovers(tmp_path / "out") == []

    # same drawing, same bytes: no timestamps or version tags in the PNG
    run(tmp_path, only=["kinematic_tree"])
    assert hashlib.sha256(png.read_bytes()).hexdigest() == entry["sha256"]


def test_only_merges_into_the_existing_manifest(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    old = {
        "id": "some_old_figure",
        "file": "some_old_figure.png",
        "function": "m:f",
        "seed": 3,
        "title": "kept",
        "wall_time_s": 1.0,
    }
    (out / "MANIFEST.json").write_text(json.dumps({"figures": [old]}))
    figures = run(tmp_path, only=["kinematic_tree"])["figures"]
    assert [e["id"] for e in figures] == ["kinematic_tree", "some_old_figure"]
    assert figures[1] == old
    # a full run drops entries of figures that are no longer registered; "full" over a
    # registry of one cheap figure (the real one trains models for most of an hour)
    from actionkit.figures import runner

    cheap = [s for s in all_figures() if s.id == "kinematic_tree"]
    monkeypatch.setattr(runner, "all_figures", lambda: cheap)
    assert [e["id"] for e in run(tmp_path)["figures"]] == ["kinematic_tree"]


def test_unknown_id_exits_2_and_lists_known_ids(tmp_path, capsys):
    status = cli.main(
        [
            "figures",
            "--only",
            "kinematic_tree",
            "no_such_figure",
            "--out",
            str(tmp_path / "out"),
            "--no-progress",
        ]
    )
    assert status == 2
    err = capsys.readouterr().err
    assert "no_such_figure" in err and "kinematic_tree" in err
    assert not (tmp_path / "out").exists()  # nothing drawn


def test_failing_figure_keeps_previous_png(tmp_path, capsys):
    from matplotlib.figure import Figure

    class HalfWritten(Figure):
        """A figure whose save dies half-way through writing the file."""

        def savefig(self, fname, **kwargs):
            Path(fname).write_bytes(b"\x89PNG half a file")
            raise OSError("disk full while saving")

    state = {"fail": False}

    def flaky(ctx):
        fig = (HalfWritten if state["fail"] else Figure)(figsize=(2, 1))
        fig.add_subplot().plot([0, 1], [1, 0])
        return fig

    with registered("test_flaky", flaky, title="flaky"):
        run(tmp_path, only=["test_flaky"])
        png = tmp_path / "out" / "test_flaky.png"
        before = png.read_bytes()
        entry = json.loads((tmp_path / "out" / "MANIFEST.json").read_text())["figures"]

        state["fail"] = True
        with pytest.raises(FigureError) as info:
            run(tmp_path, only=["test_flaky", "kinematic_tree"])
        assert info.value.failed == ["test_flaky"]
        assert isinstance(info.value.__cause__, OSError)
        assert png.read_bytes() == before
        assert leftovers(tmp_path / "out") == []
        figures = json.loads((tmp_path / "out" / "MANIFEST.json").read_text())["figures"]
        assert [e for e in figures if e["id"] == "test_flaky"] == entry  # old entry kept
        assert (tmp_path / "out" / "kinematic_tree.png").exists()  # the others still drawn

        capsys.readouterr()
        status = cli.main(
            [
                "figures",
                "--only",
                "test_flaky",
                "--out",
                str(tmp_path / "out"),
                "--cache",
                str(tmp_path / "cache"),
                "--no-progress",
            ]
        )
        assert status == 1
        err = capsys.readouterr().err
        assert "test_flaky" in err and "disk full while saving" in err
        assert png.read_bytes() == before


def test_cached_results_are_reused_until_forced(tmp_path):
    calls = []

    def expensive():
        calls.append(1)
        return np.full((20, 30, 3), 200, np.uint8)

    def cached(ctx):
        return ctx.cache.get_or_compute("test_counter", {"size": [20, 30]}, expensive)

    with registered("test_cached", cached):
        run(tmp_path, only=["test_cached"])
        run(tmp_path, only=["test_cached"])
        assert len(calls) == 1  # second run only redraws
        run(tmp_path, only=["test_cached"], force=True)
        assert len(calls) == 2
        # an image array is written as is
        assert matplotlib.image.imread(tmp_path / "out" / "test_cached.png").shape[:2] == (20, 30)


def test_progress_uses_previous_wall_times(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    old = {"id": "kinematic_tree", "wall_time_s": 125.0}
    (out / "MANIFEST.json").write_text(json.dumps({"figures": [old]}))
    make_figures(out_dir=out, only=["kinematic_tree"], cache_dir=tmp_path / "cache", progress=True)
    err = capsys.readouterr().err
    assert "kinematic_tree" in err and "02:05 left" in err  # 125 s, from the old manifest
