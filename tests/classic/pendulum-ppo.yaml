# In the style of RLlib's old tuned_examples/ppo/pendulum-ppo.yaml.
pendulum-ppo:
    env: Pendulum-v1
    run: PPO
    stop:
        episode_reward_mean: -400
        timesteps_total: 400000
    config:
        framework: torch
        train_batch_size: 512
        vf_clip_param: 10.0
        num_workers: 0
        num_envs_per_worker: 20
        lambda: 0.1
        gamma: 0.95
        lr: 0.0003
        sgd_minibatch_size: 64
        num_sgd_iter: 6
        observation_filter: MeanStdFilter
        model:
            fcnet_activation: relu
