"""A real two-node Ray cluster: a smoke suite attaches to it and Tune spreads the trials over both nodes.

The nodes are this test's own hosts: two network namespaces joined by a veth pair (Ray 2.60's `ray start`
rewrites 127.0.0.1 to the machine's interface address, so two nodes cannot both live on loopback). Needs root
for `ip netns`, as CI has.
"""

import json
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.cluster]

RLLIB = [sys.executable, "-m", "rllib_factored.cli"]  # the rllib command, by the interpreter under test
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
