#!/usr/bin/env bash
# Training recipes compared on TUNING seeds (issue 32, item 1): for each
# variant, three agents trained as deploy/measure.sh trains them (the same
# three datasets of 100 training-persona episodes, training seeds 1-3) with
# the variant's extra `teleop train` options, then one teleop eval per
# variant into OUT/<name>.
#
#   deploy/tuning/training.sh PROFILE OUT 'name:--option value ...' ...
#
# e.g. 'default:' 'minmax:--action-norm minmax' 'hidden-256:--hidden 256'.
# Environment: OPERATORS (held-out,unskilled,noisy), GAMMAS (0,0.25,0.5,0.75),
# EPISODES (20), TRAIN (100). Compare with deploy/tuning/compare.py.
set -euo pipefail
cd "$(dirname "$0")/../.."
base=${1:?usage: deploy/tuning/training.sh PROFILE OUT VARIANT...}
out=${2:?usage: deploy/tuning/training.sh PROFILE OUT VARIANT...}
shift 2
mkdir -p "$out"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for v in "$@"; do
  name=${v%%:*}; args=${v#*:}
  [ "$name" = "$v" ] && args=""
  echo "training: $name (teleop train $args)"
  VARIANT=$name TRAIN_ARGS=$args . deploy/tuning/agents.sh
  $T eval --profile "$base" --model "$list" --operators "${OPERATORS:-held-out,unskilled,noisy}" \
    --gammas "${GAMMAS:-0,0.25,0.5,0.75}" --episodes "${EPISODES:-20}" --autonomous --seed-set tuning \
    --out "$out/$name" >/dev/null 2>&1
  printf '%s\n' "$args" >"$out/$name/train-args.txt"
done
