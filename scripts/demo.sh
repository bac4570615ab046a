#!/usr/bin/env bash
# The README's main command: sets up (Debian packages), builds, and runs the main job on the embedded default:
# `gigapose demo` onboards the shipped example object (examples/lmo_obj5, LM-O object 5) with the shipped model
# (models/gigapose-lite.gpw), estimates its 6D pose in the real LM-O test image and in a synthetic scene, prints
# the poses, their errors against GT and the per-stage times, and writes the pictures into demo_output/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
OUT=${1:-demo_output}
./build/gigapose demo --out "$OUT"
