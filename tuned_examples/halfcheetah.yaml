# Appendix B, Table 4: Factored PPO on PyBullet HalfCheetah (paper Fig. 6a). Values as in the table, in its own
# (RLlib 0.8) key names, which `rllib train` translates. Where the table is silent, RLlib's default stands.
# A Tune grid: the factored policy vs the ordinary NN (the same module with a dense graph), 5 seeds each.
halfcheetah-ppo:
  run: PPO
  env: rllib_factored/HalfCheetahBullet-v0
  stop:
    timesteps_total: 5000000      # not in the paper's text; override with --stop
  checkpoint_freq: 50
  config:
    gamma: 0.99
    horizon: 1000
    kl_coeff: 1.0
    num_sgd_iter: 32
    sgd_minibatch_size: 1024
    train_batch_size: 16384
    lr: 0.0003
    use_gae: true                 # "GAE True"
    vf_loss_coeff: 0.5
    grad_clip: 0.5
    clip_param: 0.2
    # lambda, entropy_coeff, vf_clip_param, num_env_runners: RLlib's defaults (the table is silent)
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
