"""actionkit.body.smpl_io: round trips, chumpy pickles without chumpy, refusals, errors."""

from __future__ import annotations

import builtins
import collections
import copyreg
import os
import pickle
import sys
import types
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.sparse

from actionkit.body import smpl_io
from actionkit.body.smpl import ModelFormatError
from actionkit.body.smpl_io import SMPLUnpicklingError, load_model, read_model_arrays, save_model
from actionkit.body.toy_model import random_model

V, S = 300, 10
FIELDS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "faces")


@pytest.fixture(scope="module")
def model():
    return random_model(jax.random.key(0), V, S)


@pytest.fixture(scope="module")
def arrays(model):
    """The model in the file layout, float64 like the official files."""
    a = model.to_arrays()
    return {k: (v.astype(np.float64) if v.dtype.kind == "f" else v) for k, v in a.items()}


def assert_same_model(got, want):
    for name in FIELDS:
        g, w = np.asarray(getattr(got, name)), np.asarray(getattr(want, name))
        assert g.dtype == w.dtype, name
        # bit-identical, not just close
        np.testing.assert_array_equal(g.view(np.uint8), w.view(np.uint8), err_msg=name)
    assert got.parents == want.parents


def enable_x64():
    if callable(getattr(jax, "enable_x64", None)):  # jax >= 0.8
        return jax.enable_x64(True)
    from jax.experimental import enable_x64 as ctx  # older jax

    return ctx()


# --- round trips ---------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".npz", ".pkl"])
def test_save_load_round_trip(model, tmp_path, suffix):
    path = save_model(model, tmp_path / f"model{suffix}")
    assert path == tmp_path / f"model{suffix}"
    loaded = load_model(path)
    assert loaded.dtype == jnp.float32
    assert_same_model(loaded, model)

    raw = read_model_arrays(path)
    assert raw["kintree_table"][0, 0] == 2**32 - 1
    np.testing.assert_array_equal(raw["kintree_table"][0, 1:], model.parents[1:])
    np.testing.assert_array_equal(raw["kintree_table"][1], np.arange(24))
    assert raw["f"].dtype == np.uint32 and raw["f"].shape == (V - 2, 3)
    assert raw["v_template"].dtype == np.float32
    rest = np.asarray(model.J_regressor) @ np.asarray(model.v_template)
    assert raw["J"].shape == (24, 3) and raw["J"].dtype == np.float32
    np.testing.assert_array_equal(raw["J"], rest)
    if suffix == ".pkl":
        assert isinstance(raw["J_regressor"], scipy.sparse.csc_matrix)
        assert raw["J_regressor"].nnz == np.count_nonzero(np.asarray(model.J_regressor))
        assert raw["bs_style"] == "lbs" and raw["bs_type"] == "lrotmin"


def test_pkl_readable_by_plain_pickle(model, tmp_path):
    path = save_model(model, tmp_path / "model.pkl")
    with open(path, "rb") as fh:
        data = pickle.load(fh, encoding="latin1")
    assert isinstance(data["J_regressor"], scipy.sparse.csc_matrix)
    np.testing.assert_array_equal(data["J_regressor"].toarray(), np.asarray(model.J_regressor))
    assert type(data["posedirs"]) is np.ndarray
    np.testing.assert_array_equal(data["posedirs"], np.asarray(model.posedirs))


@pytest.mark.parametrize("suffix", [".npz", ".pkl"])
def test_float64_round_trip(tmp_path, suffix):
    with enable_x64():
        model64 = random_model(jax.random.key(1), V, 4, dtype=jnp.float64)
        assert model64.dtype == jnp.float64
        path = save_model(model64, tmp_path / f"model{suffix}")
        assert read_model_arrays(path)["shapedirs"].dtype == np.float64
        assert_same_model(load_model(path, dtype=jnp.float64), model64)


def test_load_casts_to_requested_dtype(model, tmp_path):
    path = save_model(model, tmp_path / "model.npz")
    with enable_x64():
        loaded = load_model(path, dtype=jnp.float64)
    assert loaded.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(loaded.weights), np.asarray(model.weights, np.float64))


