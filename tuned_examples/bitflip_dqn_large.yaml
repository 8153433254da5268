# Beyond the paper: factored DQN on BitFlip with 16, 32 and 64 bits (benchmarks/studies/large_actions.py reports it).
# The env's own MultiDiscrete([2] * n) action, no joint_action wrapper: no joint action is ever enumerated
# (2^64 could not be), a step costs O(n) (rllib_factored/algorithms/learners.py). Appendix B, Table 3's values where it has
# them; what it does not give is marked. The ordinary NN cannot be built past 2^16 joint actions: its contrast
# is the second experiment, at 8, 12 and 16 bits on the joint action.
bitflip-dqn-large:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 50000        # not in the table (its 20,000 steps are for 2-8 bits)
  config:
    env_config:
      n_bits: {grid_search: [16, 32, 64]}
    gamma: 0.99
    # "Horizon 3n": BitFlip truncates itself after 3n steps
    train_batch_size: 128
    # Table 3's rate. At 16-64 bits its Q diverges at times (the return collapses for thousands of steps); at
    # 16 and 32 bits 0.0001 does not: benchmarks/RESULTS.md, "Beyond the paper: large joint actions"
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
      mode: shared                # not in the table: one block for every bit, the sharing BitFlip's graph declares
    seed: {grid_search: [0, 1, 2, 3, 4]}

bitflip-dqn-large-ordinary:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 50000        # not in the table, as above
  config:
    env_config:
      n_bits: {grid_search: [8, 12, 16]}   # 16 bits: 65,536 Q outputs, the most this builds
      joint_action: true          # the ordinary NN has one Q value per joint action
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 10000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: true
    seed: {grid_search: [0, 1, 2, 3, 4]}

# Multi-CartPole with 16 cartpoles (2^16 joint actions), Table 3's Multi-CartPole values, on the MultiDiscrete
# action. The ordinary NN is not run: over 16 cartpoles it would need 65,536 Q outputs of 64 inputs each and is
# refused past that; the factored Q has 32.
multi-cartpole-16-dqn:
  run: FastDQN
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 100000       # not in the table (its 20,000 steps are for 2-8 cartpoles)
  config:
    env_config:
      num_cartpoles: 16
    gamma: 0.99
    horizon: 200
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.2
      epsilon_timesteps: 10000    # not in the table: RLlib's default schedule length
    target_network_update_freq: 10
    rollout_fragment_length: 8    # one update per env step, 8 steps a round (not in the table)
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64] # "Hidden layers"
      mode: shared                # not in the table: one block for every cartpole, as the graph declares
    seed: {grid_search: [0, 1, 2, 3, 4]}

# The action-branching baseline beside bitflip-dqn-large and multi-cartpole-16-dqn: the same values, `dense: true`
# on the MultiDiscrete action (a Q head per component, each over the whole state).
bitflip-dqn-large-branching:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 50000        # not in the table, as bitflip-dqn-large
  config:
    env_config:
      n_bits: {grid_search: [16, 32, 64]}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 10000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: true
    seed: {grid_search: [0, 1, 2, 3, 4]}

multi-cartpole-16-dqn-branching:
  run: FastDQN
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 100000       # not in the table, as multi-cartpole-16-dqn
  config:
    env_config:
      num_cartpoles: 16
    gamma: 0.99
    horizon: 200
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.2
      epsilon_timesteps: 10000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: true
    seed: {grid_search: [0, 1, 2, 3, 4]}
