#!/usr/bin/env bash
# Fracture in the coupled run: installs, builds, runs configs/fracture_coupled.toml (an explosion that breaks a few
# hundred links of a DEM patch inside the SEM) and its reference configs/fracture_dem.toml (the DEM over the whole
# domain), and draws results/fracture_coupled/fracture.png: the damage map of both runs, the seismograms at the
# SEM's receivers (coupled, all-DEM) and the coupled run's energy budget; prints the comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
out="results/fracture_coupled"
bash scripts/install_deps.sh
bash scripts/build.sh
build/bin/dem_solver configs/fracture_dem.toml --output "$out/all_dem"
build/bin/coupler run configs/fracture_coupled.toml --output "$out/coupled"
/usr/bin/python3 scripts/plot_fracture.py --coupled "$out/coupled" --reference "$out/all_dem" \
  --output "$out/fracture.png"
