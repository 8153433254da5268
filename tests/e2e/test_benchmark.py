"""``rllib benchmark`` as a user runs it: a suite's first experiment in a process of its own, the suite going on
from it with ``--resume``, and what reads its results back (``rllib compare``, the results notebook)."""

import os
import re

import pytest
from conftest import REPO, rllib

from rllib_factored.commands.cli import main
from rllib_factored.results.analysis import learning_curves, load_experiments, load_results, sample_efficiency

pytestmark = pytest.mark.slow


def test_smoke_dqn_suite_runs_and_reads_back(tmp_path, capsys, cli):
    # the first of the suite's two experiments, then the suite with --resume: it keeps the finished experiment and
    # runs the one not started (as after a suite cut short between its experiments)
    data = tmp_path / "data"
    out = rllib("benchmark", "dqn-bitflip", "--preset", "smoke", "--storage-path", tmp_path, "--save", data)
    assert out.returncode == 0, out.stderr[-3000:]
    before = sorted(p.name for p in (tmp_path / "dqn-bitflip-smoke").glob("FastDQN*"))
    assert len(before) == 4 and not (tmp_path / "dqn-multi-cartpole-smoke").exists()
    resumed = cli("benchmark", "dqn", "--preset", "smoke", "--storage-path", tmp_path, "--save", data, "--resume")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert sorted(p.name for p in (tmp_path / "dqn-bitflip-smoke").glob("FastDQN*")) == before
    for name, run in (("dqn-bitflip-smoke", out), ("dqn-multi-cartpole-smoke", resumed)):
        assert f"{name}: 4 trial(s), 0 failed; results in {tmp_path / name}" in run.stdout
        assert f"{name}: curves saved in {data / name}.csv.gz" in run.stdout
    df = load_experiments([tmp_path / "dqn-bitflip-smoke", tmp_path / "dqn-multi-cartpole-smoke"])
    saved = load_results(sorted(data.glob("*.csv.gz")))  # --save: the same curves, as data
    assert len(saved) == len(df) and saved["episode_return"].sum() == pytest.approx(df["episode_return"].sum(), rel=1e-5)
    assert set(df["variant"]) == {"factored", "ordinary"} and set(df["seed"]) == {0, 1}
    assert df["trial"].nunique() == 8 and df.groupby("trial")["env_steps"].max().min() >= 400
    efficiency = sample_efficiency(learning_curves(df))
    assert set(efficiency["experiment"]) == {"dqn-bitflip-smoke", "dqn-multi-cartpole-smoke"}
    # the report that benchmarks/RESULTS.md is written from (rllib compare; run in this process)
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "dqn-bitflip-smoke"), "--plots", str(tmp_path / "plots")]) == 0
    report = capsys.readouterr().out
    assert "4 trials, seeds [0, 1], env steps per trial" in report
    assert len(re.findall(r"n_bits=2 +factored +-?\d", report)) == 1
    assert len(re.findall(r"n_bits=2 +ordinary +-?\d", report)) == 1
    assert (tmp_path / "plots" / "dqn-bitflip-smoke.png").stat().st_size > 10_000
    # the suite's own output ended with the same report for the experiment it ran
    assert out.stdout.count("final return (mean ± std over seeds):") == 1
    assert re.search(r"n_bits=2: factored -?\d+\.\d\d ± \d+\.\d\d vs ordinary -?\d+\.\d\d ± \d+\.\d\d", out.stdout)
    # rllib compare: both results in one figure, and their tables
    assert main(["compare", str(tmp_path / "dqn-bitflip-smoke"), str(tmp_path / "dqn-multi-cartpole-smoke"),
                 "--plot", str(tmp_path / "both.png")]) == 0
    both = capsys.readouterr().out
    assert "## dqn-bitflip-smoke" in both and "## dqn-multi-cartpole-smoke" in both
    assert "sample efficiency (factored reaches the ordinary NN's final mean return):" in both
    assert (tmp_path / "both.png").stat().st_size > 10_000
    # rllib compare as a command, with its exit status
    missing = cli("compare", tmp_path / "nowhere")
    assert missing.returncode == 2 and "nowhere' does not exist" in missing.stderr
    # the results notebook, run on these smoke results (as a user points it at a suite's folders)

    from test_notebooks import images, run_notebook

    folders = os.pathsep.join(str(tmp_path / name) for name in ("dqn-bitflip-smoke", "dqn-multi-cartpole-smoke"))
    os.environ["RLLIB_FACTORED_RESULTS"] = folders
    try:
        nb = run_notebook(REPO / "analysis" / "results.ipynb", tmp_path)
    finally:
        del os.environ["RLLIB_FACTORED_RESULTS"]
    assert len(images(nb)) == 1
    tables = [o["data"]["text/plain"] for cell in nb.cells for o in cell.get("outputs", []) if "data" in o
              and "text/plain" in o["data"]]
    assert any("fraction" in t and "dqn-bitflip-smoke" in t for t in tables)


def test_more_seeds_run_later_give_the_curves_they_give_beside_the_others_and_merge_into_one_file(tmp_path, cli):
    """What rllib benchmark --seeds and rllib compare --merge rest on: a seed's trial does not depend on the other
    seeds of its grid, so seeds 1 and 2 run later repeat seed 1 of the first run to the digit; merging the two is
    refused, since seed 1 is in both."""
    data = tmp_path / "data"
    for seeds in ([], ["--seeds", "1", "2"]):
        out = cli("benchmark", "dqn-bitflip", "--preset", "smoke", "--storage-path", tmp_path, "--save", data, *seeds)
        assert out.returncode == 0, out.stderr[-3000:]
    first, later = data / "dqn-bitflip-smoke.csv.gz", data / "dqn-bitflip-seeds-1-2-smoke.csv.gz"
    a, b = load_results([first]), load_results([later])
    assert set(a["seed"]) == {0, 1} and set(b["seed"]) == {1, 2}
    for variant in ("factored", "ordinary"):
        curve = [df[(df["seed"] == 1) & (df["variant"] == variant)].sort_values("env_steps")["episode_return"].tolist()
                 for df in (a, b)]
        assert len(curve[0]) >= 2 and curve[0] == curve[1], (variant, curve)
    twice = cli("compare", first, later, "--merge", tmp_path / "all.csv.gz")
    assert twice.returncode == 2 and "seed 1 is in both" in twice.stderr
    assert not (tmp_path / "all.csv.gz").exists()
