# Appendix B, Table 3: Factored DQN on BitFlip with 2, 4 and 8 bits (paper Fig. 4a, 7a-c). Values as in the
# table, in its own (RLlib 0.8) key names, which `rllib train` translates; where the table is silent, RLlib's
# default stands. FastDQN is RLlib's DQN with a flat transition replay (rllib_factored/fast_dqn.py).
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

# Beyond the paper: the action-branching baseline (Tavakoli et al. 2018; DecQN) at Table 3's values. The env's own
# MultiDiscrete action and `dense: true`: one trunk over the whole state, a Q head per bit, Q = sum_k Q_k(s, a_k),
# trained with the factored Q's per-component greedy, max and epsilon. Against bitflip-dqn it answers how much of
# the factored Q's gain over the ordinary NN is the decomposition and how much the graph.
bitflip-dqn-branching:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 20000        # "Max time steps"
  config:
    env_config:
      n_bits: {grid_search: [2, 4, 8]}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:           # joint-action rates; each bit explores at the rate that matches them
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 10000    # not in the table: RLlib's default schedule length
    target_network_update_freq: 10
    rollout_fragment_length: 8    # one update per env step, 8 steps a round (not in the table)
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64] # "Hidden layers"
      dense: true                 # on the MultiDiscrete action: branching
    seed: {grid_search: [0, 1, 2, 3, 4]}
