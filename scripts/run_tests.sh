#!/usr/bin/env bash
# Installs the Debian packages, builds, and runs the whole CTest suite (the [slow] cases excluded).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j "${COSIM_TEST_JOBS:-2}"
