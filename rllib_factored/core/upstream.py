"""Every place this library leans on Ray's, RLlib's or Tune's private internals or works around their bugs.

Each piece has a test in ``tests/test_upstream.py`` that pins the upstream behaviour it relies on, so that a
Ray upgrade that changes one fails loudly here, in one place, rather than somewhere in a training.
"""

from __future__ import annotations

import functools
from typing import Callable, Mapping


def on_every_ray_init(hook: Callable[[], None]) -> None:
    """Runs ``hook`` after every later ``ray.init()`` in this process.

    Tune's registry (env creators, trainables) lives in the Ray session it was flushed to; a value registered
    before ``ray.init()`` must be registered again in the new session, as Tune itself does. Ray has no public
    hook for this: ``ray._private.worker._post_init_hooks`` is the one Tune uses.
    """
    import ray._private.worker

    if hook not in ray._private.worker._post_init_hooks:
        ray._private.worker._post_init_hooks.append(hook)


def registered_env_creator(env_id) -> Callable | None:
    """The creator ``ray.tune.register_env`` stored for ``env_id``, or None (Tune exposes no public lookup)."""
    from ray.tune.registry import ENV_CREATOR, _global_registry

    if isinstance(env_id, str) and _global_registry.contains(ENV_CREATOR, env_id):
        return _global_registry.get(ENV_CREATOR, env_id)
    return None


@functools.cache
def rllib_model_config_keys() -> frozenset[str]:
    """The keys RLlib's algorithms put into every module's model_config on their own
    (``AlgorithmConfig._model_config_auto_includes``: PPO's ``vf_share_layers``, DQN's ``double_q``, ...)."""
    from ray.rllib.algorithms.appo import APPOConfig
    from ray.rllib.algorithms.dqn import DQNConfig
    from ray.rllib.algorithms.impala import IMPALAConfig
    from ray.rllib.algorithms.ppo import PPOConfig

    return frozenset(k for c in (PPOConfig, APPOConfig, IMPALAConfig, DQNConfig)
                     for k in c()._model_config_auto_includes)


@functools.cache
def rllib_result_metrics() -> frozenset[str]:
    """The metric names RLlib's results use (``ray.rllib.utils.metrics``' constants: ``episode_return_mean``,
    ``num_env_steps_sampled_lifetime``, ...), the vocabulary of stop keys."""
    import ray.rllib.utils.metrics as metrics

    return frozenset(v for k, v in vars(metrics).items() if k.isupper() and isinstance(v, str))


def deprecated_config_keys(config) -> frozenset[str]:
    """The AlgorithmConfig keys RLlib keeps only as placeholders: they do nothing (``DEPRECATED_VALUE``)."""
    from ray._common.deprecation import DEPRECATED_VALUE

    return frozenset(k for k, v in config.to_dict().items() if isinstance(v, int) and not isinstance(v, bool)
                     and v == DEPRECATED_VALUE)


def trial_env_config(config) -> dict:
    """A trial's resolved ``env_config``, from the config Tune hands a ``tune.sample_from`` function.

    Tune 2.60 passes the trial's config itself; a function that reads the older spec dict
    (``spec["config"]``) fails on it and is called again with the spec, with a deprecation warning per trial.
    """
    return dict(config["env_config"])


def result_model_config(config: Mapping) -> dict | None:
    """The model_config of an RLlib algorithm, from its Tune result's config (``AlgorithmConfig.to_dict()``
    stores it under the private key ``_model_config``); None for a config that is not an algorithm's."""
    value = config.get("_model_config")
    return dict(value) if isinstance(value, Mapping) else None


def result_module_class(config: Mapping) -> str | None:
    """The RLModule class an RLlib algorithm's Tune result ran (``rl_module_spec``'s ``module_class``), by name."""
    spec = config.get("_rl_module_spec")
    module = getattr(spec, "module_class", None)
    return getattr(module, "__name__", None) if module is not None else None


def rewrite_progress_csv(trial_dir) -> None:
    """Rewrites a trial's ``progress.csv`` from its ``result.json``, which Tune keeps whole, as one history.

    Tune's ``CSVLoggerCallback`` continues a resumed trial's file with the fields of the first result after
    the restore, not the header's, so the file's rows stop matching its header (pandas: "Expected 106 fields,
    saw 107"). And a trial restored from a checkpoint older than its last result (after a SIGKILL, or a
    restart after a failure) logs those iterations again: the rows from the restore on replace the ones they
    repeat. The rows are Tune's own ``flatten_dict(result, delimiter="/")``, without the config.
    """
    import json
    from pathlib import Path

    import pandas as pd
    from ray.tune.utils import flatten_dict

    if trial_dir is None:  # a trial that never started
        return
    trial_dir = Path(trial_dir)
    source = trial_dir / "result.json"
    if not source.is_file():
        return
    rows = []
    for line in source.read_text().splitlines():
        if line.strip():
            result = json.loads(line)
            result.pop("config", None)
            iteration = result.get("training_iteration")
            if iteration is not None:  # a restore went back: what came after it in the old run is replaced
                rows = [r for r in rows if r.get("training_iteration", -1) < iteration]
            rows.append(flatten_dict(result, delimiter="/"))
    if rows:
        pd.DataFrame(rows).to_csv(trial_dir / "progress.csv", index=False)


