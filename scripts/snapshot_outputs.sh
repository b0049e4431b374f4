#!/usr/bin/env bash
# Write everything the commands produce for every bundled spec into DIR, so that two checkouts
# can be compared byte for byte (a refactoring must not change any of it):
#   DIR/<spec>/design/     synth's design.json, report.md and figures
#   DIR/<spec>/c64, c32/   codegen's C at float64 and float32
#   DIR/<spec>/verify.json verify's checks, without their wall times (the one field that varies)
# Usage: bash scripts/snapshot_outputs.sh DIR; then diff -r DIR_BEFORE DIR_AFTER.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: bash scripts/snapshot_outputs.sh DIR}
sd=.venv/bin/seadesign
for spec in specs/*.yaml; do
  name=$(basename "$spec" .yaml)
  dir="$out/$name"
  mkdir -p "$dir"
  "$sd" synth "$spec" -o "$dir/design" >"$dir/synth.txt" 2>&1
  "$sd" codegen "$dir/design/design.json" -o "$dir/c64" --precision float64 >/dev/null
  "$sd" codegen "$dir/design/design.json" -o "$dir/c32" --precision float32 >/dev/null
  "$sd" verify "$spec" --json "$dir/verify.raw.json" >"$dir/verify.txt" 2>&1 || true
  .venv/bin/python - "$dir/verify.raw.json" "$dir/verify.json" <<'EOF'
import json, sys
doc = json.load(open(sys.argv[1]))
for check in doc.get("checks", []):
    check.pop("seconds", None)
json.dump(doc, open(sys.argv[2], "w"), indent=1, sort_keys=True)
EOF
  rm "$dir/verify.raw.json"
  echo "snapshot: $name"
done
