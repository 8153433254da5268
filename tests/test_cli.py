"""``rllib train`` and ``rllib evaluate`` as a user runs them, in this process (``cli``) on the shared Ray."""

import json
import re
from pathlib import Path

import pytest
from conftest import EXAMPLES, rllib

pytestmark = pytest.mark.slow



def tensorboard_scalars(trial: Path) -> dict[str, list[float]]:
    """Every scalar in a trial's TensorBoard event file, by tag (TFRecord framing: length, CRC, event, CRC)."""
    import struct

    from tensorboardX.proto import event_pb2

    (events,) = trial.glob("events.out.tfevents.*")
    data, i, scalars = events.read_bytes(), 0, {}
    while i < len(data):
        (n,) = struct.unpack("<Q", data[i:i + 8])
        event = event_pb2.Event.FromString(data[i + 12:i + 12 + n])
        i += 12 + n + 4
        for value in event.summary.value:
            scalars.setdefault(value.tag, []).append(value.simple_value)
    return scalars


def test_train_file_writes_results_and_a_checkpoint_and_prints_progress(tmp_path, cli):
    out = cli("train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
              "--stop", '{"timesteps_total": 600}', "--checkpoint-freq", "1",
              "--config", json.dumps({"env_config": {"n_bits": 3}, "seed": 0, "model_config": {"dense": False},
                                      "min_sample_timesteps_per_iteration": 200,
                                      "num_steps_sampled_before_learning_starts": 100}))
    assert out.returncode == 0, out.stderr[-3000:]
    progress = [line for line in out.stdout.splitlines() if " iter " in line]
    assert len(progress) == 3 and "steps       600 / 600" in progress[-1], out.stdout
    assert "steps       200 / 600" in progress[0] and "run 33%, ~" in progress[0] and "run 100%, ~0 s left" in progress[-1]
    assert f"results in {tmp_path / 'bitflip-dqn'}" in out.stdout
    (trial,) = [p for p in (tmp_path / "bitflip-dqn").iterdir() if p.is_dir() and p.name.startswith("FastDQN")]
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert results[-1]["num_env_steps_sampled_lifetime"] == 600
    # TensorBoard's event file is there (tensorboard --logdir shows it): the return curve, one point an iteration
    returns = tensorboard_scalars(trial)["ray/tune/env_runners/episode_return_mean"]
    assert returns == pytest.approx([r["env_runners"]["episode_return_mean"] for r in results], rel=1e-6)
    # --checkpoint-freq 1: one an iteration (the file keeps all; the one at the end is the third)
    assert len(list(trial.glob("checkpoint_*/algorithm_state.pkl"))) == 3
    params = json.loads((trial / "params.json").read_text())
    assert params["env_config"] == {"n_bits": 3, "joint_action": True}
    # the trial's module carries the 3-bit graph, resolved on the driver, and the joint action's components
    assert len(params["_model_config"]["graph"]["outputs"]) == 3 and params["_model_config"]["action_nvec"] == [2, 2, 2]


def test_train_without_a_file_with_rllibs_example_script_flags(tmp_path, cli):
    out = cli("train", "--run", "PPO", "--env", "rllib_factored/BitFlip-v0", "--storage-path", str(tmp_path),
              "--config", '{"env_config": {"n_bits": 3}, "rl_module": "factored", "train_batch_size": 200,'
                          ' "minibatch_size": 100, "num_sgd_iter": 1, "model_config": {"fcnet_hiddens": [8]}}',
              "--num-env-runners", "0", "--stop-iters", "2", "--stop-reward", "1000", "--as-test")
    # BitFlip-3's return is at most 3: --as-test fails the run, after the two iterations --stop-iters allows
    assert out.returncode == 1, out.stderr[-3000:]
    assert "iter    2" in out.stdout and "iter    3" not in out.stdout and "PPO_rllib_factored_BitFlip-v0" in out.stdout
    assert "did not reach --stop-reward 1000" in out.stdout and "--as-test failed" in out.stderr
    (trial,) = [p for p in (tmp_path / "PPO_rllib_factored_BitFlip-v0").iterdir() if p.is_dir()]
    params = json.loads((trial / "params.json").read_text())
    assert params["num_epochs"] == 1 and params["num_env_runners"] == 0

    # a return the first iteration reaches: the trial stops there, and the test passes
    out = cli("train", "--run", "FactoredMCTS", "--env", "rllib_factored/MultiCartPole-v0", "--storage-path",
              str(tmp_path), "--config", json.dumps({"env_config": {"num_cartpoles": 2}, "warmup_steps": 100,
                                                     "env_steps_per_iteration": 100, "rollouts": 3}),
              "--stop-iters", "5", "--stop-reward", "5", "--as-test")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "iter    1" in out.stdout and "iter    2" not in out.stdout
    assert re.search(r"--as-test: the best training return of its 1 trial\(s\), [\d.]+, reached --stop-reward 5",
                     out.stdout), out.stdout


