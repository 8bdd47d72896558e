#!/usr/bin/env bash
# A fresh `cargo test --release` (dependencies built, this crate not) at two commits,
# side by side in one target directory, ROUNDS times each (README's test line):
#
#   benches/test_build_time.sh OLD_COMMIT NEW_COMMIT [ROUNDS]
#
# e.g. `benches/test_build_time.sh 1ce56d4 HEAD`: the commit before issue 9's work.
set -u
OLD=$1; NEW=$2; ROUNDS=${3:-2}
W=$(mktemp -d)
export CARGO_TARGET_DIR=$W/target
trap 'git worktree remove --force "$W/old" >/dev/null 2>&1; git worktree remove --force "$W/new" >/dev/null 2>&1; rm -rf "$W"' EXIT
git worktree add --detach "$W/old" "$OLD" >/dev/null 2>&1
git worktree add --detach "$W/new" "$NEW" >/dev/null 2>&1
for t in old new; do (cd "$W/$t" && cargo test --release --no-run >/dev/null 2>&1); done
for round in $(seq "$ROUNDS"); do
  for t in old new; do
    cd "$W/$t"
    cargo clean -p vesica --release >/dev/null 2>&1
    s=$(date +%s.%N)
    cargo test --release --no-run >/dev/null 2>&1
    m=$(date +%s.%N)
    cargo test --release > "$W/$t.log" 2>&1
    e=$(date +%s.%N)
    printf 'round %s %s (%s): build %.1f s, tests %.1f s, total %.1f s; %s\n' "$round" "$t" \
      "$(git rev-parse --short HEAD)" "$(echo "$m - $s" | bc)" "$(echo "$e - $m" | bc)" \
      "$(echo "$e - $s" | bc)" \
      "$(grep 'test result' "$W/$t.log" | awk '{p+=$4; f+=$6} END {print p" passed, "f" failed"}')"
  done
done
