"""``graph: discover``: a trial finds its graph from its own first transitions, trains with it, writes it to its
folder, and its checkpoint restores with it and collects nothing (rllib_factored.discover_in_run)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.discover_in_run import GRAPH_FILE, SCORES_FILE, DiscoversGraph
from rllib_factored.envs.access import env_graph
from rllib_factored.graph import FactoredGraph, policy_graph
from rllib_factored.model_config import DiscoverSettings

STEPS = 2000  # BitFlip-4's graph from this many random transitions: every edge the policy graph needs

#: In a fresh process: restore the checkpoint with collection made impossible, print the module's graph and its
#: greedy actions on fixed observations.
RESTORE = """
import json, sys
import numpy as np, torch
import rllib_factored.transitions as transitions
def refuse(*args, **kwargs):
    raise AssertionError("a restore collected transitions")
transitions.Transitions.collect = refuse
from ray.rllib.algorithms.algorithm import Algorithm
algo = Algorithm.from_checkpoint(sys.argv[1])
module = algo.get_module()
obs = torch.as_tensor(np.random.default_rng(0).integers(0, 2, (16, 8)), dtype=torch.float32)
with torch.no_grad():
    actions = module.forward_inference({"obs": obs})["actions"]
print(json.dumps({"graph": module.model_config["graph"], "actions": np.asarray(actions).tolist()}))
algo.stop()
"""


def rllib(*args):
    return subprocess.run(["rllib", *args], capture_output=True, text=True, timeout=900)


def write(tmp_path, experiments: dict) -> str:
    path = tmp_path / "discover.yaml"
    path.write_text(yaml.safe_dump(experiments))
    return str(path)


@pytest.mark.slow
def test_a_fastdqn_trial_discovers_bitflip4s_graph_and_its_checkpoint_restores_without_collecting(tmp_path):
    stop = STEPS + 600
    out = rllib("train", "-f", write(tmp_path, {"found": {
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
    # the checkpoint restores in a fresh process with the graph it trained with, collecting nothing, and acts alike
    (checkpoint,) = trial.glob("checkpoint_*")
    restored = [subprocess.run([sys.executable, "-c", RESTORE, str(checkpoint)], capture_output=True, text=True,
                               timeout=300) for _ in range(2)]
    assert all(r.returncode == 0 for r in restored), restored[0].stderr[-3000:]
    first, second = (json.loads(r.stdout.strip().splitlines()[-1]) for r in restored)
    assert FactoredGraph.from_dict(first["graph"]) == policy_graph(found)
    assert first["actions"] == second["actions"]


@pytest.mark.slow
def test_discover_in_a_grid_beside_a_kind_and_dense_on_an_env_with_no_graph(tmp_path):
    out = rllib("train", "-f", write(tmp_path, {"grid": {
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


class _Config:
    env, env_config, seed = "rllib_factored/BitFlip-v0", {"n_bits": 2}, 0


def test_a_restarted_trial_reads_its_graph_back_and_collects_nothing(tmp_path, monkeypatch):
    """Tune restores a trial by starting it again: its setup finds the discovery the first start wrote."""
    from rllib_factored import transitions

    calls = []
    collect = transitions.Transitions.collect.__func__
    monkeypatch.setattr(transitions.Transitions, "collect",
                        classmethod(lambda cls, *a, **k: calls.append(a) or collect(cls, *a, **k)))
    trial = type("Trial", (), {"_storage": _Storage(tmp_path / "trial"), "config": _Config()})()
    settings = DiscoverSettings(steps=300, fit_steps=100)
    first, fresh = DiscoversGraph._discovered(trial, settings)
    assert fresh and len(calls) == 1 and (tmp_path / "trial" / GRAPH_FILE).is_file()
    again, fresh = DiscoversGraph._discovered(trial, settings)
    assert not fresh and len(calls) == 1 and again.graph == first.graph
