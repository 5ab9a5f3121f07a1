#!/usr/bin/env bash
# Builds the project with AddressSanitizer and UndefinedBehaviorSanitizer (-DCOSIM_SANITIZE=ON) in ./build-asan
# and runs the unit tests, the transport tests and the bad-input tests (which run the sanitized executables on
# broken configurations) under them. Part of CI (scripts/run_tests.sh); the packages must be installed.
#
#   bash scripts/run_sanitized_tests.sh
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${COSIM_BUILD_JOBS:-$(nproc)}"
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Release -DCOSIM_SANITIZE=ON -DPython3_EXECUTABLE=/usr/bin/python3
cmake --build build-asan -j "$jobs" --target test_common test_common_runtime test_sem_solver test_dem_solver test_coupler
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export OMP_NUM_THREADS=1
status=0
for test in test_common test_common_runtime test_sem_solver test_dem_solver test_coupler; do
  echo "== $test under ASan+UBSan: [unit], [transport], [bad_input]"
  build-asan/bin/$test "[unit],[transport],[bad_input]" --order lex || status=1
done
exit $status
