#!/bin/sh
# Install headless Chromium and its WebDriver for the browser tests (pytest -m browser).
# Idempotent: does nothing when /usr/bin/chromium and /usr/bin/chromedriver are present.
# Called by .ci/run; needs root (apt-get) on Debian/Ubuntu.
set -eu

if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
    echo "browser.sh: $(/usr/bin/chromium --version 2>/dev/null || echo chromium) already installed"
    exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "browser.sh: apt-get not found; install chromium and chromium-driver by hand" >&2
    exit 1
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi

export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends chromium chromium-driver fonts-dejavu-core
echo "browser.sh: installed $(/usr/bin/chromium --version)"
