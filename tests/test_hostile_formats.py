"""One test per class of hostile file found in the kit's own formats: memory banks, pose
priors, trained models (regressor, predictor, ACTOR), cache entries, result records,
curves and the figures manifest. Each must end in the format's clear error (the cache: a
warning and a recompute), in bounded time and memory; anything that could hang or
allocate runs in a subprocess (``tests/isolation.py``). The seeded mutants of every
format are in ``tests/test_file_mutations.py``.
"""

import io
import json
import os
import struct
import zipfile

import numpy as np
import pytest
from isolation import run_isolated
from mutants import LOADERS, WRITERS, error, reader

from actionkit.cache import Cache, CacheWarning
from actionkit.estimate import regressor as R
from actionkit.estimate.prior import PriorFormatError, load_prior
from actionkit.figures.runner import ManifestError, ManifestWarning, load_manifest, read_manifest
from actionkit.memory.bank import BankFormatError, load_bank
from actionkit.predict import tables

NPZ_LOADERS = {k: LOADERS[k] for k in ("bank", "prior", "regressor", "predictor", "actor")}
JSON_LOADERS = {k: LOADERS[k] for k in ("results", "curves", "manifest")}


def _valid(tmp_path, fmt):
    path = tmp_path / (f"{fmt}.npz" if fmt in NPZ_LOADERS or fmt == "cache" else f"{fmt}.json")
    WRITERS[fmt](path)
    return path


def _members(path) -> list[tuple[str, bytes]]:
    with zipfile.ZipFile(path) as z:
        return [(i.filename, z.read(i)) for i in z.infolist()]


def _rezip(path, members, compression=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", compression) as z:
        for name, data in members:
            z.writestr(name, data)
    return path


def _npy_header(text: str, payload: bytes = b"") -> bytes:
    """A .npy 1.0 file whose header is ``text`` (padded as NumPy pads), then ``payload``."""
    head = text.encode("latin1")
    pad = (-(10 + len(head) + 1)) % 64
    head += b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head + payload


def _with_header(path, edit):
    """The npz at ``path`` with its JSON header replaced by ``edit(header)`` (text or dict)."""
    members = _members(path)
    for i, (name, data) in enumerate(members):
        if name == "header_json.npy":
            header = json.loads(np.lib.format.read_array(io.BytesIO(data)).tobytes())
            new = edit(header)
            text = new if isinstance(new, str) else json.dumps(new)
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.frombuffer(text.encode(), np.uint8))
            members[i] = (name, buf.getvalue())
    return _rezip(path, members)


def _load(fmt, path):
    return reader(fmt)(path)


# --- the shared .npz reader ------------------------------------------------------------------


def _patch_flags(data: bytes, flag: int) -> bytes:
    """Set general-purpose flag bits in every local and central header of a zip."""
    out = bytearray(data)
    for sig, at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = out.find(sig)
        while i >= 0:
            old = struct.unpack_from("<H", out, i + at)[0]
            struct.pack_into("<H", out, i + at, old | flag)
            i = out.find(sig, i + 4)
    return bytes(out)


@pytest.mark.parametrize("fmt", sorted(NPZ_LOADERS))
def test_an_encrypted_member_is_refused_by_name(tmp_path, fmt):
    path = _valid(tmp_path, fmt)
    path.write_bytes(_patch_flags(path.read_bytes(), 0x1))
    with pytest.raises(error(fmt), match="an encrypted member"):
        _load(fmt, path)


def test_an_unsupported_compression_method_is_refused_by_name(tmp_path):
    path = _valid(tmp_path, "bank")
    _rezip(path, _members(path), zipfile.ZIP_LZMA)
    with pytest.raises(BankFormatError, match=r"compression method 14; expected 0 .stored."):
        load_bank(path)


def test_a_duplicate_member_name_is_refused(tmp_path):
    path = _valid(tmp_path, "prior")
    members = _members(path)
    weights = next(m for m in members if m[0] == "weights.npy")
    with pytest.warns(UserWarning, match="Duplicate name"):
        _rezip(path, [*members, weights])
    with pytest.raises(PriorFormatError, match="weights.npy: the archive holds 2 members"):
        load_prior(path)


