"""Every reader and writer left out of the fingerprints (a module's ``FILE_IO``) gives back
exactly what it was given: the same arrays, bit for bit, and the same header values. That
is what lets them stay out (``actionkit.cache.source_digest``): the numbers of a committed
result cannot depend on them."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import jax
import numpy as np
import pytest
from flax import nnx

import actionkit
from actionkit.cache import _file_io

PACKAGE = Path(actionkit.__file__).parent


def _declaring_modules() -> set[str]:
    out = set()
    for path in PACKAGE.rglob("*.py"):
        # the declaration as the fingerprints read it
        if _file_io(ast.parse(path.read_text(encoding="utf-8")), str(path))[0] is not None:
            rel = path.relative_to(PACKAGE.parent).with_suffix("")
            out.add(".".join(p for p in rel.parts if p != "__init__"))
    return out


def _assert_same_arrays(a: dict, b: dict, where: str):
    assert sorted(a) == sorted(b), where
    for key in a:
        if key == "header":
            assert a[key] == b[key], f"{where}: header"
            continue
        x, y = np.asarray(a[key]), np.asarray(b[key])
        assert x.dtype == y.dtype and x.shape == y.shape, f"{where}: {key}"
        assert x.tobytes() == y.tobytes(), f"{where}: {key}: values differ"


def _bank(tmp_path):
    from actionkit.memory.bank import BankConfig, build_bank, load_bank
    from actionkit.motion.clip import MotionClip

    rng = np.random.default_rng(0)
    clips = []
    for i, action in enumerate(["slow", "fast"] * 3):
        pose = np.cumsum(rng.standard_normal((48, 72)) * (0.02 + 0.06 * (action == "fast")), 0)
        clips.append(MotionClip(name=f"c{i}", action=action, subject="S1", fps=30.0,
                                pose=pose.astype(np.float32), betas=np.zeros(10, np.float32),
                                transl=np.zeros((48, 3), np.float32)))  # fmt: skip
    bank = build_bank(clips, jax.random.key(0), BankConfig(max_items=50), name="toy")
    back = load_bank(bank.save(tmp_path / "bank.npz"))
    _assert_same_arrays(bank.to_arrays(), back.to_arrays(), "bank")
    assert back.config == bank.config and back.classes == bank.classes


def _prior(tmp_path):
    from actionkit.estimate import prior as P

    poses = np.asarray(0.3 * jax.random.normal(jax.random.key(1), (300, 72)), np.float32)
    fitted, _ = P.fit_prior(poses, jax.random.key(0), P.PriorConfig.tiny(), name="toy")
    back = P.load_prior(fitted.save(tmp_path / "prior.npz"))
    _assert_same_arrays(fitted.to_arrays(), back.to_arrays(), "prior")
    assert back.info == fitted.info


def _regressor(tmp_path):
    from actionkit.estimate import regressor_files as R
    from actionkit.estimate.regressor import Regressor, resolve_config

    model = Regressor(resolve_config("test"), rngs=nnx.Rngs(0))
    path = R.save_regressor(model, tmp_path / "r.npz", info={"seed": 3, "subjects": ["S1"]})
    back = R.load_regressor(path)
    info = R.regressor_info(path)
    assert info == {"seed": 3, "subjects": ["S1"]}
    _assert_same_arrays(R.regressor_to_arrays(model, info), R.regressor_to_arrays(back, info),
                        "regressor")  # fmt: skip
    assert back.config == model.config


def _predictor(tmp_path):
    from actionkit.predict import files as F
    from actionkit.predict import model as M

    model = M.Predictor(M.PRESETS["tiny"], rngs=nnx.Rngs(0))
    back = F.load_predictor(F.save_predictor(model, tmp_path / "p.npz", info={"seed": 1}))
    _assert_same_arrays(F.predictor_to_arrays(model, {"seed": 1}),
                        F.predictor_to_arrays(back, {"seed": 1}), "predictor")  # fmt: skip
    assert back.config == model.config


def _actor(tmp_path):
    from actionkit.actor import files as T
    from actionkit.actor import model as M
    from actionkit.actor.train import init_actor

    model = init_actor(M.preset_config("tiny", 4, 40), jax.random.key(0))
    back = T.load_actor(T.save_actor(model, tmp_path / "a.npz", info={"seed": 0}))
    _assert_same_arrays(T.actor_to_arrays(model), T.actor_to_arrays(back), "actor")
    arrays = T.actor_to_arrays(model, {"seed": 0})
    _assert_same_arrays(T.actor_to_arrays(T.actor_from_arrays(arrays)), T.actor_to_arrays(model),
                        "actor arrays")  # fmt: skip
    assert back.config == model.config


def _tables(tmp_path):
    from actionkit.predict import tables as TB

    records = [
        {"table": "table1", "method": m, "dataset": "cmu", "seed": s, "metric": "pa_mpjpe",
         "horizon": h, "dtw": False, "value": v, "config_hash": "0123456789ab", "note": "x"}
        for m, s, h, v in [("ours", 0, 1, 38.123456789012345), ("ours", 1, 30, math.nan),
                           ("constant", 2, 10, 1e-300)]
    ]  # fmt: skip
    meta = {"preset": "default", "fingerprint": "0123456789abcdef", "seeds": [0, 1, 2]}
    back_meta, back = TB.load_results(TB.write_results(tmp_path / "t.json", records, meta))
    assert back_meta == meta and len(back) == len(records)
    for want, got in zip(records, back):
        assert set(got) == set(want)
        for key, value in want.items():
            same = (math.isnan(got[key]) if isinstance(value, float) and math.isnan(value)
                    else got[key] == value and type(got[key]) is type(value))  # fmt: skip
            assert same, (key, value, got[key])


ROUND_TRIPS = {
    "actionkit.memory.bank": _bank,
    "actionkit.estimate.prior": _prior,
    "actionkit.estimate.regressor": _regressor,  # its config's from_json
    "actionkit.estimate.regressor_files": _regressor,
    "actionkit.predict.files": _predictor,
    "actionkit.actor.files": _actor,
    "actionkit.predict.tables": _tables,
}


def test_every_module_that_declares_file_io_has_a_round_trip():
    assert _declaring_modules() == set(ROUND_TRIPS)


@pytest.mark.parametrize("module", sorted(ROUND_TRIPS))
def test_round_trip_is_exact(module, tmp_path):
    ROUND_TRIPS[module](tmp_path)
