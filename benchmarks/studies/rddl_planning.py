"""Beyond the paper: planning on the IPPC domains with a learned factored model, beside the true model and references.

    python benchmarks/studies/rddl_planning.py settings [--domain SysAdmin_MDP_ippc2011] [--instance 1]
                                               [--episodes 5] [--settings 50,2,0,0.9 50,2,5,0.9]
    python benchmarks/studies/rddl_planning.py report [--budgets 1000 5000]
    python benchmarks/studies/rddl_planning.py report --budgets 1000 5000 20000 --mcts LONGER   # rddl-mcts-20k
    python benchmarks/studies/rddl_planning.py report --mcts LARGE                  # SysAdmin-10, GameOfLife-10

``settings`` chooses the search: UCT with the true model (the RDDL simulator stepped from each node's state:
``RDDLEnv.simulate``), one line per setting ``rollouts,depth,leaf_steps,gamma`` (UCB constant 6.4, Table 1's), the
mean undiscounted return of ``--episodes`` 40-step episodes and the search's seconds a real step. The setting the
true model does well with is the one tuned_examples/rddl_mcts.yaml gives all three models.

``report`` prints, per domain at instance 1, the table of the rddl-planning suite (``rllib benchmark rddl-planning
--preset local``, curves in benchmarks/results/rddl-mcts-*-local.csv.gz): each model's return at each budget (the mean
of the last 10 episodes, mean ± std over seeds), its held-out model error (FactoredMCTS's ``model_loss_held_out``, in
units frozen from the trial's warmup: a seed's factored and ordinary share them), its simulations a second, and
beside them the references: DQN factored and branching at the same env steps (their curves, benchmarks/results/
rddl-dqn*-local.csv.gz; RLlib's return there is the mean of the last 100 episodes, so every episode so far at these
budgets), random and noop (benchmarks/results/rddl-baselines.csv), JaxPlan where its study ran
(benchmarks/results/rddl-jaxplan.csv, benchmarks/studies/rddl_jaxplan.py), and the competitions' own lower anchor. The
IPPC score is max(0, (R - min) / (max - min)), min = max(random, noop) as measured here, max = the best of every
method in the table on that instance; where no outside planner (JaxPlan) ran, the score's 1 is this project's own
best and the table says "no outside reference".
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

RESULTS = Path(__file__).resolve().parents[1] / "results"
MCTS = [RESULTS / f"rddl-mcts{part}-local.csv.gz" for part in ("", "-true", "-true-drawn")]
#: the suite's other runs, each a report of its own (``--mcts``): the learned models at 20,000 steps on SysAdmin-1 and
#: GameOfLife-1 (beside the same true-model runs), and SysAdmin-10 and GameOfLife-10 (``--budgets 1000 5000``)
LONGER = [RESULTS / f"rddl-mcts{part}-local.csv.gz" for part in ("-20k", "-true", "-true-drawn")]
LARGE = [RESULTS / f"rddl-mcts{part}-local.csv.gz" for part in ("-large", "-true-large", "-gol10", "-true-gol10")]
DQN = [RESULTS / f"rddl-dqn{part}-local.csv.gz" for part in ("", "-game-of-life", "-wildfire", "-large")]
BASELINES, JAXPLAN = RESULTS / "rddl-baselines.csv", RESULTS / "rddl-jaxplan.csv"
#: The competitions' lower anchor, max(random, noop) over the horizon of 40, as PROST's benchmark files publish it
#: (issue 52; not measured here). Elevators and Wildfire were not given.
PUBLISHED_ANCHOR = {"SysAdmin_MDP_ippc2011, instance=1": 210.18, "SysAdmin_MDP_ippc2011, instance=10": 471.1,
                    "GameOfLife_MDP_ippc2011, instance=1": 70.53, "GameOfLife_MDP_ippc2011, instance=10": 176.73,
                    "Traffic_MDP_ippc2014, instance=1": -19.97, "Traffic_MDP_ippc2014, instance=10": -243.7,
                    "AcademicAdvising_MDP_ippc2014, instance=1": -200.0,
                    "AcademicAdvising_MDP_ippc2014, instance=10": -200.0}


def main_settings(args) -> None:
    import gymnasium as gym

    import rllib_factored  # noqa: F401  (registers the envs)
    from rllib_factored.algorithms.uct import search, simulator
    from rllib_factored.envs.joint_action import JointActionCodec

    env = gym.make("rllib_factored/RDDL-v0", domain=args.domain, instance=args.instance).unwrapped
    table = JointActionCodec(tuple(env.action_space.nvec), env.action_constraint).table()
    model = simulator(env.simulate, table)
    for setting in args.settings:
        rollouts, depth, leaf, gamma = (f(v) for f, v in zip((int, int, int, float), setting.split(",")))
        returns, start, steps = [], time.perf_counter(), 0
        for episode in range(args.episodes):
            obs, _ = env.reset(seed=episode)
            rng, total, done = np.random.default_rng(episode), 0.0, False
            while not done:
                joint, _ = search(obs, model, len(table), rollouts, depth, gamma, 6.4, rng, leaf)
                obs, reward, terminated, truncated, _ = env.step(table[joint])
                total, done, steps = total + reward, terminated or truncated, steps + 1
            returns.append(total)
        print(f"{args.domain} {args.instance}  rollouts {rollouts} depth {depth} leaf_steps {leaf} gamma {gamma}: "
              f"{np.mean(returns):.1f} (episodes {', '.join(f'{r:.1f}' for r in returns)}), "
              f"{(time.perf_counter() - start) / steps:.3f} s a step", flush=True)


def _at(df, steps: int):
    """Each variant's return (mean, std, seeds) and held-out loss at ``steps`` env steps, per instance, over the
    trials that ran that far (a 10,000-step DQN run has no row at 20,000)."""
    from rllib_factored.results.analysis import final_returns, stopped_at

    reached = df[df.groupby("trial").env_steps.transform("max") >= steps]
    if reached.empty:
        return pd.DataFrame(columns=["env_config", "variant", "mean", "std", "count"]), None
    cut = stopped_at(reached, steps)
    returns = final_returns(cut)
    loss = final_returns(cut, value="model_loss") if cut["model_loss"].notna().any() else None
    return returns, loss


def planning_finals() -> pd.DataFrame:
    """Every planning method's return per instance, for another table's IPPC score (env_config, method, mean,
    outside): each learned model's and the true model's final return in every file of this module's lists, and
    JaxPlan's, the one outside reference."""
    from rllib_factored.results.analysis import final_returns, load_results

    files = sorted({p for p in MCTS + LONGER + LARGE if p.is_file()})
    finals = final_returns(load_results(files)) if files else pd.DataFrame(columns=["env_config", "variant", "mean"])
    rows = [(r.env_config, f"MCTS, {r.variant}" + ("" if r.variant.startswith("true model") else " model"), r.mean,
             False)
            for r in finals.itertuples()]
    if JAXPLAN.is_file():
        rows += [(env_config, "JaxPlan", g.mean_return.mean(), True)
                 for env_config, g in pd.read_csv(JAXPLAN).groupby("env_config")]
    return pd.DataFrame(rows, columns=["env_config", "method", "mean", "outside"])