@pytest.mark.parametrize("header, fragment", [
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (-1, 3), }", "none negative"),
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (2**62, 2**62), }", "malformed"),
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (4611686018427387904, "
     "4611686018427387904), }", "over the limit"),
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (3,", "malformed .npy header"),
    ("{'descr': '<f4', 'fortran_order': False, 'shape': " + "(" * 3000 + ")" * 3000 + "}",
     "malformed .npy header"),
    ("\"\"\"", "malformed .npy header"),
    ("{'descr': '<f4', 'fortran_order': False, 'shape': (1,)*40, }", "malformed"),
])  # fmt: skip
def test_bad_npy_headers_are_refused_with_the_file_and_key(tmp_path, header, fragment):
    path = _valid(tmp_path, "prior")
    members = [(n, _npy_header(header, bytes(12)) if n == "means.npy" else d)
               for n, d in _members(path)]  # fmt: skip
    _rezip(path, members)
    with pytest.raises(PriorFormatError, match=fragment) as err:
        load_prior(path)
    assert str(path) in str(err.value) and "means" in str(err.value)


def test_a_member_declaring_more_bytes_than_the_file_holds_is_refused(tmp_path):
    path = _valid(tmp_path, "bank")
    data = bytearray(path.read_bytes())
    i = data.find(b"PK\x01\x02")  # the first central entry: its uncompressed size, +24
    struct.pack_into("<I", data, i + 24, 2**31)
    path.write_bytes(bytes(data))
    with pytest.raises(BankFormatError, match="more than that method can give"):
        load_bank(path)


def test_a_deflate_bomb_the_loader_does_not_need_is_never_inflated(tmp_path):
    """2 GB of zeros in a member of no use to the format: refused by name, at once, with
    1.5 GiB of address space for the whole process."""
    paths = {}
    for fmt in ("bank", "prior", "regressor"):
        path = paths[fmt] = str(_valid(tmp_path, fmt))
        with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as z:
            with z.open("bomb.npy", "w", force_zip64=True) as fh:
                fh.write(_npy_header("{'descr': '|u1', 'fortran_order': False, "
                                     "'shape': (2147483000,), }"))  # fmt: skip
                chunk = bytes(2**24)
                for _ in range(128):
                    fh.write(chunk)
        assert os.path.getsize(path) < 8 * 2**20
    out = run_isolated(f"""
        import importlib
        loaders, paths, bad = {NPZ_LOADERS!r}, {paths!r}, []
        for fmt, path in paths.items():
            module, fn, _ = loaders[fmt]
            try:
                getattr(importlib.import_module(module), fn)(path)
                bad.append((fmt, "loaded"))
            except ValueError as e:
                if "unexpected keys ['bomb']" not in str(e) or "none read" not in str(e):
                    bad.append((fmt, str(e)))
        assert not bad, bad
    """, timeout=90, memory_gib=1.5)  # fmt: skip
    assert not out.crashed and out.raised is None, out.describe()


# --- values --------------------------------------------------------------------------------


def _replace_array(path, key, array):
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array)
    members = [(n, buf.getvalue() if n == f"{key}.npy" else d) for n, d in _members(path)]
    return _rezip(path, members)


@pytest.mark.parametrize("fmt, key", [
    ("bank", "short_items"), ("prior", "means"),
    ("regressor", "state/ief/update/kernel"), ("predictor", None), ("actor", None),
])  # fmt: skip
def test_float64_values_beyond_float32_are_refused_not_cast_to_inf(tmp_path, fmt, key):
    path = _valid(tmp_path, fmt)
    members = dict(_members(path))
    if key is None:  # the first float parameter
        key = next(n[:-4] for n in members if n.startswith("state/") and np.lib.format.read_array(
            io.BytesIO(members[n])).dtype.kind == "f")  # fmt: skip
    a = np.lib.format.read_array(io.BytesIO(members[f"{key}.npy"])).astype(np.float64)
    a.flat[0] = 1e300
    _replace_array(path, key, a)
    with pytest.raises(error(fmt), match="float32|range"):
        _load(fmt, path)


