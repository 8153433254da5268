"""The ``rllib`` console script in a process of its own, where the process is the point: its exit status, a
signal that interrupts it, and the Ray cluster it attaches to by address."""

import json
import re
import signal
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from conftest import EXAMPLES, RayNodes, rllib

pytestmark = pytest.mark.slow


def test_resume_goes_on_with_an_interrupted_run(tmp_path, capsys):
    args = ["train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
            "--stop", '{"timesteps_total": 1000}',
            "--config", json.dumps({"env_config": {"n_bits": 3}, "seed": {"grid_search": [0, 1, 2]},
                                    "model_config": {"dense": False}, "min_sample_timesteps_per_iteration": 100,
                                    "num_steps_sampled_before_learning_starts": 100})]
    first = subprocess.Popen(["rllib", *args, "--save", str(tmp_path / "saved")], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    started, first_out = [], []
    for line in first.stdout:  # interrupt as a user does, once the third trial (2 CPUs: after one ended) reports
        first_out.append(line)
        if " started" in line:
            started.append(line.split()[0])
        if len(started) == 3 and f"{started[2]} iter" in line:
            first.send_signal(signal.SIGINT)
            break
    rest, first_err = first.communicate(timeout=300)
    first_out = "".join(first_out) + rest
    assert first.returncode == 130 and "rllib: interrupted by SIGINT:" in first_err and "--resume" in first_err, first_err[-2000:]
    # the report and the saved curves are the finished trials', not an average with where the others stopped
    left_out = int(re.search(r"bitflip-dqn: (\d) trial\(s\) did not finish; the report and saved curves leave them "
                             r"out", first_out).group(1))
    assert 1 <= left_out <= 2 and f"{3 - left_out} trials, seeds" in first_out, first_out[-3000:]
    saved = pd.read_csv(tmp_path / "saved" / "bitflip-dqn.csv.gz")
    assert saved["trial"].nunique() == 3 - left_out and saved.groupby("trial")["env_steps"].max().min() >= 1000
    experiment = tmp_path / "bitflip-dqn"

    def steps_per_trial():
        steps = []
        for trial in experiment.glob("FastDQN*"):
            rows = (trial / "result.json").read_text().splitlines() if (trial / "result.json").exists() else []
            steps.append(json.loads(rows[-1])["num_env_steps_sampled_lifetime"] if rows else 0)
        return sorted(steps)

    interrupted = steps_per_trial()
    assert len(interrupted) == 3 and interrupted[0] < 1000 and interrupted[-1] >= 1000
    resumed = rllib(*args, "--resume")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    # the progress lines count the trials that had finished: the run is past a third from its first line
    first_line = next(line for line in resumed.stdout.splitlines() if " iter " in line)
    assert int(re.search(r"run (\d+)%", first_line).group(1)) >= 100 * (3 - left_out) // 3, first_line
    finished = steps_per_trial()
    assert len(finished) == 3 and finished[0] >= 1000, resumed.stdout
    assert "bitflip-dqn: 3 trial(s), 0 failed" in resumed.stdout and "did not finish" not in resumed.stdout
    for trial in experiment.glob("FastDQN*"):  # Tune continues progress.csv with other fields: rewritten whole
        rows = (trial / "result.json").read_text().splitlines()
        assert len(pd.read_csv(trial / "progress.csv")) == len(rows)
        # restored trials reseed their env runners (tests/test_resume.py): the hook is in every trial's config
        assert "reseed_after_restore" in str(json.loads((trial / "params.json").read_text())["callbacks_on_checkpoint_loaded"])
    from rllib_factored.commands.cli import main

    capsys.readouterr()  # a wrong --storage-path: refused before Ray starts (in this process)
    assert main([*args[:3], "--storage-path", str(tmp_path / "elsewhere"), "--resume"]) == 2
    assert "no run to resume: experiment 'bitflip-dqn' has none in" in capsys.readouterr().err


def test_errors_are_one_line_and_exit_2(tmp_path):
    """The console script's side of tests/test_refusals.py (which runs its cases in this process): its exit
    status, and the one refusal that asks Ray what it has."""
    cases = [
        (["train", "-f", str(tmp_path / "nope.yaml")], "does not exist"),
        (["train", "--run", "PPO", "--env", "CartPole-v1", "--config", '{"num_env_runners": 8}', "--exact-resources"],
         "a trial needs 9 CPU (num_env_runners=8, plus the learner), but Ray has"),
    ]
    for args, message in cases:
        out = rllib(*args)
        assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr, (args, out.stderr)
        assert len([line for line in out.stderr.splitlines() if line.startswith("rllib: error: ")]) == 1, out.stderr


def test_attaches_to_an_existing_cluster_by_address_and_by_ray_address(tmp_path, ray_nodes):
    import os
    import socket

    with socket.socket() as s:  # a free port on loopback for the head's GCS
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"127.0.0.1:{port}"
    # Ray 2.60 turns 127.0.0.1 into the machine's interface address unless it runs as a one-node cluster
    # (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 on Linux), and enables token auth by default: keep both explicit.
    ray_env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_AUTH_MODE": "token"}
    ray_nodes.start("--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false", env=ray_env)
    other = RayNodes()  # a second cluster, standing for a user's own: stopping ours must leave it running
    other.start("--head", "--port=0", "--num-cpus=1", "--include-dashboard=false", env=ray_env)
    try:
        args = ["train", "--run", "PPO", "--env", "rllib_factored/BitFlip-v0", "--stop", '{"training_iteration": 1}',
                "--config", '{"env_config": {"n_bits": 2}, "num_env_runners": 0, "train_batch_size": 64,'
                            ' "minibatch_size": 64, "num_epochs": 1}']
        by_flag = subprocess.run(["rllib", *args, "--address", address, "--storage-path", str(tmp_path / "flag")],
                                 capture_output=True, text=True, timeout=600, env=ray_env)
        assert by_flag.returncode == 0, by_flag.stderr[-3000:]
        env = {**ray_env, "RAY_ADDRESS": address}
        by_env = subprocess.run(["rllib", *args, "--storage-path", str(tmp_path / "env")], capture_output=True,
                                text=True, timeout=600, env=env)
        assert by_env.returncode == 0, by_env.stderr[-3000:]
        for out in (by_flag, by_env):  # both ran on the cluster we started, not on a new local one
            assert f"Connecting to existing Ray cluster at address: {address}" in out.stderr + out.stdout
        theirs = other.processes()
        ray_nodes.stop()
        assert not ray_nodes.processes() and theirs and other.processes() == theirs
        assert not any(Path(d).exists() for d in ray_nodes.temp_dirs) and all(Path(d).is_dir() for d in other.temp_dirs)
    finally:
        other.stop()
