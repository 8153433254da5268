"""Experiment tracking as a user runs it: ``rllib train --mlflow --wandb`` in a process of its own, whose
environment (``WANDB_MODE``) reaches the logging actors Tune starts in Ray's workers."""

import json

import pytest
from conftest import EXAMPLES, rllib

pytestmark = pytest.mark.slow


def test_mlflow_and_wandb_log_each_trial_with_its_return_curve(tmp_path):
    from mlflow.tracking import MlflowClient

    out = rllib("train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
                "--stop", '{"timesteps_total": 600}', "--mlflow", "--wandb",
                "--config", json.dumps({"env_config": {"n_bits": 3}, "seed": {"grid_search": [0, 1]},
                                        "model_config": {"dense": False}, "min_sample_timesteps_per_iteration": 200,
                                        "num_steps_sampled_before_learning_starts": 100}),
                env={"WANDB_MODE": "offline"})  # no network: W&B writes its runs beside the results
    assert out.returncode == 0, out.stderr[-3000:]
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")  # --mlflow alone: a store beside the results
    runs = client.search_runs([client.get_experiment_by_name("bitflip-dqn").experiment_id])
    assert len(runs) == 2
    curves = {}
    for trial in (tmp_path / "bitflip-dqn").iterdir():
        if trial.is_dir() and trial.name.startswith("FastDQN"):
            results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
            curves[results[0]["trial_id"]] = [r["env_runners"]["episode_return_mean"] for r in results]
    for run in runs:
        history = client.get_metric_history(run.info.run_id, "env_runners/episode_return_mean")
        assert [m.step for m in history] == [1, 2, 3]
        (curve,) = [c for trial_id, c in curves.items() if run.data.tags["trial_name"].endswith(trial_id)]
        assert [m.value for m in history] == pytest.approx(curve)
        assert run.data.params["seed"] in ("0", "1")
    # W&B: one offline run per trial, named by its trial id, holding every value of its return curve (W&B's run
    # file is its own record format; the values are in it as JSON, as W&B logs them)
    files = {f.name[len("run-"):-len(".wandb")]: f.read_bytes() for f in tmp_path.glob("wandb/offline-run-*/run-*.wandb")}
    assert sorted(files) == sorted(curves)
    for trial_id, curve in curves.items():
        assert all(json.dumps(value).encode() in files[trial_id] for value in curve), trial_id
