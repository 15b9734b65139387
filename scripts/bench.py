#!/usr/bin/env python
"""Thin wrapper: ``python scripts/bench.py [options]`` == ``ffadapt bench [options]``."""

import sys

from ffadapt.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
