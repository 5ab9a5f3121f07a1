#!/usr/bin/env bash
# Benchmark of the coupled run (issue 4): wall time of `coupler run` with the participants as processes
# (ZeroMQ ipc) against `coupler run --single-process` (threads, in-process transport), alternated in the same
# session so that the machine's load affects both alike; the coupler's own time per level (waiting, decoding,
# CHOLMOD solve, sending) from its log; and the round-trip latency of one exchange (build/bin/exchange_bench).
#
#   bash scripts/bench_coupled.sh [CONFIG] [REPEATS]     (default configs/lamb_coupled.toml, 3)
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-configs/lamb_coupled.toml}"
repeats="${2:-3}"
out="${COSIM_BENCH_OUTPUT:-results/bench_coupled}"
mkdir -p "$out"
[ -x build/bin/coupler ] || bash scripts/build.sh

median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
multi_times=()
single_times=()
for ((i = 1; i <= repeats; ++i)); do
  for mode in multi single; do
    flag=""
    [ "$mode" = single ] && flag="--single-process"
    start=$(date +%s.%N)
    build/bin/coupler run "$config" --output "$out/$mode" $flag > "$out/$mode.log" 2>&1
    seconds=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { print b - a }')
    printf "run %d %-6s %8.2f s   %s\n" "$i" "$mode" "$seconds" "$(grep -o 'time per level.*' "$out/$mode.log")"
    if [ "$mode" = multi ]; then multi_times+=("$seconds"); else single_times+=("$seconds"); fi
  done
done
multi_median=$(printf "%s\n" "${multi_times[@]}" | median)
single_median=$(printf "%s\n" "${single_times[@]}" | median)
printf "median wall time: multi-process %.2f s, single-process %.2f s, ratio %.3f\n" \
  "$multi_median" "$single_median" "$(awk -v a="$multi_median" -v b="$single_median" 'BEGIN { print a / b }')"
cmp -s "$out/multi/energy.csv" "$out/single/energy.csv" && echo "energy records identical (bit for bit)" \
  || echo "energy records DIFFER"
rows=$(grep -o '[0-9]* multipliers' "$out/multi.log" | head -1 | awk '{ print $1 }')
echo "round trip of one exchange of $rows rows:"
build/bin/exchange_bench --rows "$rows" --exchanges 1000 --repeats 5
