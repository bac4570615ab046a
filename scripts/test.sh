#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite (the README's test command; .ci/run runs exactly this):
# the C++ suite (ctest), then the Python API tests (python/tests, pytest; docs/PYTHON.md) on the module just built.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
export OMP_WAIT_POLICY=passive
BUILD_DIR=$(cd "${GIGAPOSE_BUILD_DIR:-build}" && pwd)

status=0
(cd "$BUILD_DIR" && ctest --output-on-failure -j 2 --timeout 1500) || status=$?

# The interpreter the module was built for (CMake's Python3_EXECUTABLE: Debian's /usr/bin/python3, which has
# python3-numpy and python3-pytest), not whatever python3 comes first on PATH.
PYTHON=$(sed -n 's/^Python3_EXECUTABLE:[A-Z]*=//p' "$BUILD_DIR/CMakeCache.txt" | head -n 1)
PYTHON=${PYTHON:-/usr/bin/python3}
if [ ! -d "$BUILD_DIR/python/gigapose" ]; then
  echo "[test] the Python module was not built ($BUILD_DIR/python/gigapose is missing; is pybind11-dev installed?)" >&2
  exit 1
fi
echo "[test] Python API tests: $PYTHON -m pytest python/tests (PYTHONPATH=$BUILD_DIR/python)"
PYTHONPATH="$BUILD_DIR/python${PYTHONPATH:+:$PYTHONPATH}" GIGAPOSE_CLI="$BUILD_DIR/gigapose" \
  "$PYTHON" -m pytest -p no:cacheprovider -q -rs python/tests || status=$?
exit $status
