#!/usr/bin/env bash
# Issue 15, each model at its own time step, at the reference size: configs/lamb_coupled_multirate.toml (the
# reference SEM, a 1.25 m lattice patch x in [400, 700] m, z in [-200, 0] m, time_step_ratio "auto") against
#   - the monolithic SEM (configs/lamb_sem.toml) at the SEM's own step, and Lamb's solution (misfits, drift, balance);
#   - the same coupled problem at one step, the DEM's (time_step_ratio = 1, the level step kept);
#   - the SEM alone at its own step and at the DEM's, and the DEM alone (the patch, free) at its step.
# Prints the misfit table and the four times (medians of ROUNDS alternated rounds) with the issue's two ratios:
# multi-rate / (SEM alone at its step + DEM alone), and the speed-up over one step against the ideal one those
# standalone times predict, (SEM at the DEM's step + DEM) / (SEM at its step + DEM).
#
#   bash scripts/run_multirate.sh                     # 1.25 m lattice, ratio "auto" (2), 1 round
#   SPACING=2.5 RATIO=2 bash scripts/run_multirate.sh # the 2.5 m lattice at 2 levels per SEM step
#   ROUNDS=3 bash scripts/run_multirate.sh            # medians of 3 alternated rounds
#
# Results in results/multirate/<spacing>/. Needs the build (bash scripts/build.sh) and Debian's python3 packages.
set -euo pipefail
cd "$(dirname "$0")/.."
spacing="${SPACING:-1.25}"
ratio="${RATIO:-\"auto\"}"
rounds="${ROUNDS:-1}"
out="results/multirate/$spacing"
mkdir -p "$out"

# The configurations: the multi-rate run, the same at one step, and the standalone runs (written after the first
# multi-rate run, which gives the steps).
sed -e "s/^spacing = 1.25 .*/spacing = $spacing/" -e "s/^time_step_ratio = \"auto\" .*/time_step_ratio = $ratio/" \
  configs/lamb_coupled_multirate.toml > "$out/multirate.toml"
grep -q "^time_step_ratio = $ratio" "$out/multirate.toml"

wall() {  # wall seconds of "$@" (its output into the log named first)
  local log="$1"; shift
  local start end
  start=$(date +%s%N)
  if ! "$@" > "$log" 2>&1; then echo "failed: $* (see $log)" >&2; tail -3 "$log" >&2; exit 1; fi
  end=$(date +%s%N)
  awk -v ns=$((end - start)) 'BEGIN { printf "%.3f\n", ns / 1e9 }' 
}

echo "== multi-rate run (spacing $spacing m, time_step_ratio = $ratio)"
rm -rf "$out/multirate"
first=$(wall "$out/multirate.log" build/bin/coupler run "$out/multirate.toml" --output "$out/multirate")
grep -E "own time step|dt = " "$out/multirate.log" | sed 's/^\[[ 0-9.]*\] //'
level_dt=$(sed -n 's/.*\] info: dt = \([0-9.e+-]*\) s, .*/\1/p' "$out/multirate.log")
sem_dt=$(/usr/bin/python3 - "$out/multirate/sem/seismograms.h5" <<'EOF'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    group = f[next(iter(f))]
    print(repr(float(group["t"][1] - group["t"][0])))
EOF
)
echo "level step $level_dt s, SEM step $sem_dt s"
sed -e "s/^time_step_ratio = .*/time_step_ratio = 1/" -e "s/^dt = \"auto\" .*/dt = $level_dt/" \
  "$out/multirate.toml" > "$out/single.toml"
sed "s/^dt = .*/dt = $sem_dt/" configs/lamb_sem.toml > "$out/sem_own.toml"
sed "s/^dt = .*/dt = $level_dt/" configs/lamb_sem.toml > "$out/sem_level.toml"
/usr/bin/python3 - "$out/multirate.toml" "$level_dt" > "$out/dem_alone.toml" <<'EOF'
# The DEM of the coupled file alone: its [dem.*] tables at the top level, the patch as its region, a source in it.
import sys, re
text = open(sys.argv[1]).read()
patch = {k: re.search(rf"^\[coupling\.overlap\][^\[]*?^{k} = ([-0-9.]+)", text, re.M | re.S).group(1)
         for k in ("xmin", "xmax", "zmin", "zmax")}
dem = text[text.index("[dem.material]"):]
dem = dem.replace("[dem.", "[").replace("[[dem.", "[[")
region = "\n[packing.region]\ntype = \"rectangle\"\n" + "".join(f"{k} = {v}\n" for k, v in patch.items())
# After the [packing] table's last key (the table ends at the next line that opens a table).
dem = re.sub(r"(^\[packing\]\n(?:(?!\[).*\n)*)", lambda m: m.group(1) + region, dem, count=1, flags=re.M)
x0 = 0.5 * (float(patch["xmin"]) + float(patch["xmax"]))
print(dem)
print(f"""[source]
type = "ricker"
x = {x0}
z = 0.0
direction = [0.0, -1.0]
amplitude = 2.0e5
central_frequency = 14.5
delay = 0.1

[time]
duration = 1.5
dt = {sys.argv[2]}
""")
EOF

