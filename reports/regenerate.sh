#!/usr/bin/env bash
# Regenerates every example report under reports/ from the shipped assemblies.
# Usage: bash reports/regenerate.sh   (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
for f in fowler_flap fowler_flap_no_tooling linear_stack pin_hole_float three_track_flap slat_two_track gap_stack gap_stack_3d; do
  ./target/release/flapstack run "assemblies/$f.toml" --out reports
done
./target/release/flapstack run assemblies/fowler_flap.toml --method is --out reports
./target/release/flapstack sweep assemblies/fowler_flap.toml --out reports
./target/release/flapstack sweep assemblies/paper_table2.toml --out reports
./target/release/flapstack trade assemblies/fowler_flap.toml --vary clearance=0.10mm..0.27mm:18 --out reports
for f in three_track_flap slat_two_track; do
  ./target/release/flapstack sweep "assemblies/$f.toml" --out reports
  ./target/release/flapstack trade "assemblies/$f.toml" --vary clearance=0.10mm..0.30mm:5 --out reports
done
# The README's picture: the first screen of the flap's report (needs Debian's chromium).
if command -v chromium >/dev/null; then
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1280,1400 \
    --screenshot=reports/fowler_flap/report.png "file://$PWD/reports/fowler_flap/report.html"
fi
