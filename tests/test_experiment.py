"""The tuned-example format: old keys reach RLlib under their new names, bad input gets a named error, and every
tuned example builds every trial's config with the appendix's values."""

import glob
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES
from ray.rllib.evaluation.postprocessing import Postprocessing, compute_advantages
from ray.rllib.policy.sample_batch import SampleBatch
from ray.rllib.utils.postprocessing.value_predictions import compute_value_targets

from rllib_factored.algorithms.rl_modules import FactoredDQNModule, FactoredPPOModule
from rllib_factored.envs.access import env_graph
from rllib_factored.run.classic_keys import mean_std_filter
from rllib_factored.run.experiment import from_spec, load_file
from rllib_factored.run.wiring import with_factored_model


def build(config, run="PPO", env="rllib_factored/MultiCartPole-v0", **spec):
    return from_spec("test", {"run": run, "env": env, "config": config, **spec})


def test_old_ppo_keys_reach_rllib_under_their_new_names():
    c = build({"num_sgd_iter": 7, "sgd_minibatch_size": 64, "lambda": 0.9, "horizon": 123, "num_workers": 0,
               "num_envs_per_worker": 2, "timesteps_per_iteration": 50, "observation_filter": "MeanStdFilter",
               "GAE": True, "env_config": {"num_cartpoles": 3}}).config
    assert (c.num_epochs, c.minibatch_size, c.lambda_, c.num_env_runners, c.num_envs_per_env_runner) == (7, 64, 0.9, 0, 2)
    assert c.min_sample_timesteps_per_iteration == 50 and c.use_gae is True
    assert c.env_config == {"num_cartpoles": 3, "max_episode_steps": 123}
    assert c._env_to_module_connector is mean_std_filter
    assert type(mean_std_filter()).__name__ == "MeanStdFilter"


def test_use_gae_false_is_lambda_one_on_the_new_stack():
    c = build({"use_gae": False}).config
    assert c.lambda_ == 1.0 and c.use_gae is True
    with pytest.raises(ValueError, match="'use_gae: false' means lambda = 1"):
        build({"use_gae": False, "lambda": 0.95})


@pytest.mark.parametrize("terminated", [False, True])
def test_old_no_gae_targets_are_the_new_stacks_gae_at_lambda_one(terminated):
    """Why ``use_gae: false`` becomes lambda = 1: old RLlib's no-GAE value targets (the discounted return,
    bootstrapped with V at a truncation) are what RLlib 2.60's GAE computes at lambda 1, and not at 0.95."""
    rng = np.random.default_rng(0)
    steps, gamma = 20, 0.995
    rewards, values = rng.normal(size=steps), rng.normal(size=steps + 1)  # values[-1]: V of the last next-obs
    old = compute_advantages(SampleBatch({SampleBatch.REWARDS: rewards, SampleBatch.VF_PREDS: values[:-1]}),
                             last_r=0.0 if terminated else values[-1], gamma=gamma, use_gae=False, use_critic=True)
    # the rows that RLlib's AddOneTsToEpisodesAndTruncate makes: the episode, then one bootstrap row
    last_real = np.eye(steps + 1)[steps - 1]
    flags = {"terminateds": last_real if terminated else 0 * last_real,
             "truncateds": 0 * last_real if terminated else last_real}
    for lambda_, same in ((1.0, True), (0.95, False)):
        new = compute_value_targets(values, np.append(rewards, 0.0), **flags, gamma=gamma, lambda_=lambda_)
        assert np.allclose(new[:-1], old[Postprocessing.VALUE_TARGETS], atol=1e-5) is same


def test_old_dqn_keys_reach_rllib_under_their_new_names():
    c = build({"learning_starts": 300, "buffer_size": 1234, "dueling": False,
               "exploration_config": {"type": "EpsilonGreedy", "initial_epsilon": 0.3, "final_epsilon": 0.2,
                                      "epsilon_timesteps": 5000}}, run="FastDQN",
              env="rllib_factored/BitFlip-v0").config
    assert c.num_steps_sampled_before_learning_starts == 300
    assert c.replay_buffer_config["capacity"] == 1234 and c.replay_buffer_config["type"] == "PrioritizedEpisodeReplayBuffer"
    assert c.epsilon == [[0, 0.3], [5000, 0.2]]


