#!/usr/bin/env bash
# Fuzzes the message decoder (fuzz/fuzz_protocol.cpp) with libFuzzer, AddressSanitizer and UBSan, starting from
# a corpus of valid messages (fuzz/make_protocol_corpus.cpp). Needs clang (Debian package clang).
#
#   bash scripts/fuzz_protocol.sh [SECONDS] [JOBS]     (default 60 s, 1 job)
#
# The corpus grows in build-fuzz/corpus (kept between runs); a crash leaves build-fuzz/crash-* with the input,
# to be replayed with build-fuzz/fuzz_protocol FILE. Exit status non-zero if libFuzzer found a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
jobs="${2:-1}"
out=build-fuzz
mkdir -p "$out/corpus" "$out/seed"
clangxx=$(command -v clang++ || command -v clang++-14 || true)
[ -n "$clangxx" ] || { echo "fuzz_protocol.sh: clang++ not found (apt-get install clang)" >&2; exit 1; }
flags=(-std=c++17 -g -O1 -Icommon/include -Icommon/runtime/include -DMSGPACK_DEFAULT_API_VERSION=3)
sources=(common/runtime/src/protocol.cpp)
"$clangxx" "${flags[@]}" -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  "${sources[@]}" fuzz/fuzz_protocol.cpp -o "$out/fuzz_protocol"
"$clangxx" "${flags[@]}" "${sources[@]}" fuzz/make_protocol_corpus.cpp -o "$out/make_protocol_corpus"
"$out/make_protocol_corpus" "$out/seed"
echo "fuzzing the decoder for $seconds s ($jobs job(s)); corpus $(ls "$out/corpus" | wc -l) + $(ls "$out/seed" | wc -l) seed files"
cd "$out"
status=0
./fuzz_protocol -max_total_time="$seconds" -jobs="$jobs" -workers="$jobs" -max_len=65536 -print_final_stats=1 \
  -artifact_prefix=./ corpus seed 2>&1 | tee fuzz.log | grep -E "^#[0-9]+ *(DONE|INITED)|stat::|ERROR|SUMMARY|Test unit" || true
grep -q -E "ERROR: (libFuzzer|AddressSanitizer|UndefinedBehaviorSanitizer)|runtime error|deadly signal" fuzz.log && status=1
echo "corpus now $(ls corpus | wc -l) files; log in $out/fuzz.log"
exit $status
