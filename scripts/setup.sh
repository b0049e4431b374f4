#!/usr/bin/env bash
# Set up everything seadesign needs on a fresh Debian machine: system packages (as root, via
# apt-get) and a virtual environment in .venv with the package and its development tools.
# Idempotent: a second run installs nothing new. Usage: bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# System packages (Debian names). The design pipeline needs only Python; the list grows with
# the features that need more (C toolchains for the exported controller code).
APT_PACKAGES=(python3-venv)

missing=()
for pkg in "${APT_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
PYTHON=${PYTHON:-python3}
# Debian splits ensurepip out of the interpreter: "venv --help" works without it, creating one
# does not. Install the packages whenever one is missing and venv cannot bootstrap pip.
if ((${#missing[@]})) && ! "$PYTHON" -c 'import ensurepip, venv' >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update
    apt-get install -y --no-install-recommends "${missing[@]}"
  else
    echo "setup: missing system packages ${missing[*]} (install them as root)" >&2
    exit 1
  fi
fi

if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[dev]'
echo "setup: ready (.venv/bin/seadesign)"
