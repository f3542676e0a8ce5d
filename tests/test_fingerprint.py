"""Fingerprints of committed results (``actionkit.fingerprint``)."""

from __future__ import annotations

import sys

import pytest

from actionkit import fingerprint as FP

SOURCE = '''"""A module."""

WEIGHT = 1.0  # the weight


def loss(x):
    """Squared."""
    return WEIGHT * x**2
'''


def test_docstrings_comments_and_layout_do_not_change_the_digest():
    same = SOURCE.replace('"""Squared."""', '"""The square, weighted."""')
    same = same.replace("# the weight", "# why this weight").replace("x**2", "x ** 2")
    assert FP.source_digest(same) == FP.source_digest(SOURCE)


def test_constants_and_expressions_change_the_digest():
    base = FP.source_digest(SOURCE)
    assert FP.source_digest(SOURCE.replace("WEIGHT = 1.0", "WEIGHT = 2.0")) != base
    assert FP.source_digest(SOURCE.replace("x**2", "x**3")) != base


def test_source_that_does_not_parse_is_named():
    with pytest.raises(ValueError, match="where.py: not Python source"):
        FP.source_digest("def (:\n", "where.py")


def test_a_fingerprint_follows_config_code_and_data(tmp_path, monkeypatch):
    pkg = tmp_path / "fp_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "losses.py").write_text(SOURCE)
    data = tmp_path / "clips.bin"
    data.write_bytes(b"abc")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert FP.package_modules("fp_pkg") == ["fp_pkg", "fp_pkg.losses"]
    base = FP.fingerprint({"steps": 3}, ["fp_pkg.losses"], [data])
    assert len(base) == 16 and base == FP.fingerprint({"steps": 3}, ["fp_pkg.losses"], [data])
    assert FP.fingerprint({"steps": 4}, ["fp_pkg.losses"], [data]) != base
    data.write_bytes(b"abd")
    assert FP.fingerprint({"steps": 3}, ["fp_pkg.losses"], [data]) != base
    data.write_bytes(b"abc")
    (pkg / "losses.py").write_text(SOURCE.replace("1.0", "0.5"))
    sys.modules.pop("fp_pkg.losses", None)
    assert FP.fingerprint({"steps": 3}, ["fp_pkg.losses"], [data]) != base


def test_an_unknown_module_is_refused():
    with pytest.raises(ValueError, match="no source file"):
        FP.code_digest(["sys"])
