"""What the finite checks (rllib_factored.core.finite: every observation and reward, every loss term) cost a training.

Two algorithms built alike, one with the checks, trained in turn for the same iterations; prints each one's time per
iteration and the ratio. Timings here are noisy: read the ratio, and run it twice.

    python benchmarks/timings/finite_checks_cost.py [--iterations 5]
"""

import argparse
import time

import ray
from ray.rllib.algorithms.ppo import PPOConfig

import rllib_factored
from rllib_factored.algorithms.fast_dqn import FastDQNConfig
from rllib_factored.core.finite import with_finite_checks

ENV = ("rllib_factored/BitFlip-v0", {"n_bits": 8})


def fast_dqn():
    return (FastDQNConfig().environment(ENV[0], env_config={**ENV[1], "joint_action": True})
            .reporting(min_sample_timesteps_per_iteration=1000)
            .training(num_steps_sampled_before_learning_starts=500, dueling=False))


def ppo():
    return PPOConfig().environment(*ENV[:1], env_config=ENV[1]).training(train_batch_size=1000, minibatch_size=250,
                                                                          num_epochs=2)


def build(make, checked: bool):
    config = rllib_factored.with_factored_model(make().env_runners(num_env_runners=0).debugging(seed=0))
    return (with_finite_checks(config) if checked else config).build_algo()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=5)
    args = parser.parse_args()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    for name, make in (("FastDQN", fast_dqn), ("PPO", ppo)):
        plain, checked = build(make, False), build(make, True)
        plain.train(), checked.train()  # warm-up
        seconds = {"plain": 0.0, "checked": 0.0}
        for _ in range(args.iterations):
            for label, algo in (("plain", plain), ("checked", checked)):
                start = time.perf_counter()
                algo.train()
                seconds[label] += time.perf_counter() - start
        print(f"{name}, BitFlip-8, 1000 env steps an iteration: plain {seconds['plain'] / args.iterations:.2f} s, "
              f"checked {seconds['checked'] / args.iterations:.2f} s an iteration, "
              f"checked / plain {seconds['checked'] / seconds['plain']:.3f}", flush=True)
        plain.stop(), checked.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
