#!/usr/bin/env bash
# `make demo`: the main job end to end on simulated data.
set -euo pipefail
cd "$(dirname "$0")/.."
tactool demo --out demo --force
