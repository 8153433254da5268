# Appendix B, Table 1: Factored MCTS on Multi-CartPole with 2, 4 and 8 cartpoles (paper Fig. 3a-b). Values as in
# the table; keys are FactoredMCTS's own (rllib_factored/algorithms/factored_mcts.py). Where the table is silent the
# trainer's default stands, and a comment says so. Rollouts differ by size, so each size is its own experiment.
# Each is a Tune grid: the factored transition model vs the ordinary NN (dense graph), 5 seeds each.
mcts-cartpole:
  run: FactoredMCTS
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 20000        # not in the paper's text; override with --stop
  checkpoint_freq: 10
  config:
    env_config:
      num_cartpoles: {grid_search: [2, 4]}
    rollouts: 50                  # "MCTS rollouts 50 (for 2 and 4 replicas)"
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 64
    lr: 0.0005
    search_depth: 2                # the table's "horizon": how deep a rollout searches
    warmup_steps: 100
    fcnet_hiddens: [100, 100]     # "Hidden layers [100, 100]"
    buffer_size: 1000000          # the table's second "Hidden layers" row: the replay buffer size
    # env_steps_per_iteration (200) and updates_per_iteration (200): not in the table, the trainer's defaults
    dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}

mcts-cartpole-8:
  run: FactoredMCTS
  env: rllib_factored/MultiCartPole-v0
  stop:
    timesteps_total: 20000        # not in the paper's text; override with --stop
  checkpoint_freq: 10
  config:
    env_config: {num_cartpoles: 8}
    rollouts: 200                 # "MCTS rollouts 200 (for 8 replicas)"
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 64
    lr: 0.0005
    search_depth: 2                # the table's "horizon": how deep a rollout searches
    warmup_steps: 100
    fcnet_hiddens: [100, 100]
    buffer_size: 1000000
    dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
