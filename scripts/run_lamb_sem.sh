#!/usr/bin/env bash
# The main job (for now): installs, builds, runs Lamb's problem in SEM, the analytic solution for the same
# receivers, and draws the comparison (results/lamb_sem/lamb_sem.png), printing the misfits.
#   CONFIG=configs/lamb_sem_small.toml bash scripts/run_lamb_sem.sh   # the CI-sized variant
set -euo pipefail
cd "$(dirname "$0")/.."
config="${CONFIG:-configs/lamb_sem.toml}"
name="$(basename "$config" .toml)"
out="results/$name"
bash scripts/install_deps.sh
bash scripts/build.sh
build/bin/sem_solver "$config" --output "$out/sem"
build/bin/lamb_analytic "$config" --output "$out/analytic"
/usr/bin/python3 scripts/plot_lamb.py --run "SEM=$out/sem" --analytic "$out/analytic" \
  --output "$out/$name.png"
