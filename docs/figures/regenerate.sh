#!/usr/bin/env bash
# Regenerate the README's figures from the demo (the same files `tandem demo` writes).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="$(mktemp -d)"
cd "$root"
cargo run --release --locked -q -- demo --out "$out" > /dev/null
cp "$out"/step_seed-right.svg "$out"/region_zoom_seed-right.svg "$out"/ident_fit_seed-right.svg "$here"/
for f in paths errors wheels_start distance animation; do
  cp "$out/formation/$f.svg" "$here/formation_$f.svg"
done
cargo run --release --locked -q -- simulate scenarios/corners4.toml --out "$out/corners" > /dev/null
for f in paths distance animation; do
  cp "$out/corners/$f.svg" "$here/fleet_corners_$f.svg"
done
cargo run --release --locked -q -- simulate scenarios/shuffle20.toml --out "$out/shuffle" > /dev/null
for f in paths distance errors animation; do
  cp "$out/shuffle/$f.svg" "$here/fleet_shuffle20_$f.svg"
done
cargo run --release --locked -q -- simulate scenarios/cars_crossing.toml --out "$out/cars" > /dev/null
for f in paths animation; do
  cp "$out/cars/$f.svg" "$here/fleet_cars_$f.svg"
done
rm -rf "$out"
echo "figures written to $here"