def trial_checkpoint_counters(trial) -> dict | None:
    """The metrics of the checkpoint a Tune trial would be restored from (its checkpoint manager's latest), or
    None. Tune has no public view of a trial's checkpoint before it runs."""
    latest = trial.run_metadata.checkpoint_manager.latest_checkpoint_result
    return dict(latest.metrics) if latest is not None else None


def set_trial_checkpoint(trial, folder: str, counters: dict, last_index: int) -> None:
    """Makes a Tune trial restore from the checkpoint at ``folder`` (registered as Tune registers one a trainable
    reports: ``Trial.on_checkpoint``, metrics and all) and write its next checkpoint after folder number
    ``last_index`` (``StorageContext.current_checkpoint_index``, which Tune increments before each save).

    Checkpoints the trial's saved state names but ``num_to_keep`` has deleted since (a run cut off between a
    save and the next state snapshot) are forgotten first: Tune's manager would delete the oldest of them on
    registering, and fails on a folder that is not there (``_delete_fs_path`` checks it is a directory first)."""
    from pyarrow.fs import FileType
    from ray.train._internal.session import _TrainingResult
    from ray.tune import Checkpoint

    manager = trial.run_metadata.checkpoint_manager
    manager._checkpoint_results = [
        r for r in manager._checkpoint_results
        if r.checkpoint.filesystem.get_file_info(r.checkpoint.path).type != FileType.NotFound]
    trial.on_checkpoint(_TrainingResult(checkpoint=Checkpoint(folder, trial.storage.storage_filesystem),
                                        metrics=dict(counters)))
    trial.storage.current_checkpoint_index = last_index


def kill_local_ray_processes() -> None:
    """Ends the Ray processes this driver's ``ray.init()`` started (none where it attached to a cluster), at once.

    Ray has no public call for a driver that cannot wait for ``ray.shutdown()``: the node it started is
    ``ray._private.worker._global_node``, and ``kill_all_processes`` is what ``ray.shutdown`` calls on it.
    """
    import ray._private.worker

    node = getattr(ray._private.worker, "_global_node", None)
    if node is not None and getattr(node, "head", False):
        try:
            node.kill_all_processes(check_alive=False, allow_graceful=False, wait=False)
        except Exception:  # the driver is going down; what could not be killed ends with the session
            pass


def old_stack_replay_buffer(config):
    """The old API stack's local replay buffer, built without ray-project/ray#60491.

    RLlib 2.60's ``Algorithm._create_local_replay_buffer_if_necessary`` tests ``"EpisodeReplayBuffer" in
    config["replay_buffer_config"]["type"]``, a TypeError once the old stack has resolved the type to a class.
    """
    from ray.rllib.utils.from_config import from_config
    from ray.rllib.utils.replay_buffers import ReplayBuffer

    buffer_config = config.get("replay_buffer_config")
    if not buffer_config or buffer_config.get("no_local_replay_buffer"):
        return None
    return from_config(ReplayBuffer, buffer_config)


def reseed_after_restore(algorithm, **kwargs) -> None:
    """An ``on_checkpoint_loaded`` callback: gives a restored algorithm's env runners (and its own process, where
    the learner draws minibatches) fresh seeds derived from ``(seed, worker, iteration)``.

    RLlib checkpoints no random state: a restored seeded algorithm seeds its env runners as a new one does, and
    its first iteration after ``--resume`` replays the episodes of iteration 1 (same resets, same draws). With
    this the run after a restore is new, and a second restore from the same checkpoint gives the same run.
    Episodes that were running at the interruption are lost either way (RLlib does not checkpoint them).
    """
    import numpy as np
    from ray.rllib.utils.debug import update_global_seed_if_necessary

    config = algorithm.config
    if config.seed is None:
        return

    def seed_for(worker_index: int) -> int:
        return int(np.random.SeedSequence([config.seed, worker_index + 1, algorithm.iteration]).generate_state(1)[0])

    def reseed(runner) -> None:
        seed_next_reset(runner, seed_for(runner.worker_index or 0) + (1_000_000 if runner.config.in_evaluation else 0))
        update_global_seed_if_necessary(runner.config.framework_str, runner._seed)

    update_global_seed_if_necessary(config.framework_str, seed_for(-1))
    for group in (algorithm.env_runner_group, getattr(algorithm, "eval_env_runner_group", None)):
        if group is not None:
            group.foreach_env_runner(reseed, local_env_runner=True)


