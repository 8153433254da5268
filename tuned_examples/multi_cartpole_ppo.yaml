# Appendix B, Table 8: Factored PPO on Multi-CartPole with 8 cartpoles (paper Fig. 5c; Fig. 11c without a
# critic). Fig. 12c, with a critic but GAE off, is `multi-cartpole-8-ppo` itself: the table leaves lambda at
# RLlib's 1, where the advantage with GAE is the one without. Values as in the table, in its own (RLlib 0.8) key
# names, which `rllib train` translates; where the table is silent, RLlib's default stands. Each experiment is a
# Tune grid: the factored policy vs the ordinary NN (the same module with a dense graph), 5 seeds each.
multi-cartpole-8-ppo:
  run: PPO
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 5000000      # not in the paper's text; override with --stop
  config:
    env_config: {num_cartpoles: 8}
    gamma: 0.995
    horizon: 1000                 # "Max episode steps 1000" (the env's episode limit)
    kl_coeff: 1.0
    num_sgd_iter: 5
    sgd_minibatch_size: 1000
    train_batch_size: 25000
    lr: 0.0005
    use_gae: true                 # "GAE True"
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

multi-cartpole-8-ppo-no-critic:   # Fig. 11c: the same, without a critic (appendix D)
  run: PPO
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 5000000      # not in the paper's text; override with --stop
  config:
    env_config: {num_cartpoles: 8}
    gamma: 0.995
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 5
    sgd_minibatch_size: 1000
    train_batch_size: 25000
    lr: 0.0005
    use_critic: false
    use_gae: false                # without a critic there is no value for GAE
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]
      critic: none
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
