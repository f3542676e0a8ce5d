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


IO_SOURCE = SOURCE + '''
FILE_IO = ("load_weight", "Table.save")


def load_weight(path):
    return float(open(path).read())


class Table:
    def rows(self):
        return [WEIGHT]

    def save(self, path):
        open(path, "w").write(str(self.rows()))
'''


def test_file_io_definitions_are_left_out_of_the_digest():
    base = FP.source_digest(IO_SOURCE)
    # the readers and writers it names may change...
    assert FP.source_digest(IO_SOURCE.replace("float(open", "int(open")) == base
    assert FP.source_digest(IO_SOURCE.replace('"w").write', '"x").write')) == base
    # ...the rest of the module still counts, the class's other methods included
    assert FP.source_digest(IO_SOURCE.replace("WEIGHT = 1.0", "WEIGHT = 2.0")) != base
    assert FP.source_digest(IO_SOURCE.replace("return [WEIGHT]", "return []")) != base
    # naming one more definition is a change of what counts
    assert FP.source_digest(IO_SOURCE.replace('"Table.save")', '"Table.save", "loss")')) != base


def test_file_io_names_must_exist_and_be_literal():
    with pytest.raises(ValueError, match="where.py: FILE_IO: 'Table.load' is not"):
        FP.source_digest(IO_SOURCE.replace('"Table.save"', '"Table.load"'), "where.py")
    with pytest.raises(ValueError, match="where.py: FILE_IO: expected 'module' or a tuple"):
        FP.source_digest(IO_SOURCE.replace('("load_weight", "Table.save")', "NAMES"), "where.py")


def test_a_file_io_module_is_left_out_of_the_fingerprint(tmp_path, monkeypatch):
    pkg = tmp_path / "fp_io_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "losses.py").write_text(SOURCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    base = FP.fingerprint({}, FP.package_modules("fp_io_pkg"))
    (pkg / "files.py").write_text('FILE_IO = "module"\n\ndef save(x):\n    return x\n')
    assert FP.package_modules("fp_io_pkg") == ["fp_io_pkg", "fp_io_pkg.files", "fp_io_pkg.losses"]
    assert FP.fingerprint({}, FP.package_modules("fp_io_pkg")) == base
    (pkg / "other.py").write_text("def save(x):\n    return x\n")
    assert FP.fingerprint({}, FP.package_modules("fp_io_pkg")) != base
