#!/usr/bin/env bash
# The quench on 1 and 2 threads, alternated (lab/performance.md, "The quench on several
# threads"): wall seconds of `vesica run` of a critical-angle shell whose time is mostly
# the L-BFGS quench. Run it on an otherwise idle machine.
#   lab/scripts/quench_threads.sh [VESICA] [ROUNDS]
set -euo pipefail
V=${1:-target/release/vesica}; R=${2:-3}
d=$(mktemp -d); trap 'rm -rf "$d"' EXIT
scene() { cat > "$d/$1.toml" <<TOML
seed = 2
[mesh]
p = $2
q = $3
[material]
eps = 2.0
fvk = 800.0
[energy]
bend = "critical"
theta_c_deg = 4.0
[sampler]
sweeps = $4
quench = true
quench_max_iterations = $5
[output]
sample_every = 100
TOML
}
scene n6042 18 10 300 100000
scene n36002 60 0 20 400
for s in n6042 n36002; do
  for ((k = 0; k < R; k++)); do
    for t in 1 2; do
      /usr/bin/time -f "$s threads $t: %e s wall, %U s user" "$V" run "$d/$s.toml" -o "$d/$s-$t.h5" \
        --threads "$t" -q --force 2>&1 >/dev/null | tail -1
    done
  done
done
