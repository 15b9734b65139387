#!/usr/bin/env python
"""Thin wrapper: ``python scripts/ffadapt_cli.py <subcommand> ...`` == ``ffadapt ...``."""

import sys

from ffadapt.cli import main

if __name__ == "__main__":
    sys.exit(main())
