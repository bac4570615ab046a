#!/usr/bin/env bash
# Configures and builds gigapose into build/ (Release, Ninja). Extra arguments go to cmake --build.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${GIGAPOSE_BUILD_DIR:-build}
JOBS=${GIGAPOSE_JOBS:-$(nproc)}
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$BUILD_DIR" -j "$JOBS" "$@"
