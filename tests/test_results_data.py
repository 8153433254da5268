"""benchmarks/RESULTS.md's final returns are those of the curves committed beside it (benchmarks/results/*.csv.gz):
a reader re-checks them with no Tune folder, and a figure edited without its data, or data re-run without its
figure, fails here."""

import re
import subprocess
import sys

import pandas as pd
import pytest
from conftest import REPO, RESULTS

from rllib_factored.commands.cli import main
from rllib_factored.results.analysis import final_returns, learning_curves, load_results, sample_efficiency, stopped_at
from rllib_factored.run.benchmark import FEWER_SEEDS, PRESETS

# curves file -> (the heading of the RESULTS.md section that quotes its final returns, the decimals it quotes)
QUOTED = {
    "mcts-cartpole-local": ("## Factored MCTS on Multi-CartPole-4", 1),
    "discover-dqn-multi-cartpole-8-local": ("## Beyond the paper: `graph: discover` inside the run", 1),
    "discover-ppo-multi-cartpole-4-local": ("## Beyond the paper: `graph: discover` inside the run", 1),
    "discover-mcts-cartpole-4-local": ("## Beyond the paper: `graph: discover` inside the run", 1),
    "hand-mcts-cartpole-4-local": ("## Beyond the paper: `graph: discover` inside the run", 1),
    "discover-dqn-bitflip-8-local": ("## Beyond the paper: `graph: discover` inside the run", 2),
    "mcts-cartpole-8-local": ("## Factored MCTS on Multi-CartPole-8", 1),
    "mcts-cartpole-long": ("### At ten times the budget: 50,000 steps", 1),
    "mcts-cartpole-8-long": ("### At ten times the budget: 8,000 steps", 1),
    "mcts-taxi-local": ("## Factored MCTS on the simplified Taxi", 1),
    "dqn-bitflip-local": ("## DQN on BitFlip ", 2),
    "dqn-multi-cartpole-local": ("## DQN on Multi-CartPole ", 1),
    "ppo-bitflip-8-long": ("## PPO on BitFlip-8 ", 2),
    "ppo-multi-cartpole-4-long": ("## PPO on Multi-CartPole-4 ", 1),
    "ppo-multi-cartpole-8-long": ("## PPO on Multi-CartPole-8 ", 1),
    "ppo-multi-cartpole-2-local": ("## PPO on Multi-CartPole-2 ", 1),
    "ppo-bitflip-2-local": ("## PPO on BitFlip-2 ", 2),
    "ppo-bitflip-4-local": ("## PPO on BitFlip-4 ", 2),
    "ppo-multi-cartpole-no-critic-2-local": ("## PPO without a critic on Multi-CartPole-2", 1),
    "ppo-multi-cartpole-no-critic-4-local": ("## PPO without a critic on Multi-CartPole-4", 1),
    "ppo-multi-cartpole-8-no-critic-local": ("## PPO without a critic on Multi-CartPole-8", 2),
    "ppo-bitflip-no-critic-2-local": ("## PPO without a critic on BitFlip-2", 2),
    "ppo-bitflip-no-critic-4-local": ("## PPO without a critic on BitFlip-4", 2),
    "ppo-bitflip-no-critic-8-local": ("## PPO without a critic on BitFlip-8", 2),
    "ppo-halfcheetah-local": ("## PPO on HalfCheetah", 1),
    "ppo-halfcheetah-1m-local": ("## PPO on HalfCheetah", 1),
    "ppo-ant-local": ("## PPO on Ant", 1),
    "ppo-humanoid-local": ("## PPO on Humanoid", 1),
    "dqn-bitflip-large-seed0-20k": ("## Beyond the paper: large joint actions", 2),
    "dqn-bitflip-large-16-32-local": ("## Beyond the paper: large joint actions", 2),
    "bitflip-dqn-large-lr1e-4": ("## Beyond the paper: large joint actions", 2),
    "dqn-bitflip-large-ordinary-8-local": ("## Beyond the paper: large joint actions", 2),
    "dqn-bitflip-large-ordinary-12-local": ("## Beyond the paper: large joint actions", 2),
    "dqn-bitflip-large-64-local": ("## Beyond the paper: large joint actions", 2),
    "dqn-multi-cartpole-16-local": ("## Beyond the paper: large joint actions", 1),
    "dqn-bitflip-branching-8-local": ("## Beyond the paper: action branching", 2),
    "dqn-bitflip-ablation-8-local": ("## Beyond the paper: the ablation", 2),
    "dqn-bitflip-ablation-shared-8-local": ("## Beyond the paper: the ablation", 2),
    "dqn-multi-cartpole-ablation-4-local": ("## Beyond the paper: the ablation", 2),
    "dqn-multi-cartpole-ablation-shared-4-local": ("## Beyond the paper: the ablation", 2),
    "dqn-multi-cartpole-ablation-8-local": ("## Beyond the paper: the ablation", 2),
    "dqn-multi-cartpole-ablation-shared-8-local": ("## Beyond the paper: the ablation", 2),
    "dqn-bitflip-ablation-16-local": ("## Beyond the paper: the ablation", 2),
    "dqn-bitflip-ablation-shared-16-local": ("## Beyond the paper: the ablation", 2),
    "dqn-bitflip-8-factored-here": ("## Beyond the paper: the ablation", 2),
    "dqn-multi-cartpole-branching-4-8-local": ("## Beyond the paper: action branching", 1),
    "dqn-bitflip-large-branching-16-32-local": ("## Beyond the paper: action branching", 2),
    "dqn-multi-cartpole-16-branching-local": ("## Beyond the paper: action branching", 1),
    "rddl-mcts-local": ("## Beyond the paper: planning with a learned model on RDDL domains", 1),
    "rddl-mcts-true-local": ("## Beyond the paper: planning with a learned model on RDDL domains", 1),
    "rddl-mcts-20k-local": ("### At 20,000 steps: SysAdmin-1 and GameOfLife-1", 1),
    "rddl-mcts-large-local": ("### Larger instances: SysAdmin-10 and GameOfLife-10", 1),
    "rddl-mcts-true-large-local": ("### Larger instances: SysAdmin-10 and GameOfLife-10", 1),
    "rddl-mcts-gol10-local": ("### Larger instances: SysAdmin-10 and GameOfLife-10", 1),
    "rddl-mcts-true-gol10-local": ("### Larger instances: SysAdmin-10 and GameOfLife-10", 1),
    "rddl-mcts-true-drawn-local": ("## Beyond the paper: planning with a learned model on RDDL domains", 1),
    "rddl-dqn-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-dqn-ordinary-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-ppo-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-dqn-game-of-life-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-dqn-game-of-life-ordinary-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-dqn-large-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-dqn-wildfire-local": ("## Beyond the paper: planning domains (RDDL)", 1),
    "rddl-dqn-wildfire-ordinary-local": ("## Beyond the paper: planning domains (RDDL)", 1),
}

