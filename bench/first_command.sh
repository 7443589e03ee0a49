#!/usr/bin/env bash
# The README's first command from a fresh clone (issue 17): for each git revision given
# (default HEAD), clone this repository at it into a temporary directory and time
#   cargo run --release --locked -- demo
# with an empty target directory (crates already in ~/.cargo/registry are not downloaded
# again: a fresh machine adds their download). Prints wall, user and system seconds.
# Run on an idle machine; it takes about 1.5 to 3 minutes a revision on 2 cores.
#   bench/first_command.sh [REV ...]      e.g. bench/first_command.sh 1500d1f HEAD
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
revs=("$@")
[ ${#revs[@]} -eq 0 ] && revs=(HEAD)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for rev in "${revs[@]}"; do
  sha="$(git -C "$repo" rev-parse --short "$rev")"
  git clone -q "$repo" "$work/$sha"
  git -C "$work/$sha" checkout -q "$sha"
  (cd "$work/$sha" && /usr/bin/time -f "%e %U %S" -o "$work/time" \
    cargo run --release --locked -q -- demo --out "$work/out-$sha" >/dev/null)
  read -r wall user sys < "$work/time"
  test -s "$work/out-$sha/report.html"
  printf '%s  first command: %6.1f s wall, %6.1f s user, %5.1f s sys (load before: %s)\n' \
    "$sha" "$wall" "$user" "$sys" "$(cut -d' ' -f1 /proc/loadavg)"
  rm -rf "$work/$sha" "$work/out-$sha"
done
