# Beyond the paper: the action-branching baseline beside the DQN tuned examples (bitflip_dqn.yaml,
# multi_cartpole_dqn.yaml), at Table 3's values; its own file, so that those files run the paper's grids alone.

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

# Beyond the paper: the action-branching baseline (Tavakoli et al. 2018; DecQN) at Table 3's values. The env's own
# MultiDiscrete action and `dense: true`: one trunk over the whole state, a Q head per cartpole,
# Q = sum_k Q_k(s, a_k), trained with the factored Q's per-component greedy, max and epsilon.
multi-cartpole-dqn-branching:
  run: FastDQN
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 1000000      # as multi-cartpole-dqn; the local preset runs Table 3's 20,000
  config:
    env_config:
      num_cartpoles: {grid_search: [2, 4, 8]}
    gamma: 0.99
    horizon: 200
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.2
      epsilon_timesteps: 10000    # not in the table: RLlib's default schedule length
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64] # "Hidden layers"
      dense: true                 # on the MultiDiscrete action: branching
    seed: {grid_search: [0, 1, 2, 3, 4]}