# curves file -> the (env steps, decimals) at which its QUOTED section quotes every trial's return as if
# it had stopped there (analysis.stopped_at): a `long` run's first 200,000 steps are the `local` run, its first
# report, its mid-budget rows; a `local` run's first report and mid-budget rows; the `local` budget's
# sample-efficiency fraction is checked too
QUOTED_AT = {
    "ppo-bitflip-8-long": [(25_000, 2), (200_000, 2), (500_000, 2), (750_000, 2)],
    "ppo-multi-cartpole-4-long": [(25_000, 1), (100_000, 1), (200_000, 1), (500_000, 1), (750_000, 1)],
    "ppo-multi-cartpole-8-long": [(25_000, 2), (200_000, 2), (200_000, 1), (500_000, 1), (750_000, 1)],
    # (200,000 twice: the local table quotes 2 decimals, the long one's row 1)
    "ppo-multi-cartpole-2-local": [(25_000, 1), (100_000, 1)],
    "ppo-bitflip-2-local": [(25_000, 2), (100_000, 2)],
    "ppo-bitflip-4-local": [(25_000, 2), (50_000, 2), (100_000, 2), (175_000, 2)],
    "ppo-multi-cartpole-no-critic-2-local": [(25_000, 1)],
    "ppo-multi-cartpole-no-critic-4-local": [(25_000, 1), (100_000, 1)],
    "ppo-multi-cartpole-8-no-critic-local": [(25_000, 2)],
    "ppo-bitflip-no-critic-2-local": [(25_000, 2), (100_000, 2)],
    "ppo-bitflip-no-critic-4-local": [(25_000, 2), (50_000, 2), (100_000, 2)],
    "ppo-bitflip-no-critic-8-local": [(25_000, 2), (100_000, 2), (175_000, 2)],
    "ppo-halfcheetah-local": [(16_384, 1), (98_304, 1)],  # 13 iterations of 16,384: the `local` budget is 212,992
    "ppo-ant-local": [(40_000, 1), (120_000, 1), (160_000, 1)],  # reports every ~40,000 (1st at 40,000-40,007)
    "ppo-humanoid-local": [(25_000, 1), (100_000, 1), (175_000, 1)],  # reports every ~25,000 (1st at 25,000-25,006)
}
LOCAL_PPO_BUDGET = PRESETS["local"][0]["PPO"]


def section(heading: str) -> str:
    text = (REPO / "benchmarks" / "RESULTS.md").read_text()
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start:end if end > 0 else None]


#: the variants a results file names, as a table's column or row names them
VARIANTS = ("factored", "ordinary", "branching", "discovered", "true model, drawn each visit", "true model")