def test_the_ant_example_fits_its_sampling_to_a_two_cpu_machine(tmp_path, cli):
    # ant.yaml keeps RLlib's 2 env runners (3 CPUs a trial); here Ray has 2: the trial samples its 2 envs on the
    # learner's process instead, and says so
    out = cli("train", "-f", str(EXAMPLES / "ant.yaml"), "--storage-path", str(tmp_path),
              "--stop", '{"training_iteration": 1}',
              "--config", '{"seed": 0, "train_batch_size": 256, "minibatch_size": 128, "num_epochs": 1}')
    assert out.returncode == 0, out.stderr[-3000:]
    assert ("a trial needs 3 CPU (num_env_runners=2, plus the learner), but Ray has 2; sampling on the learner's "
            "process instead, with the same 2 envs (num_env_runners=0, num_envs_per_env_runner=2)") in out.stdout
    assert len([line for line in out.stdout.splitlines() if " iter    1 " in line]) == 2  # factored, ordinary
    for params in (tmp_path / "ant-ppo").glob("PPO*/params.json"):
        config = json.loads(params.read_text())
        assert (config["num_env_runners"], config["num_envs_per_env_runner"]) == (0, 2)


def test_a_failed_trial_exits_1_and_says_why_in_one_line(tmp_path, capsys):
    """A trial that fails while training (after every check on the driver passed) is a failed command."""
    from rllib_factored.algorithms.factored_mcts import FactoredMCTS
    from rllib_factored.run import runner
    from rllib_factored.run.experiment import Experiment

    class Exploding(FactoredMCTS):
        def step(self):
            raise ValueError("the model diverged at step 7")

    class FailingExperiment(Experiment):
        @property
        def trainable(self):
            return Exploding

    experiment = FailingExperiment(name="fails", run="FactoredMCTS", config={"env_config": {"num_cartpoles": 2}},
                                   stop={"training_iteration": 2}, storage_path=str(tmp_path))
    assert runner.run([experiment]) == 1
    err = capsys.readouterr().err
    assert "ValueError: the model diverged at step 7" in err and "ActorDiedError" not in err, err


def test_a_classic_rllib_tuned_example_trains(tmp_path, cli):
    out = cli("train", "-f", str(Path(__file__).resolve().parent / "classic" / "cartpole-ppo.yaml"),
              "--stop", '{"training_iteration": 2}', "--storage-path", str(tmp_path),
              "--config", '{"num_workers": 0, "train_batch_size": 256, "sgd_minibatch_size": 64}')
    assert out.returncode == 0, out.stderr[-3000:]
    (trial,) = [p for p in (tmp_path / "cartpole-ppo").iterdir() if p.is_dir() and p.name.startswith("PPO")]
    rows = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert [r["training_iteration"] for r in rows] == [1, 2] and rows[-1]["num_env_steps_sampled_lifetime"] >= 512


def test_eval_interval_evaluates_greedily_keep_best_keeps_the_best_and_evaluate_best_plays_it(tmp_path, cli):
    out = cli("train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
              "--stop", '{"timesteps_total": 1200}', "--eval-interval", "1", "--eval-episodes", "3",
              "--checkpoint-freq", "1", "--keep-best", "2",
              "--config", json.dumps({"env_config": {"n_bits": 3}, "seed": 0, "model_config": {"dense": False},
                                      "min_sample_timesteps_per_iteration": 200,
                                      "num_steps_sampled_before_learning_starts": 100}))
    assert out.returncode == 0, out.stderr[-3000:]
    (trial,) = [p for p in (tmp_path / "bitflip-dqn").iterdir() if p.is_dir() and p.name.startswith("FastDQN")]
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    score = {r["training_iteration"]: r["evaluation"]["env_runners"]["episode_return_mean"] for r in results}
    assert len(score) == 6 and all(r["evaluation"]["env_runners"]["num_episodes"] == 3 for r in results)
    # the two best by the evaluation's return stay, and the latest, which Tune always keeps
    best = sorted(score, key=lambda i: (score[i], i))[-2:]
    kept = {json.loads((c / "rllib_factored_checkpoint.json").read_text())["counters"]["training_iteration"]
            for c in trial.glob("checkpoint_*")}
    assert kept == {*best, max(score)}, (score, kept)
    assert "final greedy evaluation return (mean ± std over seeds" in out.stdout
    played = cli("evaluate", str(trial), "--best", "--episodes", "2")
    assert played.returncode == 0, played.stderr[-3000:]
    top = max(kept, key=lambda i: (score[i], i))
    assert "by the greedy evaluation return: checkpoint_" in played.stdout
    assert f"(iteration {top}, {score[top]:.3f})" in played.stdout, played.stdout


