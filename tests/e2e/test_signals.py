"""What real runs meet, run as a user meets it: SIGTERM (to the command, or to its whole process group as
``timeout`` and SLURM send it), SIGKILL, a checkpoint cut off half-way, then ``--resume``.

The rule every case checks: the command says it was interrupted, in its own words, with a documented exit status,
and ``--resume`` goes on from the iteration after the newest whole checkpoint the trial has on disk.
"""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import left_in_group

from rllib_factored.core import resumable

pytestmark = pytest.mark.slow

CONFIG = {"env_config": {"n_bits": 3}, "rl_module": "factored", "train_batch_size": 200, "minibatch_size": 100,
          "num_epochs": 1, "num_env_runners": 0, "seed": 0}


def args(storage: Path, iterations: int = 12) -> list[str]:
    return ["rllib", "train", "--run", "PPO", "--env", "rllib_factored/BitFlip-v0", "--storage-path", str(storage),
            "--experiment-name", "x", "--checkpoint-freq", "1", "--config", json.dumps(CONFIG),
            "--stop", json.dumps({"training_iteration": iterations})]


def start_and_signal(storage: Path, at_iteration: int, sig: int, group: bool = False, env=None):
    """Starts a run, sends ``sig`` (to its process group with ``group``) once it reports ``at_iteration``;
    returns (exit status, stdout, stderr, seconds from the signal to the exit)."""
    proc = subprocess.Popen(args(storage), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, **(env or {})})
    out = []
    for line in proc.stdout:
        out.append(line)
        if f"iter {at_iteration:4d}" in line:
            break
    sent = time.monotonic()
    os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
    rest, err = proc.communicate(timeout=120)
    return proc.returncode, "".join(out) + rest, err, time.monotonic() - sent, proc.pid


def trial_dir(storage: Path) -> Path:
    (trial,) = [p for p in (storage / "x").iterdir() if p.is_dir() and p.name.startswith("PPO")]
    return trial


def newest_whole(trial: Path) -> int:
    return resumable.whole_checkpoints(trial)[-1][0]


def settled(trial: Path, quiet_s: float = 3.0, limit_s: float = 60.0) -> None:
    """Waits until no checkpoint has appeared in the trial folder for ``quiet_s`` seconds."""
    start, last, seen = time.monotonic(), time.monotonic(), None
    while time.monotonic() - start < limit_s:
        now = sorted(p.name for p in trial.glob("checkpoint_*/" + resumable.MANIFEST))
        if now != seen:
            seen, last = now, time.monotonic()
        elif time.monotonic() - last >= quiet_s:
            return
        time.sleep(0.2)


def run_while_it_progresses(command: list[str], stall_s: float = 300.0) -> subprocess.CompletedProcess:
    """Runs ``command`` to its end as long as it keeps printing: a run that prints no line for ``stall_s`` seconds
    is stuck and is stopped (its process group), a slow one on a busy machine is waited for."""
    import threading

    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines, errors, last = [], [], [time.monotonic()]

    def read(stream, into):
        for line in stream:
            into.append(line)
            last[0] = time.monotonic()

    readers = [threading.Thread(target=read, args=(proc.stdout, lines), daemon=True),
               threading.Thread(target=read, args=(proc.stderr, errors), daemon=True)]
    for reader in readers:
        reader.start()
    while proc.poll() is None:
        if time.monotonic() - last[0] > stall_s:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            raise AssertionError(f"{command[:3]} printed nothing for {stall_s:.0f} s: stuck\n{''.join(errors)[-3000:]}")
        time.sleep(0.5)
    for reader in readers:
        reader.join(timeout=30)
    return subprocess.CompletedProcess(command, proc.returncode, "".join(lines), "".join(errors))


def resume(storage: Path):
    out = run_while_it_progresses([*args(storage), "--resume"])
    iterations = [int(line.split(" iter ")[1].split()[0]) for line in out.stdout.splitlines() if " iter " in line]
    return out, iterations


