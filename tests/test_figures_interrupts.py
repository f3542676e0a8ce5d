"""Figure runs that are killed, terminated or interrupted leave no debris, and the
manifest never disagrees with the PNGs; the time estimate says what it knows."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from numerics import assert_close

from actionkit.cache import Cache
from actionkit.figures import make_figures, register, runner
from actionkit.figures.registry import unregister

ROOT = Path(__file__).resolve().parents[1]


def tiny(ctx):
    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1], [ctx.seed, 1])
    return fig


@contextlib.contextmanager
def registered(**figures):
    for fig_id, fn in figures.items():
        register(fig_id)(fn)
    try:
        yield
    finally:
        for fig_id in figures:
            unregister(fig_id)


def manifest(out: Path) -> dict:
    return {e["id"]: e for e in json.loads((out / "MANIFEST.json").read_text())["figures"]}


def assert_manifest_matches_disk(out: Path) -> None:
    for fig_id, e in manifest(out).items():
        png = out / e["file"]
        assert png.exists(), f"{fig_id}: listed but not on disk"
        assert hashlib.sha256(png.read_bytes()).hexdigest() == e["sha256"], fig_id


def temporaries(out: Path) -> list[str]:
    return sorted(p.name for p in out.rglob(".*.tmp*"))


_SCRIPT = """
import pathlib, sys, time
from matplotlib.figure import Figure
from actionkit.figures import make_figures, register

out, marker = sys.argv[1], sys.argv[2]

class SlowToSave(Figure):
    def savefig(self, fname, **kwargs):  # killed half-way through writing the PNG
        pathlib.Path(fname).write_bytes(b"half a PNG")
        pathlib.Path(marker).write_text("writing")
        time.sleep(120)

@register("test_quick")
def quick(ctx):
    fig = Figure(figsize=(1, 1)); fig.add_subplot().plot([0, 1]); return fig

@register("test_slow")
def slow(ctx):
    return SlowToSave(figsize=(1, 1))

make_figures(out_dir=out, only=["test_quick", "test_slow"], cache_dir=out + "/cache",
             progress=False)
