"""Beyond the paper: factored DQN over joint actions too large to enumerate (BitFlip up to 64 bits).

    python benchmarks/studies/large_actions.py cost [--repeats R]
    rllib benchmark dqn-large --preset local [--resume]          # the learning runs: 5 seeds each
    python benchmarks/studies/large_actions.py report ~/ray_results/dqn-bitflip-large-local [...] [--save DIR] [--plot PNG]

``cost`` measures, in one process, what one DQN update (RLlib's learner: forward, FactoredDQNLearner's loss,
backward, Adam, target checks; a batch of 128) and one acting step (the module's exploration forward for one
observation) cost at n = 8, 16, 32, 64 bits on the MultiDiscrete path, as ratios to n = 8, with the joint path
(a Q value per joint action: the factored Q's combine matrix, and the ordinary NN) beside it where it can still be
built (up to 16 bits), and BitFlip's own step at n = 64 against n = 8.

``report`` reads the learning runs (Tune folders, or the CSVs ``--save`` writes) and prints, per env size, the
final return as a fraction of the optimum (BitFlip: the expected number of wrong bits at the start, n/2 / (1 -
2^-n), since the optimal policy flips exactly those, +1 each) and the steps to 90% of it (the mean curve over
seeds, first reached); then, per seed, its final return, the first report at 90% of the optimum and its collapses
(the spans of reports below half the optimum after that). Multi-CartPole's optimum is its episode length.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from rllib_factored.envs.bitflip import optimal_return
from rllib_factored.results.analysis import best_return, env_setting, seed_line

BATCH = 128


def _algo(n_bits: int, joint: bool, dense: bool):
    from rllib_factored import with_factored_model
    from rllib_factored.algorithms.fast_dqn import FastDQNConfig

    config = (FastDQNConfig().environment("rllib_factored/BitFlip-v0",
                                          env_config={"n_bits": n_bits, "joint_action": joint})
              .env_runners(num_env_runners=0).training(dueling=False, double_q=True, train_batch_size=BATCH)
              .debugging(seed=0))
    return with_factored_model(config, fcnet_hiddens=[64, 64, 64], mode="shared" if not dense else "masked",
                               dense=dense).build_algo()


def _time(fn, repeats: int) -> float:
    """The median of ``repeats`` calls, after a few to warm up: robust to a busy machine's stalls."""
    for _ in range(3):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _costs(n_bits: int, joint: bool, dense: bool, repeats: int) -> tuple[float, float]:
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.policy.sample_batch import DEFAULT_POLICY_ID, MultiAgentBatch, SampleBatch

    algo = _algo(n_bits, joint, dense)
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 2, (BATCH, 2 * n_bits)).astype(np.float32)
    actions = rng.integers(0, 2 ** n_bits if joint else 2, BATCH if joint else (BATCH, n_bits))
    columns = {Columns.OBS: obs, Columns.NEXT_OBS: obs[::-1].copy(), Columns.ACTIONS: actions,
               Columns.REWARDS: rng.standard_normal(BATCH).astype(np.float32),
               Columns.TERMINATEDS: rng.random(BATCH) < 0.1, "weights": np.ones(BATCH, np.float32),
               "n_step": np.ones(BATCH, np.float32)}
    batch = MultiAgentBatch({DEFAULT_POLICY_ID: SampleBatch(columns)}, env_steps=BATCH)
    update = _time(lambda: algo.learner_group.update(batch=batch, minibatch_size=BATCH, num_epochs=1,
                                                     shuffle_batch_per_epoch=False), repeats)
    module = algo.env_runner.module
    one = {Columns.OBS: torch.as_tensor(obs[:1])}
    with torch.no_grad():
        act = _time(lambda: module.forward_exploration(one, t=0), repeats * 10)
    algo.stop()
    return update, act


def env_step_cost(n_bits: int, steps: int = 20000) -> float:
    from rllib_factored.envs import make_env

    env = make_env("rllib_factored/BitFlip-v0", {"n_bits": n_bits})
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 2, (steps, n_bits))
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / steps


def cost(repeats: int) -> None:
    import ray
    import torch

    torch.set_num_threads(1)  # one core, as a trial's learner gets on a 2-core machine running two trials
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    rows = []
    for n in (8, 16, 32, 64):
        rows.append(("factored, MultiDiscrete", n, *_costs(n, joint=False, dense=False, repeats=repeats)))
    for n in (8, 12, 16):
        rows.append(("factored, joint action", n, *_costs(n, joint=True, dense=False, repeats=repeats)))
        rows.append(("ordinary, joint action", n, *_costs(n, joint=True, dense=True, repeats=repeats)))
    ray.shutdown()
    base = {path: (u, a) for path, n, u, a in rows if n == 8}
    print(f"DQN cost per update (batch {BATCH}, RLlib's learner) and per acting step, one process; "
          f"ratios to the same path at n = 8")
    print(f"{'path':<26}{'n':>4}{'update ms':>11}{'x n=8':>7}{'act ms':>9}{'x n=8':>7}")
    for path, n, u, a in rows:
        print(f"{path:<26}{n:>4}{u * 1e3:>11.2f}{u / base[path][0]:>7.2f}{a * 1e3:>9.3f}{a / base[path][1]:>7.2f}")
    small, large = env_step_cost(8), env_step_cost(64)
    print(f"BitFlip step: n=8 {small * 1e6:.1f} us, n=64 {large * 1e6:.1f} us, ratio {large / small:.2f}")