def table_rows(text: str) -> list[tuple[list[str], list[str]]]:
    """(header cells, row cells) of every markdown table row in ``text``."""
    rows, header = [], None
    for line in text.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
        elif not set("".join(cells)) <= set("-: "):
            rows.append((header, cells))
    return rows


def named_variant(cell: str) -> str | None:
    return next((v for v in VARIANTS if re.match(rf"{v}\b", cell)), None)


def stands_for(header: list[str], cells: list[str], column: int, variant: str, env_config: str) -> bool:
    """Whether a table cell may be this variant's and env's: its column or its row names no other variant, and its
    row's first cell, where that is an env (a size, or an env_config), is this one."""
    named = named_variant(header[column]) if column < len(header) else None
    if named is None:
        named = next((v for v in map(named_variant, cells[:column]) if v), None)
    if named is not None and named != variant:
        return False
    first = cells[0]
    if re.fullmatch(r"\d+", first):
        return first in re.findall(r"=(\d+)", env_config)
    return env_config == first if first.startswith("domain=") else True


def roundings(value: float) -> tuple[float, float]:
    """A value and its neighbours a hair away: a mean of 122.555 sums to 122.55500000000002 one way and to
    122.55499999999999 another, so either printed rounding is the same figure."""
    return value * (1 - 1e-12), value * (1 + 1e-12)


def assert_quoted(finals, text: str, decimals: int, what: str) -> None:
    """Each final is in the section; where a table shows it, in a cell that stands for its variant and env (its
    column, its row), not only in another's."""
    rows = table_rows(text)
    for row in finals.itertuples():
        quoted = f"{row.mean:.{decimals}f}" + (f" ± {row.std:.{decimals}f}" if row.count > 1 else "")
        either = {f"{m:.{decimals}f}" + (f" ± {s:.{decimals}f}" if row.count > 1 else "")
                  for m in roundings(row.mean) for s in roundings(row.std)}
        pattern = rf"(?<![\d.])(?:{'|'.join(map(re.escape, sorted(either)))})(?!\d)"
        assert re.search(pattern, text), (
            f"{what}: {row.variant} {row.env_config} ends at {quoted} over {row.count} seeds; the section does "
            f"not say so")
        cells = [(header, cells, k) for header, cells in rows for k, cell in enumerate(cells) if re.search(pattern, cell)]
        assert not cells or any(stands_for(header, c, k, row.variant, row.env_config) for header, c, k in cells), (
            f"{what}: {row.variant} {row.env_config}'s {quoted} stands in the section's tables only where another "
            f"variant's or env's would: {[' | '.join(c) for _, c, _ in cells]}")


def curves_files() -> list[str]:
    return sorted(p.name.removesuffix(".csv.gz") for p in RESULTS.glob("*.csv.gz"))


def test_every_committed_curves_file_is_quoted_somewhere_and_every_quoted_one_is_committed():
    files, quoted = set(curves_files()), set(QUOTED)
    assert not files - quoted, "add the new file's RESULTS.md section to QUOTED"
    assert not quoted - files, f"QUOTED names curves that are not in {RESULTS}: {sorted(quoted - files)}"


@pytest.mark.parametrize("name", curves_files())
def test_the_final_returns_results_md_quotes_are_the_committed_curves(name):
    heading, decimals = QUOTED[name]
    finals = final_returns(load_results([RESULTS / f"{name}.csv.gz"]))
    assert len(finals) > 0
    assert_quoted(finals, section(heading), decimals, f"{name} ({heading!r})")


def test_the_quoted_check_fails_on_a_swapped_variant_and_a_swapped_env():
    """A value moved to another variant's column, or to another env's row, fails where it passed anywhere in the
    section before."""
    def swapped(text: str, a: str, b: str) -> str:  # a and b exchanged
        assert a in text and b in text
        return text.replace(a, "\0").replace(b, a).replace("\0", b)

    finals = final_returns(load_results([RESULTS / "ppo-halfcheetah-local.csv.gz"]))
    text = section("## PPO on HalfCheetah")
    assert_quoted(finals, text, 1, "as committed")
    with pytest.raises(AssertionError, match="stands in the section's tables only where another"):
        assert_quoted(finals, swapped(text, "-871.5 ± 63.6", "-924.9 ± 82.8"), 1, "swapped variants")
    finals = final_returns(load_results([RESULTS / "dqn-bitflip-local.csv.gz"]))
    text = section("## DQN on BitFlip ")
    assert_quoted(finals, text, 2, "as committed")
    with pytest.raises(AssertionError, match="stands in the section's tables only where another"):
        assert_quoted(finals, swapped(text, "2.01 ± 0.05 | 0.16 ± 0.12", "3.79 ± 0.15 | 0.22 ± 0.51"), 2,
                      "swapped envs")


