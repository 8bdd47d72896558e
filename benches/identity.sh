#!/usr/bin/env bash
# Runs give the same output datasets, bit for bit, as another build (the performance
# work's contract: lab/performance.md). Runs each case below with both binaries, once
# per sweep order in ORDERS (default "random sequential": random made every committed
# figure, sequential is the default of new scenes), and compares every dataset
# (scripts/compare_runs.py) and the resolved scene. OLD must know `sampler.order`.
#
#   OLD=/path/to/main/vesica [ORDERS="random sequential"] benches/identity.sh [OUTDIR]
#
# NEW defaults to this checkout's target/release/vesica. Outputs of OLD already in
# OUTDIR are reused. Cases: a one-type Seung-Nelson anneal, a critical-angle anneal with
# quench, a two-component scene with swaps and line tension, tempering (8 replicas), the
# same at N = 100 002 (where the random order's lookahead prefetch is on), population
# annealing (with a quench, and with HMC), critical-angle and line-tension ladders, and a
# 2 x 2 sweep with quench. Exit 0 when everything is identical.
set -uo pipefail
HERE=$(cd "$(dirname "$0")/.." && pwd)
OLD=${OLD:?set OLD to the binary to compare against}
NEW=${NEW:-$HERE/target/release/vesica}
R=$HERE/runs
D=${1:-$(mktemp -d)}
mkdir -p "$D"
ORDERS=${ORDERS:-random sequential}
fail=0
for order in $ORDERS; do
out="--set sampler.order=$order --set output.sample_every=100 --set output.frame_every=500 --set output.checkpoint_every=500"
cases=(
  "sn_anneal|$R/quickstart.toml --set sampler.sweeps=3000 $out"
  "critical_quench|$R/critical_angle.toml --set sampler.sweeps=3000 --set sampler.quench=true $out"
  "two_component_lt|$R/line_tension.toml --set sampler.sweeps=3000 $out"
  "tempering|$R/tempering.toml --set sampler.sweeps=1000 $out"
  "sn_large_lookahead|$R/quickstart.toml --set mesh.p=100 --set mesh.q=0 --set sampler.sweeps=20 --set sampler.order=$order --set output.sample_every=5 --set output.frame_every=10 --set output.checkpoint_every=10"
  "two_component_large_lookahead|$R/line_tension.toml --set mesh.p=100 --set mesh.q=0 --set sampler.sweeps=20 --set sampler.order=$order --set output.sample_every=5 --set output.frame_every=10 --set output.checkpoint_every=10"
  "population_quench|$R/critical_angle.toml --set sampler.kind=population --set sampler.replicas=6 --set sampler.sweeps=600 --set sampler.population.every=5 --set sampler.quench=true $out"
  "population_hmc|$R/critical_angle.toml --set sampler.kind=population --set sampler.replicas=4 --set sampler.sweeps=400 --set sampler.burnin=100 --set sampler.hmc.every=10 --set sampler.hmc.steps=10 $out"
  "theta_c_ladder|$R/critical_angle.toml --set sampler.kind=tempering --set sampler.replicas=3 --set sampler.parameter_ladder.key=energy.theta_c_deg --set sampler.parameter_ladder.values=[5.0,10.0,20.0] --set sampler.sweeps=600 --set sampler.quench=true $out"
  "line_tension_ladder|$R/line_tension.toml --set sampler.kind=tempering --set sampler.replicas=3 --set sampler.parameter_ladder.key=material.line_tension --set sampler.parameter_ladder.values=[0.005,0.5,0.0] --set sampler.sweeps=600 $out"
  "critical_large_quench|$R/critical_angle.toml --set mesh.p=100 --set mesh.q=0 --set sampler.sweeps=10 --set sampler.quench=true --set sampler.quench_max_iterations=300 --set sampler.order=$order --set output.sample_every=5 --set output.frame_every=10 --set output.checkpoint_every=10"
)
for c in "${cases[@]}"; do
  name=${c%%|*}_$order; args=${c#*|}
  [ -f "$D/$name.old.h5" ] || nice -n 10 $OLD run $args -o "$D/$name.old.h5" -q --force >/dev/null || { echo "$name: old binary failed"; fail=1; }
  nice -n 10 $NEW run $args -o "$D/$name.new.h5" -q --force >/dev/null || { echo "$name: new binary failed"; fail=1; }
  python3 "$HERE/scripts/compare_runs.py" "$D/$name.old.h5" "$D/$name.new.h5" || fail=1
  # The resolved scene (a sweep decides from it whether a point must be re-run).
  python3 -c "import h5py,sys; a,b=[h5py.File(f).attrs['scene'] for f in sys.argv[1:]]; sys.exit(a!=b)" \
    "$D/$name.old.h5" "$D/$name.new.h5" || { echo "$name: resolved scene text differs"; fail=1; }
done
done
# A sweep (critical angle, quench) over a 2 x 2 grid, per order.
for order in $ORDERS; do
cat > "$D/sweep.toml" <<TOML
base = "$R/critical_angle.toml"
[grid]
"material.fvk" = [100.0, 2500.0]
"energy.theta_c_deg" = [3.0, 20.0]
[set]
"sampler.sweeps" = 1000
"sampler.quench" = true
"sampler.order" = "$order"
"output.frame_every" = 500
"output.checkpoint_every" = 500
TOML
[ -d "$D/sweep_$order.old" ] || nice -n 10 $OLD sweep "$D/sweep.toml" -o "$D/sweep_$order.old" -q --jobs 1 >/dev/null || { echo "sweep: old failed"; fail=1; }
rm -rf "$D/sweep_$order.new"
nice -n 10 $NEW sweep "$D/sweep.toml" -o "$D/sweep_$order.new" -q --jobs 1 >/dev/null || { echo "sweep: new failed"; fail=1; }
for f in "$D"/sweep_$order.old/*.h5 "$D"/sweep_$order.old/*/*.h5; do
  [ -f "$f" ] || continue
  case "$f" in */summary.h5) continue;; esac
  g=${f/sweep_$order.old/sweep_$order.new}
  python3 "$HERE/scripts/compare_runs.py" "$f" "$g" || fail=1
done
# summary.csv and summary.h5 also hold each point's wall-clock seconds: compare the rest.
python3 - "$D" "$order" <<'PY' || fail=1
import csv, sys, h5py, numpy as np
d, order = sys.argv[1], sys.argv[2]
old, new = f"sweep_{order}.old", f"sweep_{order}.new"
rows = [list(csv.DictReader(open(f"{d}/{s}/summary.csv"))) for s in (old, new)]
for r in rows:
    for x in r:
        x.pop("wall_seconds")
assert rows[0] == rows[1], "summary.csv differs beyond wall_seconds"
with h5py.File(f"{d}/{old}/summary.h5") as a, h5py.File(f"{d}/{new}/summary.h5") as b:
    names = []
    a.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    bad = [n for n in names if "wall_seconds" not in n and not np.array_equal(a[n][()], b[n][()], equal_nan=a[n].dtype.kind == "f")]
    assert not bad, f"summary.h5 differs: {bad}"
print(f"{order} sweep: summary.csv and summary.h5 identical except wall_seconds")
PY
done
echo "identity: $([ $fail = 0 ] && echo ALL IDENTICAL || echo FAILURES)"
exit $fail
