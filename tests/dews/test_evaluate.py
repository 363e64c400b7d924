import pandas as pd

from dews.data import load_hague
from dews.evaluate import FUSION, evaluate_table


def test_evaluate_writes_markdown_csv_and_png(tmp_path):
    df = load_hague()
    report = evaluate_table(df, levels=["LTP"], names=("logistic_regression", "naive_bayes"),
                            pooled=True, do_ablation=True)
    files = report.write(tmp_path)
    names = {p.name for p in files}
    assert {"report.md", "holdout_LTP.csv", "pooled_LTP.csv", "ablation_LTP.csv", "relevance_LTP.csv",
            "holdout_metrics.png", "ablation.png", "relevance.png", "pr_curves.png"} <= names
    hold = pd.read_csv(tmp_path / "holdout_LTP.csv", index_col=0)
    assert list(hold.index) == ["logistic_regression", "naive_bayes", FUSION]
    assert hold.loc[FUSION, "n"] == 60
    pooled = report.pooled["LTP"]
    assert 0 < pooled.loc[FUSION, "pr_auc"] <= 1 and pooled.loc[FUSION, "n"] > 60
    abl = report.ablation["LTP"]
    assert "all" in abl.index and "-history" in abl.index
    md = (tmp_path / "report.md").read_text()
    assert "Chronological hold-out" in md and "late_fusion" in md
    assert all((tmp_path / n).stat().st_size > 1000 for n in names if n.endswith(".png"))


def test_early_prediction_on_simulated_flights(tmp_path):
    from dews.evaluate import early_prediction, plot_early
    from dews.simulate import simulate_flights

    sim = simulate_flights(80, seed=4)
    df = early_prediction(sim.trajectories, sim.scores, sim.city, level="MTP", windows=(5, 60),
                          names=("logistic_regression", "naive_bayes"))
    assert set(df.window_s) == {5, 60} and set(df.model) == {"logistic_regression", "naive_bayes", FUSION}
    assert (df.extract_ms > 0).all()
    assert plot_early(df, tmp_path / "early.png").stat().st_size > 1000
