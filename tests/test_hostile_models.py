"""Hostile model files and HumanAct12 pickles: every one is refused with a clear error.

The corpus is built here: forged pickles (object-dtype arrays, dtype state with
object fields, BUILD on admitted functions, hash and list bombs, huge declared
lengths), scipy.sparse matrices with bad indices or absurd shapes, .npz archives
with huge declared shapes or a deflate bomb, and models with non-finite,
complex, empty or fractional arrays. Anything that could segfault, hang or
allocate what the file declares runs in a subprocess (``tests/isolation.py``),
so a crash fails its test instead of the run.
"""

from __future__ import annotations

import io
import pickle
import struct
import zlib

import jax
import numpy as np
import pytest
import scipy.sparse
from isolation import run_isolated

from actionkit.body.smpl import ModelFormatError
from actionkit.body.smpl_io import load_model, read_model_arrays, save_model
from actionkit.body.toy_model import random_model
from actionkit.motion.humanact12 import load_humanact12

V, S = 60, 4


@pytest.fixture(scope="module")
def model():
    return random_model(jax.random.key(3), V, S)


@pytest.fixture(scope="module")
def arrays(model):
    return model.to_arrays()


class Reduce:
    """Pickles as ``func(*args)`` followed by ``BUILD state``: forges any reduce."""

    def __init__(self, func, args, state=None):
        self.func, self.args, self.state = func, args, state

    def __reduce__(self):
        return (self.func, self.args) if self.state is None else (self.func, self.args, self.state)


_reconstruct = np.ndarray.__reduce__(np.zeros(1))[0]  # numpy's own, as files name it


def object_array_by_ndarray_call():
    # numpy.ndarray(shape, dtype('O'), buffer): eight bytes from the file become a pointer
    return Reduce(np.ndarray, ((1,), np.dtype("O"), b"A" * 8))


def object_array_by_dtype_state():
    # a void dtype whose state adds an object field with flags 0, then _reconstruct + BUILD
    forged = Reduce(np.dtype, ("V8", False, True),
                    (3, "|", None, ("f0",), {"f0": (np.dtype("O"), 0)}, 8, 1, 0))  # fmt: skip
    return Reduce(_reconstruct, (np.ndarray, (0,), b"b"), (1, (2,), forged, False, b"B" * 16))


def _pkl(path, obj, protocol=2):
    path.write_bytes(pickle.dumps(obj, protocol=protocol))
    return path


def _isolated_load(path, loader="load_model", timeout=60.0, memory_gib=3.0):
    call = {
        "load_model": f"from actionkit.body.smpl_io import load_model; load_model({str(path)!r})",
        "read": "from actionkit.body.smpl_io import read_model_arrays; "
        f"read_model_arrays({str(path)!r})",
        "humanact12": "from actionkit.motion.humanact12 import load_humanact12; "
        f"c = load_humanact12({str(path)!r}, transl='zeros'); [x.pose.astype(float) for x in c]",
    }[loader]
    # touch whatever came back, the way a user would: a forged pointer crashes here
    return run_isolated(call, timeout=timeout, memory_gib=memory_gib)


# --- memory safety and code execution -----------------------------------------------


@pytest.mark.parametrize("forge", [object_array_by_ndarray_call, object_array_by_dtype_state])
@pytest.mark.parametrize("where", ["smpl", "humanact12"])
def test_object_dtype_arrays_are_refused(tmp_path, arrays, forge, where):
    if where == "smpl":
        path = _pkl(tmp_path / "m.pkl", dict(arrays, v_template=forge()))
        out = _isolated_load(path)
        out.assert_refused("UnpicklingError", str(path))
    else:
        path = _pkl(tmp_path / "h.pkl", {"poses": [forge()], "y": [0]})
        out = _isolated_load(path, "humanact12")
        out.assert_refused("UnpicklingError", str(path))


def test_object_array_inside_a_set_is_refused(tmp_path, arrays):
    # builtins.set(...) over a forged object array touched its pointers while unpickling
    path = _pkl(
        tmp_path / "s.pkl", dict(arrays, extra=Reduce(set, (object_array_by_ndarray_call(),)))
    )
    _isolated_load(path, "read").assert_refused("UnpicklingError", str(path))


def test_object_dtype_is_named_in_the_message(tmp_path, arrays):
    path = _pkl(tmp_path / "d.pkl", dict(arrays, v_template=object_array_by_dtype_state()))
    with pytest.raises(pickle.UnpicklingError, match="numeric type codes") as err:
        load_model(path)
    assert str(path) in str(err.value)


