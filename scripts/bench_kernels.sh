#!/usr/bin/env bash
# Kernel and memory benchmarks of the issue "a coupled run that costs what its parts cost" (docs/SEM.md and
# docs/DEM.md, Performance): runs, alternating and repeating ROUNDS times (default 5),
#   build/bin/sem_bench -s 40 20 10 5 -t 2        SemModel::step() and K u, 1 and 2 threads, 80 601 .. 5 124 801 points
#   build/bin/sem_solver lamb_sem.toml (dt = 7.2e-4 s, 2084 steps) --threads 1, then --threads 2: the whole process
#   build/bin/dem_bench --sizes 1e6               lattice, 1 million particles, 3 million links, 1 and 2 threads
# and the memory (sem_bench --memory-only -s 5: one size per process, so that the RSS growth is the model's), then
# prints the medians over the rounds, the cost exponent of the SEM step (least-squares slope of log(cost) against
# log(points) over the four sizes) and each target with its ratio (measured / target; <= 1 meets a "<=" target).
#
#   bash scripts/bench_kernels.sh                 # 5 rounds (~7 min on 2 cores)
#   ROUNDS=7 bash scripts/bench_kernels.sh
#   BASELINE_BIN=/path/to/old/build/bin bash scripts/bench_kernels.sh   # also runs that build's sem_solver and
#                                                 # dem_bench in the same rounds and prints the speed ratios
#
# The machine may be shared: quote these medians with the load average the script prints, and compare speeds only
# as ratios measured in the same run. Needs /usr/bin/python3 (no extra module) and GNU time (/usr/bin/time).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${ROUNDS:-5}"
bin=build/bin
base="${BASELINE_BIN:-}"
for exe in sem_bench sem_solver dem_bench; do
  [[ -x "$bin/$exe" ]] || { echo "bench_kernels.sh: $bin/$exe missing: run bash scripts/build.sh" >&2; exit 1; }
done
[[ -x /usr/bin/time ]] || { echo "bench_kernels.sh: /usr/bin/time (GNU time) is needed for the peak RSS" >&2; exit 1; }
work="$(mktemp -d /tmp/bench_kernels.XXXXXX)"
trap 'rm -rf "$work"' EXIT
# The Lamb reference problem with the step of the target: dt = 7.2e-4 s (Courant 0.668), 2084 steps.
sed 's/^dt = "auto".*/dt = 7.2e-4/' configs/lamb_sem.toml > "$work/lamb_sem_dt.toml"
grep -q '^dt = 7.2e-4' "$work/lamb_sem_dt.toml" || { echo "bench_kernels.sh: could not set dt in a copy of configs/lamb_sem.toml" >&2; exit 1; }

echo "bench_kernels.sh: $rounds rounds; $(nproc) cores; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
run_solver() {  # run_solver BINDIR THREADS TAG ROUND
  /usr/bin/time -f "%e %M" -o "$work/time" "$1/sem_solver" "$work/lamb_sem_dt.toml" --threads "$2" --quiet \
    --output "$work/out_$3_$2" > /dev/null 2> "$work/solver.log" || { cat "$work/solver.log" >&2; exit 1; }
  echo "solver $3 $2 $4 $(cat "$work/time")" >> "$work/results"
}
: > "$work/results"
for round in $(seq 1 "$rounds"); do
  echo "  round $round/$rounds (load $(cut -d' ' -f1 /proc/loadavg))"
  "$bin/sem_bench" -s 40 20 10 5 -t 2 -r 5 > "$work/sem_bench_$round.txt"
  run_solver "$bin" 1 new "$round"
  run_solver "$bin" 2 new "$round"
  [[ -n "$base" ]] && run_solver "$base" 1 base "$round" && run_solver "$base" 2 base "$round"
  "$bin/dem_bench" --sizes 1e6 --threads 1,2 --repetitions 5 > "$work/dem_bench_$round.txt"
  [[ -n "$base" ]] && "$base/dem_bench" --sizes 1e6 --threads 1,2 --repetitions 5 > "$work/dem_base_$round.txt"
