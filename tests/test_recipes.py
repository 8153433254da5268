"""The guide's newcomer recipes ("Three recipes"), each done here as the guide says and checked to work: a new env is
one file and its registry line, a new flag of ``rllib train`` and ``rllib benchmark`` is one function's line, a new
RLlib algorithm on the Factored NN is one line of ``registry.TAKES``."""

from __future__ import annotations

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import rllib_factored
from rllib_factored.commands import benchmark_cli, cli, train_cli
from rllib_factored.core import registry
from rllib_factored.envs import ENV_SPECS, register_envs

NEW_ENV = '''
import gymnasium as gym
import numpy as np

from rllib_factored.envs.base import FactoredEnv
from rllib_factored.graphs.graph import FactoredGraph


class TwoSwitchesEnv(FactoredEnv, gym.Env):
    """Two lights, each toggled by its own switch; the reward counts the lights on."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(0, 1, (2,), np.float32)
        self.action_space = gym.spaces.MultiDiscrete([2, 2])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.lights = np.zeros(2, np.float32)
        return self.lights.copy(), {}

    def step(self, action):
        self.lights = np.where(np.asarray(action) == 1, 1 - self.lights, self.lights).astype(np.float32)
        return self.lights.copy(), float(self.lights.sum()), False, False, {}

    def _policy_graph(self):
        return FactoredGraph({"light0": [0], "light1": [1]}, {"switch0": [0], "switch1": [1]},
                             {"switch0": ["light0"], "switch1": ["light1"]})
'''


def test_a_new_env_is_one_file_and_its_registry_line(tmp_path, monkeypatch):
    """The file (here in a folder of the user's on the path) and its line in ``ENV_SPECS``; nothing else changes:
    the env registers with gymnasium and RLlib, its graph goes into a PPO config, and the import layers take the file
    without an edit (a module of ``envs/`` is in the envs layer)."""
    (tmp_path / "two_switches.py").write_text(NEW_ENV)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(ENV_SPECS, "rllib_factored/TwoSwitches-v0", ("two_switches:TwoSwitchesEnv", 10))
    register_envs()
    try:
        env = gym.make("rllib_factored/TwoSwitches-v0")
        check_env(env.unwrapped)
        assert env.unwrapped.factored_graph("policy").parents == {"switch0": ("light0",), "switch1": ("light1",)}
        from ray.rllib.algorithms.ppo import PPOConfig

        config = rllib_factored.with_factored_model(PPOConfig().environment("rllib_factored/TwoSwitches-v0"))
        assert config.model_config["graph"]["parents"] == {"switch0": ["light0"], "switch1": ["light1"]}
    finally:
        gym.registry.pop("rllib_factored/TwoSwitches-v0", None)
    from test_imports import layer_of  # tests/ is on the path: pytest's rootdir conftest

    assert layer_of("envs.two_switches") == layer_of("envs.bitflip")


def test_a_new_run_flag_is_one_line_and_both_commands_take_it():
    """``train_cli.add_run_arguments`` is the one place a flag that shapes a run is added: ``rllib train`` and
    ``rllib benchmark`` both parse every flag it adds, with the same default."""
    import argparse

    probe = argparse.ArgumentParser()
    train_cli.add_run_arguments(probe)
    flags = [a for a in probe._actions if a.option_strings and a.dest != "help"]
    parser = cli._parser()
    for command, extra in (("train", ["--run", "PPO", "--env", "CartPole-v1"]), ("benchmark", ["mcts"])):
        args = parser.parse_args([command, *extra])
        for flag in flags:
            assert getattr(args, flag.dest) == flag.default, (command, flag.dest)
    assert benchmark_cli.add_run_arguments is train_cli.add_run_arguments  # one definition, not a copy


def test_a_new_rllib_algorithm_takes_the_factored_nn_by_its_config_class(monkeypatch):
    """``registry.TAKES`` lists the config classes each factored model is for; an RLlib algorithm whose config is a
    subclass of one of them (APPO of IMPALA) takes it with no line at all, and one that is not (SAC) is refused by
    name until its config class is listed."""
    from ray.rllib.algorithms.appo import APPOConfig
    from ray.rllib.algorithms.sac import SACConfig

    assert registry.factored_model(APPOConfig()) is registry.POLICY
    with pytest.raises(ValueError, match="'rl_module: factored' has no module for 'SAC'"):
        registry.factored_model(SACConfig())
    monkeypatch.setitem(registry.TAKES, registry.POLICY,
                        (*registry.TAKES[registry.POLICY], "ray.rllib.algorithms.sac:SACConfig"))
    assert registry.factored_model(SACConfig()) is registry.POLICY
