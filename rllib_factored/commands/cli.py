"""The ``rllib`` command, for RLlib 2.60: one subcommand per module, each with ``add_arguments(parser)`` and
``run(args)``. A mistake the driver finds (a ValueError, before Ray starts) is one line, ``rllib: error: ...``, and
exit status 2; ``rllib SUBCOMMAND --help`` says what each takes."""

from __future__ import annotations

import argparse
import sys

from rllib_factored.commands import benchmark_cli, evaluate_cli, graph_cli, train_cli

#: subcommand -> its module: ``HELP`` (one line), ``add_arguments(parser)``, ``run(args) -> exit status``; the
from rllib_factored.results import compare, export

#: module's docstring is the subcommand's description
COMMANDS = {"train": train_cli, "benchmark": benchmark_cli, "evaluate": evaluate_cli, "export": export,
            "compare": compare, "graph": graph_cli}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command].run(args)
    except ValueError as e:
        print(f"rllib: error: {e}", file=sys.stderr)
        return 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rllib", description="RLlib's tuned-example runner, for RLlib 2.60, "
                                                               "with factored graphs (rllib-factored).")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, module in COMMANDS.items():
        module.add_arguments(commands.add_parser(name, help=module.HELP, description=module.__doc__.split("\n\n")[0],
                                                 formatter_class=argparse.RawDescriptionHelpFormatter))
    return parser


if __name__ == "__main__":
    sys.exit(main())