done
"$bin/sem_bench" -s 5 --memory-only > "$work/sem_memory.txt"
points=$(awk '$1 == "20.0" {print $3; exit}' "$work/sem_bench_1.txt")
echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"

/usr/bin/python3 - "$work" "$rounds" "$points" "${base:+yes}" <<'PY'
import math, statistics, sys
work, rounds, points, with_base = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "yes"
med = statistics.median

# sem_bench: h, elements, points, ranges | Ku 1t, Ku Nt | step 1t, step Nt | ...
sem = {}
for r in range(1, rounds + 1):
    for line in open(f"{work}/sem_bench_{r}.txt"):
        f = line.replace("|", " ").split()
        if len(f) >= 12 and f[0].replace(".", "").isdigit() and "." in f[0]:
            h = float(f[0])
            sem.setdefault(h, {"points": int(f[2]), "ku1": [], "ku2": [], "st1": [], "st2": [], "bytes": float(f[10])})
            for key, col in (("ku1", 4), ("ku2", 5), ("st1", 6), ("st2", 7)):
                sem[h][key].append(float(f[col]))
mem = [l.replace("|", " ").split() for l in open(f"{work}/sem_memory.txt") if l.strip().startswith("5.0")][0]
sem_bytes, sem_rss, sem_peak = float(mem[10]), float(mem[11]), float(mem[12])

solver = {}
for line in open(f"{work}/results"):
    _, tag, threads, _, wall, rss_kb = line.split()
    solver.setdefault((tag, int(threads)), []).append((float(wall), float(rss_kb)))

def dem_rows(prefix):
    rows = {}
    for r in range(1, rounds + 1):
        lines = open(f"{work}/{prefix}_{r}.txt").read().splitlines()
        head = lines[0].split()
        for line in lines[1:]:
            f = dict(zip(head, line.split()))
            rows.setdefault(int(f["threads"]), []).append(f)
    return rows
dem = dem_rows("dem_bench")
dem_base = dem_rows("dem_base") if with_base else {}

print("\nSEM, SemModel::step() and K u (sem_bench; degree 4; medians over rounds of sem_bench's medians), ns per GLL point")
print(f"{'h [m]':>6} {'points':>9} {'Ku 1t':>7} {'Ku 2t':>7} {'step 1t':>8} {'step 2t':>8} {'x2 step':>8} {'B/point':>8}")
sizes = sorted(sem, reverse=True)
for h in sizes:
    d = sem[h]
    print(f"{h:6.1f} {d['points']:9d} {med(d['ku1']):7.2f} {med(d['ku2']):7.2f} {med(d['st1']):8.2f} "
          f"{med(d['st2']):8.2f} {med(d['st1']) / med(d['st2']):8.2f} {d['bytes']:8.0f}")
def exponent(key):  # least-squares slope of log(total cost) against log(points)
    xs = [math.log(sem[h]["points"]) for h in sizes]
    ys = [math.log(med(sem[h][key]) * sem[h]["points"]) for h in sizes]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
e1, e2 = exponent("st1"), exponent("st2")
print(f"cost exponent of the step over {sem[sizes[0]]['points']}..{sem[sizes[-1]]['points']} points: "
      f"{e1:.3f} (1 thread), {e2:.3f} (2 threads)")
print(f"memory at 5 m (sem_bench --memory-only -s 5, 5.1 million points): SemModel::memory_bytes {sem_bytes:.0f} B per "
      f"point, RSS growth {sem_rss:.0f}, peak growth {sem_peak:.0f}")