def test_wandb_without_an_api_key_or_offline_mode_is_refused_before_ray_starts(tmp_path, monkeypatch, capsys):
    from rllib_factored.commands.cli import main

    for var in ("WANDB_MODE", "WANDB_API_KEY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))  # no ~/.netrc: nobody logged in
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "wandb-config"))
    assert main(["train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path), "--wandb"]) == 2
    assert "--wandb: W&B has no API key here (wandb login, or WANDB_API_KEY); or set WANDB_MODE=offline" \
        in capsys.readouterr().err


TINY_DQN = {"env_config": {"n_bits": 3}, "seed": 0, "model_config": {"dense": False, "fcnet_hiddens": [16]},
            "min_sample_timesteps_per_iteration": 200, "num_steps_sampled_before_learning_starts": 100}


def test_an_optuna_search_over_lr_samples_each_trial_within_its_range(tmp_path, cli):
    out = cli("train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
              "--stop", '{"timesteps_total": 600}', "--search-alg", "optuna", "--num-samples", "2",
              "--config", json.dumps({**TINY_DQN, "lr": {"loguniform": [1e-5, 1e-3]}}))
    assert out.returncode == 0, out.stderr[-3000:]
    trials = [p for p in (tmp_path / "bitflip-dqn").iterdir() if p.is_dir() and p.name.startswith("FastDQN")]
    rates = [json.loads((t / "params.json").read_text())["lr"] for t in trials]
    assert len(rates) == 2 and len(set(rates)) == 2 and all(1e-5 <= r <= 1e-3 for r in rates), rates
    assert all(len(t.name) < 40 for t in trials)  # named by trainable and id, not by every key of the config
    assert list((tmp_path / "bitflip-dqn").glob("searcher-state-*.pkl"))  # Optuna's own state, for --resume
    assert "2 trial(s), 0 failed" in out.stdout


def test_asha_stops_trials_early_and_the_run_reports_them(tmp_path, cli):
    out = cli("train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
              "--stop", '{"timesteps_total": 1200}', "--scheduler", "asha", "--max-concurrent-trials", "2",
              "--config", json.dumps({**TINY_DQN, "lr": {"grid_search": [1e-5, 1e-4, 1e-3, 3e-2]}}))
    assert out.returncode == 0, out.stderr[-3000:]
    steps = []
    for trial in (tmp_path / "bitflip-dqn").iterdir():
        if trial.is_dir() and trial.name.startswith("FastDQN"):
            last = json.loads((trial / "result.json").read_text().splitlines()[-1])
            steps.append(last["num_env_steps_sampled_lifetime"])
    assert len(steps) == 4 and min(steps) < 1200 and max(steps) == 1200, steps  # some stopped at a rung
    assert "4 trial(s), 0 failed" in out.stdout and "interrupted" not in out.stderr
    early = re.findall(r"stopped early by AsyncHyperBandScheduler: \w+ at iteration \d+ \(([\d,]+) env steps\)", out.stdout)
    assert sorted(int(s.replace(",", "")) for s in early) == sorted(s for s in steps if s < 1200), out.stdout


def test_pbt_copies_a_better_trials_weights_into_a_worse_one(tmp_path):
    # in a process of its own, on a Ray of its own: PBT exploits only while both trials run at once, which an
    # actor another test left on the shared Ray can prevent
    out = rllib("train", "-f", str(EXAMPLES / "bitflip_dqn.yaml"), "--storage-path", str(tmp_path),
                "--stop", '{"timesteps_total": 2400}', "--scheduler", "pbt",
                "--config", json.dumps({**TINY_DQN, "lr": {"grid_search": [1e-4, 3e-2]}}))
    assert out.returncode == 0, out.stderr[-3000:]
    exploits = (tmp_path / "bitflip-dqn" / "pbt_global.txt").read_text().splitlines()
    assert exploits, "PBT exploited no trial"
    target, source = json.loads(exploits[0])[:2]  # a trial restored from another's checkpoint, and went on
    assert target != source and "2 trial(s), 0 failed" in out.stdout
