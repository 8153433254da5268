# Appendix B, Table 9, for "robotics experiments which exclude GAE" (paper Fig. 13/14): Factored PPO on PyBullet
# HalfCheetah, Ant and Humanoid without GAE. Values as in the table, in its own (RLlib 0.8) key names, which
# `rllib train` translates: `use_gae: false` becomes lambda = 1 (the new stack always runs GAE; with lambda 1 it
# is the old no-GAE advantage). Where the table is silent, RLlib's default stands. Each experiment is a Tune
# grid: the factored policy vs the ordinary NN (the same module with a dense graph), 5 seeds each.
halfcheetah-ppo-no-gae:
  run: PPO
  env: rllib_factored/HalfCheetahBullet-v0
  stop: {timesteps_total: 5000000}  # not in the paper's text; override with --stop
  checkpoint_freq: 50
  config: &table9
    gamma: 0.995
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 1000
    train_batch_size: 25000
    lr: 0.0005
    use_gae: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

ant-ppo-no-gae:
  run: PPO
  env: rllib_factored/AntBullet-v0
  stop: {timesteps_total: 5000000}
  checkpoint_freq: 50
  config: *table9

humanoid-ppo-no-gae:
  run: PPO
  env: rllib_factored/HumanoidBullet-v0
  stop: {timesteps_total: 10000000}
  checkpoint_freq: 50
  config: *table9
