"""Sun et al.'s Tables 1-6 at toy scale, on both datasets, over seeds.

One **run** trains one variant of the predictor (:data:`VARIANTS`) on one dataset with one
seed and scores its test windows (:func:`run`, cached). What a run needs but does not
train -- windows, banks, the pose prior, the recogniser and the skeleton classifier of that
seed -- comes from :func:`context`. :func:`table_records` turns runs into the records of
:mod:`actionkit.predict.tables` (one per method, seed, metric, future frame, DTW flag).

At test time every bank variant reads the bank of the recogniser's top class, and the
one-hot variant is fed that class: nothing at test time sees a true label, except
Table 6's "ground truth" row, which exists to measure exactly that.

Models are selected on the validation split (:func:`~actionkit.predict.train.train_predictor`
keeps the epoch with the lowest validation loss); the test split is only scored.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from . import model as M
from . import train as T

DATASETS = ("synthetic", "cmu")
SEEDS = (0, 1, 2)
LEVELS = (0.80, 0.75, 0.70, 0.65, 0.60)  # Table 6's degraded recogniser accuracies
K_VALUES = (2, 3, 4, 5)


@dataclasses.dataclass(frozen=True)
class Variant:
    """One trained model: architecture switches, which bank, and the action loss."""

    label: str
    bank_predict: bool = True
    bank_decode: bool = True
    long_term: bool = True
    onehot: bool = False
    temporal: str = "lstm"
    agnostic: bool = False
    k: int = 3
    action_loss: bool = True
    residual: bool = False

    def config(self, preset: str, num_classes: int) -> M.PredictorConfig:
        return dataclasses.replace(
            M.PRESETS[preset],
            bank_predict=self.bank_predict,
            bank_decode=self.bank_decode,
            long_term=self.long_term,
            onehot=self.onehot,
            temporal=self.temporal,
            num_classes=num_classes if self.onehot else 0,
            theta_residual=self.residual,
        )


NO_BANK = dict(bank_predict=False, bank_decode=False)
VARIANTS: dict[str, Variant] = {
    "full": Variant("Ours (bank + action loss)"),
    "phd": Variant("PHD-style (causal conv.)", temporal="conv", action_loss=False, **NO_BANK),
    "baseline": Variant("Baseline (no bank)", action_loss=False, **NO_BANK),
    "bank_predict": Variant("+ prediction with bank", bank_decode=False, action_loss=False),
    "bank_decode": Variant("+ decoding with bank", action_loss=False),
    "onehot": Variant("One-hot label", onehot=True, action_loss=False, **NO_BANK),
    "agnostic": Variant("Action-agnostic bank", agnostic=True, action_loss=False),
    "short_only": Variant("Short-term only", long_term=False),
    "k2": Variant("K = 2", k=2),
    "k4": Variant("K = 4", k=4),
    "k5": Variant("K = 5", k=5),
    "residual": Variant("Ours, θ as a residual", residual=True),
}
BASELINES = {"oracle": "Oracle", "constant": "Constant", "nearest": "Nearest Neighbor"}

# table -> rows (method key, variant or baseline, Table 6's label mode)
TABLES: dict[str, list[tuple[str, str]]] = {
    "table1": [
        ("oracle", "oracle"),
        ("nearest", "nearest"),
        ("constant", "constant"),
        ("phd", "phd"),
        ("full", "full"),
    ],
    "table2": [
        ("baseline", "baseline"),
        ("bank_predict", "bank_predict"),
        ("bank_decode", "bank_decode"),
        ("full", "full"),
    ],
    "table3": [("onehot", "onehot"), ("bank_decode", "bank_decode")],
    "table4": [("agnostic", "agnostic"), ("bank_decode", "bank_decode")],
    "table5": [
        ("short_only", "short_only"),
        ("k2", "k2"),
        ("full", "full"),
        ("k4", "k4"),
        ("k5", "k5"),
    ],
    # the kit's own question: decode θ itself (the paper) or its change since the present
    "decoding": [("full", "full"), ("residual", "residual")],
}
# variants that appear in Tables 3-5 only train the first two seeds: to keep a chapter's
# retrain within its time budget (Tables 1-2, 6 and the decoding table keep all three)
TWO_SEEDS = frozenset({"onehot", "agnostic", "short_only", "k2", "k4", "k5"})


def seeds_of(name: str, seeds=SEEDS) -> tuple[int, ...]:
    """The seeds variant ``name`` is trained with."""
    return tuple(seeds)[:2] if name in TWO_SEEDS else tuple(seeds)


TABLE6_ROWS = ("ground_truth", "recogniser", *(f"level_{round(100 * x)}" for x in LEVELS))


# the packages a predictor record's numbers pass through (data, regressor, bank, model,
# metrics); the students' stubs compute nothing the records hold
FINGERPRINT_PACKAGES = ("actionkit.predict", "actionkit.memory", "actionkit.estimate",
                        "actionkit.body", "actionkit.motion", "actionkit.metrics")  # fmt: skip


def fingerprint(dataset: str, preset: str = "default") -> str:
    """What ``dataset``'s committed predictor records were computed from
    (:mod:`actionkit.fingerprint`): the preset, the variants and tables, the data files
    (the body model, and the CMU clips) and the code of :data:`FINGERPRINT_PACKAGES`."""
    import dataclasses

    from .. import fingerprint as FP
    from ..body.makehuman.build import BODY_FILE
    from ..motion.cmu import CLIPS_FILE
    from . import train as T

    config = {
        "dataset": dataset, "preset": preset, "seeds": list(SEEDS),
        "train": dataclasses.asdict(T.TRAIN_PRESETS[preset]),
        "variants": {k: dataclasses.asdict(v) for k, v in VARIANTS.items()},
        "seeds_per_method": {k: list(seeds_of(k)) for k in VARIANTS},
        "tables": {k: [list(r) for r in v] for k, v in TABLES.items()}, "levels": list(LEVELS),
    }  # fmt: skip
    modules = [m for m in FP.package_modules(*FINGERPRINT_PACKAGES)
               if not m.endswith(".exercises")]  # fmt: skip
    data = [BODY_FILE] + ([CLIPS_FILE] if dataset == "cmu" else [])
    return FP.fingerprint(config, modules, data)


def _key(seed: int, *names: str):
    from ..motion.observe import stable_id

    key = jax.random.key(seed)
    for name in names:
        key = jax.random.fold_in(key, stable_id(name) % (2**31))
    return key


# --- what every run of a dataset and seed shares ----------------------------------------


def bank_for(dataset: str, *, k: int = 3, agnostic: bool = False, cache=None, progress=False):
    from ..memory.bank import BankConfig
    from ..memory.dynamics import ItemSpec
    from ..memory.sources import cached_bank

    config = BankConfig(items=ItemSpec(k=k)) if k != ItemSpec().k else None
    return cached_bank(dataset, agnostic=agnostic, config=config, cache=cache, progress=progress)


def context(
    dataset: str, seed: int, preset: str = "default", *, cache=None, progress: bool = False
) -> dict:
    """Windows, the recogniser's test/validation probabilities and the skeleton classifier
    of one ``(dataset, seed)``; the classifiers are cached as arrays."""
    from .. import cache as cache_module
    from ..body.makehuman.build import load_body
    from ..estimate.train import joint_basis
    from . import classifiers as C
    from .data import OBSERVED, SPLITS, cached_windows

    cache = cache if cache is not None else cache_module.Cache()
    windows = cached_windows(dataset, cache=cache, progress=progress)
    train_w = windows["train"]
    n_cls = len(train_w.classes)
    basis = joint_basis(load_body())
    preset_c = "tiny" if preset == "tiny" else "default"
    settings = {
        "dataset": dataset,
        "seed": seed,
        "preset": preset_c,
        "classes": list(train_w.classes),
        "selection": "validation",  # both classifiers keep their best validation step
        "skeleton_betas": "zero",
    }

    def compute():
        val = windows["validation"]
        rec = C.train_recogniser(
            train_w.obs_pose,
            train_w.label,
            n_cls,
            _key(seed, "recogniser"),
            preset_c,
            validation=(val.obs_pose, val.label),
            progress=progress,
        )
        # the skeleton classifier reads mean-shape joints (beta = 0): with one subject per
        # class, bone lengths alone would name the class
        joints = {s: C.mean_shape_joints(basis, windows[s].pose[:, OBSERVED:]) for s in SPLITS}
        skel = C.train_skeleton_classifier(
            joints["train"], train_w.label, n_cls, _key(seed, "skeleton"), preset_c,
            validation=(joints["validation"], val.label), progress=progress,
        )  # fmt: skip
        probs = {s: C.recognise(rec, windows[s].obs_pose) for s in ("validation", "test")}
        skel_acc = C.accuracy(C.classify(skel, joints["test"]), windows["test"].label)
        return {
            "recogniser": C.to_arrays(rec),
            "skeleton": C.to_arrays(skel),
            "probs": probs,
            "skeleton_test_accuracy": float(skel_acc),
        }

    arrays = cache.get_or_compute(
        f"predictor_classifiers_{dataset}",
        settings,
        compute,
        code=[C, __import__("actionkit.predict.data", fromlist=["x"]),
              __import__("actionkit.predict.action_features", fromlist=["x"])],
    )
    skel = C.skeleton_from_arrays(arrays["skeleton"], preset_c, n_cls)
    return {
        "windows": windows,
        "basis": basis,
        "probs": arrays["probs"],
        "skeleton": skel,
        "skeleton_test_accuracy": arrays["skeleton_test_accuracy"],
        "classes": train_w.classes,
    }


def degraded_labels(probs: np.ndarray, labels: np.ndarray, level: float) -> np.ndarray | None:
    """The recogniser's top classes with its accuracy lowered to ``level``: its lowest-
    confidence correct windows are relabelled to their second most probable class, as
    Sun et al. do. ``None`` when ``level`` is at or above its own accuracy (unreachable)."""
    probs, labels = np.asarray(probs), np.asarray(labels)
    top = np.argmax(probs, -1)
    correct = top == labels
    n = len(labels)
    flips = int(correct.sum()) - math.ceil(level * n - 1e-9)
    if flips <= 0:
        return None
    order = np.argsort(np.where(correct, probs[np.arange(n), top], np.inf), kind="stable")
    second = np.argsort(-probs, axis=-1, kind="stable")[:, 1]
    out = top.copy()
    out[order[:flips]] = second[order[:flips]]
    return out


# --- one run ---------------------------------------------------------------------------


def _score(ctx_basis, pred, windows, *, dtw: bool):
    from ..body.makehuman.build import load_body
    from . import evaluate

    return evaluate.score_windows(load_body(), *pred, windows, dtw=dtw, basis=ctx_basis)


def run(
    dataset: str,
    seed: int,
    name: str,
    preset: str = "default",
    *,
    cache=None,
    progress: bool = False,
) -> dict:
    """Train variant ``name`` on ``dataset``'s training windows with ``seed`` and score its
    test windows (cached): ``{"scores": {...}, "model": arrays, "history": ...}``.

    Scores are ``[N, 30]`` arrays: ``pa_mpjpe`` and ``pck`` (and their ``_dtw``
    versions for Table 1's rows); the full model also holds Table 6's label modes
    under ``"table6"``.
    """
    from flax import nnx

    from .. import cache as cache_module
    from ..estimate.prior import cached_prior
    from . import classifiers, data, evaluate, model

    cache = cache if cache is not None else cache_module.Cache()
    variant = VARIANTS[name]
    settings = {
        "dataset": dataset,
        "seed": seed,
        "variant": dataclasses.asdict(variant),
        "preset": preset,
        "train": dataclasses.asdict(T.TRAIN_PRESETS[preset]),
    }

    def compute():
        ctx = context(dataset, seed, preset, cache=cache, progress=progress)
        w = ctx["windows"]
        n_cls = len(ctx["classes"])
        config = variant.config(preset, n_cls)
        train_cfg = dataclasses.replace(T.TRAIN_PRESETS[preset], action_loss=variant.action_loss)
        bank = bank_for(dataset, k=variant.k, agnostic=variant.agnostic, cache=cache)
        bank_a = T.bank_arrays(bank, ctx["classes"])
        skel_def, skel_state = nnx.split(ctx["skeleton"])
        frozen = T.Frozen(ctx["basis"], bank_a, cached_prior(dataset, cache=cache), skel_state)
        memory = T.memory_index(bank_a, w["train"].label)
        trained = T.train_predictor(
            w["train"],
            _key(seed, "predictor", name),
            config,
            train_cfg,
            frozen,
            classifier_def=skel_def if variant.action_loss else None,
            memory=memory,
            validation=w["validation"],
            progress=progress,
            desc=f"{dataset} seed {seed} {name}",
        )
        test = w["test"]
        top = np.argmax(ctx["probs"]["test"], -1).astype(np.int32)

        def scores(labels, *, dtw):
            pred = T.predict(
                trained.model,
                test,
                bank_a if config.uses_bank else None,
                memory=T.memory_index(bank_a, labels),
                label=labels,
            )
            out = _score(ctx["basis"], pred, test, dtw=False)
            if dtw:
                out.update(
                    {f"{k}_dtw": v for k, v in _score(ctx["basis"], pred, test, dtw=True).items()}
                )
            return out

        result = {
            "scores": scores(top, dtw=name in ("full", "phd")),
            "model": T.predictor_to_arrays(trained.model),
            "history": {str(k): np.asarray(v, np.float32) for k, v in trained.history.items()},
            "steps": list(trained.steps),
            "curves": {k: np.asarray(v, np.float64) for k, v in trained.curves.items()},
            "converged": -1 if trained.converged is None else int(trained.converged),
            "best_epoch": -1 if trained.best_epoch is None else int(trained.best_epoch),
        }
        if name == "full":
            table6 = {"ground_truth": scores(test.label, dtw=False), "recogniser": result["scores"]}
            for level in LEVELS:
                labels = degraded_labels(ctx["probs"]["test"], test.label, level)
                if labels is not None:
                    table6[f"level_{round(100 * level)}"] = scores(labels, dtw=False)
            result["table6"] = table6
        return result

    from ..body import kinematics
    from ..estimate import prior as prior_module
    from ..estimate import train as estimate_train
    from . import action_features, inference, losses

    # the step's own modules, those its loss computes with (joints, prior) and prediction
    code = [M, T, losses, inference, data, evaluate, model, classifiers, action_features,
            kinematics, prior_module, estimate_train]  # fmt: skip
    return cache.get_or_compute(f"predictor_run_{dataset}_{name}", settings, compute, code=code)


def baseline_scores(
    dataset: str, preset: str = "default", *, cache=None, progress: bool = False
) -> dict:
    """Oracle, Constant and Nearest Neighbor on the test windows (no seed: deterministic)."""
    from .. import cache as cache_module
    from . import baselines, data, evaluate

    cache = cache if cache is not None else cache_module.Cache()

    def compute():
        ctx_w = data.cached_windows(dataset, cache=cache, progress=progress)
        from ..body.makehuman.build import load_body
        from ..estimate.train import joint_basis

        basis = joint_basis(load_body())
        test = ctx_w["test"]
        preds = {
            "oracle": baselines.oracle(test),
            "constant": baselines.constant(test),
            "nearest": baselines.nearest_neighbour(ctx_w["train"], test, basis=basis),
        }
        out = {}
        for k, pred in preds.items():
            s = _score(basis, tuple(pred), test, dtw=False)
            s.update({f"{m}_dtw": v for m, v in _score(basis, tuple(pred), test, dtw=True).items()})
            out[k] = s
        return out

    return cache.get_or_compute(
        f"predictor_baselines_{dataset}",
        {"dataset": dataset, "preset": preset},
        compute,
        code=[baselines, data, evaluate],
    )
