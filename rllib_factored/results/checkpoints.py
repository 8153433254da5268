"""Finding what ``rllib train`` wrote: a checkpoint folder or a trial's newest whole one, the best one by its return
(``--best``), which stack wrote it, and its files read far enough to know it can be played, before Ray starts."""

from __future__ import annotations

import json
import pickle
import warnings
from pathlib import Path

import numpy as np

from rllib_factored.core import resumable, upstream


def find_checkpoint(path) -> Path:
    """The checkpoint folder ``path`` names: itself, or a trial folder's newest whole ``checkpoint_*``
    (:mod:`rllib_factored.core.resumable`'s manifest; the last by name where none has one, as RLlib's own
    ``algo.save()`` writes them). A checkpoint cut short is a ValueError naming the file that is missing or short."""
    path = Path(path).expanduser().absolute()
    if not path.exists():
        raise ValueError(f"checkpoint {str(path)!r} does not exist")
    if checkpoint_kind(path) is None and path.is_dir():
        folders = sorted(p for p in path.glob("checkpoint_*") if p.is_dir())
        whole = resumable.whole_checkpoints(path)
        if whole:
            chosen = Path(whole[-1][1])
            newer = [p for p in folders if p.name > chosen.name]
            if newer:  # the newest is cut short: say which was skipped and why, not only which one plays
                try:
                    resumable.check_whole(newer[-1])
                    why = "it has no manifest"
                except ValueError as e:
                    why = str(e)
                warnings.warn(f"skipped {newer[-1].name}, the newest checkpoint ({why}); using {chosen.name}, the "
                              f"newest whole one", SkippedCheckpointWarning, stacklevel=2)
            return chosen
        if any((p / resumable.MANIFEST).is_file() for p in folders):
            resumable.check_whole(folders[-1])  # none is whole: the newest one's missing file, named
        found = [p for p in folders if checkpoint_kind(p) is not None]
        if found:
            return found[-1]
    if (path / resumable.MANIFEST).is_file():
        resumable.check_whole(path)
    if checkpoint_kind(path) is None:
        raise ValueError(f"{str(path)!r} is not a checkpoint rllib train wrote (no rllib_checkpoint.json, "
                         f"algorithm_state.pkl or factored_mcts.pt, nor a checkpoint_* folder in it)")
    return path


class SkippedCheckpointWarning(UserWarning):
    """A trial folder's newest checkpoint was cut short, and an older whole one is used instead."""


def best_checkpoint(trial_folder) -> tuple[Path, str]:
    """The trial folder's whole checkpoint with the best return at its iteration (its ``result.json``): the greedy
    evaluation's where the trial evaluated (``--eval-interval``), else the training return; and a line saying
    which and why."""
    from rllib_factored.results.analysis import EVAL_RETURN, RETURN

    folder = Path(trial_folder).expanduser().absolute()
    whole = resumable.whole_checkpoints(folder) if folder.is_dir() else []
    if not whole:
        raise ValueError(f"--best: {str(folder)!r} is not a trial folder with whole checkpoints (rllib train writes "
                         f"them; --checkpoint-freq N takes one every N iterations)")
    try:
        rows = [json.loads(line) for line in (folder / "result.json").read_text().splitlines() if line.strip()]
    except (OSError, ValueError) as e:
        raise ValueError(f"--best: {folder / 'result.json'} cannot be read ({type(e).__name__}: {e})") from None
    by_iteration = {int(r.get("training_iteration", 0)): r for r in rows}
    metric = EVAL_RETURN if any(upstream.metric_value(r, EVAL_RETURN) is not None for r in rows) else RETURN
    values = {i: upstream.metric_value(by_iteration.get(i, {}), metric) for i, _, _ in whole}
    scored = [(values[i], i, path) for i, path, _ in whole
              if isinstance(values[i], (int, float)) and np.isfinite(values[i])]
    if not scored:
        raise ValueError(f"--best: no checkpoint of {str(folder)!r} is at an iteration that reported {metric}")
    value, iteration, path = max(scored, key=lambda s: (s[0], s[1]))
    which = "greedy evaluation return" if metric == EVAL_RETURN else "training return"
    return Path(path), (f"the best of {len(scored)} checkpoints by the {which}: {Path(path).name} (iteration "
                        f"{iteration}, {value:.3f})")


def checkpoint_kind(path: Path) -> str | None:
    """Which wrote the checkpoint: "mcts" (FactoredMCTS), "new-stack" or "old-stack" RLlib; None: not a checkpoint."""
    if (path / "factored_mcts.pt").is_file():
        return "mcts"
    if (path / "class_and_ctor_args.pkl").is_file():
        return "new-stack"
    if (path / "algorithm_state.pkl").is_file() or (path / "rllib_checkpoint.json").is_file():
        return "old-stack"
    return None


def checkpoint_env(checkpoint) -> str | None:
    """The env id a checkpoint's algorithm trained in (None where the checkpoint does not say)."""
    path = find_checkpoint(checkpoint)
    if checkpoint_kind(path) == "new-stack":
        (config_dict, *_), _ = read_pickle(path / "class_and_ctor_args.pkl")["ctor_args_and_kwargs"]
        return config_dict.get("env")
    params = path.parent / "params.json"
    return json.loads(params.read_text()).get("env") if params.is_file() else None


def read_pickle(file: Path):
    """A checkpoint's pickle file, or a ValueError naming it: missing, cut short, or not what RLlib wrote."""
    try:
        with open(file, "rb") as f:
            return pickle.load(f)
    except FileNotFoundError:
        raise ValueError(f"checkpoint {str(file.parent)!r} has no {file.name}") from None
    except (pickle.UnpicklingError, EOFError, OSError, AttributeError, ImportError, IndexError, TypeError) as e:
        raise ValueError(f"checkpoint file {str(file)!r} cannot be read, it is cut short or broken "
                         f"({type(e).__name__}: {e})") from None


def check_module_weights(path: Path) -> None:
    """A new-stack checkpoint must hold its module's weights: RLlib restores the parts it finds, and a checkpoint
    without ``learner_group/`` would play freshly initialised weights."""
    if not list((path / "learner_group" / "learner" / "rl_module").glob("*/module_state.pkl")):
        raise ValueError(f"checkpoint {str(path)!r} holds no module weights "
                         f"(learner_group/learner/rl_module/<module>/module_state.pkl): evaluating it would play "
                         f"freshly initialised weights")


def check_readable(checkpoint) -> Path:
    """The checkpoint folder, its files read far enough to know it can be played (before Ray starts): a
    new-stack one's algorithm and its module's weights; a ValueError naming what is missing or broken."""
    path = find_checkpoint(checkpoint)
    if checkpoint_kind(path) == "new-stack":
        read_pickle(path / "class_and_ctor_args.pkl")
        check_module_weights(path)
    return path
