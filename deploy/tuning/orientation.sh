#!/usr/bin/env bash
# A/B of ik-blend's orientation mapping on TUNING seeds (issue 32): one agent
# per mode trained on its own mode's training-persona demonstrations.
set -euo pipefail
cd "$(dirname "$0")/../.."
base=${1:-deploy/profiles/lockstep.toml}
name=$(basename "$base" .toml)
for mode in ${MODES:-absolute relative}; do
  prof=/tmp/ab-$name-$mode.toml
  cp "$base" "$prof"
  printf '\n[ik-blend]\norientation = "%s"\n' "$mode" >> "$prof"
  AGENTS=${AGENTS:-1} OPERATORS=${OPERATORS:-held-out,unskilled} GAMMAS=${GAMMAS:-0,0.25,0.5,0.75} EPISODES=${EPISODES:-20} SEED_SET=tuning \
    deploy/measure.sh "$prof" docs/results/tuning/orientation/$name-$mode
done
