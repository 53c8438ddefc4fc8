#!/usr/bin/env bash
# DDPM vs few-step DDIM on TUNING seeds (issue 32 item 3): the same three
# agents (relative orientation mapping), closed loop and offline fidelity.
set -euo pipefail
cd "$(dirname "$0")/../.."
base=${1:-deploy/profiles/lockstep.toml}
name=$(basename "$base" .toml)
out=docs/results/tuning/sampler/$name; mkdir -p "$out"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. deploy/tuning/agents.sh
seeded "$work/held.toml" 1000503
$T experiment --profile "$work/held.toml" --episodes 20 --operator held-out --dataset "$work/held" >/dev/null
for s in ddpm 1 2 4; do
  args=(); [ "$s" = ddpm ] || args=(--ddim-steps $s)
  for i in 1 2 3; do
    $T fidelity --dataset "$work/held" --model "${models[$((i-1))]}" --gammas 0.25,0.5,0.75 --seed $i "${args[@]}" --out "$out/fid-$s-$i" >/dev/null 2>&1
  done
done
for s in ddpm 1 2 4; do
  p="$work/p-$s.toml"; cp "$base" "$p"
  [ "$s" = ddpm ] || printf '\n[agent]\nsampler = "ddim"\nsampler-steps = %s\n' $s >> "$p"
  $T eval --profile "$p" --model "$list" --operators ${OPERATORS:-held-out,unskilled} --gammas 0,0.25,0.5,0.75 --autonomous --episodes ${EPISODES:-20} --seed-set tuning --out "$out/eval-$s" >/dev/null 2>&1
  echo "sampler $s done"
done
