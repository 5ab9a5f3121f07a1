#!/usr/bin/env bash
# The main job, the coupled Lamb benchmark of the paper: installs, builds, runs the coupled DEM-SEM problem, the
# monolithic SEM of the same mesh and the analytic solution, and draws the paper's two figures:
# results/<name>/seismograms.png (Fig. 4a) and results/<name>/energy.png (Fig. 4b), printing the misfits.
#   CONFIG=configs/lamb_coupled_small.toml MONOLITHIC=configs/lamb_sem_small.toml bash scripts/run_lamb_coupled.sh  # CI-sized
set -euo pipefail
cd "$(dirname "$0")/.."
config="${CONFIG:-configs/lamb_coupled.toml}"
monolithic="${MONOLITHIC:-configs/lamb_sem.toml}"
name="$(basename "$config" .toml)"
out="results/$name"
bash scripts/install_deps.sh
bash scripts/build.sh
build/bin/coupler run "$config" --output "$out"
build/bin/sem_solver "$monolithic" --output "$out/monolithic" --quiet
build/bin/lamb_analytic "$monolithic" --output "$out/analytic" --quiet --sample-interval 1e-4
/usr/bin/python3 scripts/plot_lamb.py --run "coupled=$out/sem" --run "coupled DEM=$out/dem" \
  --run "monolithic SEM=$out/monolithic" --analytic "$out/analytic" --output "$out/seismograms.png"
/usr/bin/python3 scripts/plot_energy.py "$out/energy.csv" --output "$out/energy.png"
