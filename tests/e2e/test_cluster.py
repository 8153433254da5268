"""A real two-node Ray cluster: a smoke suite attaches to it and Tune spreads the trials over both nodes.

The nodes are this test's own hosts: two network namespaces joined by a veth pair (Ray 2.60's `ray start`
rewrites 127.0.0.1 to the machine's interface address, so two nodes cannot both live on loopback). Needs root
for `ip netns`, as CI has.
"""

import json
import os
import subprocess
import time

import pytest
from conftest import RLLIB

pytestmark = [pytest.mark.slow, pytest.mark.cluster]

SUBNET = "10.213.47"


def sh(*args, **kwargs):
    return subprocess.run(list(args), check=True, capture_output=True, text=True, timeout=180, **kwargs)


@pytest.fixture
def two_node_cluster(ray_nodes):
    head, worker = f"rfh{os.getpid()}", f"rfw{os.getpid()}"
    env = {**os.environ, "RAY_AUTH_MODE": "token"}  # the same token auth on both nodes and the driver
    try:
        sh("ip", "netns", "add", head)
        sh("ip", "netns", "add", worker)
        sh("ip", "link", "add", f"{head}v", "type", "veth", "peer", "name", f"{worker}v")
        for ns, ip in ((head, f"{SUBNET}.1"), (worker, f"{SUBNET}.2")):
            sh("ip", "link", "set", f"{ns}v", "netns", ns)
            sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", f"{ns}v")
            sh("ip", "-n", ns, "link", "set", f"{ns}v", "up")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
    except (subprocess.CalledProcessError, FileNotFoundError) as e:
        pytest.fail(f"cannot make the test's network namespaces (needs root and iproute2): {e}")
    address = f"{SUBNET}.1:6479"
    try:
        ray_nodes.start("--head", f"--node-ip-address={SUBNET}.1", "--port=6479", "--num-cpus=1",
                        "--include-dashboard=false", env=env, prefix=("ip", "netns", "exec", head))
        ray_nodes.start(f"--address={address}", f"--node-ip-address={SUBNET}.2", "--num-cpus=1", env=env,
                        prefix=("ip", "netns", "exec", worker))
        yield head, address, env
    finally:
        ray_nodes.stop()  # the processes this test started, and only those
        for ns in (head, worker):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=60)


def test_smoke_suite_trials_run_on_both_nodes(two_node_cluster, tmp_path):
    head, address, env = two_node_cluster
    out = subprocess.run(["ip", "netns", "exec", head, *RLLIB, "benchmark", "dqn-bitflip", "--preset", "smoke",
                          "--address", address, "--storage-path", str(tmp_path)],
                         capture_output=True, text=True, timeout=900, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    nodes = [json.loads(path.read_text().splitlines()[-1])["node_ip"] for path in tmp_path.glob("*/*/result.json")]
    assert len(nodes) == 4 and set(nodes) == {f"{SUBNET}.1", f"{SUBNET}.2"}, nodes  # 1 CPU a node: 2 at once


def test_a_lost_worker_node_loses_no_trial(two_node_cluster, ray_nodes, tmp_path):
    """The worker node is killed (SIGKILL, every process of it) while a trial runs there; with --max-failures the
    trial restarts on the head from its last checkpoint, and the run ends with every trial's results."""
    head, address, env = two_node_cluster
    config = {"env_config": {"n_bits": 3}, "rl_module": "factored", "train_batch_size": 200, "minibatch_size": 100,
              "num_epochs": 1, "num_env_runners": 0, "seed": {"grid_search": [0, 1]}}
    run = subprocess.Popen(["ip", "netns", "exec", head, *RLLIB, "train", "--run", "PPO", "--env",
                            "rllib_factored/BitFlip-v0", "--experiment-name", "lost", "--storage-path", str(tmp_path),
                            "--address", address, "--checkpoint-freq", "1", "--max-failures", "2",
                            "--config", json.dumps(config), "--stop", '{"training_iteration": 15}'],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline, on_worker = time.time() + 300, None
    while on_worker is None and time.time() < deadline and run.poll() is None:
        for result in tmp_path.glob("lost/*/result.json"):
            text = result.read_text()
            rows = text.splitlines()[:text.count("\n")]  # whole lines only: Tune may be writing the last one
            if rows and json.loads(rows[-1])["node_ip"] == f"{SUBNET}.2" and len(rows) >= 3 \
                    and list(result.parent.glob("checkpoint_*/rllib_factored_checkpoint.json")):
                on_worker = result.parent
        time.sleep(0.2)
    assert on_worker is not None, "no trial ran on the worker node"
    ray_nodes.kill(1)
    out, err = run.communicate(timeout=600)
    assert run.returncode == 0, err[-3000:]
    assert "lost: trials lost 0 of 2" in out, out[-3000:]
    trial_id = json.loads((on_worker / "result.json").read_text().splitlines()[0])["trial_id"]
    assert f"lost: 1 trial(s) failed and were restarted from their last checkpoint: {trial_id} (" in out, out[-3000:]
    rows = [json.loads(line) for line in (on_worker / "result.json").read_text().splitlines()]
    assert rows[-1]["training_iteration"] == 15 and rows[-1]["node_ip"] == f"{SUBNET}.1"  # finished on the head
    # it went on from a checkpoint, not from iteration 1: no iteration after the first restarts the count
    iterations = [r["training_iteration"] for r in rows]
    assert iterations.count(1) == 1, iterations
