"""``pip install .`` and ``pip install -e .`` both give ``rllib_factored.envs`` (the repo's envs/ folder) and the
tuned examples that ``rllib benchmark`` reads, and no top-level ``envs`` package (that name belongs to another
project on PyPI)."""

import site
import subprocess
import sysconfig
import venv
from pathlib import Path

import pytest
from conftest import REPO

pytestmark = pytest.mark.slow

YAMLS = len(list((REPO / "tuned_examples").glob("*.yaml")))  # every one of them installed as package data
CHECK = ("import importlib.util, rllib_factored.envs as e, gymnasium as gym; "
         "assert importlib.util.find_spec('envs') is None, 'a top-level envs package is installed'; "
         "from rllib_factored.run.benchmark import EXAMPLES, experiments; "
         f"assert len(list(EXAMPLES.glob('*.yaml'))) == {YAMLS}; "
         "assert len(experiments('all', 'smoke')) == 14; "
         "print(e.__file__); gym.make('rllib_factored/BitFlip-v0').reset(seed=0)")


def venv_with_these_packages(path: Path) -> str:
    """A new venv that sees the packages of the interpreter running the tests (``sys.executable``'s environment:
    a user's virtualenv, or the base interpreter as CI runs it), after its own; returns its python.

    ``venv.create(system_site_packages=True)`` would see the *base* interpreter's, which in a user's virtualenv
    has none of the project's dependencies. The host's folders are listed in a ``.pth`` file, which adds them to
    ``sys.path`` without running their own ``.pth`` files: the host's editable install of this project stays out.
    """
    venv.create(path, with_pip=True)
    python = path / "bin" / "python"
    own = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    host = dict.fromkeys([*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    (Path(own) / "host-packages.pth").write_text("".join(f"{p}\n" for p in host if Path(p).is_dir()))
    return str(python)


def test_the_test_venv_sees_this_interpreters_packages(tmp_path):
    python = venv_with_these_packages(tmp_path / "venv")
    out = subprocess.run([python, "-c", "import torch, ray, sys; print(torch.__file__); print(sys.prefix)"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    torch_file, prefix = out.stdout.split()
    assert Path(prefix) == tmp_path / "venv" and not Path(torch_file).is_relative_to(tmp_path)


@pytest.mark.parametrize("editable", [False, True], ids=["install", "editable"])
def test_install_gives_rllib_factored_envs(tmp_path, editable):
    # the dependencies are this interpreter's; the build backend is not: pip builds in an isolated environment
    # with the setuptools pyproject.toml asks for, whatever setuptools the base interpreter has
    python = venv_with_these_packages(tmp_path / "venv")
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