def _build_on_global(module: str, name: str) -> bytes:
    """GLOBAL module.name; BUILD (None, {'__defaults__': ('rot13',)}); STOP."""
    state = (pickle.NONE + pickle.EMPTY_DICT + pickle.SHORT_BINUNICODE + bytes([12])
             + b"__defaults__" + pickle.SHORT_BINUNICODE + bytes([5]) + b"rot13"
             + pickle.TUPLE1 + pickle.SETITEM + pickle.TUPLE2)  # fmt: skip
    return (
        b"\x80\x02" + pickle.GLOBAL + f"{module}\n{name}\n".encode() + state + pickle.BUILD + b"."
    )


@pytest.mark.parametrize("loader", ["read", "humanact12"])
def test_build_on_an_admitted_function_is_refused(tmp_path, loader):
    # BUILD (None, {'__defaults__': ...}) on _codecs.encode would rewrite the admitted
    # helper's defaults for the whole process
    path = tmp_path / "b.pkl"
    path.write_bytes(_build_on_global("_codecs", "encode"))
    out = _isolated_load(path, loader)
    out.assert_refused("UnpicklingError", str(path), "refused to set the state of a function")


def _sparse_with(fmt: str, **broken):
    m = getattr(scipy.sparse, f"{fmt}_matrix")(np.eye(24, V))
    for attr, value in broken.items():
        setattr(m, attr, value)  # scipy checks none of these on assignment
    return m


@pytest.mark.parametrize(
    "fmt, broken, fragment",
    [
        ("csc", {"indices": np.array([10**6] + [0] * 23, np.int32)}, "indices expected in [0, 24)"),
        ("csc", {"indices": np.array([-5] + [0] * 23, np.int32)}, "indices expected in [0, 24)"),
        ("csr", {"indices": np.array([10**5] + [1] * 23, np.int32)},
         f"indices expected in [0, {V})"),
        ("csr", {"indptr": np.arange(25, dtype=np.int32)[::-1].copy()}, "indptr: expected 0"),
        ("coo", {"row": np.array([99] + [0] * 23, np.int32)}, "row indices expected in [0, 24)"),
        ("coo", {"col": np.array([-1] + [0] * 23, np.int32)}, f"col indices expected in [0, {V})"),
    ],
)  # fmt: skip
def test_sparse_regressor_with_bad_indices_is_refused(tmp_path, arrays, fmt, broken, fragment):
    path = _pkl(tmp_path / "j.pkl", dict(arrays, J_regressor=_sparse_with(fmt, **broken)))
    out = _isolated_load(path)  # out-of-range indices made toarray() write out of bounds
    out.assert_refused("ValueError", str(path), "J_regressor", fragment)


def test_sparse_shape_of_a_trillion_is_refused(tmp_path, arrays):
    huge = scipy.sparse.csc_matrix((10**6, 10**6))
    path = _pkl(tmp_path / "big.pkl", dict(arrays, J_regressor=huge))
    out = _isolated_load(path)
    out.assert_refused("ValueError", str(path), "J_regressor", "over the limit")


# --- bombs and declared sizes -----------------------------------------------------------


def _list_bomb(depth=40):
    a = [0.0] * 72
    for _ in range(depth):
        a = [a, a]  # 2**40 leaves, a few hundred bytes pickled (shared references)
    return a


def test_list_bomb_as_a_model_array_is_refused_fast(tmp_path, arrays):
    path = _pkl(tmp_path / "lb.pkl", dict(arrays, v_template=_list_bomb()))
    assert len(pickle.dumps(_list_bomb(), protocol=2)) < 5_000  # 2**40 leaves
    out = _isolated_load(path, timeout=30)
    out.assert_refused("ValueError", str(path), "v_template", "expected an array, got list")


def test_list_bomb_as_a_pose_is_refused_fast(tmp_path):
    path = _pkl(tmp_path / "lb.pkl", {"poses": [_list_bomb()], "y": [1]})
    assert path.stat().st_size < 5_000
    out = _isolated_load(path, "humanact12", timeout=30)
    out.assert_refused("ValueError", str(path), "poses[0]", "expected a NumPy array")


def _tuple_bomb(depth=60):
    t = (1,)
    for _ in range(depth):
        t = (t, t)  # hashing walks all 2**60 leaves
    return t


def _bomb_body() -> bytes:
    """Protocol-2 opcodes that push a 2**60-leaf tuple bomb (no PROTO, no STOP)."""
    return pickle.dumps(_tuple_bomb(), protocol=2)[2:-1]


