"""``rllib evaluate``: a checkpoint's policy in episodes, for each kind of checkpoint rllib train writes."""

import json
import re
import shutil

import numpy as np
import pytest
from ray.rllib.algorithms.ppo import PPOConfig

from rllib_factored import with_factored_model
from rllib_factored.algorithms.factored_mcts import FactoredMCTS
from rllib_factored.algorithms.fast_dqn import FastDQNConfig
from rllib_factored.commands.cli import main
from rllib_factored.core import resumable
from rllib_factored.results.checkpoints import SkippedCheckpointWarning, find_checkpoint
from rllib_factored.results.evaluate import evaluate, transitions

pytestmark = pytest.mark.slow

CARTS = ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2})


def ppo_checkpoint(path, old_stack=False, iterations=4):
    config = (PPOConfig().environment(*CARTS[:1], env_config=CARTS[1]).env_runners(num_env_runners=0)
              .training(train_batch_size=1000, minibatch_size=128, num_epochs=8, lr=3e-3).debugging(seed=0))
    if old_stack:
        config.api_stack(enable_rl_module_and_learner=False, enable_env_runner_and_connector_v2=False)
    algo = with_factored_model(config, fcnet_hiddens=[32, 32], mode="shared").build_algo()
    for _ in range(iterations):
        algo.train()
    algo.save(str(path))
    algo.stop()
    return path


def test_a_ppo_checkpoint_plays_greedy_and_exploring_episodes(ray_session, tmp_path, capsys, cli):
    checkpoint = ppo_checkpoint(tmp_path / "trial" / "checkpoint_000003")
    assert find_checkpoint(tmp_path / "trial") == checkpoint  # a trial folder: its latest checkpoint
    greedy = evaluate(checkpoint, episodes=4, seed=3)
    assert len(greedy.returns) == 4 and greedy.returns == evaluate(checkpoint, episodes=4, seed=3).returns
    # Multi-CartPole pays 1 per cartpole per step: the components' returns add up to the episode's
    np.testing.assert_allclose(np.stack(greedy.components).sum(1), greedy.returns)
    explore = evaluate(checkpoint, episodes=4, seed=3, explore=True)
    assert explore.returns != greedy.returns
    # the trained policy (4 iterations) balances longer than a random one does (about 11 steps a cartpole)
    assert np.mean(greedy.lengths) > 25, greedy.lengths
    with pytest.raises(ValueError, match=r'--env-config \{"num_cartpoles": 3\}: Factored graph has 8 inputs'):
        evaluate(checkpoint, episodes=1, env_config={"num_cartpoles": 3})

    # the policy's transitions, for graph discovery: whole episodes, seeded, cut at n
    data = transitions(checkpoint, 300, seed=3)
    assert (data.obs.shape, data.action.shape, data.rewards.shape) == ((300, 8), (300, 2), (300, 2))
    assert set(np.unique(data.action)) <= {0, 1} and np.all(data.rewards.sum(1) <= 2)
    ends = np.flatnonzero(data.done)
    assert len(ends) >= 1 and ends[-1] < 299  # episodes end where a terminated step is, not at the cut
    inner = np.setdiff1d(np.arange(299), ends)
    np.testing.assert_array_equal(data.next_obs[inner], data.obs[inner + 1])  # one step leads to the next
    assert np.array_equal(transitions(checkpoint, 300, seed=3).action, data.action)
    # rllib graph discover collects with it (--policy CHECKPOINT)
    out = cli("graph", "discover", "--env", CARTS[0], "--env-config", json.dumps(CARTS[1]),
              "--policy", tmp_path / "trial", "--steps", "300", "--fit-steps", "200")
    assert out.returncode == 0, out.stderr[-3000:]
    assert f"transitions of {checkpoint}'s policy" in out.stdout and "collected 300 / 300" in out.stdout
    assert "next_cart0 <- cart0" in out.stdout, out.stdout
    # a policy of one env collecting in another is refused, before any collection
    assert main(["graph", "discover", "--env", "rllib_factored/BitFlip-v0", "--policy", str(tmp_path / "trial"),
                 "--steps", "100"]) == 2
    assert f"is a policy of '{CARTS[0]}', not of --env 'rllib_factored/BitFlip-v0'" in capsys.readouterr().err


