#!/usr/bin/env bash
# Misfit of the SEM Lamb run against the analytic solution as a function of the time step (Courant number on
# the smallest GLL spacing). Not a test: a study whose table goes in the docs. Takes a few minutes.
#   bash scripts/lamb_dt_study.sh [configs/lamb_sem.toml] [0.1 0.2 0.3 0.45 0.6]
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-configs/lamb_sem.toml}"
shift || true
courants=("$@")
[ "${#courants[@]}" -eq 0 ] && courants=(0.1 0.2 0.3 0.45 0.6)
out="results/dt_study/$(basename "$config" .toml)"
mkdir -p "$out"
build/bin/lamb_analytic "$config" --output "$out/analytic" --sample-interval 5e-5 --quiet
for c in "${courants[@]}"; do
  sed -e "s/^courant_number = .*/courant_number = $c/" -e 's/^dt = .*/dt = "auto"/' "$config" > "$out/courant_$c.toml"
  build/bin/sem_solver "$out/courant_$c.toml" --output "$out/courant_$c" --quiet
  echo "== Courant number $c"
  /usr/bin/python3 scripts/plot_lamb.py --run "C$c=$out/courant_$c" --analytic "$out/analytic" \
    --output "$out/courant_$c.png" | grep -v wrote
done