@pytest.mark.parametrize(
    "blob",
    [
        # builtins.set([bomb]) by REDUCE
        pickle.dumps({"x": Reduce(set, ([_tuple_bomb()],))}, protocol=2),
        # a dict whose key is the bomb (SETITEM), and a dict built by DICT
        b"\x80\x02}" + _bomb_body() + b"K\x01s.",
        b"\x80\x02(" + _bomb_body() + b"K\x01d.",
        # EMPTY_SET + ADDITEMS, and FROZENSET (protocol 4 opcodes)
        b"\x80\x04\x8f(" + _bomb_body() + b"\x90.",
        b"\x80\x04(" + _bomb_body() + b"\x91.",
    ],
    ids=["set-call", "dict-setitem", "dict-opcode", "set-additems", "frozenset"],
)
@pytest.mark.parametrize("loader", ["read", "humanact12"])
def test_hash_bombs_are_refused_fast(tmp_path, blob, loader):
    path = tmp_path / "hb.pkl"
    path.write_bytes(blob)
    assert path.stat().st_size < 2_000
    _isolated_load(path, loader, timeout=30).assert_refused("UnpicklingError", str(path))


def _declaring(opcode: bytes, size_format: str, size: int) -> bytes:
    return b"\x80\x04" + opcode + struct.pack(size_format, size) + b"tiny"


@pytest.mark.parametrize(
    "blob",
    [
        _declaring(pickle.FRAME, "<Q", 2**62),
        _declaring(pickle.BINBYTES8, "<Q", 2**62),
        _declaring(pickle.BYTEARRAY8, "<Q", 2**62),
        _declaring(pickle.BINUNICODE8, "<Q", 2**62),
        _declaring(pickle.BINBYTES, "<I", 2**32 - 1),
        _declaring(pickle.BINSTRING, "<i", 2**31 - 1),
    ],
    ids=["frame", "binbytes8", "bytearray8", "binunicode8", "binbytes", "binstring"],
)
@pytest.mark.parametrize("loader", ["load_model", "humanact12"])
def test_huge_declared_lengths_are_refused(tmp_path, blob, loader):
    path = tmp_path / "len.pkl"
    path.write_bytes(blob)
    out = _isolated_load(path, loader, memory_gib=2.0)
    out.assert_refused("ValueError", str(path), "declares", "bytes where only")


# --- .npz archives ----------------------------------------------------------------------


def _npy(array_or_header: dict | np.ndarray) -> bytes:
    buf = io.BytesIO()
    if isinstance(array_or_header, np.ndarray):
        np.lib.format.write_array(buf, array_or_header, allow_pickle=False)
    else:
        np.lib.format.write_array_header_1_0(buf, array_or_header)
    return buf.getvalue()


def _zip(path, members: dict[str, bytes], bomb: tuple[str, bytes, int] | None = None):
    """A zip of stored members, plus optionally one deflated member ``(name, head, zeros)``
    whose ``zeros`` bytes are written as repeated full-flush deflate blocks (fast)."""
    out, central = io.BytesIO(), io.BytesIO()

    def add(name, data, crc, usize, method):
        offset = out.tell()
        raw = name.encode()
        out.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, method, 0, 0x21, crc, len(data),
                              usize, len(raw), 0) + raw + data)  # fmt: skip
        central.write(
            struct.pack(
                "<IHHHHHHIIIHHHHHII",
                0x02014B50,
                20,
                20,
                0,
                method,
                0,
                0x21,
                crc,
                len(data),
                usize,
                len(raw),
                0,
                0,
                0,
                0,
                0,
                offset,
            )
            + raw
        )

    for name, data in members.items():
        add(name, data, zlib.crc32(data), len(data), 0)
    if bomb is not None:
        name, head, zeros = bomb
        chunk = bytes(2**24)
        co = zlib.compressobj(9, zlib.DEFLATED, -15)
        first = co.compress(head) + co.flush(zlib.Z_FULL_FLUSH)
        block = co.compress(chunk) + co.flush(zlib.Z_FULL_FLUSH)  # identical for every chunk
        n = zeros // len(chunk)
        crc = zlib.crc32(head)
        for _ in range(n):
            crc = zlib.crc32(chunk, crc)
        data = first + block * n + co.flush()
        add(name, data, crc, len(head) + n * len(chunk), 8)
    cd = central.getvalue()
    count = len(members) + (bomb is not None)
    out.write(cd + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, count, count, len(cd), out.tell(), 0))
    path.write_bytes(out.getvalue())
    return path


def test_npz_header_declaring_a_huge_shape_is_refused(tmp_path, arrays):
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
    members["posedirs.npy"] = _npy({"descr": "<f8", "fortran_order": False,
                                    "shape": (10**12, 3, 207)})  # fmt: skip
    path = _zip(tmp_path / "huge.npz", members)
    out = _isolated_load(path, memory_gib=2.0)
    out.assert_refused("ValueError", str(path), "posedirs", "over the limit")


