"""``graph_check_interval``: a trial checks its model's graph against its own recent transitions and reports the
edges the data shows that the graph lacks (rllib_factored.discovery.graph_check_in_run)."""

import json

import numpy as np
import pytest
import yaml

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.algorithms.factored_mcts import FactoredMCTS
from rllib_factored.envs.access import env_graph

CARTPOLES = {"num_cartpoles": 2}
#: random actions only (a warmup longer than the run), 2,000 transitions an iteration, a check every iteration
RANDOM_MCTS = {"env_config": CARTPOLES, "warmup_steps": 10_000, "env_steps_per_iteration": 2000,
               "updates_per_iteration": 10, "graph_check_interval": 1,
               "graph_check": {"transitions": 2000, "fit_steps": 1000}}


def _without(edge_output: str, edge_input: str) -> dict:
    graph = env_graph("rllib_factored/MultiCartPole-v0", CARTPOLES, "transition").to_dict()
    graph["parents"][edge_output] = [p for p in graph["parents"][edge_output] if p != edge_input]
    return graph


@pytest.mark.slow
@pytest.mark.parametrize("graph, missing", [(None, ""), (_without("next_cart0", "push0"), "next_cart0 <- push0")])
def test_factored_mcts_reports_the_edge_its_graph_drops_and_none_when_its_graph_is_right(graph, missing):
    trainer = FactoredMCTS(config={**RANDOM_MCTS, **({"graph": graph} if graph else {})})
    result = trainer.train()
    assert result["graph/missing"] == missing
    assert result["graph/missing_edges"] == (1 if missing else 0)
    assert result["graph/weakest_gain"] > 0


def test_a_check_is_reported_every_k_iterations_only():
    trainer = FactoredMCTS(config={**RANDOM_MCTS, "env_steps_per_iteration": 300, "graph_check_interval": 2,
                                   "graph_check": {"transitions": 300, "fit_steps": 50}})
    first, second = trainer.train(), trainer.train()
    assert "graph/missing_edges" not in first and "graph/missing_edges" in second


@pytest.mark.slow
def test_a_fastdqn_trial_with_a_dropped_edge_warns_in_one_line_and_reports_it_in_its_results(tmp_path, cli):
    """Multi-CartPole-2's factored Q without push0 <- cart0: the replay's transitions show it."""
    q = env_graph("rllib_factored/MultiCartPole-v0", CARTPOLES, "policy").to_dict()
    q["parents"]["push0"] = []
    path = tmp_path / "check.yaml"
    path.write_text(yaml.safe_dump({"checked": {
        "run": "FastDQN", "env": "rllib_factored/MultiCartPole-v0", "stop": {"timesteps_total": 2400},
        "config": {"env_config": {**CARTPOLES, "joint_action": True}, "rl_module": "factored", "dueling": False,
                   "seed": 0, "min_sample_timesteps_per_iteration": 1200,
                   "num_steps_sampled_before_learning_starts": 100,
                   "model_config": {"fcnet_hiddens": [16], "graph": q, "graph_check_interval": 2,
                                    "graph_check": {"transitions": 2000, "fit_steps": 1500}}}}}))
    out = cli("train", "-f", path, "--storage-path", tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    warnings = [line for line in out.stdout.splitlines() if "WARNING graph check" in line]
    assert len(warnings) == 1 and "push0 <- cart0" in warnings[0], out.stdout
    (trial,) = [p for p in (tmp_path / "checked").iterdir() if p.is_dir() and p.name.startswith("FastDQN")]
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert "graph/missing_edges" not in results[0] and results[1]["graph/missing_edges"] >= 1
    assert np.isfinite(results[1]["graph/weakest_gain"])
