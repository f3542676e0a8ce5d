"""Seeded mutation tests of the kit's own file formats (``tests/mutants.py``).

For each format a subprocess with a memory limit and a time limit writes a valid file
with the kit's writer, loads its valid variants (reordered members and keys, re-indented
JSON: refusing everything fails here), then loads 200 mutants: truncations, bit flips and
edits of one JSON value or one array. Every mutant must load cleanly or be refused with
the format's own error (the cache: a warning and a recompute, never an exception); a
crash, a hang, an allocation past the limit or any other exception fails the test.
"""

import json

import pytest
from isolation import run_isolated

FORMATS = ("bank", "prior", "regressor", "predictor", "actor", "cache", "results", "curves",
           "manifest")  # fmt: skip
MUTANTS = 200


@pytest.mark.parametrize("fmt", FORMATS)
def test_mutants_load_cleanly_or_are_refused_by_the_formats_error(fmt):
    seed = FORMATS.index(fmt)
    out = run_isolated(f"""
        import json
        from tests.mutants import run
        print("@@SUMMARY@@" + json.dumps(run({fmt!r}, {MUTANTS}, {seed})))
    """, timeout=150, memory_gib=3.0)  # fmt: skip
    assert not out.crashed and out.raised is None, out.describe()
    line = next(x for x in out.stdout.splitlines() if x.startswith("@@SUMMARY@@"))
    summary = json.loads(line[len("@@SUMMARY@@"):])
    assert summary["other"] == [], summary["other"][:5]
    assert summary["variants"] >= 1  # valid rewrites load
    assert summary["loaded"] + summary["refused"] == MUTANTS
    if fmt != "cache":  # a damaged cache entry is a miss, which _load reports, not raises
        assert summary["refused"] > MUTANTS // 2, summary
