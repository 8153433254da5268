"""``graph: discover``: a trial finds its graph from its own first transitions, trains with it, writes it to its
folder, and its checkpoint restores with it and collects nothing (rllib_factored.discovery.discover_in_run)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.discovery.discover_in_run import (
    GRAPH_FILE,
    SCORES_FILE,
    discover_from,
    save_discovery,
    saved_discovery,
)
from rllib_factored.envs.access import env_graph
from rllib_factored.graphs.graph import FactoredGraph, policy_graph
from rllib_factored.models.model_config import DiscoverSettings
from rllib_factored.models.transitions import Transitions

STEPS = 2000  # BitFlip-4's graph from this many random transitions: every edge the policy graph needs

def graph_and_actions(checkpoint) -> dict:
    """The restored module's graph and its greedy actions on fixed observations."""
    from ray.rllib.algorithms.algorithm import Algorithm

    algo = Algorithm.from_checkpoint(str(checkpoint))
    module = algo.get_module()
    obs = torch.as_tensor(np.random.default_rng(0).integers(0, 2, (16, 8)), dtype=torch.float32)
    with torch.no_grad():
        actions = module.forward_inference({"obs": obs})["actions"]
    algo.stop()
    return {"graph": module.model_config["graph"], "actions": np.asarray(actions).tolist()}


#: In a fresh process: restore the checkpoint with collection made impossible (tests/ is on the PYTHONPATH the suite
#: gives its processes: conftest).
RESTORE = """
import json, sys
import rllib_factored.models.transitions as transitions
def refuse(*args, **kwargs):
    raise AssertionError("a restore collected transitions")
transitions.Transitions.collect = refuse
from test_discover_in_run import graph_and_actions
print(json.dumps(graph_and_actions(sys.argv[1])))
"""


def write(tmp_path, experiments: dict) -> str:
    path = tmp_path / "discover.yaml"
    path.write_text(yaml.safe_dump(experiments))
    return str(path)


@pytest.mark.slow
def test_a_fastdqn_trial_discovers_bitflip4s_graph_and_its_checkpoint_restores_without_collecting(tmp_path, cli):
    stop = STEPS + 600
    out = cli("train", "-f", write(tmp_path, {"found": {
        "run": "FastDQN", "env": "rllib_factored/BitFlip-v0", "stop": {"timesteps_total": stop},
        "config": {"env_config": {"n_bits": 4}, "rl_module": "factored", "dueling": False, "seed": 0,
                   "min_sample_timesteps_per_iteration": 200, "num_steps_sampled_before_learning_starts": 100,
                   "model_config": {"fcnet_hiddens": [16], "graph": "discover",
                                    "discover": {"steps": STEPS, "fit_steps": 1500}}}}}),
              "--storage-path", str(tmp_path))
    assert out.returncode == 0, out.stderr[-3000:]
    (trial,) = [p for p in (tmp_path / "found").iterdir() if p.is_dir() and p.name.startswith("FastDQN")]
    line = next(line for line in out.stdout.splitlines() if "graph: discover:" in line)
    assert f"from {STEPS:,} random transitions: {trial / GRAPH_FILE}" in line, out.stdout
    # the graph file holds the discovered transition graph; its policy graph is BitFlip-4's own (but the sharing
    # classes, which the env declares and data cannot show)
    found = FactoredGraph.load(trial / GRAPH_FILE)
    assert policy_graph(found) == env_graph("rllib_factored/BitFlip-v0", {"n_bits": 4}, "policy").with_sharing(None)
    assert (trial / SCORES_FILE).is_file()
    # the discovery's steps count in the trial's: its first iteration reports them on top of its own
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert results[0]["num_env_steps_sampled_lifetime"] == STEPS + 200
    assert results[-1]["num_env_steps_sampled_lifetime"] == stop and results[0]["discovery/env_steps"] == STEPS
    assert np.isfinite(results[-1]["env_runners"]["episode_return_mean"])
    # the checkpoint restores in a fresh process with the graph it trained with, collecting nothing, and acts as it
    # does restored here
    (checkpoint,) = trial.glob("checkpoint_*")
    restored = subprocess.run([sys.executable, "-c", RESTORE, str(checkpoint)], capture_output=True, text=True,
                              timeout=300)
    assert restored.returncode == 0, restored.stderr[-3000:]
    there = json.loads(restored.stdout.strip().splitlines()[-1])
    assert FactoredGraph.from_dict(there["graph"]) == policy_graph(found)
    assert there["actions"] == graph_and_actions(checkpoint)["actions"]