def plot(paths: list[Path], out: Path) -> None:
    """Per env size, each run's return as a fraction of the optimum: every seed thin (a collapse is one seed's,
    and a mean over seeds hides it), the mean over seeds thick, one colour per file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rllib_factored.results.analysis import learning_curves
    from rllib_factored.results.compare import load, name_of

    frames = {name_of(path): load(path) for path in paths}
    sizes = sorted({n for df in frames.values() for n in (env_setting(c, "n_bits") for c in df["env_config"].unique()) if n is not None})
    if not sizes:
        raise ValueError(f"{[str(p) for p in paths]}: no BitFlip runs (no n_bits in any env config) to plot")
    fig, axes = plt.subplots(1, len(sizes), figsize=(4.4 * len(sizes), 3.4), squeeze=False, sharey=True)
    for ax, n in zip(axes[0], sizes):
        best = optimal_return(n)
        for colour, (name, df) in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"], frames.items()):
            runs = df[df["env_config"].map(lambda c: env_setting(c, "n_bits")) == n]
            if runs.empty:
                continue
            for (variant, seed), run in runs.sort_values("env_steps").groupby(["variant", "seed"]):
                ax.plot(run["env_steps"], run["episode_return"] / best, color=colour, lw=0.6, alpha=0.45)
            for variant, mean in learning_curves(runs).groupby("variant"):
                ax.plot(mean["env_steps"], mean["mean"] / best, color=colour, lw=2,
                        label=f"{name} {variant} ({mean['seeds'].iloc[0]} seeds)")
        ax.axhline(0.9, color="grey", ls=":", lw=1)
        ax.set_title(f"BitFlip-{n} ({2.0 ** n:.3g} joint actions)", fontsize=9)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:g}k")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("return / optimum")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(f"plot: {out}")


def report(paths: list[Path], save: Path | None) -> None:
    from rllib_factored.results.analysis import final_returns, learning_curves, save_results
    from rllib_factored.results.compare import load, name_of

    for path in paths:
        df = load(path)
        if save is not None:
            save_results(df, save / f"{name_of(path)}.csv.gz")
        print(f"## {name_of(path)}")
        finals, curves = final_returns(df), learning_curves(df)
        steps = df.sort_values("env_steps").groupby("trial").tail(1).groupby(["env_config", "variant"])["env_steps"]
        for row in finals.itertuples():
            std = 0.0 if row.count < 2 else row.std  # one seed: no spread to give
            line = (f"  {row.env_config:<28} {row.variant:<9} final {row.mean:8.3f} ± {std:6.3f} ({row.count} seeds, "
                    f"{int(steps.min()[(row.env_config, row.variant)]):,} steps)")
            best = best_return(row.env_config)
            if best is not None:
                mean = curves[(curves["env_config"] == row.env_config) & (curves["variant"] == row.variant)]
                reached = mean[mean["mean"] >= 0.9 * best]
                to_90 = f"{int(reached['env_steps'].iloc[0]):,}" if len(reached) else "not reached"
                line += (f"  of the optimum {best:.2f}: {row.mean / best:.2f} ± {std / best:.2f}, "
                         f"steps to 90%: {to_90}")
            print(line)
            if best is not None:
                seeds = df[(df["env_config"] == row.env_config) & (df["variant"] == row.variant)]
                for seed, runs in seeds.groupby("seed"):
                    print("    " + seed_line(seed, runs, best))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    cost_cmd = sub.add_parser("cost", help="cost per update and per acting step vs the number of bits")
    cost_cmd.add_argument("--repeats", type=int, default=50)
    report_cmd = sub.add_parser("report", help="final return as a fraction of the optimum, steps to 90%")
    report_cmd.add_argument("paths", nargs="+", type=Path)
    report_cmd.add_argument("--save", type=Path)
    report_cmd.add_argument("--plot", type=Path, help="draw every run's return / optimum per env size here (PNG)")
    args = parser.parse_args(argv)
    try:
        if args.command == "cost":
            cost(args.repeats)
        else:
            report(args.paths, args.save)
            if args.plot is not None:
                plot(args.paths, args.plot)
    except ValueError as e:
        print(f"large_actions: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
