#!/usr/bin/env bash
# Installs the Debian packages, builds, and runs what CI runs: the whole CTest suite (the [slow] cases excluded),
# the check that docs/RESULTS.md is the table of the numbers the tests recorded, then the unit, transport and
# bad-input tests again under AddressSanitizer + UBSan (a separate build in build-asan), then a short libFuzzer
# run of the message decoder (COSIM_FUZZ_SECONDS, default 30 s; 0 skips it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
# The tests record their verification numbers in build/results/ (tests/support/results_record.hpp): this run's
# only. docs/RESULTS.md must be what they recorded (scripts/make_results.py --check, a diff if not).
rm -f build/results/*.jsonl
ctest --test-dir build --output-on-failure -j "${COSIM_TEST_JOBS:-2}"
/usr/bin/python3 scripts/make_results.py --check
bash scripts/run_sanitized_tests.sh
fuzz_seconds="${COSIM_FUZZ_SECONDS:-30}"
if [ "$fuzz_seconds" != 0 ]; then bash scripts/fuzz_protocol.sh "$fuzz_seconds"; fi
