"""What the library refuses: each bad input and the one-line error it gets, before any training starts.

The table below is the list; ``docs/refusals.md`` is rendered from it (``python tests/test_refusals.py >
docs/refusals.md``, and a test checks it is current), so the docs cannot drift from what is tested.
Command-line cases run ``rllib train`` in this process (``rllib_factored.commands.cli.main``): each must exit 2 with the
message on stderr and no traceback, and none starts Ray. Python cases call the library directly.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import torch
from conftest import EXAMPLES, REPO, RESULTS

BITS = ["--run", "PPO", "--env", "rllib_factored/BitFlip-v0"]
MCTS = ["--run", "FactoredMCTS", "--env", "rllib_factored/MultiCartPole-v0"]
DQN = ["--run", "FastDQN", "--env", "rllib_factored/BitFlip-v0"]


def config(value) -> list[str]:
    return ["--config", json.dumps(value)]


def factored(**model_config) -> list[str]:
    return config({"rl_module": "factored", "model_config": model_config})


#: (what is wrong, rllib train arguments or a YAML file's text, the message it must give)
CLI_CASES = [
    ("a file that does not exist", ["-f", "no/such/experiment.yaml"],
     "Tuned-example file 'no/such/experiment.yaml' does not exist"),
    ("neither a file nor an algorithm and env", ["--run", "PPO"], "give -f FILE.yaml, or --run ALGORITHM and --env ID"),
    ("--as-test without the return to reach", BITS + ["--as-test"],
     "--as-test checks that a trial reached --stop-reward: give --stop-reward R"),
    ("--stop-iters and --stop setting one key", BITS + ["--stop-iters", "3", "--stop", '{"training_iteration": 2}'],
     "--stop-iters and --stop both set 'training_iteration': give one"),
    ("--stop-timesteps that is not positive", BITS + ["--stop-timesteps", "0"], "--stop-timesteps must be a positive int"),
    ("--config that is not JSON", ["-f", str(EXAMPLES / "ant.yaml"), "--config", "{num_sgd_iter: 3}"],
     "--config is not valid JSON"),
    ("--stop that is not a JSON object", ["-f", str(EXAMPLES / "ant.yaml"), "--stop", "[1]"],
     "--stop must be a JSON object"),
    ("a misspelled config key", ["-f", str(EXAMPLES / "ant.yaml"), "--config", '{"sgd_minibatch": 3}'],
     "unknown config key 'sgd_minibatch'; did you mean 'sgd_minibatch_size'"),
    ("a misspelled model_config key", BITS + factored(fcnet_hidden=[8]),
     "unknown key(s) ['fcnet_hidden']; did you mean 'fcnet_hiddens'?"),
    ("a graph kind the env does not have", BITS + factored(graph="foo"), "BitFlipEnv has no 'foo' factored graph"),
    ("an unknown Factored NN mode", BITS + factored(mode="foo"), "model_config 'mode' must be one of"),
    ("an env with no graph, and no graph given", ["--run", "PPO", "--env", "CartPole-v1"] + factored(),
     "or graph: discover (the trial finds it from its own first transitions)"),
    ("graph: discover with too few steps", BITS + factored(graph="discover", discover={"steps": 10}),
     "model_config 'discover' 'steps' must be at least 50"),
    ("graph: discover with more steps than memory holds",
     "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n    rl_module: factored\n"
     "    model_config: {graph: discover, discover: {steps: 1000000000000}}\n",
     "model_config 'discover' 'steps' 1,000,000,000,000: 1,000,000,000,000 transitions of"),
    ("graph: discover with a misspelled setting", BITS + factored(graph="discover", discover={"step": 500}),
     "model_config 'discover': unknown key(s) ['step']; did you mean 'steps'?"),
    ("graph: discover with a policy other than random", BITS + factored(graph="discover", discover={"policy": "ppo"}),
     "'policy' must be one of"),
    ("--search-alg with nothing to search", DQN + ["--search-alg", "optuna"],
     "--search-alg optuna has nothing to search: give a config key a sampled search"),
    ("--search-alg optuna over a grid", DQN + ["--search-alg", "optuna"]
     + config({"lr": {"loguniform": [1e-5, 1e-3]}, "seed": {"grid_search": [0, 1]}}),
     "--search-alg optuna takes no grid_search (Tune's optuna samples every trial's values): search a list with"),
    ("a sampled range whose ends are the wrong way round", DQN + config({"lr": {"loguniform": [1e-3, 1e-5]}}),
     "config 'lr': {loguniform: [low, high]} needs two finite numbers, low below high, got [0.001, 1e-05]"),
    ("a sampled bound that is infinite", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n"
                                         "    lr: {loguniform: [1.0e-5, .inf]}\n",
     "config 'lr': {loguniform: [low, high]} needs two finite numbers, low below high, got [1e-05, inf]"),
    ("a sampled bound that is NaN", BITS + ["--config", '{"gamma": {"uniform": [NaN, 0.99]}}'],
     "config 'gamma': {uniform: [low, high]} needs two finite numbers, low below high, got [nan, 0.99]"),
    ("an infinite learning rate", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n    lr: .inf\n",
     "config 'lr' must be a finite number > 0, got inf"),
    ("--scheduler with a metric no result has", BITS + ["--scheduler", "asha", "--stop-timesteps", "1000",
                                                        "--metric", "env_runners/episode_return_meen"],
     "--metric 'env_runners/episode_return_meen': no PPO result has it; did you mean 'env_runners/episode_return_mean'?"),
    ("a sampled range reaching a value the key refuses",
     DQN + config({"rl_module": "factored", "gamma": {"uniform": [0.5, 1.5]}}), "grid branch gamma=1.5: "),
    ("a sampled search inside model_config", DQN + config({"rl_module": "factored", "model_config":
                                                          {"fcnet_hiddens": {"choice": [[8], [16]]}}}),
     "config 'model_config' holds a sampled search"),
    ("a factored Q asked for RLlib's dueling head", DQN + config({"dueling": True, "rl_module": "factored"}),
     "'dueling' is True, and the factored Q (a sum over action components) needs False"),
    ("FactoredMCTS discover settings without graph: discover", MCTS + config({"discover": {"steps": 500}}),
     "'discover' says how graph: discover finds the graph, and 'graph' is None"),
    ("--scheduler pbt over trials whose networks differ",
     BITS + config({"lr": {"grid_search": [1e-4, 1e-3]}, "rl_module": "factored",
                    "model_config": {"dense": {"grid_search": [False, True]}}})
     + ["--scheduler", "pbt", "--stop", '{"timesteps_total": 1000}'],
     "model_config 'dense' varies over the grid: the trials' networks differ"),
    ("--scheduler pbt over trials that each discover their graph",
     BITS + config({"lr": {"grid_search": [1e-4, 1e-3]}, "rl_module": "factored", "model_config": {"graph": "discover"}})
     + ["--scheduler", "pbt", "--stop", '{"timesteps_total": 1000}'], "with graph: discover each trial finds its own"),
    ("--scheduler pbt with nothing to mutate", BITS + ["--scheduler", "pbt", "--stop", '{"timesteps_total": 1000}'],
     "mutates the grid-searched config keys, and the grid searches none but the seed"),
    ("--scheduler with no budget to schedule against",
     BITS + ["--scheduler", "asha", "--stop", '{"time_total_s": 60}'], "--scheduler needs a budget to schedule against"),
    ("--metric without --scheduler or --search-alg", BITS + ["--metric", "foo"],
     "--metric and --mode are for --scheduler's and --search-alg's decisions: give one"),
    ("--eval-episodes without --eval-interval", BITS + ["--eval-episodes", "5"],
     "--eval-episodes needs --eval-interval N"),
    ("--eval-interval that is not positive", BITS + ["--eval-interval", "0"], "--eval-interval must be"),
    ("--eval-interval for FactoredMCTS", MCTS + ["--eval-interval", "2"],
     "--eval-interval: FactoredMCTS has no evaluation env runners"),
    ("--keep-best without checkpoints to choose from", BITS + ["--keep-best", "2"],
     "--keep-best needs checkpoints to choose from: give --checkpoint-freq N"),
    ("--keep-best at checkpoints the evaluation does not score",
     BITS + ["--keep-best", "2", "--checkpoint-freq", "3", "--eval-interval", "2"],
     "--checkpoint-freq 3 is not a multiple of it"),
    ("dense as a string", BITS + factored(dense="yes"), "model_config 'dense' must be true or false, got 'yes'"),
    ("a graph whose sizes do not match the env",
     BITS + factored(graph={"inputs": {"a": [0, 1, 2]}, "outputs": {"x": [0, 1]}, "parents": {"x": ["a"]}}),
     "Factored graph has 3 inputs but for the env's spaces there are 8"),
    ("hidden sizes that are not positive ints", BITS + factored(fcnet_hiddens=[2.7]),
     "model_config 'fcnet_hiddens' must be a list of positive ints, got [2.7]"),
    ("an action_nvec for PPO, which does not use it", BITS + factored(action_nvec=[2, 2]),
     "['action_nvec'] are not for PPO's factored module"),
    ("critic: none while PPO's use_critic is true", BITS + config({"rl_module": "factored", "use_critic": True,
                                                                   "model_config": {"critic": "none"}}),
     "'critic: none' but PPO's 'use_critic' is true"),
    ("a learning rate refused in one grid branch", BITS + config({"lr": {"grid_search": [0.001, -1.0]}}),
     "grid branch lr=-1.0: config 'lr' must be a finite number > 0, got -1.0"),
    ("a discount refused in one grid branch", BITS + config({"gamma": {"grid_search": [0.99, 1.5]}}),
     "grid branch gamma=1.5: config 'gamma' must be a number in [0, 1], got 1.5"),
    ("epochs refused in one grid branch", BITS + config({"num_epochs": {"grid_search": [1, -3]}}),
     "grid branch num_epochs=-3: config 'num_epochs' must be a positive int, got -3"),
    ("an env_config value one branch's env cannot take",
     DQN + config({"rl_module": "factored", "dueling": False, "env_config": {"n_bits": {"grid_search": [4, "four"]}}}),
     "grid branch env_config.n_bits='four': invalid literal for int()"),
    ("the ordinary DQN over more than 2^16 joint actions",
     DQN + config({"rl_module": "factored", "dueling": False, "env_config": {"n_bits": 17, "joint_action": True},
                   "model_config": {"dense": True}}),
     "2^17 = 131,072 joint actions, over the 65,536 this builds. The ordinary NN cannot go this far"),
    ("the factored DQN on a joint action of more than 2^16",
     DQN + config({"rl_module": "factored", "dueling": False, "env_config": {"n_bits": 17, "joint_action": True}}),
     "65,536 this builds: give the factored Q the env's MultiDiscrete action (no joint_action wrapper)"),
    ("an unknown env id", ["--run", "PPO", "--env", "NoSuchEnv-v0"], "env 'NoSuchEnv-v0': Environment `NoSuchEnv`"),
    ("an env id gymnasium has renamed", ["--run", "PPO", "--env", "Pendulum-v0"], "Please use `Pendulum-v1` instead"),
    ("an env kwarg the env does not take", BITS + config({"env_config": {"n_bitz": 3}}),
     "does not take env_config {'n_bitz': 3}"),
    ("--resume where no run was saved (a wrong --storage-path, say)", BITS + ["--resume"],
     "no run to resume: experiment 'PPO_rllib_factored_BitFlip-v0' has none in"),
    ("--checkpoint-freq -1", BITS + ["--checkpoint-freq", "-1"],
     "'checkpoint_freq' (--checkpoint-freq) must be an int >= 0, got -1"),
    ("--num-samples 0", BITS + ["--num-samples", "0"], "'num_samples' (--num-samples) must be a positive int, got 0"),
    ("a negative train batch", BITS + config({"train_batch_size": -5, "minibatch_size": -10}),
     "config 'train_batch_size' must be a positive int, got -5"),
    ("a minibatch larger than the train batch (RLlib's own check, run on the driver)",
     BITS + config({"train_batch_size": 100, "minibatch_size": 200}), "`minibatch_size` (200) must be <="),
    ("a stop metric no result has", BITS + ["--stop", '{"env_runners/episode_return_meann": 1}'],
     "unknown stop key 'env_runners/episode_return_meann': no PPO result has it; did you mean "
     "'env_runners/episode_return_mean'?"),
    ("a stop value that is not a number", BITS + ["--stop", '{"training_iteration": "x"}'],
     "stop 'training_iteration' must be a number, got 'x'"),
    ("an old and a new name for one key", BITS + config({"num_workers": 0, "num_env_runners": 0}),
     "config keys 'num_workers' and 'num_env_runners' are the same setting ('num_env_runners'); give one"),
    ("horizon and env_config max_episode_steps together",
     ["--run", "PPO", "--env", "rllib_factored/MultiCartPole-v0"] + config(
         {"horizon": 100, "env_config": {"max_episode_steps": 200}}),
     "'horizon' and env_config 'max_episode_steps' both set the episode limit"),
    ("RLlib's deprecated placeholder vf_share_layers at the top level", BITS + config({"vf_share_layers": True}),
     "config key 'vf_share_layers' is deprecated in RLlib and does nothing; use model_config's 'vf_share_layers'"),
    ("RLlib's deprecated placeholder synchronize_filters", BITS + config({"synchronize_filters": True}),
     "config key 'synchronize_filters' is deprecated in RLlib and does nothing"),
    ("a classic model: key with no new-stack meaning", BITS + config({"model": {"custom_model": "mine"}}),
     "model key(s) ['custom_model'] have no new-stack meaning"),
    ("FactoredMCTS dense as a string", MCTS + config({"dense": "false"}),
     "FactoredMCTS config 'dense' must be true or false, got 'false'"),
    ("FactoredMCTS negative warmup", MCTS + config({"warmup_steps": -5}),
     "FactoredMCTS config 'warmup_steps' must be an int >= 0, got -5"),
    ("FactoredMCTS gamma that is not a number", MCTS + config({"gamma": "x"}),
     "FactoredMCTS config 'gamma' must be a number in [0, 1], got 'x'"),
    ("FactoredMCTS's old name for the search depth", MCTS + config({"horizon": 2}),
     "key 'horizon' is now 'search_depth'"),
    ("FactoredMCTS over a joint action too large to enumerate",
     ["--run", "FactoredMCTS", "--env", "rllib_factored/BitFlip-v0"] + config({"env_config": {"n_bits": 17}}),
     "has 131,072 (2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2), over the 65,536 a search can enumerate"),
    ("a key given twice in a YAML file", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n"
                                         "    lr: 0.1\n    lr: 0.2\n", "key 'lr' is given twice in one mapping"),
    ("an env that is not an id", "exp:\n  run: PPO\n  env: 5\n", "'env' must be an env id (a string), got 5"),
    ("a list as a key in a YAML file", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n"
                                       "    ? [1, 2]\n    : 3\n", "found unhashable key"),
    ("graph: discover on RLlib's own module (no rl_module: factored)",
     BITS + config({"model_config": {"graph": "discover"}}),
     "model_config 'graph' is the factored model's, and RLlib's own module (no 'rl_module') takes no graph: add "
     "rl_module: factored"),
    ("graph_check_interval on RLlib's own module", DQN + config({"model_config": {"graph_check_interval": 2}}),
     "model_config 'graph_check_interval' is the factored model's"),
    ("--address where no Ray listens (ray.init would retry for minutes)", BITS + ["--address", "127.0.0.1:1"],
     "--address '127.0.0.1:1': nothing listens there (Connection refused, within 10 s)"),
    ("--num-samples in the hundreds of millions", BITS + ["--num-samples", "100000000"],
     "100,000,000 trials (num_samples 100,000,000 times the grid's points) need about 1239.8 GiB of Tune's trial "
     "state on the driver"),
    ("--config JSON with a key given twice", BITS + ["--config", '{"lr": 0.1, "lr": 0.2}'],
     "--config: key 'lr' is given twice in one object"),
    ("a graph file that does not exist", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n"
                                         "    rl_module: factored\n    model_config: {graph: mine.yaml}\n",
     "model_config 'graph' names the graph file 'mine.yaml', which does not exist"),
    ("num_samples: -1", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  num_samples: -1\n",
     "'num_samples' (--num-samples) must be a positive int, got -1"),
    ("checkpoint_freq that is not a number",
     "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  checkpoint_freq: often\n",
     "'checkpoint_freq' (--checkpoint-freq) must be an int >= 0, got 'often'"),
    ("config as a list", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config: [1, 2]\n",
     "'config' must be a mapping, got [1, 2]"),
    ("stop as a number", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  stop: 5\n",
     "'stop' must be a mapping, got 5"),
    ("run as a list", "exp:\n  run: [PPO]\n  env: rllib_factored/BitFlip-v0\n",
     "'run' must be an algorithm's name (PPO, DQN, FastDQN, ...), got ['PPO']"),
    ("env_config as a list", "exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n    env_config: [1]\n",
     "'env_config' must be a mapping, got [1]"),
    ("an experiment name that would write outside the storage path", BITS + ["--experiment-name", "../../x"],
     "--experiment-name '../../x' must be one folder's name (not empty, no '/', ':'"),
    ("an empty --experiment-name", BITS + ["--experiment-name", ""], "--experiment-name '' must be one folder's name"),
    ("an --experiment-name with a colon", BITS + ["--experiment-name", "pkg:Env"],
     "--experiment-name 'pkg:Env' must be one folder's name (not empty, no '/', ':'"),
    ("a storage path below a regular file", BITS + ["--storage-path", "/etc/hostname/results"],
     "--storage-path '/etc/hostname/results' cannot be made: '/etc/hostname' is a file"),
    ("a storage path on a file system that cannot be written", BITS + ["--storage-path", "/proc/results"],
     "--storage-path '/proc/results' cannot be made: '/proc' is not writable"),
    ("--save onto a file", BITS + ["--save", "/etc/hostname"], "--save '/etc/hostname' is a file, not a folder"),
    ("a factored model whose mode would not fit in memory (6,000 blocks, masked)",
     BITS + config({"rl_module": "factored", "env_config": {"n_bits": 6000}}),
     "model_config mode 'masked': the factored model needs about 140.4 GiB to train at batch 128 (6,000 blocks over "
     "12,000 inputs), and this machine has"),
    ("RLlib's own module with fcnet_hiddens [0]", BITS + config({"model_config": {"fcnet_hiddens": [0]}}),
     "RLlib's module cannot be built for the env's spaces (IndexError: list index out of range)"),
]

GRAPH = ["graph", "discover", "--env", "rllib_factored/BitFlip-v0", "--steps", "100"]

#: (what is wrong, rllib export arguments, the message it must give)
EXPORT_CASES = [
    ("rllib export with no file to write", ["export", "."], "rllib export needs --onnx FILE or --pt2 FILE"),
    ("rllib export of a folder that holds no checkpoint", ["export", "no/such/trial", "--pt2", "p.pt2"],
     "no/such/trial' does not exist"),
]
#: (what is wrong, rllib arguments, the message it must give): ``rllib graph``, refused before it collects
GRAPH_CASES = [
    ("discover --out into a folder that does not exist", GRAPH + ["--out", "/no/such/folder/graph.yaml"],
     "--out '/no/such/folder/graph.yaml': the folder '/no/such/folder' does not exist"),
    ("discover --scores onto a folder", GRAPH + ["--scores", "/tmp"], "--scores '/tmp' is a folder, not a file"),
    ("an --alpha that is not an error rate", GRAPH + ["--alpha", "2"],
     "--alpha is an error rate, between 0 and 1 (exclusive), got 2.0"),
    ("--fit-steps 0", GRAPH + ["--fit-steps", "0"], "--fit-steps must be a positive int, got 0"),
    ("more --steps than memory holds", GRAPH[:-1] + ["1000000000000"],
     "--steps 1,000,000,000,000: 1,000,000,000,000 transitions of"),
    ("an observation space that is not a Box (a Dict)", ["graph", "discover", "--env", "lights_env:DictLights-v0",
                                                          "--steps", "100"],
     "lights_env:DictLights-v0: transitions are logged over a Box observation, and its space is Dict("),
    ("check --screen against a saved discovery",
     ["graph", "check", "--env", "rllib_factored/BitFlip-v0", "--scores", "found.json.gz", "--screen"],
     "--screen fits its own models on new transitions: it does not read --scores"),
]


def _graph_with_numeric_names():
    import yaml

    from rllib_factored import FactoredGraph

    return FactoredGraph.from_dict(yaml.safe_load("{inputs: {1: [0], 2: [1]}, outputs: {3: [0]}, parents: {3: [1]}}"))


def _graph_of(text: str):
    import yaml

    from rllib_factored import FactoredGraph

    return lambda: FactoredGraph.from_dict(yaml.safe_load(text))


def _hidden(sizes):
    from rllib_factored import FactoredMLP

    return lambda: FactoredMLP(np.ones((1, 2)), sizes)


def _from_matrix_duplicates():
    from rllib_factored import FactoredGraph

    FactoredGraph.from_matrix([[1, 1]], input_names=["a", "a"])


def _zero_d_input():
    from rllib_factored import FactoredMLP

    FactoredMLP(np.ones((1, 2)), (4,))(torch.tensor(1.0))


#: (what is wrong, a call, the message it must give)
def _own_dqn_learner():
    from ray.rllib.algorithms.dqn import DQNConfig
    from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner

    import rllib_factored

    class MyLearner(DQNTorchLearner):
        pass

    config = DQNConfig().environment("rllib_factored/BitFlip-v0").training(learner_class=MyLearner, dueling=False)
    rllib_factored.with_factored_model(config)


def _check_policy_graph_without_groups():
    from rllib_factored.discovery.discovery import check_graph
    from rllib_factored.envs.access import env_graph
    from rllib_factored.models.transitions import Transitions

    env, config = "rllib_factored/BitFlip-v0", {"n_bits": 2}
    check_graph(env_graph(env, config, "policy"), Transitions.collect(env, 60, config))


def _discover_an_unknown_output():
    from rllib_factored.discovery.discovery import discover
    from rllib_factored.envs.access import env_graph
    from rllib_factored.models.transitions import Transitions

    env, config = "rllib_factored/BitFlip-v0", {"n_bits": 2}
    discover(Transitions.collect(env, 60, config), env_graph(env, config, "transition"), outputs=["next_bit9"])


def _screen_a_policy_graph():
    from rllib_factored.discovery.graph_screen import screen_graph
    from rllib_factored.envs.access import env_graph
    from rllib_factored.models.transitions import Transitions

    env, config = "rllib_factored/BitFlip-v0", {"n_bits": 2}
    screen_graph(env_graph(env, config, "policy"), Transitions.collect(env, 60, config))


PYTHON_CASES = [
    ("discover's outputs naming a group that is not an output", _discover_an_unknown_output,
     "discover: outputs must name some of the output groups"),
    ("screen_graph of a policy graph", _screen_a_policy_graph,
     "screen_graph: the screen checks a transition graph, got a FactoredGraph"),
    ("check_graph of a policy graph with no transition groups to discover over", _check_policy_graph_without_groups,
     "is checked against a discovered transition graph, whose groups must be given (groups=: the env's "
     "transition graph)"),
    ("a DQN learner class of the user's that is not the factored one", _own_dqn_learner,
     "learner_class 'MyLearner': the factored DQN module trains with rllib_factored.algorithms.learners.FactoredDQNLearner"),
    ("FactoredMLP hidden sizes [2.7]", _hidden([2.7]), "hidden_sizes must be a list of positive ints, got [2.7]"),
    ("FactoredMLP hidden sizes \"64\"", _hidden("64"), "hidden_sizes must be a list of positive ints, got '64'"),
    ("FactoredMLP hidden sizes [True]", _hidden([True]), "hidden_sizes must be a list of positive ints, got [True]"),
    ("FactoredMLP hidden sizes 64 (not a list)", _hidden(64), "hidden_sizes must be a list of positive ints, got 64"),
    ("a 0-D input", _zero_d_input, "expects inputs of size 2 in the last dim, got ()"),
    ("FactoredGraph.from_matrix with a name given twice", _from_matrix_duplicates,
     "input names ['a'] are given more than once"),
    ("graph group names that differ only in type (1 and \"1\")",
     _graph_of('{inputs: {1: [0], "1": [1]}, outputs: {o: [0]}, parents: {o: [1]}}'),
     "FactoredGraph inputs groups 1 and '1' are one name as strings (group names are strings): rename one"),
    ("a graph group name that is neither a string nor an int", _graph_of("{inputs: {1.5: [0]}, outputs: {o: [0]}, parents: {o: []}}"),
     "FactoredGraph inputs group name 1.5 must be a string"),
    ("a graph index typo of 3,000,000,000 (refused before any set over the range: not 9 GB)",
     _graph_of("{inputs: {a: [0], b: [3000000000]}, outputs: {o: [0]}, parents: {o: [a]}}"),
     "FactoredGraph inputs indices [1, 2, 3, 4, 5, 6, ...] (2,999,999,999 of them) are in no group"),
]


@pytest.mark.parametrize("what, given, message", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_rllib_train_refuses_before_training(what, given, message, tmp_path, capsys):
    from rllib_factored.commands.cli import main

    if isinstance(given, str):
        (tmp_path / "bad.yaml").write_text(given)
        given = ["-f", str(tmp_path / "bad.yaml")]
    storage = [] if "--storage-path" in given else ["--storage-path", str(tmp_path)]
    code = main(["train", *given, *storage])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.glob("*/*")), "a refused run wrote results"


@pytest.mark.parametrize("what, given, message", EXPORT_CASES, ids=[c[0] for c in EXPORT_CASES])
def test_rllib_export_refuses_before_exporting(what, given, message, tmp_path, capsys):
    from rllib_factored.commands.cli import main

    code = main(given)
    assert code == 2 and message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("what, given, message", GRAPH_CASES, ids=[c[0] for c in GRAPH_CASES])
def test_rllib_graph_refuses_before_collecting(what, given, message, capsys):
    from rllib_factored.commands.cli import main

    code = main(given)
    out, err = capsys.readouterr()
    assert code == 2 and message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and "collecting" not in out, (out, err)


@pytest.mark.parametrize("kind, message", [("transition", "rllib_factored/BitFlip-v0's transitions"),
                                           ("policy", "a graph that is not a transition graph must be a policy graph")])
def test_rllib_graph_check_refuses_a_graph_of_other_sizes_before_collecting(kind, message, tmp_path, capsys):
    from rllib_factored.commands.cli import main
    from rllib_factored.envs.access import env_graph

    env_graph("rllib_factored/BitFlip-v0", {"n_bits": 3}, kind).save(tmp_path / "three.yaml")
    code = main(["graph", "check", "--env", "rllib_factored/BitFlip-v0", "--env-config", '{"n_bits": 4}',
                 "--graph", str(tmp_path / "three.yaml"), "--steps", "100", *(["--kind", kind] * (kind == "policy"))])
    out, err = capsys.readouterr()
    assert code == 2 and message in err and "collecting" not in out, (out, err)


@pytest.mark.parametrize("what, call, message", PYTHON_CASES, ids=[c[0] for c in PYTHON_CASES])
def test_the_python_api_refuses(what, call, message):
    with pytest.raises(ValueError) as error:
        call()
    assert message in str(error.value)


def test_graph_group_names_are_strings_wherever_they_appear():
    graph = _graph_with_numeric_names()  # a YAML group named 1 with parent [1]
    assert graph.parents == {"3": ("1",)}


def render() -> str:
    rows = ["# What it refuses", "",
            "Each bad input below gets a one-line error before any training starts (the command exits 2); the",
            "list is `tests/test_refusals.py`'s table, rendered by `python tests/test_refusals.py >",
            "docs/refusals.md`, and every row is a test.", "",
            "| input | the error says |", "|---|---|"]
    rows += [f"| {what} | `{message}` |" for what, _, message in CLI_CASES + GRAPH_CASES + EXPORT_CASES + PYTHON_CASES]
    return "\n".join(rows) + "\n"


def test_docs_refusals_is_rendered_from_this_table():
    path = REPO / "docs" / "refusals.md"
    assert path.read_text() == render(), "python tests/test_refusals.py > docs/refusals.md"


if __name__ == "__main__":
    sys.stdout.write(render())


def test_a_yaml_file_too_large_to_be_a_config_is_refused_before_it_is_parsed(tmp_path, capsys):
    from rllib_factored.commands.cli import main
    from rllib_factored.core.schema import MAX_YAML_BYTES

    big = tmp_path / "big.yaml"
    big.write_text("exp:\n  run: PPO\n  env: rllib_factored/BitFlip-v0\n  config:\n" + "    # padding\n" *
                   (MAX_YAML_BYTES // 14 + 1))
    code = main(["train", "-f", str(big), "--storage-path", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "big.yaml' is 16 MB: reading it would take about" in err and "the most this reads" in err, err


def test_damaged_results_and_discovery_files_are_named_in_one_line(tmp_path, capsys):
    """rllib compare and rllib graph check --scores on files that are not what they say: random bytes, empty, cut
    short, another kind of file; each gets one line naming the file, no traceback."""
    import gzip

    from rllib_factored.commands.cli import main

    saved = RESULTS / "dqn-bitflip-local.csv.gz"
    (tmp_path / "random.csv.gz").write_bytes(np.random.default_rng(0).bytes(2000))
    with gzip.open(tmp_path / "empty.csv.gz", "wb"):
        pass
    (tmp_path / "short.csv.gz").write_bytes(saved.read_bytes()[:500])
    (tmp_path / "notes.txt").write_text("a results folder?")
    (tmp_path / "found.json.gz").write_bytes(gzip.compress(b'{"graph": {"inputs": ')[:30])
    cases = [(["compare", str(tmp_path / "random.csv.gz")], "cannot be read as a results table (BadGzipFile"),
             (["compare", str(tmp_path / "empty.csv.gz")], "cannot be read as a results table (EmptyDataError"),
             (["compare", str(tmp_path / "short.csv.gz")], "cannot be read as a results table (EOFError"),
             (["compare", str(tmp_path / "notes.txt")], "is a file, and rllib compare reads a Tune experiment folder"),
             (["graph", "check", "--scores", str(tmp_path / "found.json.gz"), "--graph", str(tmp_path / "g.yaml")],
              "found.json.gz' cannot be read")]
    from rllib_factored.envs.access import env_graph

    env_graph("rllib_factored/BitFlip-v0", {"n_bits": 2}, "transition").save(tmp_path / "g.yaml")
    for given, message in cases:
        code = main(given)
        err = capsys.readouterr().err
        assert code == 2 and message in err and str(tmp_path) in err and "Traceback" not in err, (given, err)
        assert len(err.strip().splitlines()) == 1, err