# --- JSON headers ----------------------------------------------------------------------------


NUMBERS = {"bank": ("config", "max_items"), "prior": ("components",),
           "regressor": ("config", "width"), "predictor": ("config", "theta_width"),
           "actor": ("config", "layers")}  # fmt: skip


def _set(header, keys, value):
    header = json.loads(json.dumps(header))
    node = header
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    return header


@pytest.mark.parametrize("fmt", sorted(NPZ_LOADERS))
@pytest.mark.parametrize("case", ["a wrong type", "a string for a number", "a negative count",
                                  "NaN", "an extra key", "a missing key"])  # fmt: skip
def test_bad_json_headers_are_refused_naming_the_key(tmp_path, fmt, case):
    path = _valid(tmp_path, fmt)
    keys = NUMBERS[fmt]
    if fmt == "prior" and case in ("a wrong type", "a missing key"):
        keys = ("dim",)
    edit = {
        "a wrong type": lambda h: _set(h, keys, [1, 2]),
        "a string for a number": lambda h: _set(h, keys, "64"),
        "a negative count": lambda h: _set(h, keys, -3),
        "NaN": lambda h: json.dumps(_set(h, keys, 12345)).replace("12345", "NaN"),
        "an extra key": lambda h: {**h, "surprise": 1},
        "a missing key": lambda h: {k: v for k, v in h.items() if k != keys[0]},
    }[case]
    _with_header(path, edit)
    with pytest.raises(error(fmt)) as err:
        _load(fmt, path)
    message = str(err.value)
    assert str(path) in message
    name = "surprise" if case == "an extra key" else "NaN" if case == "NaN" else keys[-1]
    if case == "a missing key":
        name = keys[0]
    assert name in message, message


# --- configs: checked against bounds before anything is built -----------------------------


HUGE = [("actor", ("config", "layers"), 10**9), ("actor", ("config", "latent"), 4 * 10**9),
        ("regressor", ("config", "blocks"), 10**6), ("regressor", ("config", "width"), 10**30),
        ("predictor", ("config", "theta_width"), 10**9),
        ("predictor", ("config", "conv_layers"), 10**8)]  # fmt: skip


def test_a_config_asking_for_a_huge_model_is_refused_before_building(tmp_path):
    """A billion layers or a width of 10^30: refused by the bounds in well under the time
    and memory that building even a thousandth of it would take."""
    cases = []
    for i, (fmt, keys, value) in enumerate(HUGE):
        folder = tmp_path / str(i)
        folder.mkdir()
        edit = lambda h, keys=keys, value=value: _set(h, keys, value)  # noqa: E731
        path = _with_header(_valid(folder, fmt), edit)
        cases.append((fmt, str(path), f"header.config.{keys[-1]}: expected an integer in"))
    out = run_isolated(f"""
        import importlib
        loaders, bad = {NPZ_LOADERS!r}, []
        for fmt, path, fragment in {cases!r}:
            module, fn, _ = loaders[fmt]
            try:
                getattr(importlib.import_module(module), fn)(path)
                bad.append((fmt, "loaded"))
            except ValueError as e:
                if fragment not in str(e) or path not in str(e):
                    bad.append((fmt, str(e)))
        assert not bad, bad
    """, timeout=60, memory_gib=2.0)  # fmt: skip
    assert not out.crashed and out.raised is None, out.describe()


