#!/usr/bin/env bash
# HMC on 1 and 2 threads, alternated (lab/performance.md, "HMC on several threads"):
# wall seconds of `vesica run` of a critical-angle (60,0) shell (N = 36 002) whose time is
# mostly HMC trajectories (20 sweeps, one trajectory of 200 leapfrog steps after each),
# and a check that both files hold the same bits. Run it on an otherwise idle machine.
#   lab/scripts/hmc_threads.sh [VESICA] [ROUNDS]
set -euo pipefail
V=${1:-target/release/vesica}; R=${2:-3}
HERE=$(cd "$(dirname "$0")/../.." && pwd)
d=$(mktemp -d); trap 'rm -rf "$d"' EXIT
args=("$HERE/runs/critical_angle.toml" --set mesh.p=60 --set mesh.q=0 --set sampler.sweeps=20
  --set sampler.burnin=0 --set sampler.hmc.every=1 --set sampler.hmc.steps=200
  --set sampler.hmc.dt=0.002 --set sampler.hmc.adapt=false --set output.sample_every=10
  --set output.frame_every=20 --set output.checkpoint_every=20 -q --force)
for ((k = 0; k < R; k++)); do
  for t in 1 2; do
    /usr/bin/time -f "threads $t: %e s wall, %U s user" "$V" run "${args[@]}" --threads "$t" \
      -o "$d/t$t.h5" 2>&1 >/dev/null | tail -1
  done
done
python3 "$HERE/scripts/compare_runs.py" "$d/t1.h5" "$d/t2.h5"
