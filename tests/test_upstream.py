"""Pins the Ray / RLlib / Tune behaviour that rllib_factored.core.upstream relies on: a Ray upgrade that changes one
fails here, by name. (ray-project/ray#60491, the old-stack DQN crash that ``old_stack_replay_buffer`` works
around, is pinned in tests/test_old_stack.py, which needs a Ray session.)"""

import logging

import pytest
import ray
from ray import tune
from ray.rllib.algorithms.dqn import DQNConfig
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.tune.registry import register_env
from ray.tune.search.variant_generator import generate_variants

import rllib_factored
from rllib_factored.algorithms.rl_modules import FactoredPPOModule
from rllib_factored.core import upstream


def test_post_init_hooks_run_after_every_ray_init(own_ray):
    calls = []

    def hook():
        calls.append(ray.is_initialized())

    upstream.on_every_ray_init(hook)
    upstream.on_every_ray_init(hook)  # once, however often it is asked
    for _ in range(2):
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
        try:  # rllib_factored's own hook registered its trainers by name in this session too
            assert tune.registry.get_trainable_cls("FactoredMCTS").__name__ == "FactoredMCTS"
        finally:
            ray.shutdown()
    assert calls == [True, True]


def test_registered_env_creators_are_found_and_others_are_not():
    register_env("test/Upstream-v0", lambda config: config)
    assert upstream.registered_env_creator("test/Upstream-v0")({"a": 1}) == {"a": 1}
    assert upstream.registered_env_creator("test/Nowhere-v0") is None
    assert upstream.registered_env_creator(5) is None


def test_the_keys_rllib_adds_to_model_config_are_the_auto_includes():
    keys = upstream.rllib_model_config_keys()
    assert set(PPOConfig().model_config) <= keys and set(DQNConfig().model_config) <= keys
    assert {"vf_share_layers", "double_q", "dueling", "epsilon", "num_atoms"} <= keys


def test_sample_from_sees_the_trials_resolved_env_config(caplog):
    """Tune hands a sample_from function the trial's config (a Tuner's param_space, resolved); a function that
    reads the older spec dict makes Tune warn per trial, which this would show."""
    space = {"env_config": {"n": tune.grid_search([2, 3])}, "seen": tune.sample_from(upstream.trial_env_config)}
    ray_logger = logging.getLogger("ray")  # does not propagate to the root logger caplog listens on
    ray_logger.addHandler(caplog.handler)
    try:
        assert [resolved["seen"] for _, resolved in generate_variants(space)] == [{"n": 2}, {"n": 3}]
    finally:
        ray_logger.removeHandler(caplog.handler)
    assert "deprecated" not in caplog.text, caplog.text


def test_an_algorithm_config_dict_carries_its_model_config_and_module_spec():
    config = rllib_factored.with_factored_model(PPOConfig().environment("rllib_factored/BitFlip-v0",
                                                                        env_config={"n_bits": 2}), dense=True)
    as_dict = config.to_dict()
    assert upstream.result_model_config(as_dict)["dense"] is True
    assert upstream.result_module_class(as_dict) == "FactoredPPOModule"
    assert isinstance(as_dict["_rl_module_spec"], RLModuleSpec)
    assert as_dict["_rl_module_spec"].module_class is FactoredPPOModule
    plain = PPOConfig().to_dict()
    assert upstream.result_module_class(plain) is None and upstream.result_model_config({"dense": 1}) is None


def test_tunes_csv_logger_continues_a_resumed_file_with_other_fields(tmp_path):
    """Why upstream.rewrite_progress_csv exists: after a restore Tune appends rows with the new result's fields
    under the old header. When this fails, Tune fixed it: drop the rewrite."""
    import json

    import pandas as pd
    from ray.tune.logger import CSVLoggerCallback

    class Trial:  # what the callback reads of a trial
        checkpoint = None
        local_path = str(tmp_path)

        def init_local_path(self):
            tmp_path.mkdir(exist_ok=True)

    trial = Trial()
    for results in ([{"a": 1}], [{"a": 2, "b": {"c": 3}}]):  # one run, then its resumed run
        logger = CSVLoggerCallback()
        for i, result in enumerate(results):
            logger.log_trial_result(i, trial, result)
        logger.log_trial_end(trial)
    with pytest.raises(pd.errors.ParserError, match="Expected 1 fields in line 3, saw 2"):
        pd.read_csv(tmp_path / "progress.csv")
    (tmp_path / "result.json").write_text("\n".join(json.dumps(r) for r in ({"a": 1}, {"a": 2, "b": {"c": 3}})))
    upstream.rewrite_progress_csv(tmp_path)
    assert pd.read_csv(tmp_path / "progress.csv").fillna(-1).to_dict("list") == {"a": [1, 2], "b/c": [-1, 3]}