steps = 2084
print("\nsem_solver configs/lamb_sem.toml, dt = 7.2e-4 s (2084 steps), whole process (median wall time, max RSS)")
for tag in (("new", "base") if with_base else ("new",)):
    for t in (1, 2):
        v = solver[(tag, t)]
        wall = med([w for w, _ in v])
        rss = med([m for _, m in v])
        print(f"  {tag:4s} --threads {t}: {wall:6.2f} s = {1e9 * wall / (steps * points):5.2f} ns per point per step; "
              f"max RSS {rss / 1024:6.1f} MB = {1024 * rss / points:4.0f} B per point (with the executable)")
w1, w2 = med([w for w, _ in solver[("new", 1)]]), med([w for w, _ in solver[("new", 2)]])

print("\nDEM lattice (dem_bench --sizes 1e6: 1 million particles, 3 million links; medians over rounds)")
for label, rows in (("new", dem), ("base", dem_base)):
    for t, fs in sorted(rows.items()):
        link = med([float(f["link_ns/link"]) for f in fs])
        step = med([float(f["step_ns/link"]) for f in fs])
        part = med([float(f["step_ns/part"]) for f in fs])
        mb = med([float(f["memory_MB"]) for f in fs])
        n = float(fs[0]["particles"])
        extra = f", RSS {med([float(f['RSS/part']) for f in fs]):.0f} B per particle" if "RSS/part" in fs[0] else ""
        print(f"  {label:4s} {t} thread(s): link loop {link:5.2f}, step {step:5.2f} ns per link per step "
              f"({part:5.2f} per particle); memory_bytes {1e6 * mb / n:4.0f} B per particle{extra}")
dem_step1 = med([float(f["step_ns/link"]) for f in dem[1]])
dem_step2 = med([float(f["step_ns/link"]) for f in dem[2]])
dem_mem = med([1e6 * float(f["memory_MB"]) / float(f["particles"]) for f in dem[1]])

print("\nTargets (ratio = measured / target; a '<=' target is met when the ratio is <= 1, a '>=' one when >= 1)")
def line(name, value, target, le=True, unit=""):
    ok = value <= target if le else value >= target
    print(f"  {'met   ' if ok else 'MISSED'} {name}: {value:.3f}{unit} {'<=' if le else '>='} {target}{unit} "
          f"(ratio {value / target:.2f})")
line("SEM step, 20 m, 1 thread [ns/point/step]", med(sem[20.0]["st1"]), 8.0)
line("SEM memory, SemModel::memory_bytes [B/point]", sem_bytes, 150.0)
line("SEM memory, RSS growth at 5 m [B/point]", sem_rss, 150.0)
line("sem_solver whole process, 1 thread [s]", w1, 6.5)
line("sem_solver whole process, 1 thread [ns/point/step]", 1e9 * w1 / (steps * points), 9.7)
line("sem_solver speed-up on 2 threads", w1 / w2, 1.9, le=False)
line("SEM cost exponent, 80k..5.1M points, 1 thread", e1, 1.05)
line("SEM cost exponent, 80k..5.1M points, 2 threads", e2, 1.05)
line("SEM step speed-up on 2 threads at 5.1M points", med(sem[5.0]["st1"]) / med(sem[5.0]["st2"]), 1.8, le=False)
line("DEM memory incl. links [B/particle]", dem_mem, 320.0)
if with_base:
    b1 = med([float(f["step_ns/link"]) for f in dem_base[1]])
    line("DEM step, 1 thread, against the baseline build [ns/link/step]", dem_step1, b1)
    b2 = med([float(f["step_ns/link"]) for f in dem_base[2]])
    line("DEM step, 2 threads, against the baseline build [ns/link/step]", dem_step2, b2)
    bw1 = med([w for w, _ in solver[("base", 1)]])
    print(f"  (sem_solver 1 thread: baseline {bw1:.2f} s, speed-up {bw1 / w1:.2f}x)")
else:
    print(f"  DEM step: {dem_step1:.3f} (1 thread), {dem_step2:.3f} (2 threads) ns per link per step; compare with a "
          "baseline build through BASELINE_BIN")
PY
