#!/usr/bin/env bash
# Benchmark of the MPI solvers (issue 17): one rank against two, one thread per rank, alternated rounds so that the
# machine's load affects both alike; medians of the time loop's wall time (the solver's "finished N steps ... (T s
# of wall time)" line: the set-up, the stability estimate and the output files are left out) and of the whole run, the
# speed-up as their ratio, and the halo traffic the run logs. Targets: SEM >= 1.9x on the 20 000-element
# reference mesh (configs/lamb_sem.toml).
#
#   bash scripts/bench_mpi.sh [CONFIG [ROUNDS [SOLVER]]]
#        (default configs/lamb_sem.toml 3 sem_solver; ~1 min a round on 2 cores)
#
# The machine may be shared: the script prints the load average before and after; compare only the ratios.
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-configs/lamb_sem.toml}"
rounds="${2:-3}"
solver="${3:-sem_solver}"
out="${COSIM_BENCH_OUTPUT:-results/bench_mpi}"
mkdir -p "$out"
[ -x "build/bin/$solver" ] || bash scripts/build.sh
mpirun=(mpirun --allow-run-as-root --oversubscribe --bind-to core)

median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
run() {  # run NAME COMMAND...: prints "loop_seconds wall_seconds"
  local name=$1 start log
  shift
  log="$out/$name.log"
  start=$(date +%s.%N)
  "$@" > "$log" 2>&1 || { echo "bench_mpi.sh: failed: $* (log: $log)" >&2; tail -5 "$log" >&2; exit 1; }
  local wall loop
  wall=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { print b - a }')
  loop=$(sed -n 's/.*finished [0-9]* steps.* (\([0-9.]*\) s of wall time).*/\1/p' "$log" | tail -1)
  echo "${loop:-nan} $wall"
}
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores; $solver $config"
one_loop=() one_wall=() two_loop=() two_wall=()
for ((i = 1; i <= rounds; ++i)); do
  read -r l w < <(run "np1_$i" "${mpirun[@]}" -np 1 "build/bin/$solver" "$config" --threads 1 -o "$out/np1")
  one_loop+=("$l"); one_wall+=("$w")
  read -r l w < <(run "np2_$i" "${mpirun[@]}" -np 2 "build/bin/$solver" "$config" --threads 1 -o "$out/np2")
  two_loop+=("$l"); two_wall+=("$w")
  echo "round $i: 1 rank ${one_loop[-1]} s (wall ${one_wall[-1]} s), 2 ranks ${two_loop[-1]} s (wall ${two_wall[-1]} s)"
done
m1=$(printf '%s\n' "${one_loop[@]}" | median); m2=$(printf '%s\n' "${two_loop[@]}" | median)
w1=$(printf '%s\n' "${one_wall[@]}" | median); w2=$(printf '%s\n' "${two_wall[@]}" | median)
echo "medians: 1 rank ${m1} s (wall ${w1} s), 2 ranks ${m2} s (wall ${w2} s)"
awk -v a="$m1" -v b="$m2" -v c="$w1" -v d="$w2" 'BEGIN { printf "speed-up on 2 ranks: time loop %.3f, whole run %.3f\n", a / b, c / d }'
grep -h "MPI run on" "$out/np2_1.log" | sed 's/^.*info: /two ranks: /' || true
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
