# Appendix B, Table 2: Factored MCTS on the simplified Taxi (paper Fig. 3c: passenger aboard, near the goal).
# Values as in the table; keys are FactoredMCTS's own (rllib_factored/algorithms/factored_mcts.py). Where the table is
# silent the trainer's default stands, and a comment says so. A Tune grid: the factored transition model vs the
# ordinary NN (dense graph), 5 seeds each.
mcts-taxi:
  run: FactoredMCTS
  env: rllib_factored/SimpleTaxi-v0
  stop:
    timesteps_total: 50000        # not in the paper's text; override with --stop
  checkpoint_freq: 10
  config:
    env_config: {max_distance: 3} # "within a certain distance of its destination": the distance is not given
    rollouts: 200
    gamma: 0.9
    ucb_constant: 6.4
    batch_size: 16
    lr: 0.0005
    search_depth: 5                # the table's "horizon": how deep a rollout searches
    warmup_steps: 10000
    fcnet_hiddens: [100, 100]     # "Hidden layers [100, 100]"
    buffer_size: 1000000          # the table's second "Hidden layers" row: the replay buffer size
    # env_steps_per_iteration (200) and updates_per_iteration (200): not in the table, the trainer's defaults
    dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
