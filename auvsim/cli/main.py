"""The ``auvsim`` command line.

Every module in :mod:`auvsim.cli` that defines ``register(subparsers)`` adds one
subcommand; its handler returns the process exit code. One convention for every command
(:mod:`auvsim.cli.arguments`, docs/faults.md): 0 done; 1 the autopilot of a bridged run
never connected or never answered; 2 bad input or an error, printed as one line on stderr,
never a traceback; 128 + N when signal N ended it, the record kept and where it is said:
130 Ctrl-C, 143 SIGTERM (delivered as :class:`auvsim.errors.Terminated`, a
``KeyboardInterrupt``, so that it takes Ctrl-C's path). ``--out`` is created before the
command runs and removed again if the command wrote nothing there.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import threading
import warnings
from pathlib import Path

import auvsim
import auvsim.cli
from auvsim.cli.arguments import (
    EXIT_ERROR,
    interrupt_status,
    prepare_output_dir,
    remove_empty_dirs,
)
from auvsim.errors import AuvsimError, Terminated

#: Signals that end a command as Ctrl-C does (the record kept), with exit status 128 + N.
TERMINATING_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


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
    previous = _terminate_on_signals()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line
            if isinstance(getattr(args, "out", None), Path):
                created = prepare_output_dir(args.out)
            return int(args.func(args) or 0)
    except AuvsimError as exc:
        print(f"auvsim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt as exc:  # commands that keep a record say where (e.g. run)
        what = exc.signal_name if isinstance(exc, Terminated) else "interrupted"
        print(f"auvsim {args.command}: {what}", file=sys.stderr)
        return interrupt_status(exc)
    except BrokenPipeError:  # `auvsim synth | head`: the reader left (an OSError, so first)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - no flush error at exit
        return 0
    except OSError as exc:  # an output directory that cannot be written, a full disk
        print(f"auvsim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        remove_empty_dirs(created)


def _raise_terminated(signum, frame) -> None:
    raise Terminated(signum, signal.Signals(signum).name)


def _terminate_on_signals() -> dict:
    """Deliver :data:`TERMINATING_SIGNALS` as :class:`~auvsim.errors.Terminated` (main
    thread only: elsewhere, e.g. a test runner's thread, signals stay as they are);
    returns the previous handlers."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.signal(s, _raise_terminated) for s in TERMINATING_SIGNALS}


if __name__ == "__main__":
    sys.exit(main())
