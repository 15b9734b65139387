#!/usr/bin/env python
"""Thin wrapper: ``python scripts/sweep.py [options]`` == ``ffadapt sweep [options]``."""

import sys

from ffadapt.cli import main

if __name__ == "__main__":
    sys.exit(main(["sweep", *sys.argv[1:]]))
