"""Env steps per second of RLlib DQN and PPO with the factored modules, against a pure-PyTorch floor, in one run.

    python benchmarks/timings/rllib_speed.py [--seconds 15] [--only dqn|ppo] [--dqn factored ordinary 'factored MD']
                                     [--repeats 1] [--compile] [--profile]

DQN: BitFlip-4 as one Discrete(16) action (factored, ordinary), and as its own MultiDiscrete([2, 2, 2, 2])
(factored MD: the factored Q's per-component path, no joint action), Q network [64, 64, 64] (appendix Table 3),
batch 128, one update per env step, target every 10 steps, double Q, Adam 1e-3, RLlib's Huber loss, grad clip 40.
  rllib       RLlib's DQN pipeline as RLlib runs it (episode replay, learner connectors), rollout_fragment_length 1
  fast k=1    FastDQN with the same schedule as rllib (one sampled step, one update)
  fast k=8    FastDQN sampling 8 steps then doing 8 updates in one learner call: the same ratio
  floor       a minimal PyTorch loop: the same network and update, a numpy uniform replay, no RLlib (for factored
              MD: per-component greedy actions and epsilon, the summed Q's update on the component values)
PPO: Multi-CartPole-8, policy [64, 64], train batch 2000, minibatch 250, 5 epochs, single env.
  rllib       RLlib's own default PPO module (an MLP policy and critic) with the same hidden sizes
  factored / ordinary   FactoredPPOModule (mode shared) with the policy graph / the dense graph
  floor       a minimal PyTorch PPO loop with the same network, batch, epochs and minibatches
Each row runs after one warm-up iteration; steps/s counts env steps sampled in the timed iterations (with
``--repeats``: the median of that many interleaved timings). ``--compile`` adds FastDQN k=8 with RLlib's
``torch_compile_learner``; ``--rllib-paths`` adds FastDQN k=8 with RLlib's own weight sync, optimizer step and
train/eval switches in place of rllib_factored's three shortcuts (upstream.sync_weights_from_learners,
upstream.apply_finite_gradients, rl_modules._NoIdleModeSwitches): their before and after in one run.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import pstats
import time

import numpy as np
import ray
import torch
import torch.nn.functional as F
from ray.rllib.algorithms.dqn import DQNConfig
from ray.rllib.algorithms.ppo import PPOConfig

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored import with_factored_model
from rllib_factored.algorithms.fast_dqn import FastDQNConfig
from rllib_factored.envs import make_env
from rllib_factored.models.model_config import FactoredModelConfig
from rllib_factored.models.networks import ComponentValues, FactoredQ, component_epsilon, critic_network, policy_network

BITS = ("rllib_factored/BitFlip-v0", {"n_bits": 4, "joint_action": True})
#: The Q-function variants: (dense, joint action).
DQN_VARIANTS = {"factored": (False, True), "ordinary": (True, True), "factored MD": (False, False)}
CARTS = ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 8})
DQN_NET = {"fcnet_hiddens": [64, 64, 64], "mode": "shared"}
PPO_NET = {"fcnet_hiddens": [64, 64], "mode": "shared"}


def timed(algo, seconds: float) -> float:
    algo.train()  # warm-up
    start, steps0 = time.perf_counter(), None
    while True:
        result = algo.train()
        steps = result["num_env_steps_sampled_lifetime"]
        steps0 = steps0 if steps0 is not None else steps - result["env_runners"]["num_env_steps_sampled"]
        if time.perf_counter() - start > seconds:
            return (steps - steps0) / (time.perf_counter() - start)


def dqn_algo(config_class, dense: bool, joint: bool, k: int, compiled: bool = False):
    env, env_config = BITS
    config = (config_class().environment(env, env_config=dict(env_config, joint_action=joint))
            .framework("torch", torch_compile_learner=compiled)
            .env_runners(num_env_runners=0, rollout_fragment_length=k)
            .training(train_batch_size=128, lr=1e-3, dueling=False, double_q=True, target_network_update_freq=10,
                      num_steps_sampled_before_learning_starts=256, training_intensity=128 if k > 1 else None)
            .reporting(min_sample_timesteps_per_iteration=256)
            .debugging(seed=0))
    return with_factored_model(config, dense=dense, **DQN_NET).build_algo()


@contextlib.contextmanager
def rllib_paths():
    """FastDQN as it ran before the three shortcuts: RLlib's sync_weights, apply_gradients and mode switches."""
    from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner

    from rllib_factored.algorithms import learners, rl_modules
    from rllib_factored.core import upstream

    def rllib_sync(algorithm, policies, inference_only):
        algorithm.env_runner_group.sync_weights(from_worker_or_learner_group=algorithm.learner_group,
                                                policies=set(policies), global_vars=None, inference_only=inference_only)

    def rllib_init(self, *args, **kwargs):
        super(rl_modules._NoIdleModeSwitches, self).__init__(*args, **kwargs)

    patches = [(upstream, "sync_weights_from_learners", rllib_sync),
               (learners.FactoredDQNLearner, "apply_gradients", DQNTorchLearner.apply_gradients),
               (rl_modules._NoIdleModeSwitches, "train", torch.nn.Module.train),
               (rl_modules._NoIdleModeSwitches, "__init__", rllib_init)]
    saved = [(owner, name, owner.__dict__[name]) for owner, name, _ in patches]
    try:
        for owner, name, value in patches:
            setattr(owner, name, value)
        yield
    finally:
        for owner, name, value in saved:
            setattr(owner, name, value)


