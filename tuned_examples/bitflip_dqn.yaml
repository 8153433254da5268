# Appendix B, Table 3: Factored DQN on BitFlip with 2, 4 and 8 bits (paper Fig. 4a, 7a-c). Values as in the
# table, in its own (RLlib 0.8) key names, which `rllib train` translates; where the table is silent, RLlib's
# default stands. FastDQN is RLlib's DQN with a flat transition replay (rllib_factored/algorithms/fast_dqn.py).
# A Tune grid: bits x the factored Q (sum over bits) vs the ordinary NN (one Q per joint action) x 5 seeds.
bitflip-dqn:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 20000        # "Max time steps"
  config:
    env_config:
      n_bits: {grid_search: [2, 4, 8]}
      joint_action: true          # RLlib's DQN takes one Discrete(2^n) action
    gamma: 0.99
    # "Horizon 3n": BitFlip truncates itself after 3n steps
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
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