@pytest.mark.slow
def test_discover_in_a_grid_beside_a_kind_and_dense_on_an_env_with_no_graph(tmp_path, cli):
    out = cli("train", "-f", write(tmp_path, {"grid": {
        "run": "PPO", "env": "CartPole-v1", "stop": {"timesteps_total": 1000},
        "config": {"train_batch_size": 400, "minibatch_size": 100, "num_epochs": 1, "num_env_runners": 0,
                   "rl_module": "factored", "seed": 0,
                   "model_config": {"fcnet_hiddens": [16], "graph": "discover", "dense": {"grid_search": [False, True]},
                                    "discover": {"steps": 600, "fit_steps": 200}}}}}),
              "--storage-path", str(tmp_path))
    assert out.returncode == 0, out.stderr[-3000:]
    trials = sorted(p for p in (tmp_path / "grid").iterdir() if p.is_dir() and p.name.startswith("PPO"))
    assert len(trials) == 2 and all((t / GRAPH_FILE).is_file() for t in trials)
    assert out.stdout.count("graph: discover:") == 2
    found = FactoredGraph.load(trials[0] / GRAPH_FILE)
    assert set(found.inputs) == {"obs0", "obs1", "obs2", "obs3", "action0"}  # one group per entry: CartPole has none
    for trial in trials:
        results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
        assert results[-1]["num_env_steps_sampled_lifetime"] >= 1000 and results[0]["discovery/env_steps"] == 600


class _Storage:
    def __init__(self, folder: Path):
        from pyarrow.fs import LocalFileSystem

        self.trial_fs_path, self.storage_filesystem = str(folder), LocalFileSystem()


def test_a_restarted_trial_reads_its_graph_back_from_its_folder(tmp_path):
    """Tune restores a trial by starting it again: its setup finds the discovery the first start wrote."""
    storage = _Storage(tmp_path / "trial")
    assert saved_discovery(storage) is None
    data = Transitions.collect("rllib_factored/BitFlip-v0", 300, {"n_bits": 2})
    first = discover_from(data, "rllib_factored/BitFlip-v0", {"n_bits": 2}, DiscoverSettings(steps=300, fit_steps=100), 0)
    save_discovery(storage, first)
    assert (tmp_path / "trial" / GRAPH_FILE).is_file()
    assert saved_discovery(storage).graph == first.graph == FactoredGraph.load(tmp_path / "trial" / GRAPH_FILE)


MCTS_BITS = {"env": "rllib_factored/BitFlip-v0", "env_config": {"n_bits": 4}, "graph": "discover",
             "discover": {"steps": 1000, "fit_steps": 1500}, "env_steps_per_iteration": 500, "warmup_steps": 100,
             "updates_per_iteration": 50, "rollouts": 5, "fcnet_hiddens": [16]}