@pytest.mark.parametrize("name", sorted(QUOTED_AT))
def test_the_rows_at_a_step_results_md_quotes_are_the_committed_curves(name):
    (heading, _), points = QUOTED[name], QUOTED_AT[name]
    df, text = load_results([RESULTS / f"{name}.csv.gz"]), section(heading)
    for steps, decimals in points:
        assert_quoted(final_returns(stopped_at(df, steps)), text, decimals, f"{name} at {steps:,} steps ({heading!r})")
    (row,) = sample_efficiency(learning_curves(stopped_at(df, LOCAL_PPO_BUDGET))).itertuples()  # one env size a file
    reached = f"at {row.fraction:.0%}" if row.reached else "not within the budget"
    assert re.search(rf"factored reaches the ordinary final \| [^|\n]*\b{reached}", text), (
        f"{name} at {LOCAL_PPO_BUDGET:,} steps: the factored NN reaches the ordinary final {reached}")


def test_the_halfcheetah_1m_table_is_the_committed_curves_row_by_row():
    """Fig. 6a to 1,000,000 steps: each row's factored and ordinary cells in their columns (the returns at each
    step, every seed's final in seed order, the IQM and its interval), the probability of improvement, and the
    sample-efficiency verdict, computed from the curves."""
    from rllib_factored.results import seed_stats

    df = load_results([RESULTS / "ppo-halfcheetah-1m-local.csv.gz"])
    text = section("### At 1,000,000 steps (3 seeds)")
    rows = {r.split(" | ")[0].removeprefix("| "): r for r in text.splitlines() if r.startswith("| ")}

    def cells(finals):
        by = finals.set_index("variant")
        return " | ".join(f"{by.loc[v, 'mean']:.1f} ± {by.loc[v, 'std']:.1f}" for v in ("factored", "ordinary"))

    for steps in (212_992, 507_904, 638_976):
        assert rows[f"{steps:,} steps"].endswith(f" | {cells(final_returns(stopped_at(df, steps)))} |")
    assert rows["final return (1,015,808 steps)"].endswith(f" | {cells(final_returns(df))} |")
    last = df.sort_values("env_steps").groupby("trial").tail(1).sort_values("seed")
    scores = {v: g["episode_return"].to_numpy(float) for v, g in last.groupby("variant")}
    assert rows["each seed's final (0, 1, 2)"].endswith(
        " | " + " | ".join(", ".join(f"{x:.1f}" for x in scores[v]) for v in ("factored", "ordinary")) + " |")
    iqm = {v: "{:.1f} [{:.1f}, {:.1f}]".format(*seed_stats.iqm_interval([scores[v]])) for v in scores}
    assert rows["IQM [95% interval]"].endswith(f" | {iqm['factored']} | {iqm['ordinary']} |")
    p = seed_stats.probability_of_improvement([scores["factored"]], [scores["ordinary"]])
    assert f"P(factored > ordinary) = {p:.2f} over the 9 pairs of runs" in text
    (row,) = sample_efficiency(learning_curves(df)).itertuples()
    assert not row.reached and "| factored reaches the ordinary final | not within the budget |" in text


def test_a_table_saved_before_q_max_existed_reads_back_without_it():
    old = load_results([RESULTS / "dqn-bitflip-large-seed0-20k.csv.gz"])  # saved before the q_max column
    new = load_results([RESULTS / "dqn-bitflip-large-16-32-local.csv.gz"])
    assert list(old.columns) == list(new.columns) and old["q_max"].isna().all()
    assert new["q_max"].notna().all() and new["q_max"].max() > 1000  # a diverged Q: true values are at most 16


def test_compare_refuses_a_budget_past_the_trials_end(capsys):
    assert main(["compare", str(RESULTS / "ppo-bitflip-8-long.csv.gz"), "--steps", "2000000"]) == 2
    err = capsys.readouterr().err
    assert "--steps 2000000" in err and "before 2,000,000" in err, err


def report_rows_missing_from_results_md(script: str, header: str, n_rows: int, *args: str) -> list[str]:
    """The table rows ``benchmarks/studies/SCRIPT report [ARGS]`` prints (at least ``n_rows``) that RESULTS.md
    lacks."""
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "studies" / script), "report", *args],
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    rows = [line for line in out.stdout.splitlines() if line.startswith("| ") and not line.startswith(header)]
    assert out.returncode == 0 and len(rows) >= n_rows, out.stderr[-2000:]
    text = (REPO / "benchmarks" / "RESULTS.md").read_text()
    return [row for row in rows if row not in text]


def test_the_wrong_graph_tables_results_md_shows_are_the_committed_rows():
    assert not report_rows_missing_from_results_md("wrong_graph.py", "| variant", 18)  # 9 variants x 2 experiments


