"""The ``auvsim`` command line.

Every module in :mod:`auvsim.cli` that defines ``register(subparsers)`` adds one
subcommand; its handler returns the process exit code. Errors from auvsim are printed as
one line on stderr with exit code 2, never a traceback; Ctrl-C ends a command with exit
code 130. ``--out`` is created before the command runs and removed again if the command
wrote nothing there.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings
from pathlib import Path

import auvsim
import auvsim.cli
from auvsim.cli.arguments import EXIT_INTERRUPTED, prepare_output_dir, remove_empty_dirs
from auvsim.errors import AuvsimError


class HelpFormatter(argparse.HelpFormatter):
    """Appends ``(default: X)`` to an option's help once: not when the help already says
    its default, nor for a default of None, False or an empty list (nothing to say)."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default in (None, False, argparse.SUPPRESS)
            or default == []
            or action.nargs == 0
            and default is True
        ):
            return text
        return f"{text} (default: %(default)s)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auvsim", description="MuJoCo testbed for the INFANTE AUV and its NHSF controller"
    )
    parser.add_argument("--version", action="version", version=f"auvsim {auvsim.__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(auvsim.cli.__path__), key=lambda i: i.name):
        module = importlib.import_module(f"auvsim.cli.{info.name}")
        if hasattr(module, "register"):
            module.register(subparsers)
    for action in subparsers._choices_actions:  # every command: description and defaults
        command = subparsers.choices[action.dest]
        command.formatter_class = HelpFormatter
        command.description = command.description or f"{action.help[:1].upper()}{action.help[1:]}."
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def one_line(message, category, filename, lineno, file=None, line=None):
        print(f"auvsim {args.command}: warning: {message}", file=sys.stderr)

    created: list[Path] = []
    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line
            if isinstance(getattr(args, "out", None), Path):
                created = prepare_output_dir(args.out)
            return int(args.func(args) or 0)
    except AuvsimError as exc:
        print(f"auvsim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # commands that keep a record say where (e.g. run)
        print(f"auvsim {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `auvsim synth | head`: the reader left (an OSError, so first)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - no flush error at exit
        return 0
    except OSError as exc:  # an output directory that cannot be written, a full disk
        print(f"auvsim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        remove_empty_dirs(created)


if __name__ == "__main__":
    sys.exit(main())