def test_a_trial_goes_on_from_a_checkpoint_set_on_it_and_numbers_the_next_after_it(tmp_path):
    """Why upstream.set_trial_checkpoint works: Tune restores a trial from its checkpoint manager's latest, and
    names the next checkpoint folder by the storage's index, incremented before each save."""
    from ray.train._internal.storage import StorageContext
    from ray.tune.experiment import Trial

    storage = StorageContext(str(tmp_path), "exp", trial_dir_name="trial")
    trial = Trial("PPO", stub=True, storage=storage)
    assert trial.checkpoint is None and upstream.trial_checkpoint_counters(trial) is None
    folder = str(tmp_path / "exp" / "trial" / "checkpoint_000004")
    upstream.set_trial_checkpoint(trial, folder, {"training_iteration": 5}, last_index=6)
    assert trial.checkpoint.path == folder
    assert upstream.trial_checkpoint_counters(trial) == {"training_iteration": 5}
    trial.storage._update_checkpoint_index({})  # what a save does first
    assert trial.storage.checkpoint_dir_name == "checkpoint_000007"


def test_a_checkpoint_set_on_a_trial_whose_saved_state_names_folders_gone_since_registers(tmp_path):
    """A run cut off between a checkpoint's save and the next experiment-state snapshot: the snapshot names
    checkpoints that ``num_to_keep`` has deleted since. Registering the newest on disk must not fail on them
    (Tune's manager would delete the oldest, which is not there), and must keep the folders that are."""
    from ray.train._internal.session import _TrainingResult
    from ray.train._internal.storage import StorageContext
    from ray.tune import Checkpoint, CheckpointConfig
    from ray.tune.experiment import Trial

    storage = StorageContext(str(tmp_path), "exp", trial_dir_name="trial")
    trial = Trial("PPO", stub=True, storage=storage, checkpoint_config=CheckpointConfig(num_to_keep=2))
    folders = {i: tmp_path / "exp" / "trial" / f"checkpoint_{i:06d}" for i in (18, 19, 20, 21)}
    for i in (18, 19):  # what the saved state knows
        trial.on_checkpoint(_TrainingResult(checkpoint=Checkpoint(str(folders[i])), metrics={"training_iteration": i}))
    for i in (20, 21):  # saved after it; 18 and 19 deleted by num_to_keep
        folders[i].mkdir(parents=True)
    upstream.set_trial_checkpoint(trial, str(folders[21]), {"training_iteration": 21}, last_index=21)
    assert trial.checkpoint.path == str(folders[21])
    assert folders[20].is_dir() and folders[21].is_dir()


def _fast_dqn(n_bits=4):
    from rllib_factored import with_factored_model
    from rllib_factored.algorithms.fast_dqn import FastDQNConfig

    config = (FastDQNConfig().environment("rllib_factored/BitFlip-v0", env_config={"n_bits": n_bits})
              .env_runners(num_env_runners=0).training(dueling=False, num_steps_sampled_before_learning_starts=32)
              .reporting(min_sample_timesteps_per_iteration=64).debugging(seed=0))
    return with_factored_model(config, fcnet_hiddens=[16]).build_algo()


def test_local_weight_sync_gives_the_env_runner_the_learners_weights_without_a_put(ray_session, monkeypatch):
    import torch
    from ray.rllib.policy.sample_batch import DEFAULT_POLICY_ID

    algo = _fast_dqn()
    try:
        runner_q = algo.env_runner_group.local_env_runner.module.q
        initial = [p.detach().clone() for p in runner_q.parameters()]
        puts = []
        monkeypatch.setattr(ray, "put", lambda value, **kw: puts.append(value) or ray.ObjectRef.nil())
        algo.train()  # FastDQN syncs after every round of updates, here through sync_weights_from_learners
        assert puts == []
        learner_q = algo.learner_group._learner.module[DEFAULT_POLICY_ID].q
        for (name, mine), theirs in zip(learner_q.state_dict().items(), runner_q.state_dict().values()):
            assert torch.equal(mine, theirs), name
        assert not all(torch.equal(a, b) for a, b in zip(initial, runner_q.parameters()))
        # RLlib's own sync puts the state into the object store, with no remote env runner to read it
        algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group,
                                           policies={DEFAULT_POLICY_ID}, inference_only=True)
        assert len(puts) == 1
    finally:
        algo.stop()


