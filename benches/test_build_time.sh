#!/usr/bin/env bash
# A fresh `cargo test --release` (dependencies built, this crate not) at two or more
# commits, side by side in one target directory, ROUNDS times each, alternating (README's
# test line):
#
#   benches/test_build_time.sh COMMIT COMMIT [COMMIT ...] [ROUNDS]
#
# e.g. `benches/test_build_time.sh 1ce56d4 HEAD`: the commit before issue 9's work. ROUNDS
# (default 2) is a number of at most two digits. A failing test's log is kept (its path
# is printed) so that a failure under load can be read.
set -u
ROUNDS=2
COMMITS=("$@")
last=${COMMITS[${#COMMITS[@]}-1]}
if [[ $last =~ ^[0-9]{1,2}$ ]]; then
  ROUNDS=$last
  unset 'COMMITS[${#COMMITS[@]}-1]'
fi
W=$(mktemp -d)
KEEP=$(mktemp -d)
export CARGO_TARGET_DIR=$W/target
# A fixed revision: no commit's build script asks git (older ones rewrote the index,
# which made the test step rebuild the library once more).
export VESICA_SOURCE_REVISION=build-time
cleanup() {
  for k in "${!COMMITS[@]}"; do git worktree remove --force "$W/c$k" >/dev/null 2>&1; done
  rm -rf "$W"
}
trap cleanup EXIT
for k in "${!COMMITS[@]}"; do
  git worktree add --detach "$W/c$k" "${COMMITS[$k]}" >/dev/null 2>&1
  (cd "$W/c$k" && cargo test --release --no-run >/dev/null 2>&1)
done
for round in $(seq "$ROUNDS"); do
  for k in "${!COMMITS[@]}"; do
    cd "$W/c$k"
    cargo clean -p vesica --release >/dev/null 2>&1
    s=$(date +%s.%N)
    cargo test --release --no-run >/dev/null 2>&1
    m=$(date +%s.%N)
    cargo test --release > "$W/c$k.log" 2>&1
    e=$(date +%s.%N)
    counts=$(grep 'test result' "$W/c$k.log" | awk '{p+=$4; f+=$6} END {print p" passed, "f" failed"}')
    if grep -q 'FAILED\|error: test failed' "$W/c$k.log"; then
      cp "$W/c$k.log" "$KEEP/round$round-$(git rev-parse --short HEAD).log"
      counts="$counts (log: $KEEP/round$round-$(git rev-parse --short HEAD).log)"
    fi
    printf 'round %s %s: build %.1f s, tests %.1f s, total %.1f s; %s\n' "$round" \
      "$(git rev-parse --short HEAD)" "$(echo "$m - $s" | bc)" "$(echo "$e - $m" | bc)" \
      "$(echo "$e - $s" | bc)" "$counts"
  done
done
rmdir "$KEEP" 2>/dev/null
true