def test_npz_header_larger_than_its_member_is_refused(tmp_path, arrays):
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
    members["junk.npy"] = _npy({"descr": "<f4", "fortran_order": False, "shape": (10**8,)})
    path = _zip(tmp_path / "short.npz", members)
    with pytest.raises(ModelFormatError, match=r"junk: declares shape \(100000000,\)") as err:
        read_model_arrays(path)
    assert str(path) in str(err.value)


def test_npz_deflate_bomb_that_is_not_needed_is_never_inflated(tmp_path, arrays):
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
    head = _npy({"descr": "<f8", "fortran_order": False, "shape": (2**28,)})
    path = _zip(tmp_path / "bomb.npz", members, bomb=("junk.npy", head, 2**31))
    assert path.stat().st_size < 3 * 2**20  # 2 MB on disk, 2 GB inflated
    # 1.5 GiB of address space: inflating the 2 GB member would fail
    out = run_isolated(f"""
        import time
        from actionkit.body.smpl_io import load_model
        t = time.perf_counter(); m = load_model({str(path)!r})
        assert m.num_vertices == {V}, m.num_vertices
        assert time.perf_counter() - t < 10, "took too long: the member was inflated"
    """, timeout=60, memory_gib=1.5)  # fmt: skip
    assert not out.crashed and out.raised is None, out.describe()


def test_npz_member_holding_more_than_declared_is_refused(tmp_path, arrays):
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items() if k != "weights"}
    w = arrays["weights"]
    head = _npy({"descr": w.dtype.str, "fortran_order": False, "shape": w.shape})
    path = _zip(tmp_path / "more.npz", members, bomb=("weights.npy", head, 2**30))
    out = _isolated_load(path, memory_gib=2.0)
    out.assert_refused("ValueError", str(path), "weights", "more data than its header")


def test_npz_object_and_structured_arrays_are_refused(tmp_path, arrays):
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
    members["weights.npy"] = _npy({"descr": "|O", "fortran_order": False, "shape": (V, 24)})
    path = _zip(tmp_path / "obj.npz", members)
    with pytest.raises(ModelFormatError, match="weights: expected a plain array"):
        load_model(path)
    members["weights.npy"] = _npy({"descr": [("a", "<f4")], "fortran_order": False, "shape": (V,)})
    path = _zip(tmp_path / "rec.npz", members)
    with pytest.raises(ModelFormatError, match="weights: expected a plain array"):
        load_model(path)


# --- values a model may not hold -----------------------------------------------------------


def _bad(arrays, key, fn):
    a = {k: v.copy() for k, v in arrays.items()}
    a[key] = fn(a[key])
    return a


def _with(a, idx, value):
    a = a.astype(np.result_type(a, type(value)))
    a[idx] = value
    return a


@pytest.mark.parametrize(
    "key, fn, fragment",
    [
        ("v_template", lambda a: _with(a, (3, 1), np.nan), "v_template: expected finite values"),
        ("posedirs", lambda a: _with(a, (0, 0, 5), np.inf), "posedirs: expected finite values"),
        ("shapedirs", lambda a: a.astype(np.complex64), "complex values"),
        ("weights", lambda a: _with(a.astype(np.float64), (0, 0), 1e39), "do not fit float32"),
        ("kintree_table", lambda a: _with(a.astype(np.float64), (0, 3), 1.5),
         "kintree_table: expected integer joint indices, got 1.5"),
        ("kintree_table", lambda a: a[:, ::-1].copy(), "kintree_table[1]: expected the joint ids"),
        ("shapedirs", lambda a: a[..., :0], "1 <= S"),
        ("f", lambda a: _with(a.astype(np.int64), (0, 0), -1), "f: expected vertex indices"),
    ],
)  # fmt: skip
@pytest.mark.parametrize("suffix", [".npz", ".pkl"])
def test_bad_values_are_refused(tmp_path, arrays, key, fn, fragment, suffix):
    bad = _bad(arrays, key, fn)
    path = tmp_path / f"m{suffix}"
    if suffix == ".npz":
        with open(path, "wb") as fh:
            np.savez(fh, **bad)
    else:
        _pkl(path, bad)
    with pytest.raises(ModelFormatError) as err:
        load_model(path)
    assert str(path) in str(err.value) and fragment in str(err.value)


