# Beyond the paper: Factored MCTS on the IPPC planning domains (RDDL), the paper's first arm on real factored
# problems. One UCT search, three models behind it: the Factored NN on the transition graph read from the domain's
# file, the ordinary NN (the same class with the graph dense), and the true model (pyRDDLGym's simulator stepped
# from each node's state, no learning): the ceiling of these search settings.
#
# The search settings were chosen on the true model (benchmarks/studies/rddl_search_settings.py, 5 episodes a
# setting): Table 1's 50 rollouts, depth 2, gamma 0.9 and UCB constant 6.4, and a value at each leaf from 5 random
# joint actions, without which GameOfLife-1 is no better than random (69.2 against 151.4; SysAdmin-1 278.0 and
# 306.9). The learned models search with the same settings. IPPC episodes are 40 steps, undiscounted; the search's
# own gamma (0.9) and depth (2 + 5 random steps) only rank the actions. The reported return is the mean of the last
# 10 episodes (400 steps), so that a budget's return is the search's, not the warmup's.
rddl-mcts:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 5000         # this machine's budget (benchmarks/RESULTS.md, "Planning with a learned model")
  checkpoint_freq: 5
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "1"}
        - {domain: GameOfLife_MDP_ippc2011, instance: "1"}
        - {domain: Traffic_MDP_ippc2014, instance: "1"}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1"}
        - {domain: Elevators_MDP_ippc2011, instance: "1"}
        - {domain: Wildfire_MDP_ippc2014, instance: "1"}
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 64
    lr: 0.0005
    warmup_steps: 100
    fcnet_hiddens: [100, 100]
    env_steps_per_iteration: 200
    updates_per_iteration: 100
    metrics_num_episodes_for_smoothing: 10
    dense: {grid_search: [false, true]}   # factored, ordinary
    seed: {grid_search: [0, 1, 2]}

rddl-mcts-true:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 200          # 5 episodes: the true model does not learn, so more steps only narrow the mean
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "1"}
        - {domain: GameOfLife_MDP_ippc2011, instance: "1"}
        - {domain: Traffic_MDP_ippc2014, instance: "1"}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1"}
        - {domain: Elevators_MDP_ippc2011, instance: "1"}
        - {domain: Wildfire_MDP_ippc2014, instance: "1"}
    model: simulator             # the true model: the env's own simulate
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    env_steps_per_iteration: 40
    metrics_num_episodes_for_smoothing: 10
    seed: {grid_search: [0, 1]}   # Traffic-1's search takes 3.6 s a step with the simulator (1.6 ms a step)

# The true model again, each visit drawing its outcome anew (open-loop UCT, rllib_factored/algorithms/uct.py
# search_drawn): rddl-mcts-true keeps each child's first draw, so its revisits rank an action by one draw, and the
# ceiling it gives is low where the dynamics are noisy. The same search settings otherwise.
rddl-mcts-true-drawn:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 200
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "1"}
        - {domain: GameOfLife_MDP_ippc2011, instance: "1"}
        - {domain: Traffic_MDP_ippc2014, instance: "1"}
        - {domain: AcademicAdvising_MDP_ippc2014, instance: "1"}
        - {domain: Elevators_MDP_ippc2011, instance: "1"}
        - {domain: Wildfire_MDP_ippc2014, instance: "1"}
    model: simulator
    draw_each_visit: true
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    env_steps_per_iteration: 40
    metrics_num_episodes_for_smoothing: 10
    seed: {grid_search: [0, 1]}

# The two learned models at four times the budget, on the two domains where issue 52 asks whether the learned model
# reaches 0.8 of the true-model search: the same search and learning as rddl-mcts, 3 seeds (a factored trial of
# 20,000 steps is about 13 minutes here).
rddl-mcts-20k:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 20000
  checkpoint_freq: 5
  config:
    env_config:
      grid_search:
        - {domain: SysAdmin_MDP_ippc2011, instance: "1"}
        - {domain: GameOfLife_MDP_ippc2011, instance: "1"}
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 64
    lr: 0.0005
    warmup_steps: 100
    fcnet_hiddens: [100, 100]
    env_steps_per_iteration: 200
    updates_per_iteration: 100
    metrics_num_episodes_for_smoothing: 10
    dense: {grid_search: [false, true]}   # factored, ordinary
    seed: {grid_search: [0, 1, 2]}

# A larger instance: SysAdmin-10 (50 computers, 51 valid joint actions), the same search and learning as rddl-mcts.
rddl-mcts-large:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 5000
  checkpoint_freq: 5
  config:
    env_config: {domain: SysAdmin_MDP_ippc2011, instance: "10"}
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 64
    lr: 0.0005
    warmup_steps: 100
    fcnet_hiddens: [100, 100]
    env_steps_per_iteration: 200
    updates_per_iteration: 100
    metrics_num_episodes_for_smoothing: 10
    dense: {grid_search: [false, true]}   # factored, ordinary
    seed: {grid_search: [0, 1, 2]}

rddl-mcts-true-large:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 200
  config:
    env_config: {domain: SysAdmin_MDP_ippc2011, instance: "10"}
    model: simulator
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    env_steps_per_iteration: 40
    metrics_num_episodes_for_smoothing: 10
    seed: {grid_search: [0, 1]}

# GameOfLife-10 (30 cells, at most one set alive a step: 31 valid joint actions), the same search and learning as
# rddl-mcts. 50 rollouts leave 19 after the first wave, too few to visit each child of a first-level node, so its
# leaves are valued as rollouts reach them, not all 31 at once (rllib_factored/algorithms/uct.py).
rddl-mcts-gol10:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 5000
  checkpoint_freq: 5
  config:
    env_config: {domain: GameOfLife_MDP_ippc2011, instance: "10"}
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 64
    lr: 0.0005
    warmup_steps: 100
    fcnet_hiddens: [100, 100]
    env_steps_per_iteration: 200
    updates_per_iteration: 100
    metrics_num_episodes_for_smoothing: 10
    dense: {grid_search: [false, true]}   # factored, ordinary
    seed: {grid_search: [0, 1, 2]}

rddl-mcts-true-gol10:
  run: FactoredMCTS
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 200
  config:
    env_config: {domain: GameOfLife_MDP_ippc2011, instance: "10"}
    model: simulator
    rollouts: 50
    search_depth: 2
    leaf_steps: 5
    gamma: 0.9
    ucb_constant: 6.4
    env_steps_per_iteration: 40
    metrics_num_episodes_for_smoothing: 10
    seed: {grid_search: [0, 1]}
