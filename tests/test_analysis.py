"""Analysis on real Tune experiment folders whose learning curves have known answers."""

import json
from importlib import metadata

import numpy as np
import pandas as pd
import pytest
from conftest import RESULTS, shared_ray
from ray import tune
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from rllib_factored.algorithms.rl_modules import FactoredDQNModule, FactoredPPOModule
from rllib_factored.commands.cli import main
from rllib_factored.results.analysis import (
    final_returns,
    learning_curves,
    load_experiments,
    load_results,
    sample_efficiency,
    save_results,
    stopped_at,
    trial_variant,
)
from rllib_factored.results.plots import plot_learning_curves

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def experiments(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")

    def trainable(config):
        """Ordinary NN: return = steps/1000 (+0.1 per seed); factored: `speed` times faster."""
        speed = 1.0 if config["_model_config"]["dense"] else config["speed"]
        for it in range(1, 21):
            steps = 500 * it
            dqn = {"learners": {"default_policy": {"qf_max": steps / 100}}} if config["speed"] < 1 else {}
            tune.report({"num_env_steps_sampled_lifetime": steps,
                         "env_runners": {"episode_return_mean": speed * steps / 1000 + 0.1 * config["seed"]}, **dqn})

    shared_ray()
    for name, speed in (("twice-as-fast", 2.0), ("slower", 0.5)):
        space = {"_model_config": {"dense": tune.grid_search([False, True])}, "seed": tune.grid_search([0, 1]),
                 "_rl_module_spec": RLModuleSpec(module_class=FactoredPPOModule),
                 "speed": speed, "env_config": {"n_bits": 4}}
        tune.Tuner(trainable, param_space=space, tune_config=tune.TuneConfig(reuse_actors=True),  # 2x faster
                   run_config=tune.RunConfig(name=name, storage_path=str(root), verbose=0)).fit()
    return [root / "twice-as-fast", root / "slower"]


def test_tidy_table(experiments):
    df = load_experiments(experiments)
    assert len(df) == 2 * 4 * 20
    assert set(df["variant"]) == {"factored", "ordinary"} and set(df["seed"]) == {0, 1}
    assert set(df["env_config"]) == {"n_bits=4"} and set(df["experiment"]) == {"twice-as-fast", "slower"}
    assert df["time_s"].gt(0).all() and df.groupby("trial")["time_s"].apply(lambda t: t.is_monotonic_increasing).all()
    slower = df["experiment"] == "slower"  # the one that reports a DQN learner's qf_max
    np.testing.assert_allclose(df.loc[slower, "q_max"], df.loc[slower, "env_steps"] / 100)
    assert df.loc[~slower, "q_max"].isna().all()


def test_results_saved_as_csv_read_back_and_plot_without_the_tune_folder(experiments, tmp_path, capsys):
    df = load_experiments(experiments)
    path = save_results(df, tmp_path / "results" / "twice-as-fast.csv.gz")
    assert path.stat().st_size < 20_000  # small enough to commit, not Tune's whole folder
    # beside it, what made it: the versions of what trains, read from the installed distributions
    made_by = json.loads((tmp_path / "results" / "twice-as-fast.versions.json").read_text())
    assert made_by["ray"] == metadata.version("ray") and made_by["torch"] == metadata.version("torch")
    assert made_by["rllib-factored"] == metadata.version("rllib-factored") and made_by["python"].count(".") == 2
    back = load_results([path])
    pd.testing.assert_frame_equal(back, df.loc[:, list(back.columns)].reset_index(drop=True), check_dtype=False,
                                  rtol=1e-5)
    pd.testing.assert_frame_equal(sample_efficiency(learning_curves(back)), sample_efficiency(learning_curves(df)),
                                  rtol=1e-5)
    capsys.readouterr()
    assert main(["compare", str(path), "--plots", str(tmp_path / "plots")]) == 0  # rllib compare, in this process
    assert "## twice-as-fast" in capsys.readouterr().out
    assert (tmp_path / "plots" / "twice-as-fast.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="does not exist"):
        load_results([tmp_path / "nowhere.csv.gz"])


def test_a_trial_is_labelled_by_the_network_it_trained():
    ours = {"_model_config": {"dense": True, "mode": "shared"}, "_rl_module_spec": RLModuleSpec(module_class=FactoredPPOModule)}
    assert trial_variant(ours) == ("ordinary", {"dense": True, "mode": "shared"})
    assert trial_variant({**ours, "_model_config": {}})[0] == "factored"
    rllib_own = {"_model_config": {"fcnet_hiddens": [64]}, "_rl_module_spec": None, "model": {}}
    assert trial_variant(rllib_own)[0] == "rllib"  # no dense key, and still not a factored network
    old = {"_model_config": {}, "model": {"custom_model": "factored_q", "custom_model_config": {"dense": False}}}
    assert trial_variant(old)[0] == "factored"
    assert trial_variant({"dense": True, "rollouts": 50})[0] == "ordinary"  # FactoredMCTS's own dict
    q = {"_model_config": {"dense": True}, "_rl_module_spec": RLModuleSpec(module_class=FactoredDQNModule)}
    assert trial_variant(q)[0] == "branching"  # a Q head per component of the MultiDiscrete action
    assert trial_variant({**q, "env_config": {"joint_action": True}})[0] == "ordinary"  # a Q per joint action


def test_a_grid_over_a_setting_is_reported_per_setting_and_seeds_count_only_the_seed():
    from rllib_factored.results.analysis import trial_settings

    model = {"_model_config": {"dense": False, "fcnet_hiddens": [64]}}
    configs = {"a": {"lr": 0.001, "seed": 0, **model}, "b": {"lr": 0.01, "seed": 0, **model},
               "c": {"lr": 0.001, "seed": 1, **model}, "d": {"lr": 0.01, "seed": 1, **model}}
    assert trial_settings(configs) == {"a": "lr=0.001", "b": "lr=0.01", "c": "lr=0.001", "d": "lr=0.01"}
    assert set(trial_settings({"a": configs["a"], "c": configs["c"]}).values()) == {"-"}  # only the seed varies
    df = pd.DataFrame({"experiment": "grid", "trial": list("abcd"), "variant": "factored", "mode": "masked",
                       "critic": "-", "env_config": "n_bits=4", "setting": trial_settings(configs).values(),
                       "seed": [0, 0, 1, 1], "env_steps": 100, "episode_return": [1.0, 5.0, 2.0, 6.0]})
    finals = final_returns(df)
    assert finals[["setting", "mean", "count"]].values.tolist() == [["lr=0.001", 1.5, 2], ["lr=0.01", 5.5, 2]]


def test_a_grid_over_graphs_names_a_resolved_graph_as_one_value_and_derived_keys_are_no_setting():
    from rllib_factored.results.analysis import trial_settings

    graph = {"inputs": {"x": [0], "y": [1]}, "outputs": {"a": [0], "b": [1]}, "parents": {"a": ["x"], "b": ["x", "y"]}}
    configs = {"given": {"seed": 0, "_model_config": {"graph": graph, "action_nvec": [2, 2]}},
               "found": {"seed": 0, "_model_config": {"graph": "discover", "action_nvec": [2, 2, 2]}}}
    assert trial_settings(configs) == {"given": "model_config.graph='<graph>'",
                                       "found": "model_config.graph='discover'"}
    other = {"seed": 0, "_model_config": {"graph": {**graph, "parents": {"a": ["y"], "b": ["y"]}}}}
    assert set(trial_settings({"given": configs["given"], "other": other}).values()) == {"-"}  # by env size


def test_curves_efficiency_and_final_returns(experiments, tmp_path):
    curves = learning_curves(load_experiments(experiments))
    ordinary = curves[(curves.experiment == "slower") & (curves.variant == "ordinary")]
    np.testing.assert_allclose(ordinary["mean"], ordinary["env_steps"] / 1000 + 0.05)  # mean over seeds 0 and 1
    np.testing.assert_allclose(ordinary["std"], 0.1 / np.sqrt(2))  # the sample std of two seeds 0.1 apart
    eff = sample_efficiency(curves).set_index("experiment")
    # factored at twice the speed reaches the ordinary final (10.05) at 5025 steps: half the budget, on the grid
    assert eff.loc["twice-as-fast", "reached"] and eff.loc["twice-as-fast", "fraction"] == pytest.approx(0.5, abs=0.03)
    assert not eff.loc["slower", "reached"] and np.isnan(eff.loc["slower", "fraction"])
    table = final_returns(load_experiments(experiments)).set_index(["experiment", "variant"])
    assert table.loc[("twice-as-fast", "factored"), "mean"] == pytest.approx(20.05)
    assert table.loc[("twice-as-fast", "factored"), "count"] == 2
    steps = final_returns(load_experiments(experiments), "env_steps")  # any column's final value
    assert (steps["mean"] == 10000).all() and (steps["std"] == 0).all()
    fig = plot_learning_curves(curves, tmp_path / "curves.png")
    assert (tmp_path / "curves.png").stat().st_size > 0 and len(fig.axes) == 2


def test_efficiency_of_a_curve_that_touches_the_target_and_falls_back():
    steps = np.arange(1, 11) * 100.0
    factored = [0.5, 0.1, 0.0, 0.0, 0.3, 0.6, 0.9, 1.0, 1.0, 1.0]   # above 0.4 at 100 steps, stays from 600
    curves = pd.DataFrame({"experiment": "dip", "env_config": "-", "mode": "masked", "critic": "-", "seeds": 5,
                           "variant": ["factored"] * 10 + ["ordinary"] * 10, "env_steps": np.r_[steps, steps],
                           "mean": np.r_[factored, np.linspace(0.0, 0.4, 10)], "std": 0.0})
    (row,) = sample_efficiency(curves).to_dict("records")
    assert row["steps_to_match"] == 100 and row["fraction"] == pytest.approx(0.1)
    assert row["steps_to_stay"] == 600 and row["fraction_to_stay"] == pytest.approx(0.6)
    ends_below = curves.assign(mean=np.r_[factored[:9], 0.2, np.linspace(0.0, 0.4, 10)])
    (row,) = sample_efficiency(ends_below).to_dict("records")
    assert row["reached"] and np.isnan(row["steps_to_stay"]) and np.isnan(row["fraction_to_stay"])


def test_panel_titles_name_what_differs_from_the_defaults():
    grid = np.array([0.0, 1.0])
    curves = pd.DataFrame([{"experiment": e, "env_config": "n_bits=2", "variant": v, "mode": m, "critic": c,
                            "env_steps": x, "mean": 1.0, "std": 0.1, "seeds": 5}
                           for e, m, c in (("default", "masked", "-"), ("other", "independent", "none"))
                           for v in ("factored", "ordinary") for x in grid])
    fig = plot_learning_curves(curves)
    assert [ax.get_title() for ax in fig.axes] == ["default\nn_bits=2", "other\nn_bits=2\nmode: independent\ncritic: none"]


def test_missing_folder_is_named(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_experiments([tmp_path / "nope"])


def test_stopped_at_keeps_each_trial_up_to_its_first_report_at_or_past_the_budget():
    # Tune's timesteps_total stop ends a trial at the first iteration that reaches it; iterations overshoot
    df = pd.DataFrame({"trial": ["a"] * 4 + ["b"] * 3, "env_steps": [1000, 2010, 3005, 4000, 1500, 3000, 4500],
                       "episode_return": [1.0, 2.0, 3.0, 4.0, 10.0, 20.0, 30.0]}).sample(frac=1, random_state=0)
    cut = stopped_at(df, 3000)
    assert cut.groupby("trial")["env_steps"].apply(list).to_dict() == {"a": [1000, 2010, 3005], "b": [1500, 3000]}
    assert final_returns(cut.assign(**{k: "x" for k in ("experiment", "env_config", "variant", "mode", "critic")})
                         )["mean"].item() == pytest.approx((3.0 + 20.0) / 2)
    assert stopped_at(df, 1).groupby("trial").size().to_dict() == {"a": 1, "b": 1}
    with pytest.raises(ValueError, match=r"trial a ended at 4,000 env steps, before 4,200 \(1 of 2"):
        stopped_at(df, 4200)
    with pytest.raises(ValueError, match="positive"):
        stopped_at(df, 0)


def test_the_report_of_one_seed_prints_no_spread():
    from rllib_factored.results.compare import report

    df = load_results([RESULTS / "ppo-bitflip-2-local.csv.gz"])
    one = df[df["seed"] == df["seed"].min()]
    text = report(one, "one seed")
    assert "(1 seed)" in text and "nan" not in text and "±" not in text.split("over seeds):", 1)[1]
    assert "± " in report(df, "all seeds") and "seeds)" in report(df, "all seeds")


def test_more_seeds_run_later_merge_into_one_results_file_and_a_run_held_twice_is_refused(tmp_path, capsys):
    """rllib benchmark --seeds 3 4 after a 3-seed run, then rllib compare --merge: one file whose report counts
    every seed once, and whose versions record says what made each part."""
    df = load_results([RESULTS / "dqn-multi-cartpole-ablation-4-local.csv.gz"])
    first = save_results(df[df["seed"] < 2], tmp_path / "first.csv.gz")
    later = save_results(df[df["seed"] >= 2].assign(experiment="later"), tmp_path / "later-seeds-2.csv.gz")
    merged = tmp_path / "merged" / "all.csv.gz"
    assert main(["compare", str(first), str(later), "--merge", str(merged)]) == 0
    assert "## all\n" in capsys.readouterr().out
    back = load_results([merged])
    assert set(back["experiment"]) == {"all"} and len(back) == len(df)
    pd.testing.assert_frame_equal(final_returns(back).drop(columns="experiment"),
                                  final_returns(df).drop(columns="experiment"), rtol=1e-5)
    assert set(json.loads((tmp_path / "merged" / "all.versions.json").read_text())["merged from"]) == \
        {"first", "later-seeds-2"}
    assert main(["compare", str(first), str(merged), "--merge", str(tmp_path / "twice.csv.gz")]) == 2
    err = capsys.readouterr().err
    assert "seed 0 is in both" in err and "first.csv.gz" in err and "all.csv.gz" in err, err
    assert not (tmp_path / "twice.csv.gz").exists()
    assert main(["compare", str(first), str(later), "--merge", str(merged)]) == 2  # another file: not overwritten
    assert "exists and is none of the results merged" in capsys.readouterr().err
    assert set(load_results([merged])["experiment"]) == {"all"} and len(load_results([merged])) == len(df)
