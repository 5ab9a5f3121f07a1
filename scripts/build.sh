#!/usr/bin/env bash
# Configures and builds the project in ./build (Release, -O3 -march=native; pass extra CMake options as
# arguments, e.g. -DCOSIM_NATIVE_ARCH=OFF for portable binaries). Binaries land in build/bin/.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${COSIM_BUILD_JOBS:-$(nproc)}"
cmake -S . -B build -DCMAKE_BUILD_TYPE="${COSIM_BUILD_TYPE:-Release}" -DPython3_EXECUTABLE=/usr/bin/python3 "$@"
cmake --build build -j "$jobs"
