import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import average_precision_score, f1_score, roc_auc_score

from dews.data import load_hague
from dews.evaluate import FUSION, evaluate_table


def test_evaluate_writes_markdown_csv_and_png(tmp_path):
    df = load_hague()
    report = evaluate_table(df, levels=["LTP"], names=("logistic_regression", "naive_bayes"),
                            pooled=True, do_ablation=True)
    files = report.write(tmp_path)
    names = {p.name for p in files}
    assert {"report.md", "holdout_LTP.csv", "pooled_LTP.csv", "ablation_LTP.csv", "relevance_LTP.csv",
            "holdout_metrics.png", "ablation.png", "relevance.png", "pr_curves.png", "ranking.png",
            "ranking_LTP.csv"} <= names
    hold = pd.read_csv(tmp_path / "holdout_LTP.csv", index_col=0)
    assert list(hold.index) == ["logistic_regression", "naive_bayes", FUSION]
    assert hold.loc[FUSION, "n"] == 60
    pooled = report.pooled["LTP"]
    assert 0 < pooled.loc[FUSION, "pr_auc"] <= 1 and pooled.loc[FUSION, "n"] > 60
    abl = report.ablation["LTP"]
    assert "all" in abl.index and "-history" in abl.index
    md = (tmp_path / "report.md").read_text()
    assert "Chronological hold-out" in md and "late_fusion" in md
    assert {"f1", "pr_auc", "roc_auc", "f1_lo", "f1_hi", "pr_auc_lo", "pr_auc_hi", "roc_auc_lo",
            "roc_auc_hi"} <= set(hold.columns)
    for metric in ("f1", "roc_auc"):
        assert (hold[f"{metric}_lo"] <= hold[metric]).all() and (hold[metric] <= hold[f"{metric}_hi"]).all()
    ranking = pd.read_csv(tmp_path / "ranking_LTP.csv", index_col=0)
    assert list(ranking.index) == list(hold.index)
    assert list(ranking.columns) == ["precision_at_5", "precision_at_10", "precision_at_20"]
    assert "Ranking on the hold-out" in md
    assert "late fusion against single models" in md and "logistic regression" in md
    compare = pd.read_csv(tmp_path / "comparison_LTP.csv", index_col=0)
    assert compare.loc["logistic regression", "f1_diff"] == pytest.approx(
        hold.loc[FUSION, "f1"] - hold.loc["logistic_regression", "f1"])
    assert all((tmp_path / n).stat().st_size > 1000 for n in names if n.endswith(".png"))


def test_early_prediction_on_simulated_flights(tmp_path):
    from dews.evaluate import early_prediction, plot_early, plot_runtime
    from dews.simulate import simulate_flights

    sim = simulate_flights(80, seed=4)
    df = early_prediction(sim.trajectories, sim.scores, sim.city, level="MTP", windows=(5, 60),
                          names=("logistic_regression", "naive_bayes"))
    assert set(df.window_s) == {5, 60} and set(df.model) == {"logistic_regression", "naive_bayes", FUSION}
    assert (df.extract_ms > 0).all()
    assert (df.f1_lo <= df.f1).all() and (df.f1 <= df.f1_hi).all()
    assert plot_early(df, tmp_path / "early.png").stat().st_size > 1000
    assert plot_runtime(df, tmp_path / "runtime.png").stat().st_size > 1000


def _scored_test_part(seed=0, n=120, n_pos=9):
    rng = np.random.default_rng(seed)
    y = np.zeros(n, int)
    y[rng.choice(n, n_pos, replace=False)] = 1
    S = np.clip(rng.normal(0.3 + 0.35 * y[:, None], 0.2, size=(n, 3)), 0, 1)
    return y, S, (S >= 0.5).astype(int)


def test_bootstrap_resamples_keep_the_class_counts():
    from dews.evaluate import _bootstrap_rows

    y = np.r_[np.zeros(50, int), np.ones(6, int)]
    rows = _bootstrap_rows(y, 200, np.random.default_rng(1))
    assert rows.shape == (200, 56)
    assert (y[rows].sum(axis=1) == 6).all()
    assert len(np.unique(rows)) > 40  # drawn with replacement, not a permutation of one part


