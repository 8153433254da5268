"""Tune experiment folders read back as one tidy table, curves over seeds, and the paper's sample-efficiency figure.

    df = load_experiments(["~/ray_results/bitflip-dqn"])      # one row per trial per reported iteration
    curves = learning_curves(df)                               # mean and std over seeds on a common step grid
    sample_efficiency(curves)                                  # the paper's "x% of the time" per experiment
    stopped_at(df, 200_000)                                    # the same trials, as if stopped at a shorter budget
    plot_learning_curves(curves, "curves.png")         # rllib_factored.results.plots

Results are read with Tune's own ``ExperimentAnalysis``. A trial's variant is what it ran: this library's
models (the factored RLModules, the ``factored_policy`` / ``factored_q`` ModelCatalog models, FactoredMCTS)
are ``factored`` (``discovered`` with ``graph: discover``) or, with ``dense``, ``ordinary`` (``branching`` for a Q
over a MultiDiscrete action); FactoredMCTS with ``model: simulator`` is ``true model`` (``true model, drawn each visit`` with ``draw_each_visit``); any other RLlib model is ``rllib`` (RLlib's own network).
``mode``, ``critic`` and the env's config (``num_cartpoles``, ``n_bits``, ...) are columns too, so one folder
with a grid over them splits by them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from rllib_factored.core import registry, upstream
from rllib_factored.envs.bitflip import optimal_return
from rllib_factored.graphs.graph_source import is_discover
from rllib_factored.models.nn import DEFAULT_MODE

STEPS, RETURN, LOSS, TIME = ("num_env_steps_sampled_lifetime", upstream.EPISODE_RETURN, "model_loss_held_out",
                             "time_total_s")
#: FactoredMCTS's mean search time per searched real step (the search's cost: rollouts / it is simulations a second)
SEARCH_TIME = "search_time_per_step_s"
#: The greedy evaluation's mean return (``--eval-interval``: RLlib's evaluation env runners, explore off)
EVAL_RETURN = upstream.EVAL_EPISODE_RETURN
#: DQN's learner metric, the largest Q value of a train batch: where a diverging Q shows
Q_MAX = "learners/default_policy/qf_max"
VARIANT_KEYS = ("experiment", "env_config", "setting", "variant", "mode", "critic")
#: Config keys that are never a trial's setting: the seed (what a group's trials differ by), the variant's own, and
#: what the library derives from the env_config (a DQN's action components and their constraint).
NOT_SETTINGS = {"seed", "dense", "mode", "critic", "env_config", "action_nvec", "action_constraint"}


def load_experiments(paths: Iterable) -> pd.DataFrame:
    """Columns: experiment, trial, variant, mode, critic, env_config, seed, env_steps, episode_return, model_loss,
    time_s (the trial's wall time so far), q_max (DQN's largest Q value in a train batch; NaN for the others),
    eval_return (the greedy evaluation's mean return, where the run evaluated: ``--eval-interval``; else NaN),
    search_time_s (FactoredMCTS's search time per searched step in the iteration; NaN for the others)."""
    from ray.tune import ExperimentAnalysis

    frames = []
    for path in paths:
        path = Path(path).expanduser().resolve()
        if not path.is_dir():
            raise ValueError(f"Experiment folder {str(path)!r} does not exist")
        analysis = ExperimentAnalysis(str(path))
        configs = analysis.get_all_configs()
        settings = trial_settings(configs)
        for trial, progress in analysis.trial_dataframes.items():
            if progress.empty or STEPS not in progress or RETURN not in progress:
                continue
            config = configs[trial]
            variant, model_config = trial_variant(config)
            frames.append(pd.DataFrame({
                "experiment": path.name, "trial": Path(trial).name, "variant": variant,
                "mode": model_config.get("mode", DEFAULT_MODE), "critic": model_config.get("critic", "-"),
                "env_config": describe_env_config(config.get("env_config") or {}), "setting": settings[trial],
                "seed": config.get("seed"),
                "env_steps": progress[STEPS].to_numpy(float), "episode_return": progress[RETURN].to_numpy(float),
                "model_loss": progress[LOSS].to_numpy(float) if LOSS in progress else np.nan,
                "time_s": progress[TIME].to_numpy(float) if TIME in progress else np.nan,
                "q_max": progress[Q_MAX].to_numpy(float) if Q_MAX in progress else np.nan,
                "eval_return": progress[EVAL_RETURN].to_numpy(float) if EVAL_RETURN in progress else np.nan,
                "search_time_s": progress[SEARCH_TIME].to_numpy(float) if SEARCH_TIME in progress else np.nan}))
    if not frames:
        raise ValueError(f"No trial results with {STEPS!r} and {RETURN!r} under {list(map(str, paths))}")
    return pd.concat(frames, ignore_index=True)


#: The columns of a saved results table (``save_results``): one row per trial per reported iteration.
RESULT_COLUMNS = ("experiment", "trial", "variant", "mode", "critic", "env_config", "seed", "env_steps",
                  "episode_return", "model_loss", "time_s")
#: Columns a table saved before they existed lacks; read back as NaN (``setting``: as "-").
OPTIONAL_COLUMNS = ("q_max", "setting", "eval_return", "search_time_s")


def save_results(df: pd.DataFrame, path) -> Path:
    """Writes a :func:`load_experiments` table as a compressed CSV (``.csv.gz``): the curves behind a report,
    small enough to commit, read back by :func:`load_results` with no Tune folder present; beside it, what made
    them (:func:`versions`, ``NAME.versions.json``), since a patch release of a dependency can change a curve."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = [*RESULT_COLUMNS, *(c for c in OPTIONAL_COLUMNS if c in df and df[c].notna().any()
                                  and not (c == "setting" and (df[c] == "-").all()))]
    df.loc[:, columns].to_csv(path, index=False, float_format="%.6g", compression={"method": "gzip", "mtime": 0})
    versions_file(path).write_text(json.dumps(versions(), indent=1, sort_keys=True) + "\n")
    return path


#: The distributions whose versions a results file records: what trains (Ray, torch), the envs, the arrays.
RECORDED = ("ray", "torch", "gymnasium", "numpy", "pandas", "scipy", "pybullet", "pyRDDLGym", "rllib-factored")


def versions() -> dict:
    """What this process runs: Python, the :data:`RECORDED` distributions' versions (None where not installed) and
    the machine, its CPU and the kernels torch picks for it (floating-point sums round differently across CPUs), for
    the record beside a results file."""
    import platform
    from importlib import metadata

    import torch

    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    cpuinfo = Path("/proc/cpuinfo")
    models = [line.split(":", 1)[1].strip() for line in (cpuinfo.read_text().splitlines() if cpuinfo.is_file() else [])
              if line.startswith("model name")]
    return {"python": platform.python_version(), "machine": platform.machine(), "system": platform.system(),
            "cpu": models[0] if models else platform.processor() or None,
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            **{name: version(name) for name in RECORDED}}


def versions_file(results: Path) -> Path:
    """``NAME.versions.json`` beside ``NAME.csv.gz``."""
    return results.with_name(results.name.removesuffix(".gz").removesuffix(".csv") + ".versions.json")


def load_results(paths: Iterable) -> pd.DataFrame:
    """The table of :func:`load_experiments`, from files :func:`save_results` wrote."""
    frames = []
    for path in paths:
        path = Path(path).expanduser()
        if not path.is_file():
            raise ValueError(f"Results file {str(path)!r} does not exist")
        try:
            frame = pd.read_csv(path, dtype={"env_config": str, "mode": str, "critic": str, "variant": str})
        except (OSError, EOFError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
            raise ValueError(f"Results file {str(path)!r} cannot be read as a results table ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else 'empty'})") from None
        missing = sorted(set(RESULT_COLUMNS) - set(frame.columns))
        if missing:
            raise ValueError(f"{path}: not a results table (no columns {missing})")
        frame = frame.reindex(columns=[*RESULT_COLUMNS, *OPTIONAL_COLUMNS])
        frame["setting"] = frame["setting"].astype(object).where(frame["setting"].notna(), "-").astype(str)
        frames.append(frame.fillna({"env_config": ""}))
    return pd.concat(frames, ignore_index=True)


def stopped_at(df: pd.DataFrame, env_steps: int) -> pd.DataFrame:
    """The table as if every trial had been stopped at ``env_steps`` (Tune's ``timesteps_total`` stop: up to its
    first report at or past it), so that a longer run's curves give a shorter budget's report and plots. A
    trial that ended before ``env_steps`` is a ValueError: its curve cannot say what it would have done."""
    if env_steps <= 0:
        raise ValueError(f"env steps to stop at must be positive, not {env_steps}")
    last = df.groupby("trial")["env_steps"].max()
    short = last[last < env_steps]
    if len(short):
        trial, steps = short.index[0], short.iloc[0]
        raise ValueError(f"trial {trial} ended at {steps:,.0f} env steps, before {env_steps:,} "
                         f"({len(short)} of {len(last)} trials did)")
    df = df.sort_values(["trial", "env_steps"], kind="stable")
    before = df.groupby("trial")["env_steps"].shift(fill_value=0) < env_steps  # the previous report was short
    return df[before].reset_index(drop=True)


def trial_variant(config: dict) -> tuple[str, dict]:
    """``(variant, model_config)`` of a trial from its config: what network it actually trained."""
    model_config = upstream.result_model_config(config)
    if model_config is None:  # not an RLlib algorithm: FactoredMCTS's plain dict, whose keys are its own
        if config.get("model") == "simulator":
            return ("true model, drawn each visit" if config.get("draw_each_visit") else "true model"), config
        return ("ordinary" if config.get("dense") else "discovered" if is_discover(config.get("graph")) else
                "factored"), config
    model = registry.module_model(upstream.result_module_class(config))
    if model is None:
        old_stack = config.get("model") or {}
        model = registry.model_named(old_stack.get("custom_model"))
        if model is None:
            return "rllib", {}
        model_config = old_stack.get("custom_model_config") or {}
    return variant_name(model, model_config, config.get("env_config") or {}), model_config


def variant_name(model: registry.FactoredModel, model_config: dict, env_config: dict) -> str:
    """``factored``; with ``dense``, ``ordinary``, or ``branching`` for a Q over the env's own action (a head
    per component, each over the whole state), where ordinary is a Q value per joint action (``joint_action``).
    On a plain ``Discrete`` action the two are one network. ``discovered``: a factored model whose graph the trial
    found from its own first transitions (``graph: discover``)."""
    if not model_config.get("dense"):
        return "discovered" if is_discover(model_config.get("graph")) else "factored"
    return "branching" if model is registry.Q and not env_config.get("joint_action") else "ordinary"


def learning_curves(df: pd.DataFrame, points: int = 50, value: str = "episode_return") -> pd.DataFrame:
    """Mean and std over seeds of ``value`` on a common grid of env steps, per experiment and variant.

    Each seed's curve is interpolated onto the grid, which ends at the fewest steps any of the group's seeds
    reached, so every point averages the same seeds. The std is the sample std over seeds (n - 1), as in
    :func:`final_returns`, so a band and a final "mean ± std" say the same thing; NaN for a single seed.
    """
    rows = []
    for key, group in _with_setting(df).dropna(subset=[value]).groupby(list(VARIANT_KEYS)):
        runs = [g.sort_values("env_steps") for _, g in group.groupby("trial")]
        grid = np.linspace(max(r["env_steps"].iloc[0] for r in runs), min(r["env_steps"].iloc[-1] for r in runs), points)
        values = np.array([np.interp(grid, r["env_steps"], r[value]) for r in runs])
        rows.append(pd.DataFrame({**dict(zip(VARIANT_KEYS, key)), "env_steps": grid, "mean": values.mean(0),
                                  "std": values.std(0, ddof=1) if len(runs) > 1 else np.nan, "seeds": len(runs)}))
    return pd.concat(rows, ignore_index=True)


def mean_peak(df: pd.DataFrame, variant: str) -> tuple[float, float]:
    """``(env steps, mean return)`` where a variant's mean over seeds is highest, over the reports at which every
    one of its seeds reported (a statement like "peaks at 54.9 at 19,400" comes from here, not from reading a plot)."""
    runs = df[df["variant"] == variant]
    by_step = runs.groupby("env_steps")["episode_return"].agg(["mean", "count"])
    whole = by_step[by_step["count"] == runs["seed"].nunique()]
    return float(whole["mean"].idxmax()), float(whole["mean"].max())


def rising_seeds(df: pd.DataFrame, variant: str, last_steps: float) -> list:
    """The seeds of a variant whose return still rises at the end: a least-squares slope above zero over their
    reports in the last ``last_steps`` env steps."""
    out = []
    for seed, run in df[df["variant"] == variant].groupby("seed"):
        tail = run[run["env_steps"] >= run["env_steps"].max() - last_steps]
        if len(tail) > 1 and np.polyfit(tail["env_steps"], tail["episode_return"], 1)[0] > 0:
            out.append(seed)
    return out


def sample_efficiency(curves: pd.DataFrame) -> pd.DataFrame:
    """Per experiment: the fraction of the ordinary NN's budget at which the factored NN's mean curve first
    reaches the ordinary NN's final mean return (the paper's "achieves the final score in x% of the time").
    ``fraction`` is NaN and ``reached`` False where the factored curve never gets there.

    A curve can touch the target early and fall back (an exploring policy that starts above a poor final
    score); ``fraction_to_stay`` is the fraction from which the factored mean stays at or above the target to
    the end of the budget, NaN where it ends below."""
    rows = []
    keys = [k for k in VARIANT_KEYS if k != "variant"]
    for key, group in _with_setting(curves).groupby(keys):
        by = dict(tuple(group.groupby("variant")))
        if not {"factored", "ordinary"} <= set(by):
            continue
        ordinary, factored = by["ordinary"], by["factored"]
        target, budget = ordinary["mean"].iloc[-1], ordinary["env_steps"].iloc[-1]
        above = factored["mean"].to_numpy() >= target
        steps = factored["env_steps"].to_numpy()
        first = float(steps[above][0]) if above.any() else np.nan
        below = np.flatnonzero(~above)
        stays = np.nan if not above[-1] else float(steps[below[-1] + 1] if len(below) else steps[0])
        rows.append({**dict(zip(keys, key)), "ordinary_final": target, "factored_final": factored["mean"].iloc[-1],
                     "steps_to_match": first, "fraction": first / budget, "reached": bool(above.any()),
                     "steps_to_stay": stays, "fraction_to_stay": stays / budget})
    return pd.DataFrame(rows)


def final_returns(df: pd.DataFrame, value: str = "episode_return") -> pd.DataFrame:
    """Each trial's last reported ``value`` (the return unless told), then mean, std and count over seeds, per
    experiment and variant."""
    return last_reports(df, value).groupby(list(VARIANT_KEYS))[value].agg(["mean", "std", "count"]).reset_index()


def last_reports(df: pd.DataFrame, value: str = "episode_return") -> pd.DataFrame:
    """Each trial's last report of ``value``, in seed order: the rows :func:`final_returns` and the seed statistics
    start from (the bootstrap's interval depends on the order of its runs, so every report gives it this one)."""
    last = _with_setting(df).dropna(subset=[value]).sort_values("env_steps").groupby("trial").tail(1)
    return last.sort_values([c for c in ("seed", "trial") if c in last], kind="stable")


def _with_setting(df: pd.DataFrame) -> pd.DataFrame:
    """A table built by hand (no ``setting`` column) reads as one setting."""
    return df if "setting" in df else df.assign(setting="-")


def trial_settings(configs: dict[str, dict]) -> dict[str, str]:
    """Per trial, the config values that differ between an experiment's trials besides the seed, the variant and
    the env_config (``lr=0.001``; ``-`` where none does): a grid over ``lr`` is two groups of seeds, not one."""
    flat = {trial: _scalars(config) for trial, config in configs.items()}
    keys = sorted(set().union(*flat.values())) if flat else []
    varying = [k for k in keys if len({repr(f.get(k)) for f in flat.values()}) > 1]
    return {trial: ", ".join(f"{k}={f.get(k)!r}" for k in varying) or "-" for trial, f in flat.items()}


def shown(key: str, value):
    """A config value as a report names it: a graph dict (a kind, a file or a dict, resolved on the driver) as
    ``<graph>``, one value however its edges differ with the env, beside ``discover``."""
    if key.rsplit("/", 1)[-1] in ("graph", "value_graph") and isinstance(value, dict) and "parents" in value:
        return "<graph>"
    return value


def _scalars(config: dict) -> dict:
    """A trial config's plain values (numbers, strings, lists of them), top level and model_config's."""
    out = {}
    for prefix, part in (("", config), ("model_config.", upstream.result_model_config(config) or {})):
        for key, value in part.items():
            value = shown(key, value)
            plain = isinstance(value, (int, float, str, bool)) or (
                isinstance(value, (list, tuple)) and all(isinstance(v, (int, float, str, bool)) for v in value))
            if plain and key not in NOT_SETTINGS and not key.startswith("_"):
                out[prefix + key] = value
    return out


def describe_env_config(env_config: dict) -> str:
    """How a table names a trial's env_config: ``n_bits=4, ...`` (``joint_action`` left out), ``-`` for none."""
    return ", ".join(f"{k}={v}" for k, v in sorted(env_config.items()) if k not in ("joint_action",)) or "-"


# ------------------------------------------------------------------ runs against the best return there is
def env_setting(env_config: str, key: str) -> int | None:
    """An int setting of a results table's ``env_config`` column (``"n_bits=16"``), or None where it is not set."""
    return int(env_config.split(f"{key}=")[1].split(",")[0]) if f"{key}=" in env_config else None


def best_return(env_config: str) -> float | None:
    """The most an episode can return: BitFlip's optimum, or Multi-CartPole's episode length (each step returns
    the fraction of cartpoles upright, at most 1); None for any other env."""
    if env_setting(env_config, "n_bits") is not None:
        return optimal_return(env_setting(env_config, "n_bits"))
    if env_setting(env_config, "num_cartpoles") is not None and env_setting(env_config, "max_episode_steps") is not None:
        return float(env_setting(env_config, "max_episode_steps"))
    return None


def seed_line(seed: int, runs, best: float) -> str:
    """One seed's final return, when it first reached 90% of the optimum, its collapses (the times it fell below
    half the optimum after that: a diverging Q flips every bit the wrong way), each with how long it stayed down,
    and the learner's largest Q value over the run where the table has it (BitFlip's true values are at most
    n/2, Multi-CartPole's 1 / (1 - gamma))."""
    run = runs.sort_values("env_steps")
    steps, returns = run["env_steps"].to_numpy(), run["episode_return"].to_numpy()
    line = f"seed {seed}: final {returns[-1]:7.2f} ({returns[-1] / best:.2f})"
    reached = np.flatnonzero(returns >= 0.9 * best)
    if not len(reached):
        line += ", never at 90%"
    else:
        line += f", 90% at {int(steps[reached[0]]):,}"
        down = returns[reached[0]:] < 0.5 * best
        edges = np.flatnonzero(np.diff(np.concatenate([[0], down.astype(int), [0]])))  # where runs of True start, end
        collapses = [(int(steps[reached[0] + a]), int(steps[reached[0] + b]) if reached[0] + b < len(steps) else None)
                     for a, b in zip(edges[::2], edges[1::2])]
        line += ", no collapse" if not collapses else ", below half at " + ", ".join(
            f"{a:,}-{b:,}" if b is not None else f"{a:,}-end" for a, b in collapses)
    if "q_max" in run and run["q_max"].notna().any():
        line += f"; qf_max peak {run['q_max'].max():,.0f}"
    return line
