#!/usr/bin/env bash
# Agent settings compared on TUNING seeds (issue 32): three agents trained
# as deploy/measure.sh trains them, each variant's [agent] lines appended to
# the profile, one teleop eval per variant into OUT/<name>.
#
#   deploy/tuning/variants.sh PROFILE OUT 'name:key=value;key=value' ...
#
# e.g. 'clip-3:human-clip = 3' 'adaptive:gamma-mode = "adaptive";human-clip = 3'.
# Environment: OPERATORS (held-out,unskilled,noisy), GAMMAS (0,0.25,0.5,0.75),
# EPISODES (20), TRAIN (100).
set -euo pipefail
cd "$(dirname "$0")/../.."
base=${1:?usage: deploy/tuning/variants.sh PROFILE OUT VARIANT...}
out=${2:?usage: deploy/tuning/variants.sh PROFILE OUT VARIANT...}
shift 2
mkdir -p "$out"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. deploy/tuning/agents.sh
for v in "$@"; do
  name=${v%%:*}; lines=${v#*:}
  p="$work/p-$name.toml"; cp "$base" "$p"
  if [ "$name" != "$v" ] && [ -n "$lines" ]; then
    printf '\n[agent]\n' >> "$p"; tr ';' '\n' <<<"$lines" >> "$p"; echo >> "$p"
  fi
  echo "variants: $name"
  $T eval --profile "$p" --model "$list" --operators "${OPERATORS:-held-out,unskilled,noisy}" \
    --gammas "${GAMMAS:-0,0.25,0.5,0.75}" --episodes "${EPISODES:-20}" --seed-set tuning --out "$out/$name" >/dev/null 2>&1
done
