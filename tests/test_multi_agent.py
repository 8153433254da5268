"""Multi-agent: a factored module per policy, each with its own graph, by RLlib's documented route (a user's
MultiRLModuleSpec) and by ``with_factored_model(config, graph={policy: graph})``; trained, checkpointed, restored."""

import numpy as np
import pytest
import torch
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.tune.registry import register_env
from two_bitflips import SIZES, TwoBitFlips

import rllib_factored
from rllib_factored.algorithms.rl_modules import FactoredPPOModule
from rllib_factored.envs.access import env_graph
from rllib_factored.graphs.graph import FactoredGraph

pytestmark = pytest.mark.slow
GRAPHS = {agent: env_graph("rllib_factored/BitFlip-v0", {"n_bits": n}, "policy") for agent, n in SIZES.items()}


def config():
    register_env("test/TwoBitFlips-v0", lambda c: TwoBitFlips(c))
    return (PPOConfig().environment("test/TwoBitFlips-v0").env_runners(num_env_runners=0)
            .multi_agent(policies=set(SIZES), policy_mapping_fn=lambda agent, *args, **kwargs: agent)
            .training(train_batch_size=200, minibatch_size=100, num_epochs=1).debugging(seed=0))


def actions(algo, policy: str, obs: np.ndarray) -> torch.Tensor:
    module = algo.get_module(policy)
    with torch.no_grad():
        return module.forward_inference({"obs": torch.as_tensor(obs)})["action_dist_inputs"]


def test_rllibs_documented_route_a_users_multi_rl_module_spec_trains(ray_session):
    """RLlib builds env runners' modules from a user's MultiRLModuleSpec whole and sends them the learner's
    inference-only state (no critic): the module takes it, as RLlib's own does."""
    spec = MultiRLModuleSpec(rl_module_specs={
        agent: RLModuleSpec(module_class=FactoredPPOModule, model_config={"graph": g.to_dict(), "fcnet_hiddens": [8]})
        for agent, g in GRAPHS.items()})
    algo = config().rl_module(rl_module_spec=spec).build_algo()
    try:
        result = algo.train()
        assert np.isfinite(result["env_runners"]["episode_return_mean"])
    finally:
        algo.stop()


def test_a_graph_per_policy_trains_checkpoints_and_restores(ray_session, tmp_path):
    algo = rllib_factored.with_factored_model(config(), graph={a: g.to_dict() for a, g in GRAPHS.items()},
                                              fcnet_hiddens=[8]).build_algo()
    try:
        for _ in range(2):
            algo.train()
        for agent, graph in GRAPHS.items():  # each policy's module has its own graph, sized to its own spaces
            module = algo.get_module(agent)
            assert FactoredGraph.from_dict(module.model_config["graph"]) == graph
            assert module.observation_space.shape == (2 * SIZES[agent],)
        checkpoint = algo.save(str(tmp_path / "checkpoint")).checkpoint.path
        obs = {a: np.random.default_rng(0).integers(0, 2, (6, 2 * n)).astype(np.float32) for a, n in SIZES.items()}
        before = {a: actions(algo, a, o) for a, o in obs.items()}
    finally:
        algo.stop()
    restored = Algorithm.from_checkpoint(checkpoint)
    try:
        for agent in SIZES:
            torch.testing.assert_close(actions(restored, agent, obs[agent]), before[agent])
        restored.train()  # and it goes on training
    finally:
        restored.stop()
    # rllib export: a policy at a time, each exported network acting as its policy did
    from rllib_factored.results.export import export

    with pytest.raises(ValueError, match=r"holds a multi-agent module, a module per policy \['large', 'small'\]: give "
                                         r"--policy ID"):
        export(checkpoint, pt2=tmp_path / "p.pt2")
    with pytest.raises(ValueError, match=r"--policy 'medium': checkpoint .* holds the policies \['large', 'small'\]"):
        export(checkpoint, pt2=tmp_path / "p.pt2", policy="medium")
    for agent in SIZES:
        (path,) = export(checkpoint, pt2=tmp_path / f"{agent}.pt2", policy=agent)
        program = torch.export.load(str(path)).module()
        torch.testing.assert_close(program(torch.as_tensor(obs[agent])), before[agent])


def test_a_partial_state_is_still_refused():
    module = RLModuleSpec(module_class=FactoredPPOModule, observation_space=TwoBitFlips().observation_spaces["small"],
                          action_space=TwoBitFlips().action_spaces["small"],
                          model_config={"graph": GRAPHS["small"].to_dict(), "fcnet_hiddens": [8]}).build()
    state = module.get_state()
    without_policy = {k: v for k, v in state.items() if not k.startswith("pi.")}
    with pytest.raises(ValueError, match="the state does not fit this module"):
        module.set_state(without_policy)
    one_critic_key = next(k for k in state if k.startswith("vf."))
    with pytest.raises(ValueError, match="the state does not fit this module"):  # a critic half there is not RLlib's
        module.set_state({k: v for k, v in state.items() if k != one_critic_key})
    module.set_state({k: v for k, v in state.items() if not k.startswith("vf.")})  # an inference-only state


def test_a_graph_mapping_must_name_the_configs_policies():
    with pytest.raises(ValueError, match=r"maps \['small'\] to graphs, and the config's policies are \['large', "
                                         r"'small'\]"):
        rllib_factored.with_factored_model(config(), graph={"small": GRAPHS["small"].to_dict()})
    with pytest.raises(ValueError, match="is the graph kind 'policy': a multi-agent env's kinds are not resolved"):
        rllib_factored.with_factored_model(config(), graph={"small": "policy", "large": "policy"})
    # one graph kind for a multi-agent config points to the mapping; a graph of the wrong policy's sizes names it
    with pytest.raises(ValueError, match=r"the config is multi-agent \(policies \['large', 'small'\]\).*give "
                                         r"graph=\{policy: graph\}"):
        rllib_factored.with_factored_model(config(), graph="policy")
    swapped = rllib_factored.with_factored_model(config(), graph={"small": GRAPHS["large"].to_dict(),
                                                                  "large": GRAPHS["small"].to_dict()})
    spec = swapped.rl_module_spec.rl_module_specs["large"]
    spec.observation_space, spec.action_space = (TwoBitFlips().observation_spaces["large"],
                                                 TwoBitFlips().action_spaces["large"])
    with pytest.raises(ValueError, match="has 6 inputs but for the env's spaces of policy 'large' there are 10"):
        spec.build()
