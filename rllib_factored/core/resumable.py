"""Checkpoints that say whether they are whole, and trials that go on from the newest whole one on disk.

Tune resumes a trial from the checkpoint its last experiment-state snapshot names, and it writes that snapshot
every ten seconds or more. A run stopped by SIGKILL, or by a SIGTERM that took Ray down with it, therefore goes on
from an older checkpoint than the trial had written, or from iteration 1. A checkpoint cut off while it was being
copied to storage looks like any other.

:class:`WholeCheckpoints` makes every checkpoint a trainable class writes end with a manifest (:data:`MANIFEST`:
each file and its size, and the Tune counters at that iteration); :func:`rllib_factored.run.trial.trainable` gives it
to every class a trial runs.
The :class:`NewestCheckpointFirst` callback makes a resumed trial go on from the newest whole checkpoint in its own
folder, whatever the snapshot says.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ray.tune import Callback

from rllib_factored.core import upstream

MANIFEST = "rllib_factored_checkpoint.json"
#: The counters ``Trainable.restore`` reads from a checkpoint's metrics, and RLlib's step count (progress lines).
COUNTERS = ("training_iteration", "time_total_s", "timesteps_total", "episodes_total", "num_env_steps_sampled_lifetime")


def write_manifest(checkpoint_dir, result: dict | None) -> None:
    """Writes the manifest of a finished checkpoint folder: its files' sizes and the counters of ``result``."""
    root = Path(checkpoint_dir)
    files = {p.relative_to(root).as_posix(): p.stat().st_size for p in sorted(root.rglob("*"))
             if p.is_file() and p.name != MANIFEST}
    counters = {k: (result or {}).get(k) for k in COUNTERS if (result or {}).get(k) is not None}
    (root / MANIFEST).write_text(json.dumps({"counters": counters, "files": files}))


def check_whole(checkpoint_dir, filesystem=None) -> dict:
    """The manifest of a checkpoint folder whose files are all there, each of the size it was written with; a
    ValueError naming the first file that is missing or cut short otherwise (or the manifest, where it is)."""
    fs, path = _filesystem(checkpoint_dir, filesystem)
    manifest_path = f"{path}/{MANIFEST}"
    try:
        with fs.open_input_stream(manifest_path) as f:
            manifest = json.loads(f.read())
        files, counters = dict(manifest["files"]), dict(manifest["counters"])
    except FileNotFoundError:
        raise ValueError(f"checkpoint {path!r} has no {MANIFEST} (it was cut off while being written, or not "
                         f"written by rllib train)") from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"checkpoint {path!r}: {MANIFEST} cannot be read ({type(e).__name__}: {e})") from None
    sizes = _sizes(fs, path)
    for name, size in files.items():
        if name not in sizes:
            raise ValueError(f"checkpoint {path!r} is not whole: {name} is missing")
        if sizes[name] != size:
            raise ValueError(f"checkpoint {path!r} is not whole: {name} has {sizes[name]:,} bytes of {size:,}")
    return {"counters": counters, "files": files}


def whole_checkpoints(trial_dir, filesystem=None) -> list[tuple[int, str, dict]]:
    """``(iteration, path, counters)`` of every whole checkpoint with a manifest in a trial folder, oldest first."""
    fs, path = _filesystem(trial_dir, filesystem)
    found = []
    for folder in _checkpoint_folders(fs, path):
        try:
            counters = check_whole(folder, fs)["counters"]
        except ValueError:
            continue
        found.append((int(counters.get("training_iteration", 0)), folder, counters))
    return sorted(found, key=lambda item: item[0])


def _checkpoint_folders(fs, path: str) -> list[str]:
    from pyarrow.fs import FileSelector, FileType

    try:
        infos = fs.get_file_info(FileSelector(path, recursive=False))
    except (FileNotFoundError, OSError):
        return []
    return sorted(i.path for i in infos if i.type == FileType.Directory and i.base_name.startswith("checkpoint_"))


def _sizes(fs, path: str) -> dict[str, int]:
    from pyarrow.fs import FileSelector, FileType

    infos = fs.get_file_info(FileSelector(path, recursive=True))
    return {i.path[len(path) + 1:]: i.size for i in infos if i.type == FileType.File}


def _filesystem(path, filesystem):
    from pyarrow.fs import LocalFileSystem

    path = str(path)
    return (filesystem, path.rstrip("/")) if filesystem is not None else \
        (LocalFileSystem(), os.path.abspath(os.path.expanduser(path)))


class WholeCheckpoints:
    """For a Tune class trainable: each checkpoint it saves ends with its manifest (:func:`write_manifest`)."""

    def save_checkpoint(self, checkpoint_dir):
        out = super().save_checkpoint(checkpoint_dir)
        counters = dict(self._last_result or {})
        counters.setdefault("training_iteration", self.iteration)
        write_manifest(checkpoint_dir, counters)
        return out


class NewestCheckpointFirst(Callback):
    """A Tune callback: before a resumed run starts its first trial, each trial to go on starts from the newest whole
    checkpoint in its folder where that is newer than the one Tune's experiment-state snapshot names. Tune then
    restores it (``Trainable.restore`` with its counters), brings back the trial's result files with it, and
    numbers the next checkpoints after every folder there is."""

    def __init__(self):
        self._looked = False

    def setup(self, **info):  # a resumed run brings the callback back
        self._looked = False

    def on_step_begin(self, iteration, trials, **info):
        if self._looked:
            return
        self._looked = True
        for trial in trials:
            if trial.status == trial.PENDING and trial.storage is not None:
                _go_on_from_newest(trial)


def _go_on_from_newest(trial) -> None:
    storage = trial.storage
    found = whole_checkpoints(storage.trial_fs_path, storage.storage_filesystem)
    known = upstream.trial_checkpoint_counters(trial)
    known_iteration = int((known or {}).get("training_iteration", 0))
    if not found or found[-1][0] <= known_iteration:
        return
    iteration, folder, counters = found[-1]
    indices = [int(f.rsplit("_", 1)[-1]) for f in _checkpoint_folders(storage.storage_filesystem,
                                                                       storage.trial_fs_path)
               if f.rsplit("_", 1)[-1].isdigit()]
    upstream.set_trial_checkpoint(trial, folder, counters, last_index=max(indices))
    logged = _last_logged_iteration(storage)
    gap = (f"; its log was saved up to iteration {logged}, so its curve has no points for iterations "
           f"{logged + 1}-{iteration}" if logged < iteration else "")
    print(f"{trial.trial_id} goes on from {os.path.basename(folder)} (iteration {iteration}), the newest whole "
          f"checkpoint on disk; the run's saved state named "
          f"{'iteration ' + str(known_iteration) if known else 'none'}{gap}", flush=True)


def _last_logged_iteration(storage) -> int:
    """The last iteration in the trial's ``result.json`` in storage (Tune uploads it with each state snapshot)."""
    try:
        with storage.storage_filesystem.open_input_stream(f"{storage.trial_fs_path}/result.json") as f:
            lines = f.read().decode().splitlines()
        return int(json.loads(next(line for line in reversed(lines) if line.strip())).get("training_iteration", 0))
    except (FileNotFoundError, OSError, StopIteration, ValueError):
        return 0
