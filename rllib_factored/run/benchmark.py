"""The paper's experiments as Tune sweeps, at a budget preset, on this machine or an existing Ray cluster.

    rllib benchmark SUITE|EXPERIMENT [--preset smoke|local|long|paper] [--sizes N ...] [--storage-path DIR]
                                     [--address ADDR] [--resume]


Every experiment is a tuned example (tuned_examples/, one source of truth for hyperparameters), narrowed to the
figure's env sizes; a preset only changes the budget and the number of seeds:

  smoke   minutes: 2 seeds, a few hundred env steps, the smallest env size; checks that a suite runs end to end
  local   this 2-core machine: 5 seeds at the budgets below (DQN: Table 3's 20,000 steps; the dqn-large suite,
          beyond the paper: its tuned example's 50,000 / 100,000), PPO sampling from 8 envs on the learner's process
  long    local, with PPO at 1,000,000 env steps per trial: the budget that decides Fig. 5a-c
  paper   the tuned examples' own budgets and 5 seeds, meant for a cluster (--address or RAY_ADDRESS)

``--sizes`` narrows the env sizes of the figures that have several (``--sizes 8``: the 8-bit / 8-cartpole
panels). Results go to ``<storage-path>/<experiment>-<preset>``, or ``<experiment>-<sizes>-<preset>`` when
narrowed (``ppo-bitflip-8-local``); ``rllib_factored.results.analysis`` reads them back. ``--resume`` goes on with an
interrupted run of the same command (Ctrl-C, a lost node, a session's end): finished trials and experiments
stay, the interrupted one goes on (a ``long`` trial from its last checkpoint, taken every 5 iterations;
``--checkpoint-freq N``: every N), those not started yet start.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from rllib_factored.run.experiment import load_file

#: The tuned examples, installed with the package as ``rllib_factored.tuned_examples`` (the repo's tuned_examples/).
EXAMPLES = Path(str(files("rllib_factored.tuned_examples")))

# figure -> (tuned-example file, experiment, the env sizes the figure shows, env size key)
# The paper's GAE-off "Critic" runs (Fig. 10, 12) are ppo-bitflip and ppo-multi-cartpole(-8) themselves: at Tables
# 8 and 9's lambda (unset, so 1) the advantage with GAE is the one without (tests/test_suite.py).
EXPERIMENTS = {
    "mcts-cartpole": ("mcts_cartpole.yaml", "mcts-cartpole", [4], "num_cartpoles"),          # Fig. 3a
    "mcts-cartpole-8": ("mcts_cartpole.yaml", "mcts-cartpole-8", [8], "num_cartpoles"),      # Fig. 3b
    "mcts-taxi": ("mcts_taxi.yaml", "mcts-taxi", None, None),                                 # Fig. 3c
    "dqn-bitflip": ("bitflip_dqn.yaml", "bitflip-dqn", [2, 4, 8], "n_bits"),                  # Fig. 4a, 7a-c
    "dqn-multi-cartpole": ("multi_cartpole_dqn.yaml", "multi-cartpole-dqn", [2, 4, 8], "num_cartpoles"),  # 4b-c, 7d-f
    "ppo-bitflip": ("bitflip_ppo.yaml", "bitflip-ppo", [2, 4, 8], "n_bits"),                  # Fig. 5a, 8, 10
    "ppo-bitflip-no-critic": ("bitflip_ppo.yaml", "bitflip-ppo-no-critic", [2, 4, 8], "n_bits"),  # Fig. 9
    "ppo-multi-cartpole": ("multi_cartpole_ppo_table9.yaml", "multi-cartpole-ppo", [2, 4], "num_cartpoles"),  # 5b, 8, 12a-b
    "ppo-multi-cartpole-no-critic": ("multi_cartpole_ppo_table9.yaml", "multi-cartpole-ppo-no-critic", [2, 4],
                                     "num_cartpoles"),                                        # Fig. 11a-b
    "ppo-multi-cartpole-8": ("multi_cartpole_ppo.yaml", "multi-cartpole-8-ppo", None, None),  # 5c, 12c
    "ppo-multi-cartpole-8-no-critic": ("multi_cartpole_ppo.yaml", "multi-cartpole-8-ppo-no-critic", None, None),
    "ppo-halfcheetah": ("halfcheetah.yaml", "halfcheetah-ppo", None, None),                   # Fig. 6a
    # Fig. 6a decided: the same trials to 1,000,000 steps, 3 seeds (issue 53 §7: hours a trial here, across sessions)
    "ppo-halfcheetah-1m": ("halfcheetah.yaml", "halfcheetah-ppo", None, None),
    "ppo-ant": ("ant.yaml", "ant-ppo", None, None),                                           # Fig. 6b
    "ppo-humanoid": ("humanoid.yaml", "humanoid-ppo-table5", None, None),                     # Fig. 6c
    # beyond the paper: factored DQN on MultiDiscrete actions too large to enumerate (benchmarks/studies/large_actions.py)
    "dqn-bitflip-large": ("bitflip_dqn_large.yaml", "bitflip-dqn-large", [16, 32, 64], "n_bits"),
    "dqn-bitflip-large-ordinary": ("bitflip_dqn_large.yaml", "bitflip-dqn-large-ordinary", [8, 12, 16], "n_bits"),
    "dqn-multi-cartpole-16": ("bitflip_dqn_large.yaml", "multi-cartpole-16-dqn", None, None),
    # the action-branching baseline beside the DQN suites (a Q head per component over the whole state)
    "dqn-bitflip-branching": ("dqn_branching.yaml", "bitflip-dqn-branching", [2, 4, 8], "n_bits"),
    "dqn-multi-cartpole-branching": ("dqn_branching.yaml", "multi-cartpole-dqn-branching", [2, 4, 8],
                                     "num_cartpoles"),
    "dqn-bitflip-large-branching": ("bitflip_dqn_large.yaml", "bitflip-dqn-large-branching", [16, 32, 64], "n_bits"),
    "dqn-multi-cartpole-16-branching": ("bitflip_dqn_large.yaml", "multi-cartpole-16-dqn-branching", None, None),
    # what the factored Q's gain is made of: the graph, exploration and sharing, one at a time, on the env's action
    "dqn-bitflip-ablation": ("dqn_ablation.yaml", "bitflip-dqn-ablation", [8, 16], "n_bits"),
    "dqn-bitflip-ablation-shared": ("dqn_ablation.yaml", "bitflip-dqn-ablation-shared", [8, 16], "n_bits"),
    "dqn-multi-cartpole-ablation": ("dqn_ablation.yaml", "multi-cartpole-dqn-ablation", [4, 8], "num_cartpoles"),
    "dqn-multi-cartpole-ablation-shared": ("dqn_ablation.yaml", "multi-cartpole-dqn-ablation-shared", [4, 8],
                                           "num_cartpoles"),
    # beyond the paper: IPPC planning domains (RDDL), graphs read from the files
    "rddl-dqn": ("rddl_dqn.yaml", "rddl-dqn", None, None),
    "rddl-dqn-ordinary": ("rddl_dqn.yaml", "rddl-dqn-ordinary", None, None),
    "rddl-dqn-game-of-life": ("rddl_dqn.yaml", "rddl-dqn-game-of-life", None, None),
    "rddl-dqn-game-of-life-ordinary": ("rddl_dqn.yaml", "rddl-dqn-game-of-life-ordinary", None, None),
    "rddl-dqn-large": ("rddl_dqn.yaml", "rddl-dqn-large", None, None),
    "rddl-dqn-wildfire": ("rddl_dqn.yaml", "rddl-dqn-wildfire", None, None),
    "rddl-dqn-wildfire-ordinary": ("rddl_dqn.yaml", "rddl-dqn-wildfire-ordinary", None, None),
    "rddl-ppo": ("rddl_ppo.yaml", "rddl-ppo", None, None),
    # beyond the paper: Factored MCTS on the RDDL domains, learned (factored, ordinary) and true model
    "rddl-mcts": ("rddl_mcts.yaml", "rddl-mcts", None, None),
    "rddl-mcts-true": ("rddl_mcts.yaml", "rddl-mcts-true", None, None),
    "rddl-mcts-true-drawn": ("rddl_mcts.yaml", "rddl-mcts-true-drawn", None, None),
    "rddl-mcts-20k": ("rddl_mcts.yaml", "rddl-mcts-20k", None, None),
    "rddl-mcts-large": ("rddl_mcts.yaml", "rddl-mcts-large", None, None),
    "rddl-mcts-true-large": ("rddl_mcts.yaml", "rddl-mcts-true-large", None, None),
    "rddl-mcts-gol10": ("rddl_mcts.yaml", "rddl-mcts-gol10", None, None),
    "rddl-mcts-true-gol10": ("rddl_mcts.yaml", "rddl-mcts-true-gol10", None, None),
    # beyond the paper: `graph: discover`, the figure's experiment at one size with the graph found in the trial
    "discover-dqn-bitflip-8": ("bitflip_dqn.yaml", "bitflip-dqn", [8], "n_bits"),
    "discover-ppo-multi-cartpole-4": ("multi_cartpole_ppo_table9.yaml", "multi-cartpole-ppo", [4], "num_cartpoles"),
    "discover-mcts-cartpole-4": ("mcts_cartpole.yaml", "mcts-cartpole", [4], "num_cartpoles"),
    "discover-dqn-multi-cartpole-8": ("multi_cartpole_dqn.yaml", "multi-cartpole-dqn", [8], "num_cartpoles"),
    "hand-mcts-cartpole-4": ("mcts_cartpole.yaml", "mcts-cartpole", [4], "num_cartpoles"),
}
# the discover experiments' random transitions (counted in the budget: at equal env steps a hand-written graph
# trains on them), from the recovery benchmark (benchmarks/RESULTS.md, "Graphs from data"): BitFlip-8's every
# edge at 1,000; Multi-CartPole-4's at 5,000, for PPO one Table 9 batch, 25,000 (the same edges at 20,000), so that
# the discovery takes the first iteration's place and the trial stops at 200,000 env steps as the hand-written
# graph's does (5,000 stopped it at 205,000: discover_in_run.budget_overshoot); a fifth of MCTS's 5,000-step budget
# at 1,000; the default elsewhere
DISCOVER_STEPS = {"discover-dqn-bitflip-8": 1000, "discover-ppo-multi-cartpole-4": 25_000,
                  "discover-mcts-cartpole-4": 1000, "discover-dqn-multi-cartpole-8": 5000}
# the hand-written graph's twin of a discover experiment, run in the discover suite at the same code, where the
# figure's own run at that budget is not at it (MCTS: mcts-cartpole's local run predates the search in waves)
HAND_WRITTEN = ["hand-mcts-cartpole-4"]  # discover-mcts-cartpole-4's
SUITES = {
    "mcts": ["mcts-cartpole", "mcts-cartpole-8", "mcts-taxi"],
    "dqn": ["dqn-bitflip", "dqn-multi-cartpole"],
    "ppo-discrete": ["ppo-bitflip", "ppo-bitflip-no-critic", "ppo-multi-cartpole", "ppo-multi-cartpole-no-critic",
                     "ppo-multi-cartpole-8", "ppo-multi-cartpole-8-no-critic"],
    "ppo-robots": ["ppo-halfcheetah", "ppo-ant", "ppo-humanoid"],
    "dqn-large": ["dqn-bitflip-large", "dqn-bitflip-large-ordinary", "dqn-multi-cartpole-16"],
    "rddl": ["rddl-dqn", "rddl-dqn-ordinary", "rddl-dqn-game-of-life", "rddl-dqn-game-of-life-ordinary",
             "rddl-dqn-large", "rddl-dqn-wildfire", "rddl-dqn-wildfire-ordinary", "rddl-ppo"],
    "dqn-branching": ["dqn-bitflip-branching", "dqn-multi-cartpole-branching", "dqn-bitflip-large-branching",
                      "dqn-multi-cartpole-16-branching"],
    "discover": [*DISCOVER_STEPS, *HAND_WRITTEN],
    "rddl-planning": ["rddl-mcts", "rddl-mcts-true", "rddl-mcts-true-drawn", "rddl-mcts-20k", "rddl-mcts-large", "rddl-mcts-true-large",
                      "rddl-mcts-gol10", "rddl-mcts-true-gol10"],
    "dqn-ablation": ["dqn-bitflip-ablation", "dqn-bitflip-ablation-shared", "dqn-multi-cartpole-ablation",
                     "dqn-multi-cartpole-ablation-shared"],
}
SUITES["discrete"] = SUITES["mcts"] + SUITES["dqn"] + SUITES["ppo-discrete"]
SUITES["all"] = SUITES["discrete"] + SUITES["ppo-robots"]
# preset -> (env steps per trial by algorithm, or by experiment where it differs; seeds); None keeps the tuned
# example's budget. Local: Taxi acts randomly for Table 2's 10,000 warmup steps before it searches.
PRESETS = {
    "smoke": ({"FactoredMCTS": 200, "FastDQN": 400, "PPO": 400}, 2),
    "local": ({"FactoredMCTS": 5000, "FastDQN": 20000, "PPO": 200000, "mcts-taxi": 15000, "mcts-cartpole-8": 800,
               "dqn-bitflip-large": None, "dqn-bitflip-large-ordinary": None, "dqn-multi-cartpole-16": None,
               "dqn-bitflip-large-branching": None, "dqn-multi-cartpole-16-branching": None, "ppo-halfcheetah-1m": 1_000_000,
               **dict.fromkeys(SUITES["rddl"] + SUITES["rddl-planning"])}, 5),
    "paper": (None, 5),
}
# local, but PPO long enough to decide Fig. 5a-c, and Factored MCTS at ten times the local budget (the search in
# waves is 12-27x faster than the search of the local budgets: benchmarks/RESULTS-mcts-search.md)
PRESETS["long"] = ({**PRESETS["local"][0], "PPO": 1_000_000, "FactoredMCTS": 50_000, "mcts-cartpole-8": 8_000}, 5)
# experiments with fewer seeds than a preset's (local, long): the true model's searches 3, as issue 52 asks (no
# learning: a seed is only the simulator's draws); the learned models at 20,000 steps 3, as it allows where its grid does
# not fit (12 trials of 20,000 steps took about two hours here; benchmarks/RESULTS.md, "Planning with a learned model
# on RDDL domains"); HalfCheetah to 1,000,000 steps 3, 1.1-2.3 h a trial
FEWER_SEEDS = {"rddl-mcts-true": 3, "rddl-mcts-20k": 3, "rddl-mcts-true-large": 3, "rddl-mcts-true-gol10": 3,
               "rddl-mcts-true-drawn": 3, "ppo-halfcheetah-1m": 3}
# preset, or experiment where it differs -> checkpoint every this many iterations (the latest two kept), so that
# --resume goes on with a cut-off trial from its last checkpoint instead of from its first iteration: a long PPO
# trial is up to an hour here, a HalfCheetah iteration 1.5-3 minutes
CHECKPOINT_EVERY = {"long": 5, "ppo-halfcheetah-1m": 2}
# a 2-core machine runs PPO on the learner's process (RLlib's default asks 2 more CPUs per trial)
LOCAL_CONFIG = {"FactoredMCTS": {}, "FastDQN": {}, "PPO": {"num_env_runners": 0, "num_envs_per_env_runner": 8}}
# smoke runs also shrink the per-iteration work so that each trial finishes in seconds
SMOKE_CONFIG = {
    "FactoredMCTS": {"env_steps_per_iteration": 100, "updates_per_iteration": 10, "warmup_steps": 100,
                     "rollouts": 5},
    "FastDQN": {"min_sample_timesteps_per_iteration": 200, "num_steps_sampled_before_learning_starts": 100},
    "PPO": {"train_batch_size": 200, "minibatch_size": 100, "num_epochs": 1, "num_env_runners": 0},
}


def experiments(suite: str, preset: str, storage_path: str | None = None, sizes: list[int] | None = None,
                checkpoint_freq: int | None = None, overrides: dict | None = None, seeds: list[int] | None = None):
    """The suite's (or one experiment's) runs at the preset's budget, as rllib_factored.run.experiment.Experiment
    objects; ``sizes`` keeps only those env sizes of the figures that have several; ``checkpoint_freq`` (given:
    not None) stands over the preset's and the tuned example's; ``overrides``: config keys over every
    experiment's (``--eval-interval``'s); ``seeds`` runs those seeds instead of the preset's, in a folder of its
    own (``NAME-seeds-3-4-PRESET``), so that more seeds of a finished run add to it (``rllib compare --merge``)."""
    if seeds is not None and (not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0):
        raise ValueError(f"--seeds {' '.join(map(str, seeds))}: give distinct seeds, each 0 or more")
    if suite not in SUITES and suite not in EXPERIMENTS:
        raise ValueError(f"Unknown suite {suite!r}; the suites are {sorted(SUITES)}, the experiments "
                         f"{sorted(EXPERIMENTS)}")
    if preset not in PRESETS:
        raise ValueError(f"Unknown preset {preset!r}; the presets are {sorted(PRESETS)}")
    names = SUITES.get(suite, [suite])
    if sizes:
        for name in names:
            offered = EXPERIMENTS[name][2]
            if offered and not set(sizes) <= set(offered):
                raise ValueError(f"--sizes {sizes}: experiment {name!r} has the env sizes {offered}")
    budgets, preset_seeds = PRESETS[preset]
    out = []
    for name in names:
        filename, experiment, figure_sizes, size_key = EXPERIMENTS[name]
        (spec,) = [e for e in load_file(EXAMPLES / filename) if e.name == experiment]
        kept = min(preset_seeds, FEWER_SEEDS.get(name, preset_seeds)) if preset in ("local", "long") else preset_seeds
        narrowing: dict = {**(overrides or {}), "seed": {"grid_search": sorted(seeds or range(kept))}}
        folder = name  # narrowed runs get a folder per choice of sizes and seeds, so that none overwrites another
        if figure_sizes:
            chosen = sorted(sizes) if sizes else figure_sizes[:1] if preset == "smoke" else figure_sizes
            narrowing["env_config"] = {size_key: {"grid_search": chosen}}
            folder += "".join(f"-{n}" for n in chosen) if sizes else ""
        folder += "-seeds" + "".join(f"-{n}" for n in sorted(seeds)) if seeds else ""
        if name in HAND_WRITTEN:
            narrowing["dense"] = False
        if name in DISCOVER_STEPS:
            smoke = SMOKE_CONFIG["PPO"]["train_batch_size"] if spec.run == "PPO" else 100  # PPO: one batch, as local
            settings = {"steps": smoke, "fit_steps": 100} if preset == "smoke" else {"steps": DISCOVER_STEPS[name]}
            graph_keys = {"graph": "discover", "dense": False, "discover": settings}
            narrowing.update(graph_keys if spec.run == "FactoredMCTS" else {"model_config": graph_keys})
        if preset != "paper":
            narrowing.update((SMOKE_CONFIG if preset == "smoke" else LOCAL_CONFIG)[spec.run])
        budget = budgets.get(name, budgets[spec.run]) if budgets else None  # None: the tuned example's own
        stop = {"timesteps_total": budget} if budget else None
        (narrowed,) = [e for e in load_file(EXAMPLES / filename, overrides=narrowing, stop=stop,
                                            storage_path=storage_path, checkpoint_freq=checkpoint_freq)
                       if e.name == experiment]
        narrowed.name = f"{folder}-{preset}"
        every = CHECKPOINT_EVERY.get(name, CHECKPOINT_EVERY.get(preset)) if preset != "smoke" else None
        if checkpoint_freq is None and every and not 0 < narrowed.checkpoint_freq <= every:
            # the tuned examples' own (50 for the robots) is for the paper's budget: more than a long trial has
            narrowed.checkpoint_freq, narrowed.keep_checkpoints_num = every, 2
        out.append(narrowed)
    return out


def env_configs(*suites: str) -> list[dict]:
    """The env_configs the suites' (or experiments') tuned examples run, each once, in order: what the studies
    that score or plan on the same instances read, so that they never keep a list of their own."""
    found = []
    for suite in suites:
        for name in SUITES.get(suite, [suite]):
            filename, experiment_name, _, _ = EXPERIMENTS[name]
            (experiment,) = [e for e in load_file(EXAMPLES / filename) if e.name == experiment_name]
            config = experiment.config if isinstance(experiment.config, dict) else experiment.config.to_dict()
            env_config = config["env_config"]
            for c in env_config["grid_search"] if "grid_search" in env_config else [env_config]:
                found += [c] if c not in found else []
    return found
