#!/usr/bin/env bash
# Whole-command timings of the fleet scenes (issue 16): each scene of bench/scenes/ (written
# by bench/fleet_scenes.py) run by the release `tandem simulate`, three times, with
# /usr/bin/time: the median wall time and peak memory, and the engine's own compute time
# (summary.json compute_time_s, without the CSV writing). The criterion bench
# `cargo bench -p tandem-run --bench fleet` times the engine alone on the same scenes.
#
#   bench/fleet.sh [SCENE ...]     (default: every scene of bench/scenes/)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -q -p tandem-cli
bin=target/release/tandem
scenes=("$@")
if [ ${#scenes[@]} -eq 0 ]; then
  scenes=(ring_10 ring_20 ring_50 ring_100 ring_200 shuffle_10 shuffle_20 shuffle_50)
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '%-12s %8s %10s %10s %9s %s\n' scene robots "wall [s]" "engine [s]" "RSS [MB]" verdict
for s in "${scenes[@]}"; do
  walls=(); engines=(); rss=0; verdict=""
  for i in 1 2 3; do
    /usr/bin/time -f '%e %M' -o "$out/time" "$bin" simulate "bench/scenes/$s.toml" \
      --out "$out/run" --json > "$out/summary.json"
    read -r w m < "$out/time"
    walls+=("$w"); rss=$(( m > rss ? m : rss ))
    read -r e v n < <(python3 -c "import json; s=json.load(open('$out/summary.json')); print(s['compute_time_s'], s['verdict'], len(s['robots']))")
    engines+=("$e"); verdict=$v; robots=$n
  done
  med() { printf '%s\n' "$@" | sort -g | sed -n 2p; }
  printf '%-12s %8s %10.2f %10.2f %9.1f %s\n' "$s" "$robots" "$(med "${walls[@]}")" \
    "$(med "${engines[@]}")" "$(awk "BEGIN { print $rss / 1024 }")" "$verdict"
done
