"""The large-action study's report: the per-seed lines that RESULTS.md's large-action section quotes
(rllib_factored.results.analysis, BitFlip's optimum), and its plot (benchmarks/studies/large_actions.py)."""

import importlib.util

import pandas as pd
import pytest
from conftest import REPO, RESULTS

from rllib_factored.envs.bitflip import optimal_return
from rllib_factored.results.analysis import best_return, seed_line

SCRIPT = REPO / "benchmarks" / "studies" / "large_actions.py"


@pytest.fixture(scope="module")
def large_actions():
    spec = importlib.util.spec_from_file_location("large_actions", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(returns):
    return pd.DataFrame({"env_steps": [1000 * (i + 1) for i in range(len(returns))], "episode_return": returns})


def test_optimum_is_the_expected_number_of_wrong_bits():
    assert optimal_return(1) == pytest.approx(1.0)  # one bit: always wrong at the start, else it is done
    assert optimal_return(2) == pytest.approx(4 / 3)  # 1, 1 or 2 wrong bits, equally likely
    assert optimal_return(64) == pytest.approx(32.0)


def test_a_seed_line_gives_its_first_90_percent_and_every_collapse_after_it():
    line = seed_line(3, run([0.0, 3.0, 7.5, 8.0, 2.0, 1.0, 8.0, 3.0]), best=8.0)
    # 1,000 and 2,000 are below half before the seed first reached 90%: learning, not a collapse
    assert line == "seed 3: final    3.00 (0.38), 90% at 3,000, below half at 5,000-7,000, 8,000-end"
    assert seed_line(0, run([1.0, 7.3, 7.9]), 8.0).endswith("90% at 2,000, no collapse")
    assert seed_line(1, run([1.0, 7.1]), 8.0).endswith(", never at 90%")  # 7.1 < 0.9 * 8


def test_the_plot_is_drawn_from_the_committed_curves_alone(large_actions, tmp_path):
    results = RESULTS
    large_actions.plot([results / "dqn-bitflip-large-seed0-20k.csv.gz"], tmp_path / "plots" / "large.png")
    assert (tmp_path / "plots" / "large.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="no BitFlip runs"):
        large_actions.plot([results / "mcts-taxi-local.csv.gz"], tmp_path / "taxi.png")


def test_best_return_is_known_for_bitflip_and_multi_cartpole_only():
    assert best_return("n_bits=16") == pytest.approx(8.0, rel=1e-4)
    assert best_return("max_episode_steps=200, num_cartpoles=16") == 200.0
    assert best_return("num_cartpoles=16") is None  # no episode length: no bound to give
    assert best_return("-") is None