def test_upper_case_suffix(model, tmp_path):
    path = save_model(model, tmp_path / "MODEL.NPZ")
    assert sorted(os.listdir(tmp_path)) == ["MODEL.NPZ"]  # np.savez added no ".npz"
    assert_same_model(load_model(path), model)


def test_old_numpy_core_names_load_without_warnings(model, tmp_path):
    # NumPy 1 writes numpy.core.multiarray._reconstruct; NumPy 2 warns on numpy.core
    blob = pickle.dumps(model.to_arrays(), protocol=2)
    assert b"numpy._core.multiarray" in blob
    path = tmp_path / "old.pkl"
    path.write_bytes(blob.replace(b"numpy._core.", b"numpy.core."))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert_same_model(load_model(path), model)


def test_protocol_5_pickle_loads(model, tmp_path):
    path = tmp_path / "p5.pkl"
    path.write_bytes(pickle.dumps(model.to_arrays(), protocol=5))
    assert_same_model(load_model(path), model)


# --- official-style pickles with chumpy objects, read without chumpy -------------------


def _fake_chumpy(monkeypatch):
    """Install modules chumpy, chumpy.ch, chumpy.ch_ops with chumpy-like classes."""
    chumpy = types.ModuleType("chumpy")
    ch = types.ModuleType("chumpy.ch")
    ch_ops = types.ModuleType("chumpy.ch_ops")

    class Ch:
        def __init__(self, x):
            self.x = np.asarray(x)

        def __getstate__(self):  # roughly what chumpy.Ch pickles
            return {
                "x": self.x,
                "_dirty_vars": {"x"},
                "_itr": None,
                "_depends_on_deps": {},
                "_make_dense": False,
                "_make_sparse": False,
            }

        def __setstate__(self, state):
            self.__dict__.update(state)

    class add:  # an operator node: operands, no 'x'
        def __init__(self, a, b):
            self.a, self.b = a, b

    for cls, mod in ((Ch, ch), (add, ch_ops)):
        cls.__module__, cls.__qualname__ = mod.__name__, cls.__name__
        setattr(mod, cls.__name__, cls)
    chumpy.ch, chumpy.ch_ops, chumpy.Ch = ch, ch_ops, Ch
    for mod in (chumpy, ch, ch_ops):
        monkeypatch.setitem(sys.modules, mod.__name__, mod)
    return Ch, add


def _remove_fake_chumpy(monkeypatch):
    for name in ("chumpy", "chumpy.ch", "chumpy.ch_ops"):
        monkeypatch.delitem(sys.modules, name)


def _official_dict(arrays, Ch):
    return {
        "v_template": Ch(arrays["v_template"]),
        "shapedirs": Ch(arrays["shapedirs"]),
        "posedirs": Ch(arrays["posedirs"]),
        "weights": Ch(arrays["weights"]),
        "J": Ch(arrays["J_regressor"] @ arrays["v_template"]),
        "J_regressor": scipy.sparse.csc_matrix(arrays["J_regressor"]),
        "J_regressor_prior": scipy.sparse.csc_matrix(arrays["J_regressor"]),
        "kintree_table": arrays["kintree_table"],
        "f": arrays["f"],
        "bs_type": "lrotmin",
        "bs_style": "lbs",
    }


