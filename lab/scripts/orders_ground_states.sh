#!/usr/bin/env bash
# The "Ground states at equal sweeps" table of lab/performance.md: the paper's method
# (linear anneal + FIRE quench) with the random and the sequential order at the same
# number of sweeps, on the critical-angle family of Fig. 6. About 50 min on one core.
#
#   lab/scripts/orders_ground_states.sh [BINARY]
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-target/release/vesica}
run() { python3 lab/scripts/anneal_orders.py --binary "$B" --sweeps 20000 --orders random,sequential \
          --scene runs/critical_angle.toml --set sampler.quench=true "$@"; }
run --seeds 16
F6="--set mesh.p=18 --set mesh.q=10 --set sampler.quench_tolerance=1e-6 --set sampler.quench_max_iterations=20000"
for pt in "1000.0 5.0" "316.2 20.0" "5623.0 10.0"; do
  set -- $pt
  run --seeds 8 $F6 --set material.fvk=$1 --set energy.theta_c_deg=$2
done
# The gamma 1000 point again, 16 more seeds.
run --seeds 16 --first-seed 9 $F6 --set material.fvk=1000.0 --set energy.theta_c_deg=5.0
