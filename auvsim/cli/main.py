"""The ``auvsim`` command line.

Every module in :mod:`auvsim.cli` that defines ``register(subparsers)`` adds one
subcommand; its handler returns the process exit code. Errors from auvsim are printed as
one line on stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings
from pathlib import Path

import auvsim.cli
from auvsim.cli.arguments import check_output_dir
from auvsim.errors import AuvsimError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auvsim", description="MuJoCo testbed for the INFANTE AUV and its NHSF controller"
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(auvsim.cli.__path__), key=lambda i: i.name):
        module = importlib.import_module(f"auvsim.cli.{info.name}")
        if hasattr(module, "register"):
            module.register(subparsers)
    for action in subparsers._choices_actions:  # every command: description and defaults
        command = subparsers.choices[action.dest]
        command.formatter_class = argparse.ArgumentDefaultsHelpFormatter
        command.description = command.description or f"{action.help[:1].upper()}{action.help[1:]}."
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def one_line(message, category, filename, lineno, file=None, line=None):
        print(f"auvsim {args.command}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line
            if isinstance(getattr(args, "out", None), Path):
                check_output_dir(args.out)
            return int(args.func(args) or 0)
    except AuvsimError as exc:
        print(f"auvsim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `auvsim synth | head`: the reader left (an OSError, so first)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - no flush error at exit
        return 0
    except OSError as exc:  # an output directory that cannot be written, a full disk
        print(f"auvsim {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
