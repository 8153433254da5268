# Beyond the paper: factored PPO against the ordinary NN on IPPC domains (RDDL, through pyRDDLGym), each policy
# graph read from the domain's file (rllib_factored/envs/rddl.py). PowerGen (IPPC 2023) has real-valued actions
# (two generators' production, a Box): continuous control that is cheap here, where the robots are not. Traffic
# (IPPC 2014) switches its 4 intersections at once (no max-nondef-actions limit, which PPO could not keep to).
# Table 9's PPO values, with a smaller batch (not in the table) so that the `local` budget has 20 iterations.
rddl-ppo:
  run: PPO
  env: rllib_factored/RDDL-v0
  stop:
    timesteps_total: 100000       # a pilot's choice (benchmarks/RESULTS.md, "Planning domains (RDDL)")
  config:
    env_config:
      grid_search:
        - {domain: PowerGen_ippc2023, instance: "1"}
        - {domain: Traffic_MDP_ippc2014, instance: "1"}
    gamma: 0.995
    kl_coeff: 1.0
    num_sgd_iter: 20
    sgd_minibatch_size: 500       # not in the table (its 1000 is for batches of 25,000)
    train_batch_size: 5000        # not in the table (25,000): 20 iterations in the budget
    lr: 0.0005
    rl_module: factored
    model_config:
      fcnet_hiddens: [256, 256]   # "Hidden layers"
      dense: {grid_search: [false, true]}
    seed: {grid_search: [0, 1, 2, 3, 4]}
