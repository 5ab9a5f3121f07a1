#!/usr/bin/env bash
# Benchmark of the coupled run (issue 12, "a coupled run that costs what its parts cost"). In each round, alternated
# so that the machine's load affects all alike:
#   coupler run CONFIG                      the participants as processes (ZeroMQ), the default threads
#   coupler run CONFIG --single-process     the participants as threads of one process (in-process transport)
#   sem_solver MONOLITHIC --threads CORES   the monolithic SEM of the same mesh at the coupled run's dt, on the
#                                           same cores (the coupled run's dt is read from its first round's log)
# then prints the medians, the coupler's own time per level (waiting, decoding, solving H Λ = S, sending,
# energy reports) and the targets as ratios:
#   coupled (multi-process) / monolithic SEM at the same dt   <= 1.25
#   multi-process / single-process                            <= 1.05
# and the round trip of one exchange of the run's interface size (build/bin/exchange_bench). The kernel and memory
# targets of the same issue are printed by scripts/bench_kernels.sh.
#
#   bash scripts/bench_coupled.sh [CONFIG [MONOLITHIC [ROUNDS]]]
#        (default configs/lamb_coupled.toml configs/lamb_sem.toml 5; ~3 min a round on 2 cores)
#   COUPLER_ARGS="--threads 1" bash scripts/bench_coupled.sh     # extra arguments for both coupler runs
#
# The machine may be shared: the script prints the load average before and after; compare only the ratios.
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-configs/lamb_coupled.toml}"
monolithic="${2:-configs/lamb_sem.toml}"
rounds="${3:-5}"
out="${COSIM_BENCH_OUTPUT:-results/bench_coupled}"
coupler_args="${COUPLER_ARGS:-}"
cores=$(nproc)
mkdir -p "$out"
[ -x build/bin/coupler ] || bash scripts/build.sh

median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
seconds_of() {  # runs "$@" with its output in $log; prints the wall time in seconds
  local start
  start=$(date +%s.%N)
  "$@" > "$log" 2>&1 || { echo "bench_coupled.sh: failed: $* (log: $log)" >&2; tail -5 "$log" >&2; exit 1; }
  awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { print b - a }'
}
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg); $cores cores; coupler arguments: ${coupler_args:-(none)}"
multi_times=() single_times=() mono_times=()
for ((i = 1; i <= rounds; ++i)); do
  log="$out/multi.log"
  # shellcheck disable=SC2086
  multi=$(seconds_of build/bin/coupler run "$config" --output "$out/multi" $coupler_args)
  multi_times+=("$multi")
  per_level_multi=$(grep -o 'time per level.*' "$out/multi.log")
  if [ "$i" = 1 ]; then
    dt=$(grep -o 'dt = [0-9.e+-]* s' "$out/multi.log" | head -1 | awk '{ print $3 }')
    [ -n "$dt" ] || { echo "bench_coupled.sh: no 'dt = ... s' in $out/multi.log" >&2; exit 1; }
    sed "s/^dt = .*/dt = $dt/" "$monolithic" > "$out/monolithic.toml"
  fi
  log="$out/single.log"
  # shellcheck disable=SC2086
  single=$(seconds_of build/bin/coupler run "$config" --output "$out/single" --single-process $coupler_args)
  single_times+=("$single")
  log="$out/monolithic.log"
  mono=$(seconds_of build/bin/sem_solver "$out/monolithic.toml" --output "$out/monolithic" --threads "$cores")
  mono_times+=("$mono")
  printf "round %d: multi-process %7.2f s, single-process %7.2f s, monolithic SEM %6.2f s\n" "$i" "$multi" "$single" "$mono"
  printf "         multi-process coupler %s\n" "$per_level_multi"
  printf "         single-process coupler %s\n" "$(grep -o 'time per level.*' "$out/single.log")"
done
multi_median=$(printf "%s\n" "${multi_times[@]}" | median)
single_median=$(printf "%s\n" "${single_times[@]}" | median)
mono_median=$(printf "%s\n" "${mono_times[@]}" | median)
steps=$(grep -o 'dt = [0-9.e+-]* s, [0-9]* steps' "$out/multi.log" | head -1 | awk '{ print $5 }')
mono_steps=$(grep -o '[0-9]* steps to t' "$out/monolithic.log" | head -1 | awk '{ print $1 }')
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
printf "medians of %d rounds: multi-process %.2f s, single-process %.2f s (%s levels); monolithic SEM %.2f s (%s steps, dt = %s s, %d threads)\n" \
  "$rounds" "$multi_median" "$single_median" "$steps" "$mono_median" "$mono_steps" "$dt" "$cores"
target() {  # name value target
  awk -v n="$1" -v v="$2" -v t="$3" 'BEGIN { printf "  %s %s: %.3f <= %s\n", (v <= t ? "met   " : "MISSED"), n, v, t }'
}
echo "targets (issue 12):"
target "coupled (multi-process) / monolithic SEM at the same dt" "$(awk -v a="$multi_median" -v b="$mono_median" 'BEGIN { print a / b }')" 1.25
target "multi-process / single-process" "$(awk -v a="$multi_median" -v b="$single_median" 'BEGIN { print a / b }')" 1.05
cmp -s "$out/multi/energy.csv" "$out/single/energy.csv" && echo "energy records of the two modes identical (bit for bit)" \
  || echo "energy records of the two modes DIFFER"
rows=$(grep -o '[0-9]* multipliers' "$out/multi.log" | head -1 | awk '{ print $1 }')
echo "round trip of one exchange of $rows rows:"
build/bin/exchange_bench --rows "$rows" --exchanges 1000 --repeats 5