def test_a_seed_falls_back_when_it_ends_below_half_its_peak(monkeypatch):
    """The ablation's "fall back" column, on trials made by hand: the one that ends at 1.9 of a 4.0 peak is counted,
    with its largest Q; the one at 2.1 and the one that never rose above zero are not."""
    monkeypatch.syspath_prepend(REPO / "benchmarks" / "studies")  # undone after the test
    from dqn_ablation import fallen_back

    trials = pd.DataFrame({"episode_return": [1.9, 2.1, -0.5], "peak": [4.0, 4.0, -0.2], "q_max": [262.4, 20.0, 9.0]})
    assert fallen_back(trials) == "1 of 3 (largest Q 262)"
    assert fallen_back(trials.iloc[1:]) == "0 of 2"


def test_the_ablation_tables_results_md_shows_are_the_committed_rows():
    """Row by row: a swapped variant, a changed seed or a deleted row fails."""
    assert not report_rows_missing_from_results_md("dqn_ablation.py", "| variant", 2 * 7 + 2 * 6 + 8 + 6 + 8 + 5)


#: the action-branching table, row by row: its label, then (curves file, env_config, variant) per column it computes
#: (factored, branching, and ordinary where it ran), and the decimals it prints
MC = "max_episode_steps=200, num_cartpoles={}"
BRANCHING_ROWS = [
    ("BitFlip-8", [("dqn-bitflip-local", "n_bits=8", "factored"), ("dqn-bitflip-branching-8-local", "n_bits=8", "branching"),
                   ("dqn-bitflip-local", "n_bits=8", "ordinary")], 2),
    *[(f"Multi-CartPole-{n}", [("dqn-multi-cartpole-local", MC.format(n), "factored"),
                               ("dqn-multi-cartpole-branching-4-8-local", MC.format(n), "branching"),
                               ("dqn-multi-cartpole-local", MC.format(n), "ordinary")], 1) for n in (4, 8)],
    *[(f"BitFlip-{n} (50,000 steps)", [("dqn-bitflip-large-16-32-local", f"n_bits={n}", "factored"),
                                       ("dqn-bitflip-large-branching-16-32-local", f"n_bits={n}", "branching")], 2)
      for n in (16, 32)],
    ("Multi-CartPole-16 (100,000 steps)", [("dqn-multi-cartpole-16-local", MC.format(16), "factored"),
                                           ("dqn-multi-cartpole-16-branching-local", MC.format(16), "branching")], 1),
]


def test_the_action_branching_table_is_the_committed_curves_row_by_row():
    """Each row's cells in their columns, computed from the curves: a value moved to another column or row fails
    (the QUOTED check only finds each value somewhere in the section)."""
    from rllib_factored.results.analysis import final_returns, load_results

    text = section("## Beyond the paper: action branching")
    for label, columns, decimals in BRANCHING_ROWS:
        cells = []
        for name, env_config, variant in columns:
            finals = final_returns(load_results([RESULTS / f"{name}.csv.gz"]))
            (row,) = finals[(finals.env_config == env_config) & (finals.variant == variant)].itertuples()
            cells.append(f"{row.mean:.{decimals}f} ± {row.std:.{decimals}f}")
        assert f"| {label} | " + " | ".join(cells) + " |" in text, (label, cells)


def test_the_discover_table_is_the_committed_curves_row_by_row(capsys, monkeypatch):
    """Each setting's row: the discovered and hand-written returns in their columns and the ratio between them, as
    benchmarks/studies/discover_vs_hand.py computes them (the hand-written MCTS row from the suite's own twin)."""
    monkeypatch.syspath_prepend(REPO / "benchmarks" / "studies")  # undone after the test
    import discover_vs_hand

    df = discover_vs_hand.table()
    text = section("## Beyond the paper: `graph: discover` inside the run")
    rows = {line.split(" | ")[0].removeprefix("| "): line for line in text.splitlines() if line.startswith("| ")}
    for setting, group in df.groupby("setting", sort=False):
        found = group.set_index("variant")
        decimals = 2 if "BitFlip" in setting else 1
        cells = [f"{found.loc[v, 'mean']:.{decimals}f} ± {found.loc[v, 'std']:.{decimals}f}"
                 for v in ("discovered", "factored")]
        (row,) = [line for label, line in rows.items() if label.startswith(f"{setting} (")]
        assert row.split(" | ")[1:3] == cells, (setting, cells, row)
        assert f" | {found.loc['discovered', 'of_hand']:.2f} | " in row, (setting, row)


def test_the_summary_seed_statistics_are_the_committed_rows():
    """Each beyond-the-paper row's IQM, interval and probability of improvement, task by task, as
    benchmarks/studies/summary_intervals.py computes them from the curves files."""
    assert not report_rows_missing_from_results_md("summary_intervals.py", "| Summary row", 30)


