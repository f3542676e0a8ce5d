"""The paper's orderings judged on records: holds, reversed, intervals apart or not."""

from actionkit.figures import predict_claims as C
from actionkit.predict.tables import make_records


def records(table, method, per_seed, horizon=30, dtw=False, metric="pa_mpjpe"):
    out = []
    for seed, v in enumerate(per_seed):
        out += make_records({horizon: v}, table=table, method=method, dataset="synthetic",
                            seed=seed, metric=metric, dtw=dtw, config_hash="0" * 12)  # fmt: skip
    return out


def verdicts(recs):
    return {(j["a"], j["b"]): C.verdict(j) for j in C.judge(recs)}


def test_an_ordering_holds_or_is_reversed_with_or_without_apart_intervals():
    recs = {
        "table2": records("table2", "full", [60.0, 61.0, 62.0])
        + records("table2", "baseline", [70.0, 71.0, 72.0])  # below, apart
        + records("table2", "bank_predict", [69.0, 75.0, 80.0])  # below on the mean only
        + records("table2", "bank_decode", [50.0, 51.0, 52.0]),  # full is above it, apart
    }
    got = verdicts(recs)
    assert got[("full", "baseline")] == "holds, the intervals apart"
    assert got[("bank_predict", "baseline")] == "reversed on the means only"
    assert got[("bank_decode", "bank_predict")] == "holds, the intervals apart"
    assert got[("full", "bank_decode")] == "reversed, the intervals apart"
    # only the claims whose two methods are present are judged
    assert set(got) == {("full", "baseline"), ("bank_predict", "baseline"),
                        ("bank_decode", "bank_predict"), ("full", "bank_decode")}  # fmt: skip


def test_only_frame_30_without_dtw_counts_and_one_number_has_no_interval():
    recs = {
        "table1": records("table1", "full", [80.0, 82.0, 84.0])
        + records("table1", "constant", [81.0])  # deterministic: one number
        + records("table1", "constant", [10.0], horizon=1)  # another frame: ignored
        + records("table1", "constant", [1.0], dtw=True),  # with DTW: ignored
    }
    (j,) = C.judge(recs)
    assert (j["a"], j["b"], j["mean_b"], j["ci_b"]) == ("full", "constant", 81.0, 0.0)
    assert j["holds"] is False and C.verdict(j) == "reversed on the means only"


def test_a_method_from_another_table_serves_a_claim():
    # Table 3's one-hot row is judged against the baseline of Table 2
    recs = {"table2": records("table2", "baseline", [70.0, 70.5]),
            "table3": records("table3", "onehot", [60.0, 60.5])}  # fmt: skip
    assert verdicts(recs) == {("onehot", "baseline"): "holds, the intervals apart"}


def test_the_markdown_counts_what_holds():
    recs = {"table2": records("table2", "full", [60.0, 61.0, 62.0])
            + records("table2", "baseline", [70.0, 71.0, 72.0])}  # fmt: skip
    text = "\n".join(C.markdown(recs, {"full": "Ours", "baseline": "Baseline"}))
    row = ("| 2 | Ours below the no-bank baseline | Ours: 61.0 ± 2.5 | Baseline: 71.0 ± 2.5 "
           "| holds, the intervals apart |")  # fmt: skip
    assert row in text
    assert "1 of 1 orderings hold on the means, 1 with the intervals apart." in text
    assert C.markdown({}, {}) == []
