"""The benchmark suite from a checkout: ``python benchmarks/suite.py ARGS`` is ``rllib benchmark ARGS``.

The suites, experiments and presets live in ``rllib_factored/benchmark.py``.
"""

import sys

from rllib_factored.cli import main

if __name__ == "__main__":
    sys.exit(main(["benchmark", *sys.argv[1:]]))