def test_the_rddl_score_tables_are_the_committed_rows(capsys, monkeypatch):
    """Each of the planning-domain sections' score tables, as its own command in RESULTS.md prints it (rddl_scores.py
    report with its --results, in this process): every variant's return and its score against every method run on
    the instance."""
    import argparse

    monkeypatch.syspath_prepend(REPO / "benchmarks" / "studies")  # undone after the test
    import rddl_scores

    text = (REPO / "benchmarks" / "RESULTS.md").read_text()
    commands = re.findall(r"^python benchmarks/studies/rddl_scores.py report(.*)$", text.replace("\\\n", " "), re.M)
    assert len(commands) == 5
    for args in commands:
        files = args.split()[1:] if args.strip() else rddl_scores.SUITE  # "--results FILE ..." or the default
        rddl_scores.main_report(argparse.Namespace(results=[REPO / f for f in files], baselines=rddl_scores.DEFAULT_CSV))
        rows = [line for line in capsys.readouterr().out.splitlines()
                if line.startswith("| ") and not line.startswith("| instance")]
        assert len(rows) >= 4 and not [row for row in rows if row not in text], args


def test_the_graph_recovery_table_results_md_shows_is_the_committed_rows():
    assert not report_rows_missing_from_results_md("graph_discovery.py", "| env", 16)


def test_the_graph_screen_table_results_md_shows_is_the_committed_rows():
    assert not report_rows_missing_from_results_md("graph_screen.py", "| env", 4)  # the four largest instances


def test_the_every_ippc_domain_table_and_count_results_md_shows_are_the_committed_rows(capsys, monkeypatch):
    """The study's report, in this process: its count line and a row per domain, each in RESULTS.md as printed."""
    import argparse

    monkeypatch.syspath_prepend(REPO / "benchmarks" / "studies")  # undone after the test
    import rddl_domains

    rddl_domains.main_report(argparse.Namespace(csv=rddl_domains.DEFAULT_CSV))
    count, *lines = capsys.readouterr().out.splitlines()  # "N of M instances run end to end (31 domains); ..."
    rows = [line for line in lines if line.startswith("| ") and not line.startswith("| domain")]
    text = section("### Every IPPC domain")
    assert re.match(r"\d+ of \d+ instances run end to end", count) and count in text
    assert len(rows) == 31 and not [row for row in rows if row not in text]


def test_the_peaks_and_trends_results_md_states_come_from_the_curves():
    """A peak or a "still rising" is computed (analysis.mean_peak, rising_seeds), not read off a plot: the 50,000-step
    Multi-CartPole-4 and 8,000-step Multi-CartPole-8 runs, as RESULTS.md states them."""
    from rllib_factored.results.analysis import mean_peak, rising_seeds

    four = load_results([RESULTS / "mcts-cartpole-long.csv.gz"])
    steps, value = mean_peak(four, "factored")
    assert f"the mean peaks at {value:.1f} at {steps:,.0f}" in section("## Summary")
    assert f"The factored mean return peaks at {steps:,.0f} steps ({value:.1f})" in \
        section("### At ten times the budget: 50,000 steps").replace("\n", " ")
    eight = load_results([RESULTS / "mcts-cartpole-8-long.csv.gz"])
    steps, value = mean_peak(eight, "factored")
    rising = rising_seeds(eight, "factored", 2000)
    text = section("### At ten times the budget: 8,000 steps").replace("\n", " ")
    assert f"over the last 2,000 steps only {len(rising)} of 5 seeds rises (seed {rising[0]})" in text
    assert f"the mean peaks at {value:.1f} at {steps:,.0f}" in text


@pytest.mark.parametrize("name, heading, budgets", [
    ("mcts-cartpole-long", "### At ten times the budget: 50,000 steps", [5000, 10000, 25000, 50000]),
    ("mcts-cartpole-8-long", "### At ten times the budget: 8,000 steps", [2000, 4000, 6000, 8000])])