def test_full_size_configs_pass_their_bounds(tmp_path):
    """Headers of the largest presets (``full``, ``gpu``) are admitted and their layouts
    build abstractly: the bounds leave room above every preset."""
    from actionkit import schema as S
    from actionkit.actor import files as actor_files
    from actionkit.actor import model as AM
    from actionkit.estimate import regressor_files
    from actionkit.nnx_files import layout_keys
    from actionkit.predict import files as predictor_files
    from actionkit.predict import model as PM

    actor = AM.preset_config("full", 12, 200).__dict__
    S.check(actor, actor_files.config_spec(), where="full ACTOR")
    predictor = PM.PRESETS["full"]
    S.check(predictor_files.config_to_json(predictor), predictor_files.config_spec(),
            where="full predictor")  # fmt: skip
    S.check(R.PRESETS["gpu"].to_json(), regressor_files.config_spec(), where="gpu regressor")
    assert len(layout_keys(predictor_files._layout(predictor, "full")[1])) > 10
    from actionkit.nnx_files import abstract_module

    full_actor = abstract_module(actor_files._build, actor, where="full ACTOR")[1]
    decoder = "state/decoder/layers/"
    layers = {k.split("/")[3] for k in layout_keys(full_actor) if k.startswith(decoder)}
    assert layers == {str(i) for i in range(8)}  # the full preset's 8 decoder layers
    assert len(layout_keys(regressor_files._layout(R.PRESETS["gpu"], "gpu")[1])) > 10
    # every preset of every model, and each bound has headroom above it (x2 at least)
    for name, cfg in PM.PRESETS.items():
        S.check(predictor_files.config_to_json(cfg), predictor_files.config_spec(), where=name)
    for name, cfg in R.PRESETS.items():
        doubled = {k: 2 * v if type(v) is int else v for k, v in cfg.to_json().items()}
        S.check(doubled, regressor_files.config_spec(), where=name)
    for name in AM.PRESETS:
        doubled = {k: 2 * v if type(v) is int else v
                   for k, v in AM.preset_config(name, 12, 200).__dict__.items()}  # fmt: skip
        S.check(doubled, actor_files.config_spec(), where=name)


def test_regressor_info_refuses_a_file_of_another_format(tmp_path):
    bank = _valid(tmp_path, "bank")
    with pytest.raises(R.RegressorFormatError, match="not a pose regressor"):
        R.regressor_info(bank)
    assert R.regressor_info(_valid(tmp_path, "regressor")) == {"n": 1}


# --- not files -------------------------------------------------------------------------------


def test_a_fifo_a_device_or_a_directory_is_refused_at_once_by_every_reader(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "folder").mkdir()
    targets = [str(fifo), "/dev/zero", "/dev/urandom", str(tmp_path / "folder")]
    loaders = {**NPZ_LOADERS, **JSON_LOADERS}
    out = run_isolated(f"""
        import importlib
        loaders, targets, bad = {loaders!r}, {targets!r}, []
        for fmt, (module, fn, err) in loaders.items():
            load = getattr(importlib.import_module(module), fn)
            for target in targets:
                try:
                    load(target)
                    bad.append((fmt, target, "loaded"))
                except ValueError as e:
                    if "expected a regular file" not in str(e) or target not in str(e):
                        bad.append((fmt, target, str(e)))
        assert not bad, bad
    """, timeout=90, memory_gib=2.0)  # fmt: skip
    assert not out.crashed and out.raised is None, out.describe()


@pytest.mark.parametrize("kind", ["fifo", "directory", "device"])
def test_the_cache_recomputes_over_what_is_not_an_entry(tmp_path, kind):
    cache = Cache(tmp_path / "c")
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(3)}

    cache.get_or_compute("m", {}, compute)
    (entry,) = (tmp_path / "c").rglob("*.npz")
    entry.unlink()
    if kind == "fifo":
        os.mkfifo(entry)
    elif kind == "directory":
        entry.mkdir()
    else:
        entry.symlink_to("/dev/zero")
    with pytest.warns(CacheWarning) as caught:
        got = cache.get_or_compute("m", {}, compute)
    assert "corrupt or unreadable" in str(caught[0].message)
    np.testing.assert_array_equal(got["x"], np.arange(3))
    assert len(calls) == 2
    # a FIFO or a link is replaced by the new entry; a directory cannot be, and says so
    written = not any("could not be written" in str(w.message) for w in caught)
    assert written == (kind != "directory")
    if written:
        assert cache.get_or_compute("m", {}, compute)["x"].shape == (3,) and len(calls) == 2