@pytest.mark.parametrize("protocol", [0, 2])
def test_chumpy_pickle_loads_without_chumpy(arrays, tmp_path, monkeypatch, protocol):
    Ch, _ = _fake_chumpy(monkeypatch)
    blob = pickle.dumps(_official_dict(arrays, Ch), protocol=protocol)
    # written like a Python 2 file: copy_reg / __builtin__ names, chumpy classes by name
    assert b"chumpy.ch" in blob and b"__builtin__" in blob
    if protocol == 0:
        assert b"copy_reg\n_reconstructor" in blob
    path = tmp_path / "basicModel.pkl"
    path.write_bytes(blob)
    _remove_fake_chumpy(monkeypatch)

    raw = read_model_arrays(path)
    assert not any(name == "chumpy" or name.startswith("chumpy.") for name in sys.modules)
    for key in ("v_template", "shapedirs", "posedirs", "weights"):
        assert type(raw[key]) is np.ndarray, key
        assert raw[key].dtype == np.float64
        np.testing.assert_array_equal(raw[key], arrays[key], err_msg=key)
    np.testing.assert_array_equal(raw["J"], arrays["J_regressor"] @ arrays["v_template"])
    for key in ("J_regressor", "J_regressor_prior"):
        assert isinstance(raw[key], scipy.sparse.csc_matrix), key
        np.testing.assert_array_equal(raw[key].toarray(), arrays["J_regressor"])
    assert raw["bs_type"] == "lrotmin" and raw["bs_style"] == "lbs"

    model = load_model(path)
    assert model.dtype == jnp.float32
    for name, key in zip(
        FIELDS, ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f"), strict=True
    ):
        want = arrays[key].astype(np.int32 if key == "f" else np.float32)
        np.testing.assert_array_equal(np.asarray(getattr(model, name)), want, err_msg=name)
    assert model.parents[0] == -1 and model.parents[1:] == tuple(arrays["kintree_table"][0, 1:])


def test_chumpy_object_without_x_names_the_key(arrays, tmp_path, monkeypatch):
    Ch, add = _fake_chumpy(monkeypatch)
    d = _official_dict(arrays, Ch)
    d["v_template"] = add(Ch(arrays["v_template"]), Ch(arrays["v_template"]))
    path = tmp_path / "op.pkl"
    path.write_bytes(pickle.dumps(d, protocol=2))
    _remove_fake_chumpy(monkeypatch)
    with pytest.raises(ModelFormatError, match=r"v_template: a chumpy chumpy\.ch_ops\.add") as err:
        load_model(path)
    assert str(path) in str(err.value)


def test_other_sparse_layouts_rebuilt(arrays, tmp_path):
    dense = arrays["J_regressor"]
    d = {"csr": scipy.sparse.csr_matrix(dense), "coo": scipy.sparse.coo_matrix(dense)}
    d["csc_array"] = scipy.sparse.csc_array(dense)
    path = tmp_path / "sparse.pkl"
    path.write_bytes(pickle.dumps(d, protocol=2))
    raw = read_model_arrays(path)
    assert isinstance(raw["csr"], scipy.sparse.csr_matrix)
    assert isinstance(raw["coo"], scipy.sparse.coo_matrix)
    assert isinstance(raw["csc_array"], scipy.sparse.csc_array)
    for key in d:
        np.testing.assert_array_equal(raw[key].toarray(), dense, err_msg=key)


# --- refusals: nothing outside the allow-list runs ----------------------------------


