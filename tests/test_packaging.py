"""``pip install .`` and ``pip install -e .`` both give ``rllib_factored.envs`` (the repo's envs/ folder) and the
tuned examples that ``rllib benchmark`` reads, and no top-level ``envs`` package (that name belongs to another
project on PyPI)."""

import subprocess
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
YAMLS = len(list((REPO / "tuned_examples").glob("*.yaml")))  # every one of them installed as package data
CHECK = ("import importlib.util, rllib_factored.envs as e, gymnasium as gym; "
         "assert importlib.util.find_spec('envs') is None, 'a top-level envs package is installed'; "
         "from rllib_factored.benchmark import EXAMPLES, experiments; "
         f"assert len(list(EXAMPLES.glob('*.yaml'))) == {YAMLS}; "
         "assert len(experiments('all', 'smoke')) == 14; "
         "print(e.__file__); gym.make('rllib_factored/BitFlip-v0').reset(seed=0)")


@pytest.mark.parametrize("editable", [False, True], ids=["install", "editable"])
def test_install_gives_rllib_factored_envs(tmp_path, editable):
    # the dependencies are the host's; the build backend is not: pip builds in an isolated environment with the
    # setuptools pyproject.toml asks for, whatever setuptools the base interpreter has
    venv.create(tmp_path / "venv", system_site_packages=True, with_pip=True)
    python = str(tmp_path / "venv" / "bin" / "python")
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "rllib_factored", "envs", "tuned_examples"):  # an sdist's contents
        subprocess.run(["cp", "-r", str(REPO / name), str(source)], check=True)
    cmd = [python, "-m", "pip", "install", "-q", "--no-deps", *(["-e"] if editable else []), str(source)]
    built = subprocess.run(cmd, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-2000:]
    out = subprocess.run([python, "-c", CHECK], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    location = Path(out.stdout.strip().splitlines()[-1])
    expected = source / "envs" if editable else tmp_path / "venv"
    assert location.is_relative_to(expected), location
