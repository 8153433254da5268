# In the style of RLlib's old tuned_examples/dqn/cartpole-dqn.yaml.
cartpole-dqn:
    env: CartPole-v1
    run: DQN
    stop:
        episode_reward_mean: 150
        timesteps_total: 100000
    config:
        framework: torch
        model:
            fcnet_hiddens: [64]
            fcnet_activation: linear
        n_step: 3
        gamma: 0.99
        num_workers: 0
        learning_starts: 500
        buffer_size: 50000
        exploration_config:
            type: EpsilonGreedy
            initial_epsilon: 1.0
            final_epsilon: 0.02
            epsilon_timesteps: 10000