def test_model_without_vertices_is_refused(tmp_path, arrays):
    empty = {k: (v[:0] if k in ("v_template", "shapedirs", "posedirs", "weights") else v)
             for k, v in arrays.items()}  # fmt: skip
    empty["J_regressor"], empty["f"] = arrays["J_regressor"][:, :0], arrays["f"][:0]
    path = tmp_path / "v0.npz"
    with open(path, "wb") as fh:
        np.savez(fh, **empty)
    with pytest.raises(ModelFormatError, match="1 <= V"):
        load_model(path)


@pytest.mark.parametrize("suffix", [".npz", ".pkl"])
def test_a_model_without_faces_saves_and_loads_back(tmp_path, model, suffix):
    import dataclasses

    import jax.numpy as jnp

    faceless = dataclasses.replace(model, faces=jnp.zeros((0, 3), jnp.int32))
    back = load_model(save_model(faceless, tmp_path / f"nof{suffix}"))
    assert back.faces.shape == (0, 3)
    np.testing.assert_array_equal(np.asarray(back.v_template), np.asarray(model.v_template))


def test_save_refuses_what_load_would_refuse(tmp_path, model):
    import dataclasses

    bad = dataclasses.replace(model, v_template=model.v_template.at[0, 0].set(np.nan))
    with pytest.raises(ModelFormatError, match="v_template: expected finite values"):
        save_model(bad, tmp_path / "nan.npz")
    assert not list(tmp_path.iterdir())


# --- HumanAct12 layouts ---------------------------------------------------------------------


def _ha(path, **data):
    return _pkl(path, {"y": [1], **data})


@pytest.mark.parametrize(
    "poses, fragment",
    [
        (np.zeros((1, 72), np.float32), "poses[0]: expected shape [T, 72]"),  # one clip, not a list
        ("poses", "poses: expected a list"),
        (b"poses", "poses: expected a list"),
        ({"a": 1}, "poses: expected a list"),
        (7, "poses: expected a list"),
        ([None], "poses[0]: expected a NumPy array"),
        (["abc"], "poses[0]: expected a NumPy array"),
        ([np.array(["x"] * 72)], "poses[0]: expected a NumPy array"),  # refused when unpickled
        ([np.zeros((4, 72), "datetime64[s]")], "poses[0]"),
        ([np.full((4, 72), np.nan, np.float32)], "poses[0]: expected finite values"),
        ([np.full((4, 72), np.inf)], "poses[0]: expected finite values"),
        ([np.zeros((4, 71))], "poses[0]: expected shape [T, 72]"),
        ([np.zeros((0, 72))], "poses[0]: expected shape [T, 72]"),
    ],
)
def test_humanact12_bad_poses(tmp_path, poses, fragment):
    path = _ha(tmp_path / "p.pkl", poses=poses)
    with pytest.raises(ValueError) as err:  # HumanAct12FormatError or the unpickling refusal
        load_humanact12(path, transl="zeros")
    msg = str(err.value)
    assert str(path) in msg and (fragment in msg or "numeric" in msg), msg


@pytest.mark.parametrize(
    "labels, fragment",
    [
        ([np.array([1])], "y[0]: expected an int"),
        ([True], "y[0]: expected an int"),
        ([1.0], "y[0]: expected an int"),
        (["1"], "y[0]: expected an int"),
        ([None], "y[0]: expected an int"),
        ([12], "y[0]: expected an int in [0, 12), got 12"),
        ("1", "y: expected a list"),
    ],
)
def test_humanact12_bad_labels(tmp_path, labels, fragment):
    path = _pkl(tmp_path / "y.pkl", {"poses": [np.zeros((4, 72), np.float32)], "y": labels})
    with pytest.raises(ValueError) as err:
        load_humanact12(path, transl="zeros")
    assert str(path) in str(err.value) and fragment in str(err.value), str(err.value)


@pytest.mark.parametrize(
    "joints, fragment",
    [
        ([np.full((4, 24, 3), np.nan)], "joints3D[0]: expected finite values"),
        ([None], "joints3D[0]: expected a NumPy array"),
        (np.float64(3.0), "joints3D: expected a list"),
    ],
)
def test_humanact12_bad_joints(tmp_path, joints, fragment):
    path = _pkl(tmp_path / "j.pkl", {"poses": [np.zeros((4, 72))], "y": [0], "joints3D": joints})
    with pytest.raises(ValueError) as err:
        load_humanact12(path)
    assert str(path) in str(err.value) and fragment in str(err.value), str(err.value)


def test_humanact12_labels_as_an_integer_array_load(tmp_path):
    path = _pkl(tmp_path / "ok.pkl", {"poses": [np.zeros((4, 72))] * 2, "y": np.array([3, 5])})
    clips = load_humanact12(path, transl="zeros")
    assert [c.meta["label"] for c in clips] == [3, 5]
