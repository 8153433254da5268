# Appendix B, Table 9 ("the rest of the Factored PPO experiments"): Factored PPO on BitFlip with 2, 4 and 8 bits
# (paper Fig. 5a and 8; Fig. 9 without a critic). Fig. 10, with a critic but GAE off, is `bitflip-ppo` itself:
# the table leaves lambda at RLlib's 1, where the advantage with GAE is the one without. Values as in the table,
# in its own (RLlib 0.8) key names, which `rllib train` translates; where the table is silent, RLlib's default
# stands. Each experiment is a Tune grid: bits x the factored policy vs the ordinary NN (the same module with a
# dense graph) x 5 seeds.
bitflip-ppo:
  run: PPO
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 2000000      # not in the paper's text; override with --stop
  config:
    env_config:
      n_bits: {grid_search: [2, 4, 8]}
    gamma: 0.995
    horizon: 1000                 # "horizon 1000", "Max episode steps 1000"; BitFlip itself truncates at 3n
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

bitflip-ppo-no-critic:            # Fig. 9: the same, without a critic (appendix D)
  run: PPO
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 2000000      # not in the paper's text; override with --stop
  config:
    env_config:
      n_bits: {grid_search: [2, 4, 8]}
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
