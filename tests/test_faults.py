"""Faults a run meets inside one process: a nan or inf from the env or the loss, a checkpoint cut off half-way, a
crafted weights file, a lock that cannot be removed. Signals and killed processes: ``e2e/test_signals.py``."""

import contextlib
import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import EXAMPLES
from nan_env import NaNAt
from ray import tune

from rllib_factored.core import finite, registry, resumable, upstream

pytestmark = pytest.mark.slow


def test_a_manifest_names_what_is_missing_or_cut_short(tmp_path):
    checkpoint = tmp_path / "checkpoint_000000"
    (checkpoint / "sub").mkdir(parents=True)
    (checkpoint / "a.pkl").write_bytes(b"x" * 10)
    (checkpoint / "sub" / "b.pt").write_bytes(b"y" * 5)
    with pytest.raises(ValueError, match="has no rllib_factored_checkpoint.json"):
        resumable.check_whole(checkpoint)
    resumable.write_manifest(checkpoint, {"training_iteration": 3, "config": {"lr": 1}})
    assert resumable.check_whole(checkpoint) == {"counters": {"training_iteration": 3},
                                                 "files": {"a.pkl": 10, "sub/b.pt": 5}}
    (checkpoint / "sub" / "b.pt").write_bytes(b"y" * 2)
    with pytest.raises(ValueError, match=r"is not whole: sub/b.pt has 2 bytes of 5"):
        resumable.check_whole(checkpoint)
    (checkpoint / "sub" / "b.pt").unlink()
    with pytest.raises(ValueError, match=r"is not whole: sub/b.pt is missing"):
        resumable.check_whole(checkpoint)
    assert resumable.whole_checkpoints(tmp_path) == []


def test_progress_csv_keeps_one_history_when_a_restore_goes_back(tmp_path):
    """A trial restored from iteration 2 after it had logged 4 logs 3 and 4 again: the later rows win."""
    rows = [{"training_iteration": i, "r": i} for i in (1, 2, 3, 4)] + \
           [{"training_iteration": i, "r": 10 * i} for i in (3, 4, 5)]
    (tmp_path / "result.json").write_text("\n".join(json.dumps(r) for r in rows))
    upstream.rewrite_progress_csv(tmp_path)
    progress = pd.read_csv(tmp_path / "progress.csv")
    assert progress.to_dict("list") == {"training_iteration": [1, 2, 3, 4, 5], "r": [1, 2, 30, 40, 50]}


def build(run: str, env_config: dict):
    tune.register_env("nan-at", NaNAt)  # in this Ray session (Tune's registry lives in the session it was flushed to)
    config = (registry.algorithm_class(run).get_default_config().environment("nan-at", env_config=env_config)
              .env_runners(num_env_runners=0).debugging(seed=0))
    if run == "PPO":
        config.training(train_batch_size=100, minibatch_size=50, num_epochs=1)
    else:
        config.training(num_steps_sampled_before_learning_starts=20, train_batch_size=16).reporting(
            min_sample_timesteps_per_iteration=50)
    return finite.with_finite_checks(config).build_algo()


@pytest.mark.parametrize("run, where, message", [
    ("PPO", "reward", "env 'nan-at' (env_config {'at': 7, 'where': 'reward'}): the reward at step 7 of an episode "
                      "is nan"),
    ("PPO", "obs", "the observation at step 7 of an episode has nan at observation[1]"),
    ("FastDQN", "obs", "the observation at step 7 of an episode has nan at observation[1]"),
    ("FastDQN", "reward", "the reward at step 7 of an episode is nan"),
])
def test_the_first_nan_from_the_env_stops_the_trial_naming_the_env_step_and_key(ray_session, run, where, message):
    algo = build(run, {"at": 7, "where": where})
    with pytest.raises(finite.NonFiniteError, match=re.escape(message)):
        algo.train()
    algo.stop()


def test_a_loss_gone_to_inf_stops_the_trial_naming_the_loss_term(ray_session):
    """A finite reward too large for float32 (1e200): the env check passes it, the Q loss it trains becomes inf."""
    algo = build("FastDQN", {"at": 3, "where": "reward", "value": 1e200})
    with pytest.raises(finite.NonFiniteError, match=r"iteration 1: the learner's loss term 'qf_loss' is (inf|nan), .*"
                                                    r"'total_loss' is (inf|nan) \(module 'default_policy'\): training"):
        algo.train()
    algo.stop()


def test_a_nan_trial_fails_the_command_with_exit_1_and_its_cause_in_one_line(tmp_path, cli):
    """Through ``rllib train``'s own path: the checks are in every new-stack trial's config."""
    tune.register_env("nan-at", NaNAt)
    out = cli("train", "--run", "PPO", "--env", "nan-at", "--storage-path", tmp_path,
              "--config", json.dumps({"env_config": {"at": 5, "where": "reward"}, "train_batch_size": 100,
                                      "minibatch_size": 50, "num_epochs": 1, "num_env_runners": 0}),
              "--stop", '{"training_iteration": 3}')
    assert out.returncode == 1, out.stderr[-3000:]
    assert "NonFiniteError: env 'nan-at' (env_config {'at': 5, 'where': 'reward'}): the reward at step 5 of an " \
           "episode is nan" in out.stderr, out.stderr[-3000:]