def dqn_floor(dense: bool, joint: bool, seconds: float) -> float:
    env = make_env(BITS[0], dict(BITS[1], joint_action=joint))
    nvec = tuple(int(n) for n in (env.nvec if joint else env.action_space.nvec))
    config = FactoredModelConfig(graph=env.unwrapped.factored_graph("policy"), dense=dense, **{
        "fcnet_hiddens": (64, 64, 64), "mode": "shared"})
    q = FactoredQ(config, env.observation_space, nvec, joint=joint)
    target = FactoredQ(config, env.observation_space, nvec, joint=joint)
    target.load_state_dict(q.state_dict())
    opt = torch.optim.Adam(q.parameters(), lr=1e-3)
    values, epsilon = ComponentValues(nvec), component_epsilon(0.1, nvec)
    if joint:  # one value per joint action: pick it out of the row; else each component's, summed
        greedy, value_of = (lambda v: v.argmax(-1)), (lambda v, a: v.gather(1, a[:, None]).squeeze(1))
    else:
        greedy, value_of = values.greedy, values.of
    n_obs, cap = env.observation_space.shape[0], 50000
    obs_buf, next_buf = np.zeros((cap, n_obs), np.float32), np.zeros((cap, n_obs), np.float32)
    act_buf = np.zeros((cap,) if joint else (cap, len(nvec)), np.int64)
    rew_buf, done_buf = np.zeros(cap, np.float32), np.zeros(cap, np.float32)
    rng, size, steps = np.random.default_rng(0), 0, 0
    obs, _ = env.reset(seed=0)
    start = None
    while True:
        with torch.no_grad():
            best = greedy(q(torch.as_tensor(obs)[None]))[0].numpy()
        if joint:
            action = int(best) if rng.random() > 0.1 else int(rng.integers(env.action_space.n))
        else:
            action = np.where(rng.random(len(nvec)) < epsilon, rng.integers(0, nvec), best)
        nxt, reward, terminated, truncated, _ = env.step(action)
        i = steps % cap
        obs_buf[i], next_buf[i], act_buf[i], rew_buf[i], done_buf[i] = obs, nxt, action, reward, terminated
        size, steps = min(size + 1, cap), steps + 1
        obs = env.reset()[0] if terminated or truncated else nxt
        if steps >= 256:
            start = start or time.perf_counter()
            idx = rng.integers(0, size, 128)
            o, n = torch.as_tensor(obs_buf[idx]), torch.as_tensor(next_buf[idx])
            both = q(torch.cat([o, n]))
            q_sa = value_of(both[:128], torch.as_tensor(act_buf[idx]))
            with torch.no_grad():
                y = torch.as_tensor(rew_buf[idx]) + 0.99 * (1 - torch.as_tensor(done_buf[idx])) * \
                    value_of(target(n), greedy(both[128:]))
            loss = F.huber_loss(q_sa, y)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(q.parameters(), 40.0)
            opt.step()
            if steps % 10 == 0:
                target.load_state_dict(q.state_dict())
            if time.perf_counter() - start > seconds:
                return (steps - 256) / (time.perf_counter() - start)


def ppo_algo(kind: str):
    env, env_config = CARTS
    config = (PPOConfig().environment(env, env_config=env_config).env_runners(num_env_runners=0)
              .training(train_batch_size=2000, minibatch_size=250, num_epochs=5, lr=5e-4)
              .debugging(seed=0))
    if kind == "rllib":
        config.rl_module(model_config={"fcnet_hiddens": PPO_NET["fcnet_hiddens"], "fcnet_activation": "tanh"})
    else:
        with_factored_model(config, dense=kind == "ordinary", **PPO_NET)
    return config.build_algo()


