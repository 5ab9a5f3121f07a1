#!/usr/bin/env bash
# Installs the Debian packages, builds, and runs what CI runs: the whole CTest suite (the [slow] cases excluded),
# then the unit, transport and bad-input tests again under AddressSanitizer + UBSan (a separate build in
# build-asan), then a short libFuzzer run of the message decoder (COSIM_FUZZ_SECONDS, default 30 s; 0 skips it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j "${COSIM_TEST_JOBS:-2}"
bash scripts/run_sanitized_tests.sh
fuzz_seconds="${COSIM_FUZZ_SECONDS:-30}"
if [ "$fuzz_seconds" != 0 ]; then bash scripts/fuzz_protocol.sh "$fuzz_seconds"; fi