"""


def _start_and_kill(tmp_path: Path, sig: int) -> tuple[Path, int]:
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(_SCRIPT))
    out, marker = tmp_path / "out", tmp_path / "started"
    proc = subprocess.Popen([sys.executable, str(script), str(out), str(marker)], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
        assert time.monotonic() < deadline, "the slow figure never started"
        time.sleep(0.05)
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    return out, proc.returncode


def test_sigterm_stops_the_run_cleanly(tmp_path):
    out, code = _start_and_kill(tmp_path, signal.SIGTERM)
    assert code != 0
    assert temporaries(out) == []  # handled like Ctrl-C: the half-drawn PNG is removed
    assert set(manifest(out)) == {"test_quick"}  # written as soon as its PNG landed
    assert not (out / "test_slow.png").exists()
    assert_manifest_matches_disk(out)


def test_the_next_run_removes_what_a_sigkill_left(tmp_path):
    out, code = _start_and_kill(tmp_path, signal.SIGKILL)
    assert code == -signal.SIGKILL
    left = temporaries(out)
    assert left and all(name.startswith(".test_slow.png.") for name in left)
    assert_manifest_matches_disk(out)
    with registered(test_other=tiny):
        make_figures(out_dir=out, only=["test_other"], cache_dir=tmp_path / "cache",
                     progress=False)  # fmt: skip
    assert temporaries(out) == []
    assert set(manifest(out)) == {"test_quick", "test_other"}
    assert_manifest_matches_disk(out)


def test_a_live_writers_temporary_is_left_alone(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    mine = out / f".test_other.png.{os.getpid()}.abcd1234.tmp.png"
    mine.write_bytes(b"being written")
    with registered(test_other=tiny):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", only=["test_other"], progress=False)
    assert mine.exists()


def test_sigint_during_the_manifest_write_is_held_until_it_is_written(tmp_path, monkeypatch):
    out = tmp_path / "out"
    real = runner._write_manifest
    sent = []

    def interrupted(*args, **kwargs):
        if not sent:
            sent.append(1)
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives mid-write
            time.sleep(0.05)
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "_write_manifest", interrupted)
    with registered(test_one=tiny, test_two=tiny):
        with pytest.raises(KeyboardInterrupt):
            make_figures(out_dir=out, cache_dir=tmp_path / "c", only=["test_one", "test_two"],
                         progress=False)  # fmt: skip
    assert sent
    assert set(manifest(out)) == {"test_one"}  # the run stopped after the first figure
    assert_manifest_matches_disk(out)
    assert temporaries(out) == []


def test_entries_that_disagree_with_their_png_are_dropped(tmp_path):
    out = tmp_path / "out"
    with registered(test_one=tiny, test_two=tiny):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", progress=False,
                     only=["test_one", "test_two"])  # fmt: skip
        (out / "test_two.png").write_bytes(b"replaced by a killed run")
        make_figures(out_dir=out, cache_dir=tmp_path / "c", progress=False, only=["test_one"])
    assert set(manifest(out)) == {"test_one"}
    assert_manifest_matches_disk(out)


# --- the estimate ---------------------------------------------------------------------------


def test_estimate_counts_missing_cached_results_and_says_when_it_guesses(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    drawn = []

    def fig(name):
        def draw(ctx):
            drawn.append(name)
            return tiny(ctx)

        return draw

    # test_costly drew in 1 s from a cache entry that took 100 s and is not in this cache
    old = [
        {"id": "test_costly", "wall_time_s": 1.0, "draw_time_s": 1.0,
         "cache": [{"name": "model", "key": "0" * 64, "compute_s": 100.0}]},
        {"id": "test_cheap", "wall_time_s": 4.0, "draw_time_s": 4.0, "cache": []},
    ]  # fmt: skip
    (out / "MANIFEST.json").write_text(json.dumps({"figures": old}))
    with registered(test_costly=fig("costly"), test_new=fig("new"), test_cheap=fig("cheap")):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", progress=True,
                     only=["test_costly", "test_new", "test_cheap"])  # fmt: skip
    err = capsys.readouterr().err
    assert drawn == ["cheap", "costly", "new"]  # cheapest first, never-timed last
    # 4 s + 101 s known, plus the new one guessed at the median (52.5 s)
    assert "02:37 left, 1 never timed: a guess" in err


def test_estimate_counts_a_result_two_figures_share_once(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    shared = {"name": "model", "key": "0" * 64, "compute_s": 100.0}
    old = [{"id": f"test_{n}", "wall_time_s": 1.0, "draw_time_s": 1.0, "cache": [shared]}
           for n in ("first", "second")]  # fmt: skip
    (out / "MANIFEST.json").write_text(json.dumps({"figures": old}))
    with registered(test_first=tiny, test_second=tiny):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", progress=True,
                     only=["test_first", "test_second"])  # fmt: skip
    err = capsys.readouterr().err
    # the first computes the model (101 s), the second reads it (1 s): not 202 s
    assert "~01:42 left" in err and "03:22" not in err


def test_a_figure_computing_what_another_was_charged_with_keeps_the_estimate_sane(
    tmp_path, capsys
):
    """test_a computes the result test_b was charged 100 s for: test_b is re-estimated at
    its drawing time, and test_a's computing does not read as a slow machine."""
    import re
    import time

    out = tmp_path / "out"
    out.mkdir()

    def compute():
        time.sleep(0.3)
        return [1.0]

    probe = Cache(tmp_path / "probe")  # the entry's real key, as the run will ask for it
    probe.get_or_compute("test_model", {}, compute)
    model = {"name": "test_model", "key": probe.events[0]["key"], "compute_s": 100.0}
    old = [
        {"id": "test_a", "wall_time_s": 1.0, "draw_time_s": 1.0, "cache": []},
        {"id": "test_b", "wall_time_s": 101.0, "draw_time_s": 1.0, "cache": [model]},
    ]
    (out / "MANIFEST.json").write_text(json.dumps({"figures": old}))

    def a(ctx):
        ctx.cache.get_or_compute("test_model", {}, compute)
        time.sleep(1.0)  # drawing as long as estimated: this machine's pace is 1
        return tiny(ctx)

    def b(ctx):
        ctx.cache.get_or_compute("test_model", {}, compute)
        return tiny(ctx)

    with registered(test_a=a, test_b=b):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", progress=True,
                     only=["test_a", "test_b"])  # fmt: skip
    left = re.findall(r"~(\d\d):(\d\d) left", capsys.readouterr().err)
    assert left and left[0] == ("01", "42")  # before: 1 s + 101 s
    assert int(left[-1][0]) * 60 + int(left[-1][1]) <= 5  # at test_b: its drawing only


def test_a_result_recomputed_under_a_new_key_is_not_counted_again(tmp_path, capsys):
    """The manifest recorded test_b's model under an older code's key; test_a computes the
    model under the current one: test_b is then estimated at its drawing time, not at the
    hour the old key's compute took (the old key is missing for good)."""
    import re

    out = tmp_path / "out"
    out.mkdir()
    model = {"name": "test_model", "key": "0" * 64, "compute_s": 3600.0}  # the old key
    old = [
        {"id": "test_a", "wall_time_s": 1.0, "draw_time_s": 1.0, "cache": []},
        {"id": "test_b", "wall_time_s": 3601.0, "draw_time_s": 1.0, "cache": [model]},
    ]
    (out / "MANIFEST.json").write_text(json.dumps({"figures": old}))

    def uses_model(ctx):
        ctx.cache.get_or_compute("test_model", {"code": "new"}, lambda: [1.0])
        return tiny(ctx)

    with registered(test_a=uses_model, test_b=uses_model):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", progress=True,
                     only=["test_a", "test_b"])  # fmt: skip
    left = re.findall(r"~(\d+:)?(\d\d):(\d\d) left", capsys.readouterr().err)
    assert left[0][0] == "1:"  # before anything ran: the old compute time is the best guess
    assert left[-1][0] == "" and int(left[-1][1]) == 0, left  # at test_b: seconds


