#!/usr/bin/env bash
# Issue 11's verification cases: a DEM patch buried (lattice and Voronoi), tilted, holding the source, reaching the
# free surface at an angle, each coupled and against the monolithic SEM of the same mesh at the coupled time step;
# prints the table of misfits, drifts and energy balances and draws one figure per case.
#
#   bash scripts/run_patch_cases.sh                  # CI size, 2.5 m DEM (what tests/coupler/test_patch_cases.cpp runs)
#   SIZE=reference bash scripts/run_patch_cases.sh   # the 4 km x 2 km box of configs/lamb_sem.toml, larger patches
#   SPACING=5 bash scripts/run_patch_cases.sh        # another DEM spacing (m)
#   CASES="buried fault" bash scripts/run_patch_cases.sh
#
# Results in results/patches/<size>_<spacing>/: one directory per run, <case>.png, table.md. Needs the build
# (bash scripts/build.sh) and Debian's python3 packages.
set -euo pipefail
cd "$(dirname "$0")/.."
size="${SIZE:-ci}"
spacing="${SPACING:-2.5}"
cases="${CASES:-buried buried_voronoi tilted source fault}"
out="results/patches/${size}_${spacing}"
mkdir -p "$out/configs"
# shellcheck disable=SC2086
/usr/bin/python3 scripts/make_patch_configs.py --size "$size" --spacing "$spacing" --output "$out/configs" $cases
suffix=""
[ "$size" = reference ] && suffix="_reference"
scored=()
for case in $cases; do
  name="$case$suffix"
  echo "== $name (DEM spacing $spacing m)"
  rm -rf "${out:?}/$name"
  build/bin/coupler run "$out/configs/$name.toml" --output "$out/$name" --quiet
  # The monolithic reference at the coupled run's time step.
  dt=$(/usr/bin/python3 - "$out/$name/sem/seismograms.h5" <<'EOF'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    group = f[next(iter(f))]
    print(repr(float(group["t"][1] - group["t"][0])))
EOF
)
  sed "s/^dt = \"auto\"/dt = $dt/" "$out/configs/${name}_sem.toml" > "$out/configs/${name}_sem_dt.toml"
  build/bin/sem_solver "$out/configs/${name}_sem_dt.toml" --output "$out/${name}_sem" --quiet
  scored+=("$name=$out/$name,$out/${name}_sem")
done
/usr/bin/python3 scripts/score_patch_cases.py --voronoi "buried_voronoi$suffix" --plots "$out" "${scored[@]}" \
  | tee "$out/table.md"