class _RunsCode:
    """What a crafted checkpoint holds: unpickling it calls ``os.makedirs(path)``."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return os.makedirs, (self.path,)


def test_the_mcts_weights_file_loads_without_running_what_it_holds(tmp_path):
    import torch

    from rllib_factored.algorithms.factored_mcts import FactoredMCTS

    trainer = FactoredMCTS(config={"env": "rllib_factored/MultiCartPole-v0", "env_config": {"num_cartpoles": 2},
                                   "warmup_steps": 0})
    saved = tmp_path / "ckpt"
    saved.mkdir()
    trainer.save_checkpoint(str(saved))
    trainer.load_checkpoint(str(saved))  # its own file loads with weights_only=True
    marker = tmp_path / "code-ran"
    torch.save({"model": _RunsCode(str(marker))}, saved / "factored_mcts.pt")
    with pytest.raises(ValueError, match="holds more than tensors and plain values .*it is not loaded"):
        trainer.load_checkpoint(str(saved))
    assert not marker.exists()
    trainer.stop()


def test_the_command_tells_a_sigint_tune_handled_from_a_stop_without_one():
    """Tune handles SIGINT itself; the command still hears it (set_wakeup_fd), so that trials Tune stopped on its
    own (storage gone read-only, say) are a failed run (exit 1), not an interruption (130)."""
    from rllib_factored.run.interruption import Interruption

    with Interruption() as quiet:
        assert quiet.poll() is None
    with Interruption() as heard:
        previous = signal.signal(signal.SIGINT, lambda *a: None)  # as Tune's handler takes it
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
        finally:
            signal.signal(signal.SIGINT, previous)
        assert heard.poll() == signal.SIGINT and heard.exit_status() == 130


def test_a_lock_that_cannot_be_removed_is_a_warning_not_a_traceback(tmp_path, monkeypatch, capsys):
    """Storage gone read-only mid-run: releasing the run's lock fails, and the command's own error stays the one
    shown (a PermissionError at the lock's release used to end it in a traceback)."""
    from rllib_factored.core.outputs import LOCK, RunLock

    with RunLock(tmp_path / "run", "experiment 'x'"):
        def refuse(self, missing_ok=False):
            raise PermissionError(13, "Read-only file system")

        monkeypatch.setattr(Path, "unlink", refuse)
    monkeypatch.undo()
    assert "experiment 'x': could not remove the lock" in capsys.readouterr().err
    assert (tmp_path / "run" / LOCK).is_file()  # left, and a later run takes it over: its pid is this live one's


@contextlib.contextmanager
def made_read_only_later(folder: Path):
    """A folder, and a call that makes it read-only while a run writes in it: a tmpfs of its own remounted
    read-only where this process may mount (root, to whom mode bits do not apply), else its mode bits."""
    folder.mkdir()
    if os.geteuid() != 0:
        def read_only():
            for path in [folder, *folder.rglob("*")]:
                path.chmod(path.stat().st_mode & ~0o222)
        yield read_only
        for path in [folder, *folder.rglob("*")]:
            path.chmod(path.stat().st_mode | 0o200)
        return
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256m", "rllib-factored-test", str(folder)]).returncode:
        pytest.skip("root without the right to mount: no way here to make a folder read-only under it")
    try:
        yield lambda: subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=True)


def test_storage_gone_read_only_mid_run_is_a_failed_trial_and_exit_1(tmp_path, cli):
    """Tune reads a trial's error back from the storage; when the storage goes read-only, the trial that errored
    on it looked unfailed (exit 0, "0 failed"). The driver's own record names it, and the lock's release is a
    warning, not a traceback. The storage goes read-only once the trial's folder has its first result row."""
    store = tmp_path / "store"
    with made_read_only_later(store) as make_read_only:
        def when_the_first_result_is_written():
            deadline = time.monotonic() + 600
            while time.monotonic() < deadline:
                if any(p.stat().st_size for p in store.glob("bitflip-dqn/*/result.json")):
                    make_read_only()
                    return
                time.sleep(0.2)

        watcher = threading.Thread(target=when_the_first_result_is_written, daemon=True)
        watcher.start()
        run = cli("train", "-f", EXAMPLES / "bitflip_dqn.yaml", "--storage-path", store,
                  "--stop", '{"timesteps_total": 3000}', "--checkpoint-freq", "3",
                  "--config", json.dumps({"env_config": {"n_bits": 3}, "seed": 0, "model_config": {"dense": False},
                                          "min_sample_timesteps_per_iteration": 100,
                                          "num_steps_sampled_before_learning_starts": 100}))
        watcher.join(timeout=5)
    assert run.returncode == 1, (run.stdout[-2000:], run.stderr[-2000:])
    assert "bitflip-dqn: 1 trial(s), 1 failed" in run.stdout, run.stdout[-2000:]
    failed = re.search(r"  failed: (\w+): (.*)", run.stderr)
    assert failed and failed.group(1) in run.stdout and re.search("Read-only file system|Permission denied",
                                                                   failed.group(2))
    assert "could not remove the lock" in run.stderr and "Traceback" not in run.stderr[failed.start():]
