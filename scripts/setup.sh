#!/usr/bin/env bash
# Installs every Debian package gigapose needs (idempotent: a no-op when all are installed).
# Debian 12 (bookworm). Run as root or with sudo available.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libtorch-dev                      # LibTorch 1.13 (nn layer only)
  python3-torch                     # Debian's python3 torch: the checkpoint converter (python/)
  pybind11-dev python3-dev python3-numpy python3-pytest   # the Python module `import gigapose` and its tests (docs/PYTHON.md)
  libopenblas0-pthread libopenblas-pthread-dev   # fast BLAS (Debian's default libblas is the slow reference one)
  libdnnl-dev                                    # oneDNN sgemm for the retrieval (CPU dispatch at run time)
  libopencv-dev                     # image I/O, drawing, solvePnPRansac
  libeigen3-dev nlohmann-json3-dev libcli11-dev
  libassimp-dev                     # OBJ/STL/... mesh import (PLY has its own reader)
  libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri   # headless EGL + OpenGL 3.3 (Mesa llvmpipe)
  libgtest-dev libgmock-dev libbenchmark-dev
  unzip
  sweethome3d-furniture             # training mesh corpus (train layer; docs/training-data.md §4.1)
)

missing=()
for package in "${PACKAGES[@]}"; do
  case "$package" in \#*) continue ;; esac
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$package")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing ${#missing[@]} packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "[setup] all ${#PACKAGES[@]} packages already installed"
fi

# Make OpenBLAS the active BLAS (the package raises its own priority; enforce it in case another
# alternative was pinned by hand).
blas_target=/usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3
if [ -e "$blas_target" ]; then
  current=$(readlink -f /usr/lib/x86_64-linux-gnu/libblas.so.3 || true)
  if [ "$current" != "$(readlink -f $blas_target)" ]; then
    $SUDO update-alternatives --set libblas.so.3-x86_64-linux-gnu "$blas_target"
  fi
  current=$(readlink -f /usr/lib/x86_64-linux-gnu/liblapack.so.3 || true)
  lapack_target=/usr/lib/x86_64-linux-gnu/openblas-pthread/liblapack.so.3
  if [ -e "$lapack_target" ] && [ "$current" != "$(readlink -f $lapack_target)" ]; then
    $SUDO update-alternatives --set liblapack.so.3-x86_64-linux-gnu "$lapack_target"
  fi
fi
echo "[setup] BLAS: $(readlink -f /usr/lib/x86_64-linux-gnu/libblas.so.3)"