def test_factored_module_and_its_model_config():
    experiment = build({"rl_module": "factored", "model_config": {"mode": "shared", "dense": {"grid_search": [False, True]}},
                        "env_config": {"num_cartpoles": {"grid_search": [2, 4]}}, "seed": {"grid_search": [0, 1]}})
    trials = experiment.trial_configs()
    assert len(trials) == 8
    for t in trials:
        assert t._rl_module_spec.module_class.__name__ == "FactoredPPOModule"
        # the graph is resolved on the driver, per trial: it follows the trial's env, and no env travels with it
        assert t._model_config["graph"] == env_graph(t.env, t.env_config, "policy").to_dict()
        assert "env" not in t._model_config and "env_config" not in t._model_config
    assert {(t.env_config["num_cartpoles"], t._model_config["dense"], t.seed) for t in trials} == {
        (n, d, s) for n in (2, 4) for d in (False, True) for s in (0, 1)}


def test_buffer_size_is_the_capacity_of_whichever_replay_config_stands():
    replay = {"type": "EpisodeReplayBuffer"}
    c = build({"buffer_size": 777, "replay_buffer_config": replay}, run="FastDQN", env="rllib_factored/BitFlip-v0").config
    assert c.replay_buffer_config["capacity"] == 777 and c.replay_buffer_config["type"] == "EpisodeReplayBuffer"
    with pytest.raises(ValueError, match="'buffer_size' 777 and replay_buffer_config's 'capacity' 5 disagree"):
        build({"buffer_size": 777, "replay_buffer_config": {**replay, "capacity": 5}}, run="FastDQN",
              env="rllib_factored/BitFlip-v0")


def test_critic_none_and_use_critic_follow_each_other():
    none = build({"rl_module": "factored", "model_config": {"critic": "none"}}).config
    assert none.use_critic is False
    off = build({"rl_module": "factored", "use_critic": False}).config
    assert off._model_config["critic"] == "none"
    with pytest.raises(ValueError, match="'critic: none' but PPO's 'use_critic' is true"):
        build({"rl_module": "factored", "use_critic": True, "model_config": {"critic": "none"}})
    with pytest.raises(ValueError, match="'use_critic' is false but model_config 'critic' is 'ordinary'"):
        build({"rl_module": "factored", "use_critic": False, "model_config": {"critic": "ordinary"}})


def test_stop_keys_are_translated():
    e = build({}, stop={"timesteps_total": 10, "episode_reward_mean": 5, "training_iteration": 2})
    assert e.stop == {"num_env_steps_sampled_lifetime": 10, "env_runners/episode_return_mean": 5,
                      "training_iteration": 2}


@pytest.mark.parametrize("run, module", [("PPO", FactoredPPOModule), ("APPO", FactoredPPOModule),
                                         ("DQN", FactoredDQNModule), ("FastDQN", FactoredDQNModule)])
def test_rllib_train_wires_the_factored_model_as_python_does(run, module):
    """One path: ``rl_module: factored`` is ``with_factored_model`` on the algorithm's config, by its class."""
    spec = {"run": run, "env": "rllib_factored/BitFlip-v0",
            "config": {"rl_module": "factored", "model_config": {"fcnet_hiddens": [8]},
                       **({"dueling": False} if "DQN" in run else {})}}
    e = from_spec("wired", spec)
    assert e.config.rl_module_spec.module_class is module
    python = with_factored_model(type(e.config)().environment("rllib_factored/BitFlip-v0"), fcnet_hiddens=[8])
    assert e.config.rl_module_spec.module_class is python.rl_module_spec.module_class
    assert e.config._model_config["graph"] == python._model_config["graph"]
    assert e.check() == 1


