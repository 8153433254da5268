# Appendix B gives two hyperparameter sets for Factored PPO on PyBullet Humanoid (paper Fig. 6c): Table 5 and
# Table 7. Both are here, one experiment each, named after their table. Values as in the tables, in their own
# (RLlib 0.8) key names, which `rllib train` translates; where a table is silent, RLlib's default stands.
# Each is a Tune grid: the factored policy vs the ordinary NN (the same module, dense graph), 5 seeds each.
humanoid-ppo-table5:
  run: PPO
  env: rllib_factored/HumanoidBullet-v0
  stop:
    timesteps_total: 10000000     # not in the paper's text; override with --stop
  checkpoint_freq: 50
  config:
    gamma: 0.995
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 1000
    train_batch_size: 25000
    lr: 0.0005
    lambda: 0.95
    clip_param: 0.2
    use_gae: true                 # "GAE True"
    # vf_loss_coeff, grad_clip, entropy_coeff, num_env_runners: RLlib's defaults (the table is silent)
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

humanoid-ppo-table7:
  run: PPO
  env: rllib_factored/HumanoidBullet-v0
  stop:
    timesteps_total: 10000000     # not in the paper's text; override with --stop
  checkpoint_freq: 50
  config:
    gamma: 0.995
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 1024
    train_batch_size: 10000
    lr: 0.0001
    lambda: 0.95
    clip_param: 0.2
    use_gae: true                 # "GAE True"
    clip_actions: true
    normalize_actions: true
    # vf_loss_coeff, grad_clip, entropy_coeff, num_env_runners: RLlib's defaults (the table is silent)
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