def ppo_floor(seconds: float) -> float:
    env = make_env(*CARTS)
    config = FactoredModelConfig(graph=env.unwrapped.factored_graph("policy"), fcnet_hiddens=(64, 64), mode="shared")
    pi, vf = policy_network(config, env.observation_space, env.action_space), critic_network(config, env.observation_space)
    opt = torch.optim.Adam([*pi.parameters(), *vf.parameters()], lr=5e-4)
    obs, _ = env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        batch_obs, batch_act, batch_logp, rewards, dones = [], [], [], [], []
        for _ in range(2000):
            with torch.no_grad():
                logits = pi(torch.as_tensor(obs)[None]).view(8, 2)
                dist = torch.distributions.Categorical(logits=logits)
                action = dist.sample()
            nxt, reward, terminated, truncated, _ = env.step(action.numpy())
            batch_obs.append(obs), batch_act.append(action), batch_logp.append(dist.log_prob(action).sum())
            rewards.append(reward), dones.append(terminated or truncated)
            obs = env.reset()[0] if terminated or truncated else nxt
        steps += 2000
        o = torch.as_tensor(np.array(batch_obs))
        with torch.no_grad():
            values = vf(o).numpy()
        adv, last = np.zeros(2000, np.float32), 0.0
        for t in reversed(range(2000)):
            next_value = 0.0 if dones[t] or t == 1999 else values[t + 1]
            delta = rewards[t] + 0.99 * next_value - values[t]
            last = delta + 0.99 * 0.95 * (0.0 if dones[t] else last)
            adv[t] = last
        adv, ret = torch.as_tensor(adv), torch.as_tensor(adv + values)
        act, old_logp = torch.stack(batch_act), torch.stack(batch_logp)
        for _ in range(5):
            for mb in torch.randperm(2000).split(250):
                dist = torch.distributions.Categorical(logits=pi(o[mb]).view(-1, 8, 2))
                ratio = (dist.log_prob(act[mb]).sum(1) - old_logp[mb]).exp()
                a = (adv[mb] - adv[mb].mean()) / (adv[mb].std() + 1e-8)
                loss = -torch.min(ratio * a, ratio.clamp(0.8, 1.2) * a).mean() + (vf(o[mb]) - ret[mb]).pow(2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    return steps / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15)
    parser.add_argument("--only", choices=["dqn", "ppo"])
    parser.add_argument("--dqn", nargs="+", choices=list(DQN_VARIANTS), default=list(DQN_VARIANTS),
                        help="the DQN Q-functions to time")
    parser.add_argument("--profile", action="store_true", help="profile one FastDQN k=8 iteration of each")
    parser.add_argument("--compile", action="store_true",
                        help="add FastDQN k=8 with RLlib's torch_compile_learner (row 'k=8 comp')")
    parser.add_argument("--rllib-paths", action="store_true",
                        help="add FastDQN k=8 with RLlib's own weight sync, optimizer step and mode switches "
                             "(row 'k=8 rllib')")
    parser.add_argument("--repeats", type=int, default=1,
                        help="time every DQN row this many times, interleaved, and report the median")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    if args.only != "ppo":
        print("DQN, BitFlip-4 (Discrete(16); MD: MultiDiscrete([2, 2, 2, 2])), one update of 128 per env step")
        rows = {}
        for name in args.dqn:
            dense, joint = DQN_VARIANTS[name]
            labels = [("rllib", DQNConfig, 1, False), ("fast k=1", FastDQNConfig, 1, False),
                      ("fast k=8", FastDQNConfig, 8, False)]
            if args.compile:
                labels.append(("k=8 comp", FastDQNConfig, 8, True))
            if args.rllib_paths:
                labels.append(("k=8 rllib", FastDQNConfig, 8, False))
            for repeat in range(args.repeats):  # interleaved, so a busy spell of the machine hits every row
                for label, config_class, k, compiled in labels:
                    with rllib_paths() if label == "k=8 rllib" else contextlib.nullcontext():
                        algo = dqn_algo(config_class, dense, joint, k, compiled)
                        rows.setdefault((name, label), []).append(timed(algo, args.seconds))
                    if args.profile and label == "fast k=8" and not repeat:
                        cProfile.runctx("algo.train()", globals(), locals(), "/tmp/fast_dqn.prof")
                        pstats.Stats("/tmp/fast_dqn.prof").sort_stats("cumulative").print_stats(25)
                    algo.stop()
                rows.setdefault((name, "floor"), []).append(dqn_floor(dense, joint, args.seconds))
            rows.update({key: float(np.median(v)) for key, v in rows.items() if isinstance(v, list)})
            for label in [label for label, *_ in labels] + ["floor"]:
                sps = rows[(name, label)]
                print(f"  {name:>11} {label:>9}: {sps:7.1f} steps/s   x rllib {sps / rows[(name, 'rllib')]:5.2f}"
                      f"   x floor {sps / rows[(name, 'floor')]:5.2f}")
    if args.only != "dqn":
        print("PPO, Multi-CartPole-8, train batch 2000, 5 epochs of minibatch 250")
        rows = {}
        for kind in ("rllib", "factored", "ordinary"):
            algo = ppo_algo(kind)
            rows[kind] = timed(algo, args.seconds)
            algo.stop()
        rows["floor"] = ppo_floor(args.seconds)
        for kind, sps in rows.items():
            print(f"  {kind:>8}: {sps:7.1f} steps/s   x rllib {sps / rows['rllib']:5.2f}   x floor {sps / rows['floor']:5.2f}")
    ray.shutdown()


if __name__ == "__main__":
    main()
