#!/usr/bin/env bash
# What an Ms limit costs `tune --method fastest` (issue 17: at most 2x the unconstrained search
# when the limit does not bind), and `--method sigma --max-ms 1.3` (the README's example):
# CPU time (user + system, all threads) of the whole command, median of N runs (default 5).
# The criterion bench `cargo bench -p tandem-tuning --bench fastest` times the searches alone
# (fastest_seed_right, fastest_seed_right_max_ms_1e300, sigma_max_ms_1_3_seed_right).
#
#   bench/max_ms.sh [N] [BIN]     (BIN default: target/release/tandem, built here)
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-5}
bin=${2:-}
if [ -z "$bin" ]; then
  cargo build --release --locked -q -p tandem-cli
  bin=target/release/tandem
fi
cpu() {
  local t=()
  for _ in $(seq "$n"); do
    t+=("$( { /usr/bin/time -f '%U %S' "$bin" "$@" >/dev/null; } 2>&1 | tail -1 | awk '{print $1 + $2}')")
  done
  printf '%s\n' "${t[@]}" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'
}
base=$(cpu tune --plant seed-right --method fastest)
loose=$(cpu tune --plant seed-right --method fastest --max-ms 1e300)
sigma=$(cpu tune --plant seed-right --method sigma --max-ms 1.3)
printf '%-50s %8s\n' command "CPU [s]"
printf '%-50s %8s\n' "tune --plant seed-right --method fastest" "$base"
printf '%-50s %8s  (%.2fx)\n' "  ... --max-ms 1e300" "$loose" "$(echo "$loose / $base" | bc -l)"
printf '%-50s %8s\n' "tune --plant seed-right --method sigma --max-ms 1.3" "$sigma"
