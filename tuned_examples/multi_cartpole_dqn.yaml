# Appendix B, Table 3: Factored DQN on Multi-CartPole with 2, 4 and 8 cartpoles (paper Fig. 4b-c, 7d-f). Values
# as in the table, in its own (RLlib 0.8) key names, which `rllib train` translates; where the table is silent,
# RLlib's default stands. FastDQN is RLlib's DQN with a flat transition replay (rllib_factored/algorithms/fast_dqn.py).
# A Tune grid: cartpoles x the factored Q (sum over cartpoles) vs the ordinary NN (one Q per joint action) x 5 seeds.
multi-cartpole-dqn:
  run: FastDQN
  env: rllib_factored/MultiCartPole-v0
  stop:
    # Table 3 says "Max time steps 20000"; section 8.2 and Fig. 4 run Multi-CartPole for 1 million steps.
    timesteps_total: 1000000
  config:
    env_config:
      num_cartpoles: {grid_search: [2, 4, 8]}
      joint_action: true          # RLlib's DQN takes one Discrete(2^d) action
    gamma: 0.99
    horizon: 200
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.2
      epsilon_timesteps: 10000    # not in the table: RLlib's default schedule length
    target_network_update_freq: 10
    # One update of train_batch_size per env step, 8 steps sampled per round (not in the table).
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false                # an additive Q has no separate value stream
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64] # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
