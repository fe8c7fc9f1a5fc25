#!/usr/bin/env bash
# Regenerates the sample dataset in recordings/ with tactool itself (see recordings/README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
for face in Doll1 Doll2 Robota HOAP; do
  tactool record sim-face --face "$face" --trajectories 10 --seed 0 --out "recordings/faces/$face" --force
done
for scenario in backward lateral across; do
  tactool record sim-tap --scenario "$scenario" --seed 0 --out "recordings/taps/$scenario" --force
done
