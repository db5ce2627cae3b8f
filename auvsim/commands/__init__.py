"""One module per ``auvsim`` subcommand, each with ``register(subparsers)``."""