def test_one_finiteness_test_steps_exactly_as_rllibs_apply_gradients(ray_session):
    import copy

    import torch
    from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner

    algo = _fast_dqn()
    try:
        algo.train()
        learner = algo.learner_group._learner
        optimizer = learner.get_optimizer()
        params = list(learner._params.values())
        start = ([p.detach().clone() for p in params], copy.deepcopy(optimizer.state_dict()))
        grads = {pid: torch.randn_like(p) for pid, p in learner._params.items()}

        def step(apply):
            with torch.no_grad():
                for p, value in zip(params, start[0]):
                    p.copy_(value)
            optimizer.load_state_dict(copy.deepcopy(start[1]))
            apply({pid: g.clone() for pid, g in grads.items()})
            return [p.detach().clone() for p in params]

        def one_test(g):
            assert upstream.apply_finite_gradients(learner, g) is True

        rllib = step(lambda g: DQNTorchLearner.apply_gradients(learner, g))
        ours = step(one_test)
        assert all(torch.equal(a, b) for a, b in zip(rllib, ours))
        assert not all(torch.equal(a, b) for a, b in zip(rllib, start[0]))  # the step moved the weights

        grads[next(iter(grads))][0] = float("nan")  # a non-finite gradient: RLlib's own zeroing must run
        before = [p.detach().clone() for p in params]
        assert upstream.apply_finite_gradients(learner, grads) is False
        assert all(torch.equal(a, p) for a, p in zip(before, params))
    finally:
        algo.stop()


def test_tunes_checkpoint_manager_orders_by_a_flat_key_only(tmp_path):
    """Tune 2.60 sorts checkpoints by a flattened result but admits only a key of the nested one: a nested
    ``checkpoint_score_attribute`` keeps them by age (the newest K), so --keep-best scores a flat copy
    (upstream.checkpoint_score_key)."""
    from ray.train import Checkpoint, CheckpointConfig
    from ray.train._internal.checkpoint_manager import _CheckpointManager
    from ray.train._internal.session import _TrainingResult

    def kept(attribute: str) -> list[float]:
        manager = _CheckpointManager(CheckpointConfig(num_to_keep=2, checkpoint_score_attribute=attribute,
                                                      checkpoint_score_order="max"))
        for i, score in enumerate([3.0, 1.0, 0.0, 2.0]):
            folder = tmp_path / attribute.replace("/", "_") / str(i)
            folder.mkdir(parents=True)
            metrics = upstream.with_checkpoint_scores({"evaluation": {"env_runners": {"episode_return_mean": score}}},
                                                      [upstream.EVAL_EPISODE_RETURN])
            manager.register_checkpoint(_TrainingResult(Checkpoint.from_directory(str(folder)), metrics))
        return sorted(r.metrics["evaluation"]["env_runners"]["episode_return_mean"]
                      for r in manager.best_checkpoint_results)

    assert kept(upstream.EVAL_EPISODE_RETURN) == [0.0, 2.0]  # nested: the newest two, whatever their scores
    assert kept(upstream.checkpoint_score_key(upstream.EVAL_EPISODE_RETURN)) == [2.0, 3.0]  # the best one and the latest


def test_checkpoint_scores_are_copied_flat_from_nested_and_flat_results():
    key, metrics = upstream.checkpoint_score_key(upstream.EPISODE_RETURN), [upstream.EPISODE_RETURN]
    assert upstream.with_checkpoint_scores({"env_runners": {"episode_return_mean": 2.0}}, metrics)[key] == 2.0
    assert upstream.with_checkpoint_scores({upstream.EPISODE_RETURN: 3.0}, metrics)[key] == 3.0  # FactoredMCTS's
    assert key not in upstream.with_checkpoint_scores({"env_runners": {}}, metrics)


@pytest.mark.slow
def test_rllibs_episode_recording_writes_the_factored_modules_episodes(ray_session, tmp_path):
    """``output_write_episodes=True`` serialises episodes with msgpack_numpy, which RLlib imports and does not
    require (the env runner died without it): an install dependency here. Read back, the episodes are whole."""
    import pandas as pd
    from ray.rllib.algorithms.ppo import PPOConfig

    from rllib_factored import with_factored_model

    config = (PPOConfig().environment("rllib_factored/BitFlip-v0", env_config={"n_bits": 2})
              .env_runners(num_env_runners=0, batch_mode="complete_episodes")
              .training(train_batch_size=200, minibatch_size=100, num_epochs=1)
              .offline_data(output=str(tmp_path), output_write_episodes=True, output_max_rows_per_file=50)
              .debugging(seed=0))
    algo = with_factored_model(config, fcnet_hiddens=[8]).build_algo()
    try:
        algo.train()
    finally:
        algo.stop()
    files = list(tmp_path.rglob("*.parquet"))
    assert files and sum(len(pd.read_parquet(f)) for f in files) >= 50
