"""Seed statistics (rllib_factored.results.seed_stats), against cases computed by hand, and in rllib compare's report."""

import numpy as np
import pandas as pd
import pytest

from rllib_factored.results import seed_stats
from rllib_factored.results.compare import report


def test_the_interquartile_mean_is_the_mean_of_the_middle_half():
    assert seed_stats.iqm([1, 2, 3, 4, 5, 6, 7, 8]) == 4.5  # (3 + 4 + 5 + 6) / 4
    assert seed_stats.iqm([100, 0, 2, 10, 1]) == pytest.approx(13 / 3)  # one trimmed at each end of 5: 1, 2, 10


def test_the_bootstrap_is_stratified_by_task():
    """Two tasks of 4 runs, all 0 and all 10: resampling within each task always draws four of each, so the pooled
    IQM (the middle half of 0 0 0 0 10 10 10 10: 0 0 10 10) is 5 in every resample. A bootstrap over the pooled runs
    would draw 3 zeros as often as not, and its interval would be wide."""
    assert seed_stats.iqm_interval([[0, 0, 0, 0], [10, 10, 10, 10]]) == (5.0, 5.0, 5.0)
    point, low, high = seed_stats.iqm_interval([[1.0, 2.0, 3.0, 4.0, 9.0]])
    assert low < point < high and 1 <= low and high <= 9
    assert seed_stats.iqm_interval([[1.0, 2.0, 3.0, 4.0, 9.0]]) == (point, low, high)  # seeded: repeatable
    assert seed_stats.iqm_interval([[7.0]]) == (7.0, 7.0, 7.0)


def test_the_probability_of_improvement_counts_pairs_and_ties_a_half():
    assert seed_stats.probability_of_improvement([[1, 3]], [[2, 2]]) == 0.5  # 3 beats both 2s, 1 neither: 2 of 4
    assert seed_stats.probability_of_improvement([[2]], [[2]]) == 0.5
    assert seed_stats.probability_of_improvement([[3, 4]], [[1, 2]]) == 1.0
    assert seed_stats.probability_of_improvement([[3], [0]], [[1], [1]]) == 0.5  # the tasks' mean: (1 + 0) / 2
    with pytest.raises(ValueError, match="the same tasks"):
        seed_stats.probability_of_improvement([[1]], [[1], [2]])


def test_rllib_compares_report_gives_each_variants_iqm_and_the_probability_of_improvement():
    rows = [{"experiment": "x", "trial": f"{v}{s}", "variant": v, "mode": "masked", "critic": "-",
             "env_config": "n_bits=4", "setting": "-", "seed": s, "env_steps": 100, "episode_return": r,
             "model_loss": np.nan, "time_s": 1.0, "eval_return": np.nan, "q_max": np.nan}
            for v, returns in (("factored", [1, 2, 3, 4, 5, 6, 7, 8]), ("ordinary", [0, 0, 0, 0, 9, 9, 9, 9]))
            for s, r in enumerate(returns)]
    text = report(pd.DataFrame(rows), "x")
    assert "n_bits=4                         factored  IQM     4.500 [" in text
    assert "n_bits=4                         ordinary  IQM     4.500 [" in text
    assert "n_bits=4: P(factored > ordinary) = 0.50" in text  # 1-4 beat four 0s, 5-8 four 0s: 32 of 64
    # Tune's trial ids do not sort in seed order, and a merged file holds seeds 3-4 after 0-2: the bootstrap still
    # sees each variant's runs in seed order, as the studies feed it, so that both print one interval
    uneven = pd.DataFrame(rows).assign(episode_return=lambda d: d["episode_return"] * 1.37 + d["seed"] ** 1.5)
    renamed = uneven.assign(trial=lambda d: d["variant"] + (9 - d["seed"]).astype(str))
    assert report(renamed.sample(frac=1.0, random_state=3), "x") == report(uneven, "x")
