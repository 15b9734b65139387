"""The ``ffadapt`` command line: :func:`main` and one module per subcommand.

Imports anything of ffadapt, each subcommand's heavy modules only when it runs.
"""

from .main import main

__all__ = ["main"]
