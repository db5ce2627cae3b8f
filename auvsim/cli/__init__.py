"""The ``auvsim`` command line: :func:`main` and one module per subcommand."""

from auvsim.cli.main import main

__all__ = ["main"]
