#!/usr/bin/env bash
# Set up everything seadesign needs on a fresh Debian machine: system packages (as root, via
# apt-get) and a virtual environment in .venv holding exactly uv.lock: the package, its extras
# and its development tools.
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

# The Python environment is exactly uv.lock (every package, extras and development tools
# included, with hashes), then seadesign itself in editable mode. uv is bootstrapped at the
# version the lock pins, so the lock installs itself. "--locked" also fails when pyproject.toml
# has changed without the lock being refreshed (README, "Refreshing the lock").
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
UV_VERSION=$(.venv/bin/python -c '
import tomllib
lock = tomllib.load(open("uv.lock", "rb"))
print(next(p["version"] for p in lock["package"] if p["name"] == "uv"))')
if [ "$(.venv/bin/uv --version 2>/dev/null | cut -d" " -f2)" != "$UV_VERSION" ]; then
  .venv/bin/python -m pip install --quiet --disable-pip-version-check "uv==$UV_VERSION"
fi
# --compile-bytecode: uv does not write .pyc files by default, and where PYTHONDONTWRITEBYTECODE
# is set (as on CI here) no process writes them later either: every process would compile
# numpy, scipy, cvxpy and CasADi's Python from source again (seconds per command).
UV_PROJECT_ENVIRONMENT=.venv .venv/bin/uv sync --locked --all-extras --compile-bytecode --quiet
echo "setup: ready (.venv/bin/seadesign)"
