#!/usr/bin/env bash
# Set up everything seadesign needs on a fresh Debian machine: system packages (as root, via
# apt-get) and a virtual environment in .venv with the package and its development tools.
# Idempotent: a second run installs nothing new. Usage: bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# System packages (Debian names): venv for the environment, a C compiler and binutils for the
# compiled plant step and the exported controller code (compile, nm), and the Cortex-M cross
# toolchain with QEMU for processor-in-the-loop runs of the exported code (~115 MB).
APT_PACKAGES=(python3-venv gcc libc6-dev binutils gcc-arm-none-eabi libnewlib-arm-none-eabi
              qemu-system-arm)

missing=()
for pkg in "${APT_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
PYTHON=${PYTHON:-python3}
# Install whatever is missing. (Debian splits ensurepip out of the interpreter: "venv --help"
# works without python3-venv, creating an environment does not.)
if ((${#missing[@]})); then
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
.venv/bin/python -m pip install --quiet -e '.[dev,mujoco,dask]'
echo "setup: ready (.venv/bin/seadesign)"