def test_a_figure_drawn_from_committed_results_is_estimated_at_its_drawing(tmp_path):
    """A fresh clone has an empty cache, but a figure whose results are committed and
    current computes nothing: its estimate is its drawing time, not the hours its missing
    cache entries once took (a fresh clone read "~10:24:34 left" for 7 minutes of work)."""
    from actionkit.cache import Cache

    entry = {"id": "test_x", "wall_time_s": 3601.0, "draw_time_s": 1.0,
             "cache": [{"name": "model", "key": "0" * 64, "compute_s": 3600.0}]}  # fmt: skip
    empty = Cache(tmp_path / "empty")
    assert runner._estimate(entry, empty, force=False) == 3601.0
    assert runner._estimate(entry, empty, force=False, reused=True) == 1.0
    assert runner._estimate(entry, empty, force=True, reused=True) == 3601.0  # --force retrains

    def broken():
        raise OSError("unreadable")

    spec = type("Spec", (), {"reused": staticmethod(broken)})()
    assert runner._reuses(spec) is False  # a failing check counts as "computes"
    spec.reused = lambda: True
    assert runner._reuses(spec) is True


def test_estimate_of_a_cached_figure_is_its_drawing_time(tmp_path, capsys):
    out = tmp_path / "out"
    calls = []

    def cached(ctx):
        ctx.cache.get_or_compute("test_result", {}, lambda: calls.append(1) or [1.0])
        return tiny(ctx)

    with registered(test_cached=cached):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", only=["test_cached"], progress=False)
        entry = manifest(out)["test_cached"]
        assert entry["cache"][0]["name"] == "test_result" and len(calls) == 1
        cache = Cache(tmp_path / "c")
        warm = runner._estimate(entry, cache, force=False)
        cold = runner._estimate(entry, cache, force=True)
        assert_close(warm, entry["draw_time_s"], dtype=np.float64)
        assert_close(cold, entry["draw_time_s"] + entry["cache"][0]["compute_s"], dtype=np.float64)
        assert runner._estimate(entry, Cache(tmp_path / "empty"), force=False) == cold


def test_estimate_corrects_for_a_slower_machine():
    specs = [type("Spec", (), {"id": i})() for i in ("a", "b", "c")]
    bar = runner._Progress(specs, {"a": 1.0, "b": 10.0, "c": None}, enabled=False)
    assert bar._left(["a", "b", "c"]) == "~00:16 left, 1 never timed: a guess"  # 1 + 10 + median
    bar.done(2.0)  # "a" took twice its 1 s: weak evidence, the pace moves a little
    assert bar._left(["b", "c"]) == "~00:18 left, 1 never timed: a guess"  # 15.5 x 7 / 6
    bar.done(20.0)  # "b" took twice its 10 s too: now the rest go at about 2x
    assert bar._left(["c"]) == "~00:09 left, 1 never timed: a guess"  # 5.5 x 27 / 16


def test_a_sub_second_figure_taking_seconds_does_not_multiply_the_rest():
    """A figure estimated at 0.3 s (last time it read what another figure computed) that
    takes 7 s now must not make the next hour-long figure read as a day."""
    specs = [type("Spec", (), {"id": i})() for i in ("a", "b")]
    bar = runner._Progress(specs, {"a": 0.3, "b": 3600.0}, enabled=False,
                           draw_estimates={"a": 0.3, "b": 3600.0})  # fmt: skip
    bar.done(7.0, draw_seconds=7.0)
    left = bar._left(["b"])
    assert left.startswith("~2:") or left.startswith("~1:"), left  # 1-3 h, not 23 h


def test_two_runs_into_one_folder_keep_each_others_entries(tmp_path):
    """A run writes its manifest merged with what is on disk now, not with the manifest it
    read when it started: a second run that drew a figure meanwhile keeps its entry."""
    out = tmp_path / "out"
    with registered(test_a=tiny, test_b=tiny):
        make_figures(out_dir=out, cache_dir=tmp_path / "c", only=["test_a"], progress=False)
        started = runner._matching_entries(out)  # run 1's snapshot: test_a alone
        make_figures(out_dir=out, cache_dir=tmp_path / "c", only=["test_b"], progress=False)
        entry = dict(started["test_a"], wall_time_s=9.0)  # run 1 redraws test_a, then writes
        runner._write_manifest(out, ["test_a", "test_b"], started, {"test_a": entry},
                               keep_others=True)  # fmt: skip
        assert set(manifest(out)) == {"test_a", "test_b"}
        assert manifest(out)["test_a"]["wall_time_s"] == 9.0
