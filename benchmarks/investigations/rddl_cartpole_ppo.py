"""Does factored PPO learn a domain whose return is only its episode's length? rddlrepository's CartPole pays 1 a
step, so its force reaches the return through the termination alone: its policy and value graphs read what the
termination reads (``policy_graph``, ``value_graph``); before, the policy was a constant.

    python benchmarks/investigations/rddl_cartpole_ppo.py [--iterations 12] [--seed 0]

PPO with the Factored NN as policy and critic, 2,000 steps an iteration on 4 envs of the learner's process; prints
each iteration's mean return (a uniformly random policy scores about 22).

Measured at seed 0, one run each, beside other benchmarks' trials: 24.1 at 2,000 steps, 54.7 at 10,004, 171.5 at
24,012 (175.2 at 20,012); with the graphs of before (the force reading nothing) 19.9 at 24,021, where it started.
"""

import argparse
import time

import ray
from ray.rllib.algorithms.ppo import PPOConfig

from rllib_factored import with_factored_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    config = (PPOConfig().environment("rllib_factored/RDDL-v0",
                                      env_config={"domain": "CartPole_Discrete_gym", "instance": "0"})
              .env_runners(num_env_runners=0, num_envs_per_env_runner=4)
              .training(train_batch_size=2000, minibatch_size=250, num_epochs=10, lr=3e-4)
              .debugging(seed=args.seed))
    algo = with_factored_model(config, fcnet_hiddens=[32, 32], critic="factored").build_algo()
    start = time.perf_counter()
    try:
        for i in range(args.iterations):
            result = algo.train()
            print(f"iteration {i + 1}: {int(result['num_env_steps_sampled_lifetime']):,} steps, mean return "
                  f"{result['env_runners']['episode_return_mean']:.1f} ({time.perf_counter() - start:.0f} s)",
                  flush=True)
    finally:
        algo.stop()
        ray.shutdown()


if __name__ == "__main__":
    main()