def test_old_stack_fast_dqn_and_mcts_checkpoints_evaluate(ray_session, tmp_path):
    old = evaluate(ppo_checkpoint(tmp_path / "old", old_stack=True, iterations=1), episodes=2)
    assert len(old.returns) == 2 and len(old.components) == 2

    config = (FastDQNConfig().environment("rllib_factored/BitFlip-v0", env_config={"n_bits": 5})
              .env_runners(num_env_runners=0).reporting(min_sample_timesteps_per_iteration=200)
              .training(num_steps_sampled_before_learning_starts=100).debugging(seed=0))
    algo = with_factored_model(config, fcnet_hiddens=[16]).build_algo()  # the helper sets dueling=False
    algo.train()
    algo.save(str(tmp_path / "dqn"))
    algo.stop()
    dqn = evaluate(tmp_path / "dqn", episodes=3)
    assert len(dqn.returns) == 3 and all(n <= 15 for n in dqn.lengths)  # BitFlip-5 truncates after 15 steps
    steps = transitions(tmp_path / "dqn", 60)
    assert steps.action.shape == (60, 5)  # the MultiDiscrete action, a component per bit
    assert np.array_equal(steps.obs[:, :5] != steps.next_obs[:, :5], steps.action == 1)  # a bit moves where flipped

    mcts_config = {"env_config": {"num_cartpoles": 2}, "env_steps_per_iteration": 60, "updates_per_iteration": 20,
                   "warmup_steps": 30, "rollouts": 5, "seed": 1}
    trainer = FactoredMCTS(config=mcts_config)
    trainer.train()
    trial = tmp_path / "FactoredMCTS_trial"
    trial.mkdir()
    (trial / "params.json").write_text(json.dumps(trainer.config))  # as Tune writes it beside the checkpoints
    trainer.save(str(trial / "checkpoint_000000"))
    trainer.stop()
    mcts = evaluate(trial, episodes=2)
    assert len(mcts.returns) == 2 and min(mcts.lengths) > 15  # the search balances the cartpoles a while
    searched = transitions(trial, 40, seed=1)
    assert searched.action.shape == (40, 2) and set(np.unique(searched.action)) <= {0, 1}  # the joint push decoded


def test_video_writes_an_mp4_per_episode_with_a_frame_per_step(ray_session, tmp_path):
    import imageio

    checkpoint = ppo_checkpoint(tmp_path / "ppo", iterations=1)
    episodes = evaluate(checkpoint, episodes=2, video=tmp_path / "videos")
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 2  # not a third for the episode the env runner starts after the last
    for path, length in zip(videos, episodes.lengths):
        reader = imageio.get_reader(path, "ffmpeg")
        frames = [frame for frame in reader]
        assert len(frames) == length + 1  # the reset's frame, then one per step
        assert frames[0].shape[1] == 2 * 300  # Multi-CartPole-2: two CartPole drawings side by side


def test_the_command_prints_returns_and_refuses_what_is_not_a_checkpoint(ray_session, tmp_path, capsys, cli, monkeypatch):
    checkpoint = ppo_checkpoint(tmp_path / "ppo", iterations=1)
    out = cli("evaluate", checkpoint, "--episodes", "3", "--seed", "1")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "(greedy, seed 1):" in out.stdout
    assert re.search(r"3 episodes: return \d+\.\d+ ± \d+\.\d+ .*length \d+\.\d ± ", out.stdout), out.stdout
    assert "reward components (return each, mean ± std over episodes):" in out.stdout
    for args, message in [([str(tmp_path / "nowhere")], "does not exist"),
                          ([str(tmp_path)], "is not a checkpoint rllib train wrote"),
                          ([str(checkpoint), "--env-config", "[1]"], "--env-config must be a JSON object"),
                          ([str(checkpoint), "--episodes", "0"], "--episodes must be a positive int, got 0")]:
        # in this process, whose Ray is up: a refusal comes before the command starts its own
        assert main(["evaluate", *args]) == 2, args
        assert message in capsys.readouterr().err, args

    # a trial folder: its newest whole checkpoint; one cut short is never evaluated, and is named with its file
    trial = tmp_path / "trial"
    for i in (0, 1):
        shutil.copytree(checkpoint, trial / f"checkpoint_{i:06d}")
        resumable.write_manifest(trial / f"checkpoint_{i:06d}", {"training_iteration": i + 1})
    (trial / "checkpoint_000001" / "algorithm_state.pkl").write_bytes(b"cut")
    with pytest.warns(SkippedCheckpointWarning, match=r"skipped checkpoint_000001, the newest checkpoint \(.*"
                                                      r"algorithm_state.pkl has 3 bytes of .*using checkpoint_000000"):
        assert find_checkpoint(trial) == trial / "checkpoint_000000"
    with pytest.raises(ValueError, match=r"checkpoint_000001' is not whole: algorithm_state.pkl has 3 bytes of"):
        find_checkpoint(trial / "checkpoint_000001")
    # a file cut short, without a manifest to say so (RLlib's own algo.save()), and a checkpoint without its weights
    broken = tmp_path / "broken"
    shutil.copytree(checkpoint, broken)
    (broken / "class_and_ctor_args.pkl").write_bytes(b"\x80\x04cut")
    assert main(["evaluate", str(broken)]) == 2
    assert f"checkpoint file {str(broken / 'class_and_ctor_args.pkl')!r} cannot be read, it is cut short or " \
           f"broken" in capsys.readouterr().err
    shutil.copy(checkpoint / "class_and_ctor_args.pkl", broken)
    shutil.rmtree(broken / "learner_group")
    with pytest.raises(ValueError, match="holds no module weights .*: evaluating it would play freshly initialised"):
        evaluate(broken, episodes=1)
    # a relative path, from where the user stands (RLlib itself wants a URI)
    monkeypatch.chdir(trial)
    here = cli("evaluate", ".", "--episodes", "1")
    assert here.returncode == 0 and f"{trial / 'checkpoint_000000'} (greedy, seed 0):" in here.stdout, here.stderr[-2000:]
