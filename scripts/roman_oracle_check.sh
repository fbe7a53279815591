#!/usr/bin/env bash
# The ROMAN scene's oracle checks (issue "ROMAN at training speed"): oracle success per task case
# at the skills' noise 0.5 and 1 cm, the gating noise at 2 cm against 0 for case 7, for one arm
# model. One JSON line per run on stdout (ige eval's row).
# Usage: scripts/roman_oracle_check.sh [ARM (kinematic|dynamic)] [EPISODES (100)] [IGE (build/ige)]
set -euo pipefail
cd "$(dirname "$0")/.."
ARM=${1:-kinematic}
EPISODES=${2:-100}
IGE=${3:-build/ige}
for noise in 0.5 1; do
  for c in 1 2 3 4 5 6 7; do
    "$IGE" eval --scene roman --policy oracle --arm "$ARM" --case "$c" --skill-noise-cm "$noise" \
      --episodes "$EPISODES" --json
  done
done
for g in 0 2; do
  "$IGE" eval --scene roman --policy oracle --arm "$ARM" --case 7 --noise-cm "$g" \
    --episodes "$EPISODES" --json
done
