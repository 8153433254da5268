"""``rllib export``: a trained factored module's acting network as ONNX and as a torch.export program, each giving
the module's own outputs (rllib_factored.results.export)."""


import numpy as np
import onnxruntime as ort
import pytest
import torch
import yaml

from rllib_factored.results.export import load_module

pytestmark = pytest.mark.slow

TINY = {"stop": {"training_iteration": 1}, "checkpoint_at_end": True}
PPO = {"train_batch_size": 200, "minibatch_size": 100, "num_epochs": 1, "num_env_runners": 0, "rl_module": "factored",
       "seed": 0}
EXPERIMENTS = {
    "ppo-bits": {"run": "PPO", "env": "rllib_factored/BitFlip-v0", **TINY,
                 "config": {**PPO, "env_config": {"n_bits": 3}, "model_config": {"fcnet_hiddens": [8]}}},
    "ppo-box": {"run": "PPO", "env": "Pendulum-v1", **TINY,  # a Box action: means and log-stds
                "config": {**PPO, "model_config": {"fcnet_hiddens": [8], "graph": {
                    "inputs": {"cos": [0], "sin": [1], "speed": [2]}, "outputs": {"torque": [0]},
                    "parents": {"torque": ["cos", "sin", "speed"]}}}}},
    "dqn-constrained": {"run": "FastDQN", "env": "rllib_factored/RDDL-v0", **TINY,  # a greedy kept to the limit
                        "config": {"env_config": {"domain": "SysAdmin_MDP_ippc2011", "instance": "1"},
                                   "rl_module": "factored", "dueling": False, "seed": 0,
                                   "min_sample_timesteps_per_iteration": 100,
                                   "num_steps_sampled_before_learning_starts": 50,
                                   "model_config": {"fcnet_hiddens": [8]}}},
}


def test_an_exported_policy_gives_the_modules_outputs(tmp_path, cli):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(EXPERIMENTS))
    out = cli("train", "-f", str(tmp_path / "tiny.yaml"), "--storage-path", str(tmp_path))
    assert out.returncode == 0, out.stderr[-3000:]
    for name in EXPERIMENTS:
        (trial,) = [p for p in (tmp_path / name).iterdir() if p.is_dir() and (p / "params.json").is_file()]
        onnx, pt2 = tmp_path / f"{name}.onnx", tmp_path / f"{name}.pt2"
        done = cli("export", str(trial), "--onnx", str(onnx), "--pt2", str(pt2))
        assert done.returncode == 0 and f"wrote {onnx}" in done.stdout, done.stderr[-3000:]
        module = load_module(trial)
        space = module.observation_space
        space.seed(0)
        obs = np.stack([space.sample() for _ in range(5)]).astype(np.float32)  # a batch size it was not traced at
        with torch.no_grad():
            if name.startswith("ppo"):
                expected = [module.pi(torch.as_tensor(obs)).numpy()]
            else:
                expected = [np.asarray(module._forward_inference({"obs": torch.as_tensor(obs)})["actions"]),
                            module.q(torch.as_tensor(obs)).numpy()]
        got = ort.InferenceSession(str(onnx)).run(None, {"obs": obs})
        program = torch.export.load(str(pt2)).module()
        with torch.no_grad():
            traced = program(torch.as_tensor(obs))
        traced = [t.numpy() for t in (traced if isinstance(traced, tuple) else (traced,))]
        for want, onnx_out, pt2_out in zip(expected, got, traced):
            np.testing.assert_allclose(onnx_out, want, rtol=1e-5, atol=1e-5, err_msg=name)
            np.testing.assert_allclose(pt2_out, want, rtol=1e-6, atol=1e-6, err_msg=name)
        if name == "dqn-constrained":  # SysAdmin reboots one computer a step, in the exported greedy too
            assert (got[0] != 0).sum(1).max() <= 1