def _rollouts() -> int:
    """The suite's rollouts a real step (tuned_examples/rddl_mcts.yaml, the one home of the search settings)."""
    from rllib_factored.run.benchmark import experiments

    (experiment,) = experiments("rddl-mcts", "local")
    return int(experiment.config["rollouts"])


def main_report(args) -> None:
    from rllib_factored.results.analysis import final_returns, load_results

    mcts = load_results([p for p in args.mcts if p.is_file()])
    dqn = load_results([p for p in DQN if p.is_file()])
    baselines = pd.read_csv(BASELINES).groupby(["env_config", "policy"]).mean_return.mean().unstack()
    jaxplan = pd.read_csv(JAXPLAN) if JAXPLAN.is_file() else None
    rollouts = _rollouts()
    searched = mcts[mcts.env_steps > mcts.groupby("trial").env_steps.transform("min")]  # past the warmup's report
    speed = (rollouts / searched.groupby(["env_config", "variant", "trial"]).search_time_s.mean()).groupby(
        ["env_config", "variant"]).mean()
    simulated = mcts.variant.str.startswith("true model")
    learned, true = mcts[~simulated], mcts[simulated]
    at = {b: _at(learned, b) for b in args.budgets}
    true_returns = final_returns(true) if len(true) else None  # no learning: the same at every budget
    dqn_at = {b: _at(dqn, b)[0] for b in args.budgets}
    for env_config in at[args.budgets[0]][0].env_config.unique():
        key = env_config.removeprefix("domain=")
        rows = []  # (method, {budget: (mean, std, seeds)}, held-out loss at the last budget, simulations a second)
        for variant in ("factored", "ordinary"):
            by_budget, loss = {}, None
            for b in args.budgets:
                returns, losses = at[b]
                r = returns[(returns.env_config == env_config) & (returns.variant == variant)]
                if len(r):
                    by_budget[b] = (float(r["mean"].iloc[0]), float(r["std"].iloc[0]), int(r["count"].iloc[0]))
                if losses is not None and b == args.budgets[-1]:
                    m = losses[(losses.env_config == env_config) & (losses.variant == variant)]
                    loss = float(m["mean"].iloc[0]) if len(m) and np.isfinite(m["mean"].iloc[0]) else None
            if by_budget:
                rows.append((f"MCTS, {variant} model", by_budget, loss, speed.get((env_config, variant))))
        if true_returns is not None:
            for r in true_returns[true_returns.env_config == env_config].sort_values("variant").itertuples():
                value = (float(r.mean), float(r.std), int(r.count))
                rows.append((f"MCTS, {r.variant} (no learning)", dict.fromkeys(args.budgets, value), None,
                             speed.get((env_config, r.variant))))
        for variant in ("factored", "branching"):
            by_budget = {}
            for b in args.budgets:
                r = dqn_at[b][(dqn_at[b].env_config == env_config) & (dqn_at[b].variant == variant)]
                if len(r):
                    by_budget[b] = (float(r["mean"].iloc[0]), float(r["std"].iloc[0]), int(r["count"].iloc[0]))
            if by_budget:
                rows.append((f"DQN, {variant}", by_budget, None, None))
        flat = {}
        if env_config in baselines.index:
            for policy in ("random", "noop"):
                flat[policy] = float(baselines.loc[env_config, policy])
        outside = None
        if jaxplan is not None and env_config in set(jaxplan.env_config):
            j = jaxplan[jaxplan.env_config == env_config]
            outside = (float(j.mean_return.mean()), int(j.episodes.sum()), float(j.seconds_a_step.iloc[0]),
                       int(j.lookahead.iloc[0]))
        floor = max(flat.values()) if flat else None
        best = max([v[0] for _, by, _, _ in rows for v in by.values()] + ([outside[0]] if outside else []) +
                   list(flat.values()))
        print(f"\n### {key}\n")
        print("| method | " + " | ".join(f"return at {b:,}" for b in args.budgets) +
              f" | held-out error at {args.budgets[-1]:,} | simulations/s | IPPC score at {args.budgets[-1]:,} |")
        print("|---|" + "---|" * (len(args.budgets) + 3))

        def score(value: float) -> str:
            if floor is None or best <= floor:
                return "-"
            return f"{max(0.0, (value - floor) / (best - floor)):.2f}"

        for method, by_budget, loss, sims in rows:
            cells = [("-" if b not in by_budget else f"{by_budget[b][0]:.1f} ({by_budget[b][2]})" if by_budget[b][2] < 2
                      else f"{by_budget[b][0]:.1f} ± {by_budget[b][1]:.1f} ({by_budget[b][2]})") for b in args.budgets]
            last = by_budget.get(args.budgets[-1])
            print(f"| {method} | " + " | ".join(cells) + f" | {'-' if loss is None else f'{loss:.3f}'} | "
                  f"{'-' if sims is None else f'{sims:,.0f}'} | {score(last[0]) if last else '-'} |")
        if outside:
            print(f"| JaxPlan, replanning ({outside[2]:g} s a step, lookahead {outside[3]}) | {outside[0]:.1f} "
                  f"({outside[1]} episodes) |" + " |" * (len(args.budgets) - 1) + f" - | - | {score(outside[0])} |")
        for policy, value in flat.items():
            print(f"| {policy} | {value:.1f} |" + " |" * (len(args.budgets) - 1) + f" - | - | {score(value)} |")
        if key in PUBLISHED_ANCHOR:
            print(f"| the competitions' anchor, max(random, noop) (PROST's files) | {PUBLISHED_ANCHOR[key]:.2f} |"
                  + " |" * (len(args.budgets) - 1) + " - | - | - |")
        if not outside:
            print(f"\nThe score's 1 is this table's best ({best:.1f}): no outside reference ran on this instance.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    settings = commands.add_parser("settings")
    settings.add_argument("--domain", default="SysAdmin_MDP_ippc2011")
    settings.add_argument("--instance", default="1")
    settings.add_argument("--episodes", type=int, default=5)
    settings.add_argument("--settings", nargs="+", default=["50,2,0,0.9", "50,2,5,0.9"],
                          help="rollouts,depth,leaf_steps,gamma")
    report = commands.add_parser("report")
    report.add_argument("--budgets", nargs="+", type=int, default=[1000, 5000])
    report.add_argument("--mcts", nargs="+", default=["MCTS"],
                        help="the suite's curves files, or MCTS (the default), LONGER or LARGE: this module's lists")
    args = parser.parse_args()
    if args.command == "report":
        named = {"MCTS": MCTS, "LONGER": LONGER, "LARGE": LARGE}
        args.mcts = [p for name in args.mcts for p in named.get(name, [Path(name)])]
    main_settings(args) if args.command == "settings" else main_report(args)


if __name__ == "__main__":
    main()
