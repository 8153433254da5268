# Appendix B, Table 6: Factored PPO on PyBullet Ant (paper Fig. 6b). Values as in the table, in its own (RLlib 0.8)
# key names, which `rllib train` translates. Where the table is silent, RLlib's default stands.
# A Tune grid: the factored policy vs the ordinary NN (the same module with a dense graph), 5 seeds each.
ant-ppo:
  run: PPO
  env: rllib_factored/AntBullet-v0
  stop:
    timesteps_total: 5000000      # not in the paper's text; override with --stop
  checkpoint_freq: 50
  config:
    gamma: 0.995
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 8192
    train_batch_size: 40000
    lr: 0.0001
    clip_param: 0.2
    use_gae: true                 # "GAE True"
    observation_filter: MeanStdFilter
    # lambda, vf_loss_coeff, grad_clip, entropy_coeff, num_env_runners: RLlib's defaults (the table is silent)
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