@pytest.mark.parametrize("config, spec, message", [
    ({"num_sgd_iters": 3}, {}, "unknown config key 'num_sgd_iters'; did you mean 'num_sgd_iter'"),
    ({"soft_horizon": True}, {}, "config key 'soft_horizon' was removed"),
    ({"model": {"custom_model": "mine"}}, {}, r"model key\(s\) \['custom_model'\] have no new-stack meaning"),
    ({"observation_filter": "ConcurrentMeanStdFilter"}, {}, "'observation_filter' 'ConcurrentMeanStdFilter' is not"),
    ({"exploration_config": {"type": "SoftQ"}}, {}, "only EpsilonGreedy"),
    ({"rl_module": "factored"}, {"run": "SAC"}, "'rl_module: factored' has no module for 'SAC'"),
    ({"rl_module": "nowhere.Module"}, {}, "cannot import 'nowhere.Module'"),
    ({}, {"run": "PPOO"}, "Unknown 'run' 'PPOO'"),
    ({}, {"stop": {"reward": 1}}, "unknown stop key 'reward'"),
    ({}, {"checkpoint_frequency": 3}, r"unknown key\(s\) \['checkpoint_frequency'\]"),
])
def test_bad_input_names_the_key(config, spec, message):
    with pytest.raises(ValueError, match=message):
        from_spec("bad", {"run": "PPO", "env": "rllib_factored/BitFlip-v0", "config": config, **spec})


def test_yaml_merge_keys_merge_and_the_mappings_own_keys_override_them(tmp_path):
    (tmp_path / "merge.yaml").write_text(
        "base: &base\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config: &config {lr: 0.1, gamma: 0.9}\n"
        "other:\n  <<: *base\n  config:\n    <<: *config\n    lr: 0.2\n")
    base, other = load_file(tmp_path / "merge.yaml")
    assert (base.config.lr, base.config.gamma) == (0.1, 0.9) and (other.config.lr, other.config.gamma) == (0.2, 0.9)


