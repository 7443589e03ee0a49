#!/usr/bin/env bash
# Release profile choice (issue 7): thin LTO against no LTO for the binary users get.
# For each, a clean release build of `tandem` in its own target directory (wall time), then
# the default formation run timed 15 times (median wall time of the whole command, and the
# median compute_time_s the run reports for the simulation alone).
# Usage: bench/build_profile.sh   (takes ~4 minutes on 2 cores; run on an idle machine)
set -euo pipefail
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
for lto in thin off; do
  target="$work/target-$lto"
  start=$(date +%s.%N)
  CARGO_TARGET_DIR="$target" cargo build --release --locked -q -p tandem-cli \
    --config "profile.release.lto=\"$lto\""
  end=$(date +%s.%N)
  build=$(echo "$end - $start" | bc)
  bin="$target/release/tandem"
  walls=(); computes=()
  for i in $(seq 15); do
    s=$(date +%s.%N)
    c=$("$bin" simulate --out "$work/out" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["compute_time_s"])')
    e=$(date +%s.%N)
    walls+=("$(echo "$e - $s" | bc)"); computes+=("$c")
  done
  wall=$(printf '%s\n' "${walls[@]}" | median)
  comp=$(printf '%s\n' "${computes[@]}" | median)
  size=$(stat -c %s "$bin")
  printf 'lto=%-4s clean build %6.1f s, binary %5.1f MB, simulate: whole command %.3f s, simulation %.4f s (medians of 15)\n' \
    "$lto" "$build" "$(echo "$size / 1000000" | bc -l)" "$wall" "$comp"
done
