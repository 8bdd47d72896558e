#!/usr/bin/env bash
# Build times at two or more commits, measured side by side, ROUNDS times each,
# alternating (README's test line, lab/test_build_time.md):
#
#   [MODE=test|lib|empty] lab/scripts/test_build_time.sh COMMIT COMMIT [COMMIT ...] [ROUNDS]
#
# MODE=test (default): a fresh `cargo test --release` with the dependencies built
#   (`cargo clean -p vesica --release`, then build and run), all commits in one target
#   directory.
# MODE=lib: the release library alone (`touch src/lib.rs; cargo build --release --lib`).
# MODE=empty: `cargo test --release` from an empty target directory, dependencies
#   included (one target directory per commit, emptied each round).
#
# e.g. `lab/scripts/test_build_time.sh 1ce56d4 HEAD`: the commit before issue 9's work. ROUNDS
# (default 2) is a number of at most two digits. A failing test's log is kept (its path
# is printed) so that a failure under load can be read.
set -u
MODE=${MODE:-test}
case $MODE in test | lib | empty) ;; *) echo "MODE must be test, lib or empty" >&2; exit 2 ;; esac
ROUNDS=2
COMMITS=("$@")
last=${COMMITS[${#COMMITS[@]}-1]}
if [[ $last =~ ^[0-9]{1,2}$ ]]; then
  ROUNDS=$last
  unset 'COMMITS[${#COMMITS[@]}-1]'
fi
W=$(mktemp -d)
KEEP=$(mktemp -d)
# A fixed revision: no commit's build script asks git (older ones rewrote the index,
# which made the test step rebuild the library once more).
export VESICA_SOURCE_REVISION=build-time
target_of() { if [ "$MODE" = empty ]; then echo "$W/target$1"; else echo "$W/target"; fi; }
cleanup() {
  for k in "${!COMMITS[@]}"; do git worktree remove --force "$W/c$k" >/dev/null 2>&1; done
  rm -rf "$W"
}
trap cleanup EXIT
for k in "${!COMMITS[@]}"; do
  git worktree add --detach "$W/c$k" "${COMMITS[$k]}" >/dev/null 2>&1
  [ "$MODE" = empty ] && continue
  (cd "$W/c$k" && CARGO_TARGET_DIR=$(target_of "$k") cargo test --release --no-run >/dev/null 2>&1)
done
for round in $(seq "$ROUNDS"); do
  for k in "${!COMMITS[@]}"; do
    cd "$W/c$k"
    export CARGO_TARGET_DIR
    CARGO_TARGET_DIR=$(target_of "$k")
    rev=$(git rev-parse --short HEAD)
    if [ "$MODE" = lib ]; then
      touch src/lib.rs
      s=$(date +%s.%N)
      cargo build --release --lib >/dev/null 2>&1
      e=$(date +%s.%N)
      printf 'round %s %s: library %.1f s\n' "$round" "$rev" "$(echo "$e - $s" | bc)"
      continue
    fi
    if [ "$MODE" = empty ]; then
      rm -rf "$CARGO_TARGET_DIR"
    else
      cargo clean -p vesica --release >/dev/null 2>&1
    fi
    s=$(date +%s.%N)
    cargo test --release --no-run >/dev/null 2>&1
    m=$(date +%s.%N)
    cargo test --release > "$W/c$k.log" 2>&1
    e=$(date +%s.%N)
    counts=$(grep 'test result' "$W/c$k.log" | awk '{p+=$4; f+=$6} END {print p" passed, "f" failed"}')
    if grep -q 'FAILED\|error: test failed' "$W/c$k.log"; then
      cp "$W/c$k.log" "$KEEP/round$round-$rev.log"
      counts="$counts (log: $KEEP/round$round-$rev.log)"
    fi
    printf 'round %s %s: build %.1f s, tests %.1f s, total %.1f s; %s\n' "$round" "$rev" \
      "$(echo "$m - $s" | bc)" "$(echo "$e - $m" | bc)" "$(echo "$e - $s" | bc)" "$counts"
  done
done
rmdir "$KEEP" 2>/dev/null
true
