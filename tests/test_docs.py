"""The generated reference is current, and the README's Python tour runs as written."""

import re
import subprocess
import sys

from conftest import REPO

from rllib_factored.commands.reference import reference


def test_docs_reference_is_generated_from_the_code():
    assert (REPO / "docs" / "reference.md").read_text() == reference(), (
        "docs/reference.md is out of date: python -m rllib_factored.commands.reference > docs/reference.md")


def test_the_readmes_python_blocks_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), flags=re.S)
    assert blocks
    for block in blocks:
        out = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, (block, out.stderr[-2000:])
