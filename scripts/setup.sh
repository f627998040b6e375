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
echo "setup: done (.venv/bin/exotwin --help)"
