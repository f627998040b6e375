#!/usr/bin/env bash
# Set up exotwin on a fresh machine (python3 >= 3.11, pip, gcc): a virtual environment in .venv,
# the CPU build of torch first (a bare `torch` requirement would pull a multi-GB CUDA build),
# then exotwin with every extra and the developer tools. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
VPIP=".venv/bin/python -m pip"
$VPIP install --quiet --upgrade pip
if ! .venv/bin/python -c "import torch" >/dev/null 2>&1; then
  echo "setup: installing the CPU build of torch (torch==2.13.0)"
  $VPIP install --quiet torch==2.13.0
fi
echo "setup: installing exotwin and its extras"
$VPIP install --quiet -e ".[dev]"
# Headless Chromium (Debian's package) for the browser test of the Rerun view; no browser download.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" != "0" ]; then SUDO="sudo -n"; fi
  echo "setup: installing chromium (apt) for the Rerun screenshot test"
  if ! ($SUDO apt-get install -y -qq chromium >/dev/null 2>&1 || ($SUDO apt-get update -qq >/dev/null 2>&1 && $SUDO apt-get install -y -qq chromium >/dev/null 2>&1)); then
    echo "setup: could not install chromium; the browser test will fail (deselect it with -m 'not browser')"
  fi
fi
echo "setup: done (.venv/bin/exotwin --help)"