def test_bad_files(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_file(tmp_path / "missing.yaml")
    (tmp_path / "broken.yaml").write_text("a: [1, 2\n")
    with pytest.raises(ValueError, match="broken.yaml. is not valid YAML"):
        load_file(tmp_path / "broken.yaml")
    (tmp_path / "norun.yaml").write_text("exp:\n  env: CartPole-v1\n")
    with pytest.raises(ValueError, match="norun.yaml: experiment 'exp': 'run' is missing"):
        load_file(tmp_path / "norun.yaml")


# ------------------------------------------------------------------------------------- the appendix's tables
PPO_TABLES = {  # experiment -> (gamma, num_epochs, minibatch_size, train_batch_size, lr, extra checks)
    "halfcheetah-ppo": (0.99, 32, 1024, 16384, 3e-4, {"kl_coeff": 1.0, "vf_loss_coeff": 0.5, "grad_clip": 0.5,
                                                      "clip_param": 0.2, "use_gae": True}),
    "ant-ppo": (0.995, 20, 8192, 40000, 1e-4, {"kl_coeff": 1.0, "clip_param": 0.2, "use_gae": True}),
    "humanoid-ppo-table5": (0.995, 20, 1000, 25000, 5e-4, {"kl_coeff": 1.0, "lambda_": 0.95, "clip_param": 0.2}),
    "humanoid-ppo-table7": (0.995, 20, 1024, 10000, 1e-4, {"kl_coeff": 1.0, "lambda_": 0.95, "clip_param": 0.2,
                                                           "clip_actions": True, "normalize_actions": True}),
    "multi-cartpole-8-ppo": (0.995, 5, 1000, 25000, 5e-4, {"kl_coeff": 1.0}),
    "multi-cartpole-8-ppo-no-critic": (0.995, 5, 1000, 25000, 5e-4, {"use_critic": False}),
    "multi-cartpole-ppo": (0.995, 20, 1000, 25000, 5e-4, {"kl_coeff": 1.0}),
    "multi-cartpole-ppo-no-critic": (0.995, 20, 1000, 25000, 5e-4, {"use_critic": False}),
    "bitflip-ppo": (0.995, 20, 1000, 25000, 5e-4, {"kl_coeff": 1.0}),
    "bitflip-ppo-no-critic": (0.995, 20, 1000, 25000, 5e-4, {"use_critic": False}),
    "halfcheetah-ppo-no-gae": (0.995, 20, 1000, 25000, 5e-4, {"lambda_": 1.0}),
    "ant-ppo-no-gae": (0.995, 20, 1000, 25000, 5e-4, {"lambda_": 1.0}),
    "humanoid-ppo-no-gae": (0.995, 20, 1000, 25000, 5e-4, {"lambda_": 1.0}),
}
DQN_TABLE = {"bitflip-dqn": 0.05, "multi-cartpole-dqn": 0.2}  # Table 3: final epsilon (BitFlip / Multi-CartPole)
#: Beyond the paper, at Table 3's values: the factored DQN on MultiDiscrete BitFlip-16/32/64, the ordinary one at 8-16
LARGE_DQN = {"bitflip-dqn-large": (False, ("n_bits", {16, 32, 64})),
             "bitflip-dqn-large-ordinary": (True, ("n_bits", {8, 12, 16})),
             "multi-cartpole-16-dqn": (False, ("num_cartpoles", {16}))}
#: Beyond the paper, Table 3's values on the IPPC domains: experiment -> the env_configs' (domain, instance, joint)
INSTANCES = [("SysAdmin_MDP_ippc2011", "1"), ("SysAdmin_MDP_ippc2011", "1-half"), ("AcademicAdvising_MDP_ippc2014", "1"),
             ("AcademicAdvising_MDP_ippc2014", "1-half"), ("Traffic_MDP_ippc2014", "1")]
LARGEST = [(d, "10") for d in ("SysAdmin_MDP_ippc2011", "AcademicAdvising_MDP_ippc2014", "Traffic_MDP_ippc2014",
                                "GameOfLife_MDP_ippc2011")]
RDDL = {"rddl-dqn": {(d, i, False) for d, i in INSTANCES}, "rddl-dqn-ordinary": {(d, i, True) for d, i in INSTANCES},
        "rddl-dqn-game-of-life": {("GameOfLife_MDP_ippc2011", "1", False)},
        "rddl-dqn-game-of-life-ordinary": {("GameOfLife_MDP_ippc2011", "1", True)},
        "rddl-dqn-large": {(d, i, False) for d, i in LARGEST},
        "rddl-dqn-wildfire": {("Wildfire_MDP_ippc2014", "1", False)},
        "rddl-dqn-wildfire-ordinary": {("Wildfire_MDP_ippc2014", "1", True)}}
#: Beyond the paper, Table 9's PPO values but the batch sizes (5,000 and 500), on PowerGen and Traffic
RDDL_PPO = {"rddl-ppo": {("PowerGen_ippc2023", "1"), ("Traffic_MDP_ippc2014", "1")}}
#: Beyond the paper, at Table 3's values: action branching (dense on the MultiDiscrete action), by size
BRANCHING = {"bitflip-dqn-branching": ("n_bits", {2, 4, 8}), "multi-cartpole-dqn-branching": ("num_cartpoles", {2, 4, 8}),
             "bitflip-dqn-large-branching": ("n_bits", {16, 32, 64}),
             "multi-cartpole-16-dqn-branching": ("num_cartpoles", {16})}
#: Beyond the paper, at Table 3's values: the ablation, every variant on the env's MultiDiscrete action, by size, with
#: its variants as (dense, mode, exploration)
ABLATION = {"bitflip-dqn-ablation": ("n_bits", {8, 16}, {(d, "masked", e) for d in (False, True)
                                                         for e in ("per_component", "joint")}),
            "bitflip-dqn-ablation-shared": ("n_bits", {8, 16}, {(False, "shared", "per_component")}),
            "multi-cartpole-dqn-ablation": ("num_cartpoles", {4, 8}, {(d, "masked", e) for d in (False, True)
                                                                      for e in ("per_component", "joint")}),
            "multi-cartpole-dqn-ablation-shared": ("num_cartpoles", {4, 8}, {(False, "shared", "per_component")})}
MCTS_TABLES = {  # Tables 1 and 2: rollouts, gamma, UCB constant, batch size, lr, horizon, warm-up steps, buffer size
    "mcts-cartpole": (50, 0.9, 6.4, 64, 5e-4, 2, 100, 1_000_000),
    "mcts-cartpole-8": (200, 0.9, 6.4, 64, 5e-4, 2, 100, 1_000_000),
    "mcts-taxi": (200, 0.9, 6.4, 16, 5e-4, 5, 10000, 1_000_000),
}

#: Beyond the paper: Factored MCTS on the RDDL domains, one search for the three models (rllib_factored/algorithms/factored_mcts.py
#: model key): Table 1's search with a value past the leaf, 3 seeds of each learned model, 2 of the true model
RDDL_MCTS_DOMAINS = {"SysAdmin_MDP_ippc2011", "GameOfLife_MDP_ippc2011", "Traffic_MDP_ippc2014",
                     "AcademicAdvising_MDP_ippc2014", "Elevators_MDP_ippc2011", "Wildfire_MDP_ippc2014"}
RDDL_MCTS = {"rddl-mcts": ("learned", (False, True), 3, RDDL_MCTS_DOMAINS),
             "rddl-mcts-true": ("simulator", (False,), 2, RDDL_MCTS_DOMAINS),
             "rddl-mcts-true-drawn": ("simulator", (False,), 2, RDDL_MCTS_DOMAINS),
             "rddl-mcts-20k": ("learned", (False, True), 3, {"SysAdmin_MDP_ippc2011", "GameOfLife_MDP_ippc2011"}),
             "rddl-mcts-large": ("learned", (False, True), 3, {"SysAdmin_MDP_ippc2011"}),
             "rddl-mcts-true-large": ("simulator", (False,), 2, {"SysAdmin_MDP_ippc2011"}),
             "rddl-mcts-gol10": ("learned", (False, True), 3, {"GameOfLife_MDP_ippc2011"}),
             "rddl-mcts-true-gol10": ("simulator", (False,), 2, {"GameOfLife_MDP_ippc2011"})}
#: what a learned model's search learns with, the same at every budget
RDDL_MCTS_LEARNING = ("batch_size", "lr", "warmup_steps", "fcnet_hiddens", "env_steps_per_iteration",
                      "updates_per_iteration")


def all_experiments():
    return [e for path in sorted(glob.glob(str(EXAMPLES / "*.yaml"))) for e in load_file(path)]


def test_every_experiment_the_benchmarks_run_is_a_tuned_example_whose_table_is_checked_here():
    from rllib_factored.run.benchmark import EXPERIMENTS

    by_file = {(Path(path).name, e.name) for path in sorted(glob.glob(str(EXAMPLES / "*.yaml"))) for e in load_file(path)}
    assert {(file, name) for file, name, _, _ in EXPERIMENTS.values()} <= by_file  # the suites' names resolve
    unchecked = {name for _, name in by_file} - {*PPO_TABLES, *DQN_TABLE, *MCTS_TABLES, *LARGE_DQN, *BRANCHING, *RDDL, *RDDL_PPO,
                                                *RDDL_MCTS, *ABLATION}
    assert not unchecked, f"tuned examples whose appendix values no test checks: {sorted(unchecked)}"


@pytest.mark.parametrize("experiment", [e for e in all_experiments() if e.name in MCTS_TABLES], ids=lambda e: e.name)
def test_mcts_tuned_examples_carry_tables_1_and_2(experiment):
    trials = experiment.trial_configs()
    for t in trials:
        assert (t.rollouts, t.gamma, t.ucb_constant, t.batch_size, t.lr, t.search_depth, t.warmup_steps,
                t.buffer_size) == MCTS_TABLES[experiment.name]
        assert t.fcnet_hiddens == (100, 100)
    assert {(t.dense, t.seed) for t in trials} == {(d, s) for d in (False, True) for s in range(5)}
    if experiment.name == "mcts-cartpole":
        assert {t.env_config["num_cartpoles"] for t in trials} == {2, 4}


@pytest.mark.parametrize("experiment", [e for e in all_experiments() if e.name in RDDL_MCTS], ids=lambda e: e.name)
def test_the_rddl_planning_examples_give_the_three_models_one_search(experiment):
    model, dense, seeds, domains = RDDL_MCTS[experiment.name]
    trials = experiment.trial_configs()
    (five_thousand,) = [e for e in all_experiments() if e.name == "rddl-mcts"]
    learning = {tuple(getattr(t, key) for key in RDDL_MCTS_LEARNING) for t in five_thousand.trial_configs()}
    for t in trials:
        assert (t.model, t.rollouts, t.search_depth, t.leaf_steps, t.gamma, t.ucb_constant) == (model, 50, 2, 5, 0.9, 6.4)
        assert t.metrics_num_episodes_for_smoothing == 10
        assert t.env_config["instance"] == ("10" if experiment.name.endswith(("-large", "-gol10")) else "1")
        if model == "learned":
            assert {tuple(getattr(t, key) for key in RDDL_MCTS_LEARNING)} == learning
    assert {t.env_config["domain"] for t in trials} == domains
    assert {(t.dense, t.seed) for t in trials} == {(d, s) for d in dense for s in range(seeds)}


@pytest.mark.parametrize("experiment", [e for e in all_experiments() if e.name not in MCTS_TABLES | RDDL_MCTS.keys()],
                         ids=lambda e: e.name)
def test_tuned_example_trials_carry_the_tables_values(experiment):
    trials = experiment.trial_configs()
    seeds_per_variant = {}
    for t in trials:
        dense = t._model_config.get("dense", False)
        assert dense in (False, True)
        key = (dense, tuple(sorted((k, v) for k, v in t.env_config.items() if k != "joint_action")))
        seeds_per_variant.setdefault(key, set()).add(t.seed)
        if experiment.name in RDDL_PPO:
            assert (t.gamma, t.num_epochs, t.minibatch_size, t.train_batch_size, t.lr) == (0.995, 20, 500, 5000, 5e-4)
            assert t._model_config["fcnet_hiddens"] == [256, 256] and t.kl_coeff == 1.0
        elif experiment.name in PPO_TABLES:
            gamma, epochs, minibatch, batch, lr, extra = PPO_TABLES[experiment.name]
            assert (t.gamma, t.num_epochs, t.minibatch_size, t.train_batch_size, t.lr) == (gamma, epochs, minibatch, batch, lr)
            assert t._model_config["fcnet_hiddens"] == [256, 256]
            assert t.env_config.get("max_episode_steps") == 1000
            for name, value in extra.items():
                assert getattr(t, name) == value, name
            assert (t._model_config.get("critic") == "none") == (not t.use_critic)
        else:
            assert (t.gamma, t.train_batch_size, t.lr, t.target_network_update_freq) == (0.99, 128, 1e-3, 10)
            final = 0.2 if "cartpole" in experiment.name else 0.05
            assert t.epsilon == [[0, 0.3], [5000 if experiment.name in RDDL else 10000, final]]
            assert t._model_config["fcnet_hiddens"] == [64, 64, 64]
            # the ordinary NN needs the joint action; the large factored runs and branching take the env's
            # MultiDiscrete one
            multi_discrete = experiment.name in {*BRANCHING, *ABLATION} or (experiment.name in LARGE_DQN and not dense)
            if experiment.name not in RDDL:
                assert t.env_config.get("joint_action", False) is not multi_discrete
        assert t._model_config["graph"] == env_graph(t.env, t.env_config, "policy").to_dict()
    assert all(seeds == {0, 1, 2, 3, 4} for seeds in seeds_per_variant.values())  # 5 seeds per grid point
    if experiment.name in RDDL_PPO:
        assert {(t.env_config["domain"], t.env_config["instance"]) for t in trials} == RDDL_PPO[experiment.name]
        assert {d for d, _ in seeds_per_variant} == {False, True}
    elif experiment.name in RDDL:
        envs = {(dict(env)["domain"], dict(env)["instance"], t.env_config.get("joint_action", False))
                for t in trials for env in [tuple(sorted(t.env_config.items()))]}
        assert envs == RDDL[experiment.name]
        assert {d for d, _ in seeds_per_variant} == ({True} if experiment.name.endswith("-ordinary") else {False, True})
    elif experiment.name in ABLATION:
        size_key, sizes, variants = ABLATION[experiment.name]
        assert {(t._model_config.get("dense", False), t._model_config.get("mode", "masked"),
                 t._model_config.get("exploration", "per_component")) for t in trials} == variants
        assert {dict(env)[size_key] for _, env in seeds_per_variant} == sizes
    elif experiment.name in BRANCHING:
        size_key, sizes = BRANCHING[experiment.name]
        assert {d for d, _ in seeds_per_variant} == {True}
        assert {dict(env)[size_key] for _, env in seeds_per_variant} == sizes
    elif experiment.name in LARGE_DQN:
        dense, (size_key, sizes) = LARGE_DQN[experiment.name]
        assert {d for d, _ in seeds_per_variant} == {dense}
        assert {dict(env)[size_key] for _, env in seeds_per_variant} == sizes
    else:
        assert {dense for dense, _ in seeds_per_variant} == {False, True}  # factored vs ordinary
    if experiment.name == "ant-ppo":
        assert all(t._env_to_module_connector is mean_std_filter for t in trials)


@pytest.mark.parametrize("experiment", all_experiments(), ids=lambda e: e.name)
def test_every_tuned_example_passes_the_drivers_checks(experiment):
    # each trial's env made, its model built for the env's spaces, RLlib's validation passed
    assert experiment.check() == len(experiment.trial_configs())


CLASSIC = Path(__file__).resolve().parent / "classic"


def test_rllibs_classic_tuned_examples_translate_to_the_new_stack():
    """Files in the style of RLlib's old cartpole-ppo.yaml, pendulum-ppo.yaml and cartpole-dqn.yaml."""
    (ppo,) = load_file(CLASSIC / "cartpole-ppo.yaml")
    c = ppo.config
    assert (c.num_env_runners, c.num_epochs, c.minibatch_size, c.lr) == (1, 6, 128, 0.0003)
    assert c._model_config == {"fcnet_hiddens": [32], "fcnet_activation": "linear", "vf_share_layers": True}
    assert c._env_to_module_connector is mean_std_filter
    assert ppo.stop == {"env_runners/episode_return_mean": 150, "num_env_steps_sampled_lifetime": 100000}
    (pendulum,) = load_file(CLASSIC / "pendulum-ppo.yaml")
    assert (pendulum.config.lambda_, pendulum.config.num_envs_per_env_runner) == (0.1, 20)
    assert pendulum.config._model_config == {"fcnet_activation": "relu"}
    (dqn,) = load_file(CLASSIC / "cartpole-dqn.yaml")
    d = dqn.config
    assert d.replay_buffer_config["capacity"] == 50000 and d.num_steps_sampled_before_learning_starts == 500
    assert d.epsilon == [[0, 1.0], [10000, 0.02]] and d._model_config["fcnet_hiddens"] == [64]
    for experiment in (ppo, pendulum, dqn):
        experiment.check()  # RLlib's own validation, on the driver
    with pytest.raises(ValueError, match="Cannot use `framework=tf` with the new API stack"):
        load_file(CLASSIC / "cartpole-ppo.yaml", overrides={"framework": "tf"})[0].check()


def test_the_old_stack_gets_the_filter_and_the_exploration_it_was_given():
    old = {"enable_rl_module_and_learner": False, "enable_env_runner_and_connector_v2": False}
    exploration = {"type": "EpsilonGreedy", "initial_epsilon": 0.5, "final_epsilon": 0.1, "epsilon_timesteps": 99}
    c = build({**old, "observation_filter": "MeanStdFilter", "exploration_config": exploration}, run="DQN",
              env="CartPole-v1").config
    assert c.observation_filter == "MeanStdFilter" and c.exploration_config == exploration


def test_an_override_replaces_a_setting_whichever_name_either_uses():
    (e,) = [e for e in load_file(EXAMPLES / "bitflip_ppo.yaml", overrides={"minibatch_size": 64, "num_env_runners": 0})
            if e.name == "bitflip-ppo"]  # the file says sgd_minibatch_size and num_workers
    assert (e.config.minibatch_size, e.config.num_env_runners) == (64, 0)


def test_a_sampled_search_is_checked_at_its_ends_and_handed_to_tune_as_its_distribution():
    from ray.tune.search.hyperopt import HyperOptSearch
    from ray.tune.search.sample import Float

    from rllib_factored.run import schedulers

    spec = {"run": "FastDQN", "env": "rllib_factored/BitFlip-v0",
            "config": {"rl_module": "factored", "lr": {"loguniform": [1e-5, 1e-3]}, "gamma": {"choice": [0.9, 0.99]}}}
    experiment = from_spec("searched", spec, num_samples=6)
    assert experiment.n_trials == 6  # a sampled search draws per sample; it does not multiply the trials
    checked = {(c.lr, c.gamma) for c in experiment.trial_configs()}  # the driver checks the ends, every choice
    assert checked == {(1e-5, 0.9), (1e-5, 0.99), (1e-3, 0.9), (1e-3, 0.99)}
    space = experiment.param_space
    assert isinstance(space["lr"], Float) and (space["lr"].lower, space["lr"].upper) == (1e-5, 1e-3)
    assert schedulers.search_alg("random", experiment) is None  # Tune's own random draws
    assert isinstance(schedulers.search_alg("hyperopt", experiment), HyperOptSearch)
    gridded = from_spec("gridded", {**spec, "config": {**spec["config"], "seed": {"grid_search": [0, 1]}}}, num_samples=3)
    assert gridded.n_trials == 6  # the grid's 2 points, 3 samples each