def test_the_mcts_long_runs_per_seed_figures_and_counts_are_the_curves(name, heading, budgets):
    """The long MCTS runs' per-seed finals and losses, each seed's loss ratio at each budget, the mean returns at
    them and the count of seed-reports where the factored loss is lower, as the section states them."""
    df, text = load_results([RESULTS / f"{name}.csv.gz"]), section(heading).replace("\n", " ")
    last = df.sort_values("env_steps").groupby("trial").tail(1).sort_values("seed")

    def listed(values, fmt=lambda x: f"{x:.1f}"):
        return ", ".join(map(fmt, values))

    by = {v: last[last.variant == v] for v in ("factored", "ordinary")}
    assert (f"Per-seed final returns: factored {listed(by['factored'].episode_return)}; ordinary "
            f"{listed(by['ordinary'].episode_return)}") in text
    loss = lambda x: f"{x:.3f}" if x < 1 else f"{x:.1f}"
    assert (f"| final held-out model loss (warmup units), per seed 0–4 | {listed(by['factored'].model_loss, loss)} | "
            f"{listed(by['ordinary'].model_loss, loss)} |") in text
    at = {b: stopped_at(df, b).sort_values("env_steps").groupby("trial").tail(1).set_index(["variant", "seed"])
          for b in budgets}
    ratios = "; ".join(f"{s}: " + ", ".join(f"{at[b].model_loss['factored', s] / at[b].model_loss['ordinary', s]:.2f}"
                                             for b in budgets) for s in range(5))
    assert f"at {' / '.join(f'{b:,}' for b in budgets)} steps | {ratios} |" in text
    if name == "mcts-cartpole-long":
        means = {v: " / ".join(f"{at[b].episode_return[v].mean():.1f}" for b in budgets) for v in by}
        assert f"| {means['factored']} | {means['ordinary']} |" in text
    pairs = df.pivot_table(index=["seed", "env_steps"], columns="variant", values="model_loss").dropna()
    assert re.search(rf"lower in {int((pairs.factored < pairs.ordinary).sum()):,} of (the )?{len(pairs):,} seed-reports",
                     text)


#: the Summary's paper-panel rows: (the row's start, its curves file, the env_config where the file has several, the
#: decimals, whether the row quotes mean ± std or means only, the steps and decimals of an "(at N: ...)" figure)
SUMMARY_ROWS = [
    ("| MCTS Multi-CartPole-4 (Fig. 3a) | 5,000", "mcts-cartpole-local", None, 1, False, None),
    ("| MCTS Multi-CartPole-4 (Fig. 3a) | 50,000", "mcts-cartpole-long", None, 1, False, None),
    ("| MCTS Multi-CartPole-8 (Fig. 3b) | 800", "mcts-cartpole-8-local", None, 1, False, None),
    ("| MCTS Multi-CartPole-8 (Fig. 3b) | 8,000", "mcts-cartpole-8-long", None, 1, False, None),
    ("| MCTS Taxi (Fig. 3c)", "mcts-taxi-local", None, 1, False, None),
    *[(f"| DQN BitFlip-{n} (", "dqn-bitflip-local", f"n_bits={n}", 2, True, None) for n in (2, 4, 8)],
    *[(f"| DQN Multi-CartPole-{n} (", "dqn-multi-cartpole-local", MC.format(n), 1, True, None) for n in (2, 4, 8)],
    ("| PPO BitFlip-2 (", "ppo-bitflip-2-local", None, 2, True, None),
    ("| PPO BitFlip-4 (", "ppo-bitflip-4-local", None, 2, True, None),
    ("| PPO BitFlip-8 (", "ppo-bitflip-8-long", None, 2, True, (200_000, 2)),
    ("| PPO Multi-CartPole-2 (", "ppo-multi-cartpole-2-local", None, 1, True, None),
    ("| PPO Multi-CartPole-4 (", "ppo-multi-cartpole-4-long", None, 1, True, (200_000, 1)),
    ("| PPO Multi-CartPole-8 (", "ppo-multi-cartpole-8-long", None, 1, True, (200_000, 2)),
    ("| PPO Multi-CartPole-8 without a critic", "ppo-multi-cartpole-8-no-critic-local", None, 2, True, None),
    ("| PPO Multi-CartPole-2 without a critic", "ppo-multi-cartpole-no-critic-2-local", None, 1, True, None),
    ("| PPO Multi-CartPole-4 without a critic", "ppo-multi-cartpole-no-critic-4-local", None, 1, True, None),
    *[(f"| PPO BitFlip-{n} without a critic", f"ppo-bitflip-no-critic-{n}-local", None, 2, True, None)
      for n in (2, 4, 8)],
    ("| PPO HalfCheetah", "ppo-halfcheetah-local", None, 1, True, None),
    ("| PPO Ant", "ppo-ant-local", None, 1, True, None),
    ("| PPO Humanoid", "ppo-humanoid-local", None, 1, True, None),
]


def test_the_summary_rows_of_the_papers_panels_are_the_curves():
    """Each paper-panel row of the Summary quotes its own curves' factored and ordinary finals, in that order (a row
    whose figures were moved, or copied from another row, fails)."""
    text = section("## Summary")
    for start, name, env_config, decimals, spread, also_at in SUMMARY_ROWS:
        (row,) = [line for line in text.splitlines() if line.startswith(start)]
        df = load_results([RESULTS / f"{name}.csv.gz"])
        for steps, digits in [(None, decimals)] + ([also_at] if also_at else []):
            finals = final_returns(df if steps is None else stopped_at(df, steps))
            if env_config is not None:
                finals = finals[finals.env_config == env_config]
            cell = {r.variant: f"{r.mean:.{digits}f}" + (f" ± {r.std:.{digits}f}" if spread else "")
                    for r in finals.itertuples()}
            quoted = f"{cell['factored']} vs {cell['ordinary']}"
            assert (quoted if steps is None else f"at {steps:,}: {quoted}") in row, (start, steps, quoted, row)