declare -a t_multi t_single t_sem_own t_sem_level t_dem
for round in $(seq 1 "$rounds"); do
  echo "== round $round of $rounds"
  if [ "$round" -eq 1 ]; then t_multi+=("$first"); else
    rm -rf "$out/multirate"; t_multi+=("$(wall "$out/multirate.log" build/bin/coupler run "$out/multirate.toml" --output "$out/multirate")")
  fi
  rm -rf "$out/single"; t_single+=("$(wall "$out/single.log" build/bin/coupler run "$out/single.toml" --output "$out/single")")
  t_sem_own+=("$(wall "$out/sem_own.log" build/bin/sem_solver "$out/sem_own.toml" --output "$out/sem_own")")
  t_sem_level+=("$(wall "$out/sem_level.log" build/bin/sem_solver "$out/sem_level.toml" --output "$out/sem_level")")
  t_dem+=("$(wall "$out/dem_alone.log" build/bin/dem_solver "$out/dem_alone.toml" --output "$out/dem_alone")")
  echo "multi-rate ${t_multi[-1]} s, one step ${t_single[-1]} s, SEM alone ${t_sem_own[-1]} s (own step) / ${t_sem_level[-1]} s (DEM's), DEM alone ${t_dem[-1]} s"
done
build/bin/lamb_analytic configs/lamb_sem.toml --sample-interval "$sem_dt" --output "$out/analytic" --quiet

/usr/bin/python3 - "$out" "${t_multi[*]}" "${t_single[*]}" "${t_sem_own[*]}" "${t_sem_level[*]}" "${t_dem[*]}" <<'EOF' | tee "$out/table.md"
import sys, statistics, h5py, numpy as np
out = sys.argv[1]
median = lambda s: statistics.median(float(x) for x in s.split())
multi, single, sem_own, sem_level, dem = (median(s) for s in sys.argv[2:7])
def load(path):
    with h5py.File(path, "r") as f:
        return {name: {k: f[name][k][()] for k in ("t", "ux", "uz")} for name in f}
coupled, mono, exact = load(f"{out}/multirate/sem/seismograms.h5"), load(f"{out}/sem_own/seismograms.h5"), \
    load(f"{out}/analytic/seismograms.h5")
one_step = load(f"{out}/single/sem/seismograms.h5")
rel = lambda a, b: np.linalg.norm(a - b) / np.linalg.norm(b)
print("| receiver | vs monolithic SEM at the SEM's step uz / ux | vs Lamb uz / ux | vs the run at one step uz / ux |")
print("|---|---|---|---|")
for name in ("x1000", "x1500"):
    c, m = coupled[name], mono[name]
    n = min(len(c["t"]), len(m["t"]))
    e = exact[name]
    ne = min(n, len(e["t"]))
    s = one_step[name]
    ts = c["t"][:n]
    su, sx = np.interp(ts, s["t"], s["uz"]), np.interp(ts, s["t"], s["ux"])
    print(f"| {name} | {100 * rel(c['uz'][:n], m['uz'][:n]):.2f} / {100 * rel(c['ux'][:n], m['ux'][:n]):.2f} % | "
          f"{100 * rel(c['uz'][:ne], e['uz'][:ne]):.2f} / {100 * rel(c['ux'][:ne], e['ux'][:ne]):.2f} % | "
          f"{100 * rel(c['uz'][:n], su):.2f} / {100 * rel(c['ux'][:n], sx):.2f} % |")
energy = np.genfromtxt(f"{out}/multirate/energy.csv", delimiter=",", names=True)
u_max = max(np.abs(coupled[n][k]).max() for n in coupled for k in ("ux", "uz"))
v_max = max(np.abs(np.gradient(coupled[n][k], coupled[n]["t"])).max() for n in coupled for k in ("ux", "uz"))
print(f"\nmax drift |C1 U1 + C2 U2| = {energy['drift'].max():.3e} m = {energy['drift'].max() / u_max:.2e} max|u|; "
      f"|C1 V1 + C2 V2| = {energy['velocity_drift'].max():.3e} m/s = {energy['velocity_drift'].max() / v_max:.2e} "
      f"max|v| (max|u|, max|v| over the SEM's receivers); "
      f"max |balance| / source work = {np.abs(energy['balance']).max() / np.abs(energy['semsource_work']).max():.2e}")
print(f"\n| run | wall s (median of {len(sys.argv[2].split())}) |\n|---|---|")
for what, t in (("coupled, each model at its own step", multi), ("coupled, one step (the DEM's)", single),
                ("SEM alone at its own step", sem_own), ("SEM alone at the DEM's step", sem_level),
                ("DEM alone (the patch) at its step", dem)):
    print(f"| {what} | {t:.1f} |")
ideal = (sem_level + dem) / (sem_own + dem)
print(f"\nmulti-rate / (SEM alone + DEM alone) = {multi / (sem_own + dem):.2f} (target <= 1.3)")
print(f"speed-up over one step {single / multi:.2f}, ideal {ideal:.2f}: {single / multi / ideal:.2f} of it (target >= 0.8)")
EOF