def test_sigterm_stops_gracefully_and_resume_goes_on_after_the_newest_checkpoint(tmp_path):
    status, out, err, _, _ = start_and_signal(tmp_path, 4, signal.SIGTERM)
    assert status == 143, err[-3000:]
    assert err.count("rllib: interrupted by SIGTERM: 1 trial(s) of 'x' did not finish; go on with the same "
                     "command and --resume") == 1, err[-3000:]
    # one summary, in the command's words: not Tune's own hints beside it
    assert "Tuner.restore" not in err and "Stop signal received" not in err and "Traceback" not in err
    assert "x: 1 trial(s): 0 finished, 0 failed, 1 interrupted" in out, out[-2000:]
    settled(trial_dir(tmp_path))
    newest = newest_whole(trial_dir(tmp_path))
    assert newest >= 3
    resumed, iterations = resume(tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert iterations[0] == newest + 1 and iterations[-1] == 12
    progress = pd.read_csv(trial_dir(tmp_path) / "progress.csv")
    assert progress["training_iteration"].tolist() == list(range(1, 13))  # one history, no iteration twice


def test_sigterm_to_the_process_group_ends_the_command_and_ray_with_it(tmp_path):
    """``timeout`` and SLURM signal the whole group: Ray's own processes die with the driver's, Tune's graceful stop
    would wait on them forever, and the command gives up after its grace instead."""
    status, out, err, seconds, pid = start_and_signal(tmp_path, 4, signal.SIGTERM, group=True)
    assert status == 143 and "rllib: interrupted by SIGTERM" in err, err[-3000:]
    assert seconds < 30
    left = left_in_group(pid, limit_s=20)  # they are signalled; on a loaded machine dying takes them a few seconds
    assert not left, f"processes of the run's group still there 20 s after the command ended: {left}"
    settled(trial_dir(tmp_path))  # Ray's workers keep groups of their own, and may outlive the node a moment
    newest = newest_whole(trial_dir(tmp_path))
    resumed, iterations = resume(tmp_path)
    assert resumed.returncode == 0 and iterations[0] == newest + 1, resumed.stdout[-3000:]


def test_after_sigkill_resume_goes_on_from_the_newest_whole_checkpoint_not_tunes_snapshot(tmp_path):
    """Tune's experiment state is a snapshot taken every 10 s or more (here: only at the start): after a SIGKILL it
    names an older checkpoint than the trial wrote, or none. The newest checkpoint is also cut short here, as a copy
    to storage cut off half-way leaves it: the newest whole one before it wins."""
    status, _, _, _, driver = start_and_signal(tmp_path, 8, signal.SIGKILL,
                                               env={"TUNE_GLOBAL_CHECKPOINT_S": "100000"})
    assert status == -signal.SIGKILL
    trial = trial_dir(tmp_path)
    settled(trial)  # the trial's actor outlives its driver a moment, and may still write a checkpoint
    *_, (before, _, _), (newest, folder, _) = resumable.whole_checkpoints(trial)
    assert newest >= 6  # the checkpoint of the iteration it had just reported may not be on disk yet
    biggest = max((p for p in Path(folder).rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    biggest.write_bytes(biggest.read_bytes()[:100])  # cut off half-way
    resumed, iterations = resume(tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert iterations[0] == before + 1 == newest, resumed.stdout[-3000:]
    assert f"goes on from checkpoint_{before - 1:06d} (iteration {before}), the newest whole checkpoint on disk; " \
           f"the run's saved state named none" in resumed.stdout
    # the checkpoints written after the resume come after every folder there was, not over one of them
    assert (trial / f"checkpoint_{newest - 1:06d}" / biggest.relative_to(folder)).stat().st_size == 100
    # the killed driver's Ray (its session: its process group) ends without it: its agents notice their raylet is
    # gone, within about a minute (60 s measured here; by now the resume has taken longer)
    assert not left_in_group(driver, limit_s=120), "the killed driver's Ray processes outlived it"


def test_a_second_run_into_the_same_folder_is_refused_while_the_first_holds_it(tmp_path, capsys):
    from rllib_factored.commands.cli import main

    first = subprocess.Popen(args(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in first.stdout:
        if " iter " in line:
            break
    code = main(args(tmp_path)[1:])
    err = capsys.readouterr().err
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=120)
    assert code == 2 and f"experiment 'x': {str(tmp_path / 'x')!r} is in use by another run (pid {first.pid} on" in err, err
    assert first.returncode == 130
    # once it has ended (here: interrupted, the lock released), the folder is free again: --resume goes on
    assert not (tmp_path / "x" / ".rllib_factored.lock").exists()
