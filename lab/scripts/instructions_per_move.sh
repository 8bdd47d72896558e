#!/usr/bin/env bash
# Instructions per attempted move, counted by valgrind (repeatable on a shared machine,
# unlike seconds): the difference between 60 and 30 sweeps of a (18,10) shell
# (stretch + Seung-Nelson bending, T = 1e-3), divided by 30 N. Extra arguments are
# passed to `vesica run` (e.g. --set energy.bend=critical).
set -euo pipefail
cd "$(dirname "$0")/../.."
V=${VESICA:-target/release/vesica}
[ -x "$V" ] || cargo build --release
command -v valgrind >/dev/null || { echo "needs valgrind (apt-get install valgrind)" >&2; exit 1; }
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
cat > "$d/s.toml" <<'TOML'
[mesh]
p = 18
q = 10
[material]
eps = 2.0
kappa = 0.1
[sampler.schedule]
kind = "constant"
t_start = 1e-3
TOML
n=$(( 10 * (18*18 + 18*10 + 10*10) + 2 ))
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$V" run "$d/s.toml" -o "$d/o$1.h5" -q \
    --set sampler.sweeps="$1" --set output.sample_every="$1" --set output.frame_every="$1" \
    --set output.checkpoint_every="$1" "${@:2}" 2>&1 | grep refs | tr -d , | awk '{print $NF}'
}
a=$(count 30 "$@"); b=$(count 60 "$@")
echo "instructions per attempted move: $(( (b - a) / (30 * n) ))"