class Touch:
    """Unpickling this would create ``marker`` (if the loader let it)."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


class Custom:
    pass


def _refused(path, *fragments):
    with pytest.raises(SMPLUnpicklingError) as err:
        load_model(path)
    assert isinstance(err.value, pickle.UnpicklingError)
    msg = str(err.value)
    assert str(path) in msg
    for fragment in fragments:
        assert fragment in msg
    assert "may only hold" in msg  # says what is allowed
    return msg


@pytest.mark.parametrize("protocol", [2, 4])
def test_os_system_payload_refused_and_not_run(arrays, tmp_path, protocol):
    marker = tmp_path / "pwned"
    d = dict(arrays, v_template=Touch(os.system, f"touch {marker}"))
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps(d, protocol=protocol))
    _refused(path, f"{os.system.__module__}.system")
    assert not marker.exists()


def test_eval_payload_refused_and_not_run(arrays, tmp_path):
    marker = tmp_path / "pwned"
    d = dict(arrays, f=Touch(builtins.eval, f"open({str(marker)!r}, 'w')"))
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps(d, protocol=4))
    _refused(path, "builtins.eval")
    assert not marker.exists()


def test_ordered_dict_and_custom_class_refused(arrays, tmp_path):
    path = tmp_path / "od.pkl"
    path.write_bytes(pickle.dumps(collections.OrderedDict(arrays), protocol=2))
    _refused(path, "collections.OrderedDict")
    path = tmp_path / "custom.pkl"
    path.write_bytes(pickle.dumps(dict(arrays, extra=Custom()), protocol=2))
    _refused(path, f"{Custom.__module__}.Custom")


def test_extension_code_goes_through_the_allow_list(tmp_path):
    marker = tmp_path / "pwned"
    code = 0x7FFF_FFF0
    copyreg.add_extension("posix", "system", code)
    try:
        path = tmp_path / "ext.pkl"
        path.write_bytes(pickle.dumps({"v": Touch(os.system, f"touch {marker}")}, protocol=2))
        assert b"posix" not in path.read_bytes()  # the global is named by a number only
        _refused(path, "posix.system")
    finally:
        copyreg.remove_extension("posix", "system", code)
    assert not marker.exists()


@pytest.mark.parametrize(
    "module, name",
    [
        ("chumpyevil", "Ch"),  # a prefix of chumpy is not chumpy
        ("scipy.sparse_evil", "csc_matrix"),
        ("scipy.sparse.linalg", "spsolve"),  # scipy.sparse, but not a matrix class
        ("scipy.sparse._lil", "lil_matrix"),  # a matrix whose state we do not rebuild
        ("numpy", "load"),
        ("numpy.core.multiarray", "frombuffer"),
        ("builtins", "getattr"),
    ],
)
def test_globals_near_the_allow_list_refused(tmp_path, module, name):
    path = tmp_path / "g.pkl"
    path.write_bytes(b"c" + f"{module}\n{name}\n".encode() + b".")  # GLOBAL, STOP
    _refused(path, f"{module}.{name}")


def test_reconstructor_only_builds_stand_ins(tmp_path):
    # copyreg._reconstructor(cls, base, state) runs base.__init__(obj, state): refuse
    # any base but object, and any cls but a stand-in
    path = tmp_path / "r.pkl"
    path.write_bytes(b"ccopy_reg\n_reconstructor\n(cnumpy\nndarray\ncnumpy\nndarray\nI1\ntR.")
    with pytest.raises(SMPLUnpicklingError, match="_reconstructor") as err:
        load_model(path)
    assert str(path) in str(err.value)
    path.write_bytes(b"ccopy_reg\n_reconstructor\n(c__builtin__\nset\nc__builtin__\nobject\nNtR.")
    with pytest.raises(SMPLUnpicklingError, match="_reconstructor"):
        load_model(path)


def test_numpy_reconstruct_only_builds_ndarrays(tmp_path):
    path = tmp_path / "n.pkl"
    path.write_bytes(b"cnumpy.core.multiarray\n_reconstruct\n(c__builtin__\nobject\n(I0\ntVb\ntR.")
    with pytest.raises(SMPLUnpicklingError, match="expected numpy.ndarray"):
        read_model_arrays(path)


def test_codecs_encode_only_latin1_text(tmp_path):
    path = tmp_path / "c.pkl"
    path.write_bytes(b"c_codecs\nencode\n(Vabc\nVrot13\ntR.")
    with pytest.raises(SMPLUnpicklingError, match="latin1"):
        read_model_arrays(path)


# --- not a model / malformed model ---------------------------------------------------


def _write_npz(path, arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def test_missing_key(arrays, tmp_path):
    path = _write_npz(tmp_path / "m.npz", {k: v for k, v in arrays.items() if k != "weights"})
    with pytest.raises(ModelFormatError, match="weights: missing") as err:
        load_model(path)
    assert str(path) in str(err.value)


def test_wrong_shape(arrays, tmp_path):
    path = _write_npz(tmp_path / "m.npz", dict(arrays, posedirs=arrays["posedirs"][..., :200]))
    with pytest.raises(ModelFormatError) as err:
        load_model(path)
    msg = str(err.value)
    assert str(path) in msg and "posedirs" in msg
    assert "[V, 3, 207]" in msg and f"({V}, 3, 200)" in msg


def test_wrong_joint_count(arrays, tmp_path):
    j52 = np.concatenate([arrays["J_regressor"]] * 3)[:52]
    d = dict(arrays, J_regressor=scipy.sparse.csc_matrix(j52))
    path = tmp_path / "m.pkl"
    path.write_bytes(pickle.dumps(d, protocol=2))
    with pytest.raises(ModelFormatError) as err:
        load_model(path)
    msg = str(err.value)
    assert str(path) in msg and "J_regressor" in msg
    assert "24 joints" in msg and f"(52, {V})" in msg


@pytest.mark.parametrize("suffix", [".npz", ".pkl"])
@pytest.mark.parametrize("content", [b"v 0 0 0\nf 1 2 3\n", b""])
def test_text_or_empty_file_is_not_a_model(tmp_path, suffix, content):
    path = tmp_path / f"model{suffix}"
    path.write_bytes(content)
    with pytest.raises(ModelFormatError, match="expected") as err:
        load_model(path)
    assert str(path) in str(err.value)


def test_pickle_of_a_list_is_not_a_model(tmp_path):
    path = tmp_path / "list.pkl"
    path.write_bytes(pickle.dumps([np.zeros(3)], protocol=2))
    with pytest.raises(ModelFormatError, match="expected a pickled dict.*got a list") as err:
        load_model(path)
    assert str(path) in str(err.value)


def test_npy_named_npz_is_not_a_model(tmp_path):
    path = tmp_path / "single.npz"
    with open(path, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(ModelFormatError, match="expected an .npz archive"):
        load_model(path)


def test_npz_with_object_array_is_refused(arrays, tmp_path):
    d = dict(arrays, bs_type=np.array(["lrotmin", None], dtype=object))
    with open(tmp_path / "o.npz", "wb") as fh:
        np.savez(fh, **d)
    with pytest.raises(ModelFormatError, match="bs_type"):
        read_model_arrays(tmp_path / "o.npz")


def test_unsupported_extension(model, tmp_path):
    path = tmp_path / "model.obj"
    path.write_text("v 0 0 0\n")
    with pytest.raises(ModelFormatError, match=r"\.npz or \.pkl.*'\.obj'") as err:
        load_model(path)
    assert str(path) in str(err.value)
    with pytest.raises(ValueError, match="model.obj"):
        save_model(model, path)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.npz"
    with pytest.raises(FileNotFoundError) as err:
        load_model(path)
    assert str(path) in str(err.value)


# --- atomic writes -------------------------------------------------------------------


@pytest.mark.parametrize("suffix, writer", [(".npz", "savez"), (".pkl", "dump")])
@pytest.mark.parametrize("existing", [True, False])
def test_failed_write_leaves_old_file_and_no_temp(
    model, tmp_path, monkeypatch, suffix, writer, existing
):
    target = tmp_path / f"model{suffix}"
    if existing:
        save_model(model, target)
    before = target.read_bytes() if existing else None

    def broken(*args, **kwargs):  # np.savez(fh, **arrays) / pickle.dump(obj, fh, ...)
        fh = next(a for a in args if hasattr(a, "write"))
        fh.write(b"half a model")
        fh.flush()
        raise RuntimeError("disk full")

    monkeypatch.setattr(np if writer == "savez" else pickle, writer, broken)
    with pytest.raises(RuntimeError, match="disk full"):
        save_model(model, target)
    monkeypatch.undo()
    assert os.listdir(tmp_path) == ([target.name] if existing else [])
    if existing:
        assert target.read_bytes() == before
        assert_same_model(load_model(target), model)


def test_save_overwrites(model, tmp_path):
    target = tmp_path / "model.npz"
    other = random_model(jax.random.key(5), V, 3)
    save_model(other, target)
    save_model(model, target)
    assert_same_model(load_model(target), model)
    assert os.listdir(tmp_path) == ["model.npz"]


def test_module_docstring_names_the_notebook():
    assert "notebooks/00_smpl_forward.ipynb" in smpl_io.__doc__
