"""Shared fixtures: one small local Ray for the tests of a pytest process, ``rllib`` in this process and in a
process of its own, and Ray nodes started with ``ray start`` that a test stops itself, by the processes it
started (never ``ray stop``, which ends every Ray on the machine)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import ray
import torch

# One OpenMP thread in every process of the suite: this one, the ``rllib`` commands it runs and the Ray daemons and
# workers they start inherit it (Ray sets it for its workers only where unset). The two pytest-xdist workers'
# trainings already fill both cores; a torch with a thread per core beside them spins on its locks.
os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))

REPO = Path(__file__).resolve().parents[1]
# The tests' own envs (tests/nan_env.py, ...) importable in Ray's workers too, which the shared Ray starts with this
# process's environment: a trial that makes one is unpickled there.
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO / "tests"), os.environ.get("PYTHONPATH")) if p)
EXAMPLES = REPO / "tuned_examples"
RESULTS = REPO / "benchmarks" / "results"
#: the rllib command, by the interpreter under test (a fresh virtualenv's, or the base one's)
RLLIB = [sys.executable, "-m", "rllib_factored.commands.cli"]


def rllib(*args, cwd=None, env=None, timeout: float = 900) -> subprocess.CompletedProcess:
    """``rllib ARGS`` in its own process, as a user runs it: for the end-to-end tests in ``tests/e2e/``."""
    return subprocess.run([*RLLIB, *map(str, args)], capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env=None if env is None else {**os.environ, **env})


@pytest.fixture(autouse=True, scope="session")
def _algorithm_logdirs_in_a_temp_folder(tmp_path_factory):
    """An Algorithm built outside Tune (``config.build_algo()``) makes a log dir in Ray's DEFAULT_STORAGE_PATH,
    ``~/ray_results``, read once at import: the tests' go to a temp folder instead of the user's."""
    from ray.tune.trainable import trainable

    patch = pytest.MonkeyPatch()
    patch.setattr(trainable, "DEFAULT_STORAGE_PATH", str(tmp_path_factory.mktemp("ray_results")))
    yield
    patch.undo()


def shared_ray() -> None:
    """This pytest process's Ray, 2 CPUs and no dashboard, started unless it runs: the tests share it (a command
    run in this process uses it and leaves it running, ``core.outputs.ray_session``), and it ends with the
    session. A test that ended it (``own_ray``) leaves the next one to start it again."""
    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)


@pytest.fixture
def ray_session():
    shared_ray()


@pytest.fixture
def own_ray():
    """For a test that starts and ends Ray itself: the shared one is ended first."""
    ray.shutdown()


@pytest.fixture(autouse=True, scope="session")
def _the_shared_ray_ends_with_the_session():
    yield
    ray.shutdown()


@pytest.fixture
def cli(capsys):
    """``rllib ARGS`` in this process, on the shared Ray: ``cli(*args)`` gives its exit status and what it
    printed, as ``rllib`` does (a CompletedProcess), at none of a new process's start-up cost."""
    from rllib_factored.commands.cli import main

    def run(*args: str) -> subprocess.CompletedProcess:
        shared_ray()
        capsys.readouterr()
        try:
            code = main([str(a) for a in args])
        except SystemExit as e:  # argparse's usage errors
            code = e.code
        out = capsys.readouterr()
        return subprocess.CompletedProcess(["rllib", *args], code, out.out, out.err)

    return run


def _process_table(live: bool = False) -> dict[int, tuple[int, int]]:
    """pid -> (parent pid, process group) of every process, from /proc; ``live``: leaving out zombies (an exited
    process its parent, here often an init that does not reap, has not waited for)."""
    table = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if not (live and fields[0] == "Z"):
                table[int(entry.name)] = (int(fields[1]), int(fields[2]))
    return table


def left_in_group(group: int, limit_s: float) -> list[int]:
    """The live processes of a process group, once none is left or ``limit_s`` has passed."""
    deadline = time.monotonic() + limit_s
    while (left := [p for p, (_, g) in _process_table(live=True).items() if g == group]) and \
            time.monotonic() < deadline:
        time.sleep(0.5)
    return left


class RayNodes:
    """Ray nodes this test starts with ``ray start``, each in a session of its own, and stops by process.

    ``ray start`` runs in a new session, so the daemons it leaves behind (GCS, raylet, agents) are in its
    process group; Ray's workers set their own groups but are the raylet's children. :meth:`stop` signals
    exactly those processes and their descendants.
    """

    def __init__(self):
        self.groups: list[int] = []
        self.temp_dirs: list[str] = []

    def start(self, *args: str, env: dict | None = None, prefix: tuple[str, ...] = ()) -> None:
        """``[prefix] ray start ARGS``; a head gets a temp dir of its own (``/tmp/ray`` may be a user's)."""
        if "--head" in args:
            self.temp_dirs.append(tempfile.mkdtemp(prefix="rf-ray-"))
            args = (*args, f"--temp-dir={self.temp_dirs[-1]}")
        proc = subprocess.Popen([*prefix, "ray", "start", *args, "--disable-usage-stats"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
        self.groups.append(proc.pid)  # a new session: its process group is its own pid
        _, err = proc.communicate(timeout=180)
        if proc.returncode != 0:
            raise RuntimeError(f"ray start failed: {err[-2000:]}")

    def processes(self) -> set[int]:
        table = _process_table()
        mine = {pid for pid, (_, group) in table.items() if group in self.groups}
        while True:
            children = {pid for pid, (parent, _) in table.items() if parent in mine} - mine
            if not children:
                return mine
            mine |= children

    def kill(self, index: int) -> None:
        """SIGKILLs the node of the ``index``-th ``start`` (its daemons and the raylet's workers): a lost machine."""
        table = _process_table()
        node = {pid for pid, (_, group) in table.items() if group == self.groups[index]}
        while True:
            children = {pid for pid, (parent, _) in table.items() if parent in node} - node
            if not children:
                break
            node |= children
        for pid in node:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float = 5) -> None:
        """SIGTERM, then SIGKILL what is left after ``timeout`` s: Ray 2.60's GCS server (and one Python daemon)
        outlive a SIGTERM by more than 40 s, and a test's own nodes have nothing to save."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for pid in self.processes():
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.time() + timeout
            while self.processes() and time.time() < deadline:
                time.sleep(0.5)
            if not self.processes():
                break
        for path in self.temp_dirs:  # the nodes' logs and sockets, once nothing of theirs runs
            shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def ray_nodes():
    nodes = RayNodes()
    yield nodes
    nodes.stop()