def seed_next_reset(runner, seed: int) -> None:
    """Makes an env runner's next ``sample`` reset its envs with ``seed`` (``SingleAgentEnvRunner`` seeds only its
    first reset, from the private ``_seed``, where ``_needs_initial_reset`` says one is due)."""
    runner._seed = int(seed)
    runner._needs_initial_reset = True


def reseeding_after_restore(config):
    """``config`` with :func:`reseed_after_restore` among its ``on_checkpoint_loaded`` callbacks (once)."""
    hooks = config.callbacks_on_checkpoint_loaded
    hooks = [] if hooks is None else list(hooks) if isinstance(hooks, (list, tuple)) else [hooks]
    if reseed_after_restore not in hooks:
        config.callbacks(on_checkpoint_loaded=[*hooks, reseed_after_restore])
    return config


def sync_weights_from_learners(algorithm, policies, inference_only: bool) -> None:
    """``EnvRunnerGroup.sync_weights(from_worker_or_learner_group=learner_group, ...)`` without its ``ray.put``
    of the whole module state when no remote env runner is there to read it.

    RLlib 2.60 puts the state into the object store on every sync, remote env runners or not, then hands the
    local env runner the same state directly: with the env runner on the driver (``num_env_runners=0``) the
    put is pure cost, about 3 ms a sync of a small Q network on CPU, and FastDQN syncs after every round.
    """
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_RL_MODULE
    from ray.rllib.utils.metrics import WEIGHTS_SEQ_NO

    group = algorithm.env_runner_group
    if group.num_remote_workers() or group.local_env_runner is None:
        group.sync_weights(from_worker_or_learner_group=algorithm.learner_group, policies=policies,
                           global_vars=None, inference_only=inference_only)
        return
    state = algorithm.learner_group.get_state(
        components=[f"{COMPONENT_LEARNER}/{COMPONENT_RL_MODULE}/{p}" for p in policies],
        inference_only=inference_only)[COMPONENT_LEARNER]
    group.local_env_runner.set_state({k: v for k, v in state.items() if k in (COMPONENT_RL_MODULE, WEIGHTS_SEQ_NO)})


def apply_finite_gradients(learner, gradients_dict) -> bool:
    """``TorchLearner.apply_gradients`` in its default setting, with one finiteness test of all the gradients
    instead of two per parameter tensor; returns False, having done nothing, where RLlib's own must run.

    RLlib 2.60 tests ``isfinite(grad).all()`` for each tensor (to zero a non-finite one) and again for each
    before ``optimizer.step()``: two small ops and a host sync per tensor, about 0.25 ms an update of an
    8-tensor Q network on CPU. All gradients are finite when their total norm is; where it is not (a non-finite
    gradient, or an overflow), or where RLlib's step does more (a grad scaler, torch lr schedulers,
    ``torch_skip_nan_gradients``), RLlib's ``apply_gradients`` is left to do it.
    """
    import torch

    grads = [g for g in gradients_dict.values() if g is not None]
    if (not grads or learner.config.torch_skip_nan_gradients or learner._grad_scalers is not None
            or learner._lr_scheduler_classes is not None
            or not bool(torch.isfinite(torch.nn.utils.get_total_norm(grads)))):
        return False
    for pid, grad in gradients_dict.items():
        learner._params[pid].grad = grad
    for module_id, optimizer_names in learner._module_optimizers.items():
        for name in optimizer_names:
            learner.get_optimizer(module_id, name).step()
    return True


#: RLlib's result keys of the training return (its exploring policy's) and the greedy evaluation's return.
EPISODE_RETURN, EVAL_EPISODE_RETURN = "env_runners/episode_return_mean", "evaluation/env_runners/episode_return_mean"
#: Where a result's nested metric is copied, flat, for Tune to score checkpoints by it.
SCORE_PREFIX = "checkpoint_score/"


def checkpoint_score_key(metric: str) -> str:
    """The result key Tune's ``checkpoint_score_attribute`` must name to score checkpoints by ``metric`` (a nested
    key such as ``evaluation/env_runners/episode_return_mean``). Tune 2.60's checkpoint manager sorts by a flattened
    result but first looks the key up in the nested one (``score_attr in checkpoint_result.metrics``), so a nested
    key never matches and the checkpoints are kept by age, silently: :func:`with_checkpoint_scores` copies each
    metric to a flat key that does."""
    return SCORE_PREFIX + metric


def metric_value(result: dict, metric: str):
    """A result's value of ``metric``: nested as RLlib reports it ("/"-separated), or flat as this library's own
    trainables do (FactoredMCTS); None where it has none."""
    value = result.get(metric)
    if value is None:
        value = result
        for part in metric.split("/"):
            value = value.get(part) if isinstance(value, dict) else None
    return value


def with_checkpoint_scores(result: dict, metrics) -> dict:
    """``result`` with each of ``metrics`` that it holds (:func:`metric_value`) also at its flat score key."""
    for metric in metrics:
        value = metric_value(result, metric)
        if isinstance(value, (int, float)):
            result[checkpoint_score_key(metric)] = value
    return result
