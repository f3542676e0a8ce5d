"""Learning-curve files (``actionkit.curves``): round trip, thinning, and refusals."""

import json

import numpy as np
import pytest

from actionkit import curves

FIELDS = {"epoch": "epochs done", "loss": "training loss"}


def _run(n, **kw):
    curves_ = {"epoch": np.arange(1, n + 1), "loss": np.linspace(2, 1, n)}
    return {"method": "full", "seed": 0, "steps": [3, n], "converged": True, "best_epoch": 2,
            "curves": curves_, **kw}  # fmt: skip


def test_round_trip_keeps_nan_as_not_measured(tmp_path):
    run = _run(5)
    run["curves"]["loss"][1] = np.nan
    path = curves.write_curves(tmp_path / "c.json", [run], {"dataset": "toy"}, FIELDS)
    doc = curves.load_curves(path)
    assert doc["meta"] == {"dataset": "toy"} and doc["fields"] == FIELDS
    (back,) = doc["runs"]
    np.testing.assert_array_equal(back["curves"]["loss"], run["curves"]["loss"])
    assert back["converged"] is True and back["steps"] == [3, 5]
    assert "NaN" not in path.read_text()  # strict JSON: null, not NaN


def test_long_runs_are_thinned_keeping_both_ends(tmp_path):
    path = curves.write_curves(tmp_path / "c.json", [_run(1000)], {}, FIELDS)
    (back,) = curves.load_curves(path)["runs"]
    epoch = back["curves"]["epoch"]
    assert len(epoch) <= curves.MOST_POINTS and epoch[0] == 1 and epoch[-1] == 1000
    assert np.all(np.diff(epoch) > 0)
    np.testing.assert_array_equal(curves.thinned(7), np.arange(7))


def test_bad_documents_are_refused(tmp_path):
    with pytest.raises(ValueError, match="fields"):
        curves.write_curves(tmp_path / "c.json", [_run(3)], {}, {"epoch": "x"})
    bad = _run(3)
    bad["curves"]["loss"] = bad["curves"]["loss"][:2]
    with pytest.raises(ValueError, match="one length"):
        curves.write_curves(tmp_path / "c.json", [bad], {}, FIELDS)
    with pytest.raises(ValueError, match="converged"):
        curves.write_curves(tmp_path / "c.json", [_run(3, converged="yes")], {}, FIELDS)
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"schema": "something-else"}))
    with pytest.raises(ValueError, match="schema"):
        curves.load_curves(path)
    assert not (tmp_path / "c.json").exists()  # nothing half-written by the refusals
