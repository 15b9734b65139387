"""Subcommands of the ``ffadapt`` CLI, one module each (``register(subparsers)``)."""
