"""The benchmark suite: every suite and preset builds from the tuned examples; a smoke suite runs end to end."""


import pytest
from conftest import REPO

from rllib_factored.algorithms.factored_mcts import MCTSConfig
from rllib_factored.commands.cli import main
from rllib_factored.run import benchmark as suite
from rllib_factored.run.experiment import load_file

pytestmark = pytest.mark.slow



@pytest.mark.parametrize("preset", sorted(suite.PRESETS))
def test_every_suite_builds_factored_vs_ordinary_over_the_presets_seeds(preset):
    budget, seeds = suite.PRESETS[preset]
    runs = {e.name: e for e in suite.experiments("all", preset)}
    assert set(runs) == {f"{name}-{preset}" for name in suite.SUITES["all"]}
    for name, experiment in runs.items():
        trials = experiment.trial_configs()
        variants = {(t.dense, t.seed) if isinstance(t, MCTSConfig) else (t._model_config["dense"], t.seed)
                    for t in trials}
        assert variants == {(d, s) for d in (False, True) for s in range(seeds)}, name
        if budget:
            steps = budget.get(name.removesuffix(f"-{preset}"), budget[experiment.run])
            assert experiment.stop == {"num_env_steps_sampled_lifetime": steps}, name


@pytest.mark.parametrize("name", ["ppo-bitflip", "ppo-multi-cartpole", "ppo-multi-cartpole-8"])
def test_the_papers_gae_off_runs_are_the_suites_ppo_runs(name):
    """Fig. 10 and 12 ("Critic": GAE off) need no experiments of their own: at Tables 8 and 9's lambda (unset,
    RLlib's 1.0) turning GAE off builds exactly the same trials."""
    filename, experiment = suite.EXPERIMENTS[name][:2]
    (with_gae,) = [e for e in load_file(suite.EXAMPLES / filename) if e.name == experiment]
    (without,) = [e for e in load_file(suite.EXAMPLES / filename, overrides={"use_gae": False})
                  if e.name == experiment]
    configs = [[t.to_dict() for t in e.trial_configs()] for e in (with_gae, without)]
    assert configs[0] == configs[1] and {c["lambda"] for c in configs[0]} == {1.0}
    (lower,) = [e for e in load_file(suite.EXAMPLES / filename, overrides={"use_gae": True, "lambda": 0.95})
                if e.name == experiment]
    assert [t.to_dict() for t in lower.trial_configs()] != configs[0]


def test_local_taxi_budget_searches_after_table2s_warmup():
    (taxi,) = suite.experiments("mcts-taxi", "local")
    (config, *_) = taxi.trial_configs()
    assert config.warmup_steps == 10000 and taxi.stop["num_env_steps_sampled_lifetime"] > config.warmup_steps


def test_one_experiment_narrowed_to_sizes():
    (run,) = suite.experiments("ppo-bitflip", "local", sizes=[8])
    trials = run.trial_configs()
    assert run.name == "ppo-bitflip-8-local" and len(trials) == 10
    assert {t.env_config["n_bits"] for t in trials} == {8}
    assert {(t.num_env_runners, t.num_envs_per_env_runner) for t in trials} == {(0, 8)}
    with pytest.raises(ValueError, match="'ppo-multi-cartpole' has the env sizes \\[2, 4\\]"):
        suite.experiments("ppo-discrete", "local", sizes=[8])
    assert [e.name for e in suite.experiments("dqn-bitflip", "local", sizes=[4, 2])] == ["dqn-bitflip-2-4-local"]
    assert [e.name for e in suite.experiments("dqn-bitflip", "local")] == ["dqn-bitflip-local"]


def test_more_seeds_for_a_finished_run_go_to_a_folder_of_their_own(capsys):
    """--seeds 3 4 after a run cut to 3 seeds: those two seeds only, in a folder the first run's never is."""
    (run,) = suite.experiments("dqn-multi-cartpole-ablation", "local", sizes=[4], seeds=[4, 3])
    assert run.name == "dqn-multi-cartpole-ablation-4-seeds-3-4-local"
    assert {t.seed for t in run.trial_configs()} == {3, 4}
    (run,) = suite.experiments("ppo-halfcheetah-1m", "local", seeds=[4, 3])
    assert run.name == "ppo-halfcheetah-1m-seeds-3-4-local"
    assert {t.seed for t in run.trial_configs()} == {3, 4}
    (first,) = suite.experiments("ppo-halfcheetah-1m", "local")  # FEWER_SEEDS cuts it to 3
    assert {t.seed for t in first.trial_configs()} == {0, 1, 2} and first.name != run.name
    for bad in (["3", "3"], ["-1"]):
        assert main(["benchmark", "dqn-bitflip", "--seeds", *bad]) == 2
        assert f"--seeds {' '.join(bad)}: give distinct seeds, each 0 or more" in capsys.readouterr().err


def test_long_trials_checkpoint_as_they_go_so_resume_continues_them():
    """An hour-long trial cut off at iteration 37 goes on from iteration 35, not from 1: Tune restores a trial
    from its latest checkpoint (tests/test_resume.py checks that restore); other presets keep the tuned example's
    own checkpointing."""
    for run in suite.experiments("ppo-discrete", "long") + suite.experiments("ppo-humanoid", "long"):
        # Humanoid's tuned example checkpoints every 50 iterations, for the paper's budget: a long trial has 40
        assert (run.checkpoint_freq, run.keep_checkpoints_num, run.checkpoint_at_end) == (5, 2, True), run.name
    for run in suite.experiments("all", "local"):
        filename, experiment = suite.EXPERIMENTS[run.name.removesuffix("-local")][:2]
        (spec,) = [e for e in load_file(suite.EXAMPLES / filename) if e.name == experiment]
        assert (run.checkpoint_freq, run.keep_checkpoints_num) == (spec.checkpoint_freq, spec.keep_checkpoints_num)
    # --checkpoint-freq stands over both: a local Humanoid trial (8 iterations of minutes each) loses at most one
    (run,) = suite.experiments("ppo-humanoid", "local", checkpoint_freq=1)
    assert (run.checkpoint_freq, run.keep_checkpoints_num) == (1, None)
    assert {r.checkpoint_freq for r in suite.experiments("ppo-discrete", "long", checkpoint_freq=0)} == {0}


def test_resume_without_a_run_to_resume_is_an_error(tmp_path, capsys):
    assert main(["benchmark", "dqn-bitflip", "--storage-path", str(tmp_path), "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"no run to resume: experiment 'dqn-bitflip-smoke' has none in {tmp_path / 'dqn-bitflip-smoke'}" in err


def test_unknown_suite_or_preset():
    with pytest.raises(ValueError, match="Unknown suite 'dq'.*the experiments"):
        suite.experiments("dq", "smoke")
    with pytest.raises(ValueError, match="Unknown preset 'huge'"):
        suite.experiments("dqn", "huge")


def test_cluster_launcher_config_passes_rays_schema():
    import yaml
    from ray.autoscaler._private.util import fillout_defaults, validate_config

    config = yaml.safe_load((REPO / "benchmarks" / "cluster" / "aws.yaml").read_text())
    validate_config(fillout_defaults(config))  # Ray's launcher defaults merged in, then its schema check
    assert config["provider"]["type"] == "aws" and config["head_node_type"] in config["available_node_types"]
    assert "pip install -q -e ~/rllib-factored" in config["setup_commands"][0]
