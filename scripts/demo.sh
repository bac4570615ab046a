#!/usr/bin/env bash
# Sets up, builds and runs the main job on the embedded default (the README's first command).
# Today: renders the 162 GigaPose templates of the shipped LM-O example mesh and writes a contact sheet.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
OUT=${1:-demo_output}
./build/gigapose render-templates --mesh examples/lmo_obj5/obj_000005.ply --out "$OUT/templates_obj5" \
  --contact-sheet "$OUT/templates_obj5_contact_sheet.png"
echo "[demo] wrote $OUT/templates_obj5 and $OUT/templates_obj5_contact_sheet.png"