@pytest.mark.slow
def test_factored_mcts_discovers_from_its_warmup_collects_nothing_more_and_its_checkpoint_carries_the_graph(
        tmp_path, monkeypatch):
    from rllib_factored.algorithms.factored_mcts import FactoredMCTS
    from rllib_factored.models import transitions

    collected = []
    collect = transitions.Transitions.collect.__func__
    monkeypatch.setattr(transitions.Transitions, "collect",
                        classmethod(lambda cls, env, n, *a, **k: collected.append(n) or collect(cls, env, n, *a, **k)))
    trainer = FactoredMCTS(config=MCTS_BITS)
    first = trainer.train()  # 500 of the 1,000 warmup steps: random, no model yet
    assert trainer.model is None and np.isnan(first["model_loss_held_out"]) and "discovery/edges" not in first
    second = trainer.train()  # the warmup is over: the graph is found from its 1,000 transitions, before step 1,001
    assert second["discovery/env_steps"] == 1000 and second["discovery/edges"] > 0
    assert second["num_env_steps_sampled_lifetime"] == 1000  # the search starts in the third iteration
    assert set(collected) == {1}  # only the probe that sizes the buffers: the discovery collected nothing
    # BitFlip-4's policy graph from the warmup's transitions (the sharing classes are the env's, not the data's)
    assert policy_graph(trainer.found) == env_graph("rllib_factored/BitFlip-v0", {"n_bits": 4}, "policy").with_sharing(None)
    third = trainer.train()
    assert np.isfinite(third["model_loss_held_out"]) and np.isfinite(third["search_time_per_step_s"])
    trainer.save_checkpoint(str(tmp_path))
    restored = FactoredMCTS(config=MCTS_BITS)
    restored.load_checkpoint(str(tmp_path))
    assert restored.found == trainer.found and restored.model is not None
    rows = torch.rand(32, trainer.found.n_inputs)
    with torch.no_grad():
        assert all(torch.equal(a, b) for a, b in zip(trainer.model.predict(rows), restored.model.predict(rows)))
    assert "discovery/edges" not in restored.train() and set(collected) == {1}


def test_factored_mcts_refuses_discover_settings_without_graph_discover():
    from rllib_factored.algorithms.factored_mcts import MCTSConfig

    with pytest.raises(ValueError, match="'discover' says how graph: discover finds the graph, and 'graph' is None"):
        MCTSConfig.from_dict({"discover": {"steps": 500}})


@pytest.mark.parametrize("steps, stops_at", [(5000, 205_000), (25_000, None), (50_000, None), (30_000, 205_000)])
def test_a_discovering_ppo_trial_is_warned_where_its_stop_falls_on_other_env_steps_than_a_given_graphs(
        steps, stops_at):
    """PPO samples a whole train batch an iteration: a discovery of 5,000 steps before batches of 25,000 ends the
    trial at 205,000 env steps where the hand-written graph's ends at 200,000 (issue 53's PPO discover row)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    from rllib_factored.discovery.discover_in_run import budget_overshoot

    config = PPOConfig().training(train_batch_size_per_learner=25_000).rl_module(
        model_config={"graph": "discover", "discover": {"steps": steps}})
    said = budget_overshoot(config, {"num_env_steps_sampled_lifetime": 200_000})
    if stops_at is None:
        assert said is None
    else:
        assert f"its trials stop at {stops_at:,}, the same trials with their graph given at 200,000" in said
        assert f"'steps' {steps:,} is not a multiple of the 25,000" in said
    given = PPOConfig().training(train_batch_size_per_learner=25_000).rl_module(model_config={"graph": "policy"})
    assert budget_overshoot(given, {"num_env_steps_sampled_lifetime": 200_000}) is None


def test_the_benchmarks_discover_experiments_stop_where_their_hand_written_graphs_do():
    """Equal budgets by construction: no discover experiment of the suite gets the warning above."""
    from rllib_factored.discovery.discover_in_run import budget_overshoot
    from rllib_factored.run.benchmark import DISCOVER_STEPS, experiments

    for name in DISCOVER_STEPS:
        for experiment in experiments(name, "local") + experiments(name, "smoke"):
            for _, config in experiment.trials()[:1]:
                if hasattr(config, "model_config"):
                    assert budget_overshoot(config, experiment.stop) is None, name
