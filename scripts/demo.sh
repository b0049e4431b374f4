#!/usr/bin/env bash
# Set up, then run the main job on a bundled spec: synthesise the 3-joint planar arm.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/seadesign check specs/planar3.yaml
.venv/bin/seadesign synth specs/planar3.yaml -o build/planar3