# --- text: results, curves and the manifest ------------------------------------------------


@pytest.mark.parametrize("fmt", sorted(JSON_LOADERS))
@pytest.mark.parametrize("content, fragment", [
    (b"\xff\xfe{}", "expected UTF-8 text"),
    (b'{"a": ' + b"7" * 5000 + b"}", "at most 40 characters"),
    (b"[" * 100_000 + b"]" * 100_000, "nested at most 32 deep"),
    (b'{"a": NaN}', "finite numbers"),
    (b'{"a": 1e400}', "finite number"),
])  # fmt: skip
def test_bad_text_is_refused_naming_the_file(tmp_path, fmt, content, fragment):
    path = tmp_path / "doc.json"
    path.write_bytes(content)
    with pytest.raises(error(fmt), match=fragment) as err:
        _load(fmt, path)
    assert str(path) in str(err.value)


def _results_doc(tmp_path):
    path = _valid(tmp_path, "results")
    return path, json.loads(path.read_text())


@pytest.mark.parametrize("edit, fragment", [
    (lambda r: r.update(metric="pck", value=-3.0), r"value: expected a pck in \[0, 1\]"),
    (lambda r: r.update(metric="pa_mpjpe", value=-1.0), r"expected a pa_mpjpe in \[0, 1e\+09\]"),
    (lambda r: r.update(horizon=10**30), r"horizon: expected an int in \[1, 30\]"),
    (lambda r: r.update(horizon=0), "horizon: expected an int >= 1"),
    (lambda r: r.update(seed=-1), r"seed: expected an int in \[0, 2\*\*32\)"),
    (lambda r: r.update(table="t" * 500), "table: expected at most 200 characters"),
])  # fmt: skip
def test_record_values_outside_their_metrics_range_are_refused(tmp_path, edit, fragment):
    path, doc = _results_doc(tmp_path)
    edit(doc["records"][3])
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=fragment) as err:
        tables.load_results(path)
    assert str(path) in str(err.value) and "records[3]" in str(err.value)


def test_a_duplicate_record_is_refused_naming_the_file(tmp_path):
    path, doc = _results_doc(tmp_path)
    doc["records"].append(dict(doc["records"][2]))
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"records\[24\]: the same keys as records\[2\]") as err:
        tables.load_results(path)
    assert str(path) in str(err.value)


def test_the_manifest_refuses_bad_entries_and_the_runner_starts_afresh(tmp_path):
    path = _valid(tmp_path, "manifest")
    doc = json.loads(path.read_text())
    doc["figures"][0]["wall_time_s"] = "slow"
    path.write_text(json.dumps(doc))
    with pytest.raises(ManifestError, match=r"figures\[0\].wall_time_s: expected a finite"):
        load_manifest(path)
    path.rename(tmp_path / "MANIFEST.json")
    with pytest.warns(ManifestWarning, match="starting a new manifest"):
        assert read_manifest(tmp_path) == {"figures": []}


def test_a_cache_entry_never_inflates_a_member_its_writer_does_not_make(tmp_path):
    """A deflated or foreign member in an entry is a recompute, with nothing inflated."""
    cache = Cache(tmp_path / "c")
    cache.get_or_compute("m", {}, lambda: {"x": np.arange(3)})
    (entry,) = (tmp_path / "c").rglob("*.npz")
    for name, method in (("bomb.npy", zipfile.ZIP_STORED), ("a0.npy", zipfile.ZIP_DEFLATED)):
        members = [(n, d) for n, d in _members(entry) if n != name]
        with zipfile.ZipFile(entry, "w") as z:
            for n, d in members:
                z.writestr(n, d)
            z.writestr(name, _npy_header("{'descr': '<i8', 'fortran_order': False, "
                                         "'shape': (3,), }", bytes(24)), method)  # fmt: skip
        with pytest.warns(CacheWarning, match="not of this cache's writer"):
            assert cache.get_or_compute("m", {}, lambda: {"x": np.arange(3)})["x"].shape == (3,)
