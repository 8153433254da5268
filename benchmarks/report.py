"""The benchmark report (benchmarks/RESULTS.md is written from it): ``rllib compare``, under its old name.

    python benchmarks/report.py RESULTS [...] [--plot FILE] [--plots DIR] [--save DIR]

See ``rllib_factored/compare.py`` (``rllib compare --help``).
"""

import sys

from rllib_factored.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", *sys.argv[1:]]))
