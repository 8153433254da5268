# In the style of RLlib's old tuned_examples/ppo/cartpole-ppo.yaml (before the new API stack).
cartpole-ppo:
    env: CartPole-v1
    run: PPO
    stop:
        episode_reward_mean: 150
        timesteps_total: 100000
    config:
        framework: torch
        gamma: 0.99
        lr: 0.0003
        num_workers: 1
        observation_filter: MeanStdFilter
        num_sgd_iter: 6
        vf_loss_coeff: 0.01
        sgd_minibatch_size: 128
        model:
            fcnet_hiddens: [32]
            fcnet_activation: linear
            vf_share_layers: true
