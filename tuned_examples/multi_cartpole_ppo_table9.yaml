# Appendix B, Table 9 ("the rest of the Factored PPO experiments"): Factored PPO on Multi-CartPole with 2 and 4
# cartpoles (paper Fig. 5b and 8; Fig. 11 without a critic). Fig. 12, with a critic but GAE off, is
# `multi-cartpole-ppo` itself: the table leaves lambda at RLlib's 1, where the advantage with GAE is the one
# without. 8 cartpoles use Table 8: multi_cartpole_ppo.yaml. Values as in the table, in its own (RLlib 0.8) key
# names, which `rllib train` translates; where the table is silent, RLlib's default stands. Each experiment is a
# Tune grid: cartpoles x the factored policy vs the ordinary NN (the same module with a dense graph) x 5 seeds.
multi-cartpole-ppo:
  run: PPO
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 5000000      # not in the paper's text; override with --stop
  config:
    env_config:
      num_cartpoles: {grid_search: [2, 4]}
    gamma: 0.995
    horizon: 1000                 # "Max episode steps 1000" (the env's episode limit)
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 1000
    train_batch_size: 25000
    lr: 0.0005
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

multi-cartpole-ppo-no-critic:     # Fig. 11: the same, without a critic (appendix D)
  run: PPO
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 5000000      # not in the paper's text; override with --stop
  config:
    env_config:
      num_cartpoles: {grid_search: [2, 4]}
    gamma: 0.995
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 1000
    train_batch_size: 25000
    lr: 0.0005
    use_critic: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]
      critic: none
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