def test_resampled_metrics_equal_scikit_learn_on_every_resample():
    from dews.evaluate import _bootstrap_rows, _resampled_metrics

    y, S, P = _scored_test_part()
    rows = _bootstrap_rows(y, 40, np.random.default_rng(2))
    S[::3, 0] = np.round(S[::3, 0], 1)  # ties, which ROC-AUC counts as half
    f1, ap, roc = _resampled_metrics(y, S[:, 0], P[:, 0], rows)
    for b in range(len(rows)):
        assert f1[b] == pytest.approx(f1_score(y[rows[b]], P[rows[b], 0], zero_division=0), abs=1e-12)
        assert ap[b] == pytest.approx(average_precision_score(y[rows[b]], S[rows[b], 0]), abs=1e-12)
        assert roc[b] == pytest.approx(roc_auc_score(y[rows[b]], S[rows[b], 0]), abs=1e-12)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.integers(0, 5)), min_size=1, max_size=40), st.integers(1, 45))
def test_precision_at_k_is_the_share_of_positives_among_the_k_best_scored(rows, k):
    from dews.evaluate import precision_at_k

    y = np.array([int(p) for p, _ in rows])
    score = np.array([float(s) for _, s in rows])
    got = precision_at_k(y, score, ks=(k,))[f"precision_at_{k}"]
    # brute force: sort by score, highest first, ties by row order
    ranked = sorted(range(len(y)), key=lambda i: (-score[i], i))[:k]
    assert got == pytest.approx(np.mean([y[i] for i in ranked]))


def test_bootstrap_intervals_bracket_the_observed_metrics_and_compare_in_pairs():
    from dews.evaluate import bootstrap_intervals

    y, S, P = _scored_test_part()
    names = ["logistic_regression", "svm", FUSION]
    best = int(np.argmax([f1_score(y, P[:, j]) for j in (0, 1)]))
    other = 1 - best
    S[:, 2], P[:, 2] = S[:, best], P[:, best]  # a "fusion" that is the best single model: paired difference 0
    intervals, compare = bootstrap_intervals(y, S, P, names, n_boot=300)
    for j, name in enumerate(names):
        lo, hi = intervals.loc[name, ["f1_lo", "f1_hi"]]
        assert 0 <= lo < f1_score(y, P[:, j]) < hi <= 1
        lo, hi = intervals.loc[name, ["pr_auc_lo", "pr_auc_hi"]]
        assert lo < average_precision_score(y, S[:, j]) < hi
        lo, hi = intervals.loc[name, ["roc_auc_lo", "roc_auc_hi"]]
        assert lo < roc_auc_score(y, S[:, j]) < hi
    assert list(compare.index) == [f"best single ({names[best]})", "logistic regression"]
    same = compare.loc[f"best single ({names[best]})"]
    assert same.f1_diff == same.f1_diff_lo == same.f1_diff_hi == 0 and same.share_fusion_f1_ge == 1
    assert same.pr_auc_diff == same.pr_auc_diff_lo == same.pr_auc_diff_hi == 0
    assert f1_score(y, P[:, other]) < f1_score(y, P[:, best])
    lr = compare.loc["logistic regression"]
    assert lr.f1_diff == pytest.approx(f1_score(y, P[:, 2]) - f1_score(y, P[:, 0]))
    assert lr.f1_diff_lo <= lr.f1_diff <= lr.f1_diff_hi
    again, _ = bootstrap_intervals(y, S, P, names, n_boot=300)
    pd.testing.assert_frame_equal(intervals, again)  # seeded


def test_bootstrap_intervals_shrink_with_more_test_positives():
    from dews.evaluate import bootstrap_intervals

    widths = []
    for n_pos in (6, 60):
        y, S, P = _scored_test_part(seed=3, n=12 * n_pos, n_pos=n_pos)
        intervals, _ = bootstrap_intervals(y, S, P, ["a", "b", FUSION], n_boot=300)
        widths.append(float((intervals.f1_hi - intervals.f1_lo).mean()))
    assert widths[1] < widths[0] / 2


def test_bootstrap_intervals_of_a_test_part_of_one_class_are_missing_not_an_error():
    from dews.evaluate import bootstrap_intervals

    y, S, P = _scored_test_part()
    intervals, compare = bootstrap_intervals(np.zeros_like(y), S, P, ["a", "b", FUSION])
    assert intervals.shape == (3, 6) and intervals.isna().all().all()
    assert compare.empty
