# Beyond the paper: what the factored Q's gain is made of. Every variant acts on the env's own MultiDiscrete action
# (no joint wrapper), at Table 3's values (bitflip_dqn.yaml, multi_cartpole_dqn.yaml), so that one factor moves at a
# time:
#   the graph       factored masked (dense: false) against branching (dense: true: a Q head per component over the
#                   whole state), both exploring per component;
#   exploration     per_component (each component epsilon-greedy, the whole action as often greedy as joint
#                   epsilon-greedy) against joint (with the joint epsilon, a uniformly random joint action: what
#                   RLlib's epsilon-greedy does on the ordinary NN's joint Discrete action);
#   sharing         mode: shared (one network for every component, the sharing the env's graph declares), its own
#                   experiment below.
# The ordinary NN (one Q per joint action) is bitflip-dqn's and multi-cartpole-dqn's dense trials.
bitflip-dqn-ablation:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 20000        # "Max time steps"
  config:
    env_config:
      n_bits: {grid_search: [8, 16]}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:           # the joint rates: joint exploration takes them as they are, per component at
      initial_epsilon: 0.3        # the rate that matches them
      final_epsilon: 0.05
      epsilon_timesteps: 10000    # not in the table: RLlib's default schedule length
    target_network_update_freq: 10
    rollout_fragment_length: 8    # one update per env step, 8 steps a round (not in the table)
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64] # "Hidden layers"
      dense: {grid_search: [false, true]}
      exploration: {grid_search: [per_component, joint]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

bitflip-dqn-ablation-shared:
  run: FastDQN
  env: rllib_factored/BitFlip-v0
  stop:
    timesteps_total: 20000
  config:
    env_config:
      n_bits: {grid_search: [8, 16]}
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
      mode: shared                # one block for every bit, the sharing BitFlip's graph declares
    seed: {grid_search: [0, 1, 2, 3, 4]}

multi-cartpole-dqn-ablation:
  run: FastDQN
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 20000        # Table 3's "Max time steps"
  config:
    env_config:
      num_cartpoles: {grid_search: [4, 8]}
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
      dense: {grid_search: [false, true]}
      exploration: {grid_search: [per_component, joint]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

multi-cartpole-dqn-ablation-shared:
  run: FastDQN
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 20000
  config:
    env_config:
      num_cartpoles: {grid_search: [4, 8]}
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
      mode: shared                # one block for every cartpole, as the graph declares
    seed: {grid_search: [0, 1, 2, 3, 4]}