#: curves files of fewer seeds than the suites' 5, on purpose (RESULTS.md says why)
SEEDS = {"dqn-bitflip-large-seed0-20k": 1}


def seeds_of(name: str) -> int:
    """The seeds a curves file must have: ``NAME[-SIZES]-local.csv.gz`` is experiment NAME's run, which
    ``FEWER_SEEDS`` may cut below 5."""
    if name in SEEDS:
        return SEEDS[name]
    experiment = re.sub(r"(-\d+)+$", "", name.removesuffix("-local"))
    return FEWER_SEEDS.get(experiment, 5) if name.endswith("-local") else 5


def budget_and_seed_problems(df, seeds: int) -> list[str]:
    """What makes a curves file unfit to quote: a variant with other than ``seeds`` seeds, or a trial that ended
    short of the file's budget (before 98% of the steps its longest trial reached)."""
    last = df.sort_values("env_steps").groupby("trial").tail(1)
    problems = [f"{key}: {n} seeds" for key, n in
                last.groupby(["env_config", "setting", "variant", "mode", "critic"])["seed"].nunique().items()
                if n != seeds]
    budget = last["env_steps"].max()
    problems += [f"trial {r.trial} ended at {r.env_steps:,.0f} of {budget:,.0f} steps"
                 for r in last.itertuples() if r.env_steps < 0.98 * budget]
    return problems


@pytest.mark.parametrize("name", curves_files())
def test_every_curves_file_has_its_seeds_and_every_trial_reached_its_budget(name):
    assert not budget_and_seed_problems(load_results([RESULTS / f"{name}.csv.gz"]), seeds_of(name))


def test_the_seed_and_budget_check_fails_on_a_trial_cut_short_and_a_seed_missing():
    df = load_results([RESULTS / "dqn-bitflip-local.csv.gz"])
    trial = df["trial"].iloc[0]
    cut = df[(df["trial"] != trial) | (df["env_steps"] <= df["env_steps"].max() / 2)]
    assert any(f"trial {trial} ended at" in p for p in budget_and_seed_problems(cut, 5))
    assert any(p.endswith(": 4 seeds") for p in budget_and_seed_problems(df[df["trial"] != trial], 5))


def test_the_planning_tables_results_md_shows_are_the_committed_curves(capsys, monkeypatch):
    """benchmarks/studies/rddl_planning.py report, in this process: every row it prints for the six domains (the
    learned models at each budget, the true model, DQN, JaxPlan, random and noop) is in RESULTS.md as printed."""
    import argparse

    monkeypatch.syspath_prepend(REPO / "benchmarks" / "studies")  # undone after the test
    import rddl_planning

    text = section("## Beyond the paper: planning with a learned model on RDDL domains")
    for budgets, files, domains in (([1000, 5000], rddl_planning.MCTS, 6),
                                    ([1000, 5000, 20000], rddl_planning.LONGER, 2),
                                    ([1000, 5000], rddl_planning.LARGE, 2)):
        rddl_planning.main_report(argparse.Namespace(budgets=budgets, mcts=files))
        lines = capsys.readouterr().out.splitlines()
        rows = [line for line in lines if line.startswith("| ") and not line.startswith("| method")]
        assert sum(line.startswith("### ") for line in lines) == domains and len(rows) >= domains * 6
        assert not [row for row in rows if row not in text]


def test_the_rerun_paragraph_is_the_reruns_file():
    """RESULTS.md's "Repeatable from the same seeds": four reruns give one curve, which parts from the committed
    seed at its second report."""
    import pandas as pd

    df = pd.read_csv(RESULTS / "dqn-bitflip-8-seed1-reruns.csv")
    curves = {run: g.sort_values("env_steps")["episode_return"].round(3).tolist() for run, g in df.groupby("run")}
    committed = curves.pop("committed (dqn-bitflip-local.csv.gz)")
    (rerun,) = {tuple(c) for c in curves.values()}  # four runs, one curve
    assert len(curves) == 4 and len(rerun) == len(committed) == 20
    text = section("## Results as data").replace("\n", " ")
    assert f"({rerun[1]:.3f} against {committed[1]:.3f})" in text and f"reaches {rerun[14]:.3f} at 15,000" in text
    assert f"collapses to {rerun[16]:.3f} at 17,000 and ends at {rerun[-1]:.3f}, where the committed seed ends at " \
           f"{committed[-1]:.3f}" in text
