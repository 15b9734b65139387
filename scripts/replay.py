#!/usr/bin/env python
"""Thin wrapper: ``python scripts/replay.py RUN [options]`` == ``ffadapt replay RUN [options]``."""

import sys

from ffadapt.cli import main

if __name__ == "__main__":
    sys.exit(main(["replay", *sys.argv[1:]]))
