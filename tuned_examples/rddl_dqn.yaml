# Beyond the paper: IPPC planning domains (RDDL, through pyRDDLGym), factored DQN against action branching and the
# ordinary NN, with each graph read from the domain's file (rllib_factored/envs/rddl.py). Table 3's DQN values, which
# the paper tuned for BitFlip and Multi-CartPole; nothing here is tuned for these domains.
#
# Instances: SysAdmin and AcademicAdvising at instance 1 (10 computers / 10 courses, one non-default action a step:
# 11 valid joint actions), the same with the limit raised to 5 (this project's own instance files, "1-half": 638
# valid joint actions), and Traffic instance 1 (4 intersections switched at once, no limit: 16 joint actions).
# Factored and branching (dense) take the env's MultiDiscrete action, their greedy and exploration kept to the limit;
# the ordinary NN takes the valid joint actions only.
rddl-dqn:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000        # a pilot's choice (benchmarks/RESULTS.md, "Planning domains (RDDL)")
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "1"}
        - {domain: SysAdmin_MDP_ippc2011, instance: "1-half"}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1"}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1-half"}
        - {domain: Traffic_MDP_ippc2014, instance: "1"}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:           # joint-action rates; each component explores at the rate that matches them
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000     # half the budget
    target_network_update_freq: 10
    rollout_fragment_length: 8    # one update per env step, 8 steps a round
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: {grid_search: [false, true]}   # factored, branching
    seed: {grid_search: [0, 1, 2, 3, 4]}

rddl-dqn-ordinary:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "1", joint_action: true}
        - {domain: SysAdmin_MDP_ippc2011, instance: "1-half", joint_action: true}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1", joint_action: true}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1-half", joint_action: true}
        - {domain: Traffic_MDP_ippc2014, instance: "1", joint_action: true}
      # joint_action: the valid joint actions only (11, 638, 11, 638, 16)
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: true
    seed: {grid_search: [0, 1, 2, 3, 4]}


# A fourth domain: GameOfLife (IPPC 2011) at instance 1 (a 3 x 3 grid, one cell set alive a step: 10 valid joint
# actions). Its policy graph read from the file is dense (every cell reaches every reward through its neighbours),
# so factored is branching here; the run shows it.
rddl-dqn-game-of-life:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000        # as rddl-dqn
  config:
    env_config: {domain: GameOfLife_MDP_ippc2011, instance: "1"}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: {grid_search: [false, true]}   # factored, branching
    seed: {grid_search: [0, 1, 2, 3, 4]}

rddl-dqn-game-of-life-ordinary:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000
  config:
    env_config: {domain: GameOfLife_MDP_ippc2011, instance: "1", joint_action: true}   # the 10 valid joint actions
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: true
    seed: {grid_search: [0, 1, 2, 3, 4]}

# The largest official instance of each domain (instance 10), factored and branching only: SysAdmin 50 computers,
# AcademicAdvising 30 courses (two at once: 466 valid joint actions), Traffic 80 observations (4 intersections),
# GameOfLife a 30-cell grid. The same budget and values as rddl-dqn.
rddl-dqn-large:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000        # as rddl-dqn (benchmarks/RESULTS.md states each trial's wall time)
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "10"}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "10"}
        - {domain: Traffic_MDP_ippc2014, instance: "10"}
        - {domain: GameOfLife_MDP_ippc2011, instance: "10"}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: {grid_search: [false, true]}   # factored, branching
    seed: {grid_search: [0, 1, 2, 3, 4]}

# A fifth domain: Wildfire (IPPC 2014) at instance 1 (a 3 x 3 grid, one cell cut out or put out a step: 19 valid
# joint actions). Three of its cut-out actions (on the TARGET cells, which the CPF masks out) reach no reward: the
# policy graph gives them no parents (a learned constant). The rest of its policy graph is dense (fire spreads to
# every cell within a few steps), so factored is branching here; its sparse graph is the transition graph.
rddl-dqn-wildfire:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000        # as rddl-dqn
  config:
    env_config: {domain: Wildfire_MDP_ippc2014, instance: "1"}
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: {grid_search: [false, true]}   # factored, branching
    seed: {grid_search: [0, 1, 2, 3, 4]}

rddl-dqn-wildfire-ordinary:
  run: FastDQN
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 10000
  config:
    env_config: {domain: Wildfire_MDP_ippc2014, instance: "1", joint_action: true}   # the 19 valid joint actions
    gamma: 0.99
    train_batch_size: 128
    lr: 0.001
    exploration_config:
      initial_epsilon: 0.3
      final_epsilon: 0.05
      epsilon_timesteps: 5000
    target_network_update_freq: 10
    rollout_fragment_length: 8
    training_intensity: 128
    dueling: false
    rl_module: factored
    model_config:
      fcnet_hiddens: [64, 64, 64]
      dense: true
    seed: {grid_search: [0, 1, 2, 3, 4]}
