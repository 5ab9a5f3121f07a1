#!/usr/bin/env bash
# Benchmark of the DEM on MPI ranks (issue 17: "DEM on 2 ranks >= 1.8x one rank at 1 M particles"; docs/DEM.md,
# "MPI"). In each round, alternated so that the machine's load affects both alike:
#   mpirun -np 1 dem_solver CONFIG --threads 1
#   mpirun -np 2 dem_solver CONFIG --threads 1
# then prints the medians over the rounds of the time loop (the solver's "N steps in T s": the steps, exchanges
# and records, what the ranks divide) and of the whole run (wall time of mpirun: with the set-up every rank does
# in full, the packing and the stable time step), the speed-ups, the bytes exchanged per step, and whether the
# two runs' seismograms and energies are the same bit for bit.
#
#   bash scripts/bench_dem_mpi.sh [CONFIG [ROUNDS]]     (default configs/bench_dem_1m.toml 3; ~1.5 min a round)
#   MPIRUN_ARGS="--bind-to none" bash scripts/bench_dem_mpi.sh   # extra mpirun arguments for both runs
#
# The machine may be shared: the script prints the load average before and after; quote the medians with it.
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-configs/bench_dem_1m.toml}"
rounds="${2:-3}"
out="${COSIM_BENCH_OUTPUT:-results/bench_dem_mpi}"
mpirun_args="${MPIRUN_ARGS:-}"
bin="${COSIM_BIN_DIR:-build/bin}"  # where dem_solver is (scripts/build.sh builds build/bin)
[ -x "$bin/dem_solver" ] || { echo "bench_dem_mpi.sh: $bin/dem_solver missing: run bash scripts/build.sh (or set COSIM_BIN_DIR)" >&2; exit 1; }
command -v mpirun > /dev/null || { echo "bench_dem_mpi.sh: mpirun not found (Debian's openmpi-bin)" >&2; exit 1; }
mkdir -p "$out"

median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
run_ranks() {  # run_ranks N: one run on N ranks; prints "WALL LOOP" (s)
  local n="$1" log="$out/np$1.log" start
  start=$(date +%s.%N)
  # shellcheck disable=SC2086
  mpirun --allow-run-as-root --oversubscribe $mpirun_args -np "$n" "$bin/dem_solver" "$config" --threads 1 \
    --output "$out/np$n" > "$log" 2>&1 || { echo "bench_dem_mpi.sh: the run on $n rank(s) failed (log: $log)" >&2; tail -5 "$log" >&2; exit 1; }
  local wall loop
  wall=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { print b - a }')
  loop=$(grep -o '[0-9]* steps in [0-9.e+-]* s' "$log" | tail -1 | awk '{ print $4 }')
  [ -n "$loop" ] || { echo "bench_dem_mpi.sh: no 'N steps in T s' in $log" >&2; exit 1; }
  echo "$wall $loop"
}

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores; config $config; mpirun arguments: ${mpirun_args:-(none)}"
wall1=() loop1=() wall2=() loop2=()
for ((i = 1; i <= rounds; ++i)); do
  one=$(run_ranks 1)
  read -r w l <<< "$one"
  wall1+=("$w") loop1+=("$l")
  two=$(run_ranks 2)
  read -r w2 l2 <<< "$two"
  wall2+=("$w2") loop2+=("$l2")
  printf "round %d: 1 rank: loop %7.2f s, whole run %7.2f s;  2 ranks: loop %7.2f s, whole run %7.2f s  (load %s)\n" \
    "$i" "$l" "$w" "$l2" "$w2" "$(cut -d' ' -f1 /proc/loadavg)"
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
m_loop1=$(printf "%s\n" "${loop1[@]}" | median)
m_loop2=$(printf "%s\n" "${loop2[@]}" | median)
m_wall1=$(printf "%s\n" "${wall1[@]}" | median)
m_wall2=$(printf "%s\n" "${wall2[@]}" | median)
grep -o '[0-9]* particles, [0-9]* links' "$out/np1.log" | head -1 | sed 's/^/packing: /'
grep -o '[0-9]* steps to t' "$out/np1.log" | head -1 | sed 's/ to t//; s/^/steps: /'
grep -o '[0-9]* B exchanged per step in all' "$out/np2.log" | head -1 | sed 's/^/2 ranks: /'
printf "medians of %d rounds: time loop 1 rank %.2f s, 2 ranks %.2f s: speed-up %.2f; whole run %.2f s, %.2f s: speed-up %.2f\n" \
  "$rounds" "$m_loop1" "$m_loop2" "$(awk -v a="$m_loop1" -v b="$m_loop2" 'BEGIN { print a / b }')" \
  "$m_wall1" "$m_wall2" "$(awk -v a="$m_wall1" -v b="$m_wall2" 'BEGIN { print a / b }')"
awk -v a="$m_loop1" -v b="$m_loop2" 'BEGIN { s = a / b; printf "target (issue 17): time loop on 2 ranks >= 1.8x one rank: %s (%.2f)\n", (s >= 1.8 ? "met" : "MISSED"), s }'
same=yes
for f in energy.csv broken_links.csv; do cmp -s "$out/np1/$f" "$out/np2/$f" || same=no; done
for f in "$out"/np1/receivers/*.csv; do cmp -s "$f" "$out/np2/receivers/$(basename "$f")" || same=no; done
echo "seismograms, energies and broken links of the two runs identical (CSV, 17 digits): $same"
