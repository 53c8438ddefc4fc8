#!/usr/bin/env bash
# The measuring stick on one task (issue 31): AGENTS diffusion agents, each
# trained on TRAIN human-only episodes of the training personas (ada, ben,
# cai) from its own training seeds, then measured on test seeds only:
#   - offline fidelity (teleop fidelity) on EPISODES held-out-persona episodes;
#   - closed loop (teleop eval): OPERATORS alone and at GAMMAS with every
#     agent, and every agent alone, with the agents' spread and the team
#     criterion.
# Nothing here is tuned; the seeds are shared_types::seeds' sets.
#
#   deploy/measure.sh deploy/profiles/lockstep.toml [OUT]
#
# OUT defaults to docs/results/<the profile's task>; it gets eval.{json,md,csv},
# success.png, fidelity-agent-N.{json,md} and measure.json (the commit, the
# command, the seeds and the wall time). Environment: AGENTS (3), TRAIN
# (100), EPISODES (20), GAMMAS (0,0.25,0.5,0.75),
# OPERATORS (held-out,noisy,laggy,unskilled), SEED_SET (test: the reported
# figures; tuning: for choosing a recipe or a setting, never reported as a
# result); QUICK=1 is the version for the
# slow hand tasks (TRAIN 50, EPISODES 10, GAMMAS 0,0.5, OPERATORS
# held-out,unskilled), and its measure.json says "quick": true.
# GAMMA_MODE (fixed | adaptive | confidence), CONFIDENCE_RELEASE_S,
# ADAPTIVE_RELEASE_S and RATE_HZ measure a copy of the profile with
# agent.gamma-mode, agent.confidence-release-s, agent.adaptive-release-s or
# clock.rate-hz set (training and evaluation
# alike); measure.json records them. POLICY=bc trains BC policies
# (`teleop train --policy bc`) on the same data instead and measures BC
# blending (agent.mode = "bc-blend", fixed gamma; no offline fidelity,
# which is the diffusion agent's): the paper's Fig. 1 baseline.
set -euo pipefail

profile=${1:?usage: deploy/measure.sh PROFILE [OUT]}
[ -f "$profile" ] || { echo "measure: no profile $profile" >&2; exit 2; }
task=$(sed -nE 's/^task = "([a-z-]+)"/\1/p' "$profile")
[ -n "$task" ] || { echo "measure: $profile names no task" >&2; exit 2; }
out=${2:-docs/results/$task}
quick=${QUICK:-0}
if [ "$quick" = 1 ]; then
    : "${TRAIN:=50}" "${EPISODES:=10}" "${GAMMAS:=0,0.5}" "${OPERATORS:=held-out,unskilled}"
fi
agents=${AGENTS:-3}
train=${TRAIN:-100}
episodes=${EPISODES:-20}
gammas=${GAMMAS:-0,0.25,0.5,0.75}
operators=${OPERATORS:-held-out,noisy,laggy,unskilled}
seed_set=${SEED_SET:-test}
policy=${POLICY:-diffusion}
case "$policy" in
    diffusion) ;;
    bc) [ -z "${GAMMA_MODE:-}${CONFIDENCE_RELEASE_S:-}${ADAPTIVE_RELEASE_S:-}" ] || {
            echo "measure: POLICY=bc blends at a fixed gamma; GAMMA_MODE, CONFIDENCE_RELEASE_S and ADAPTIVE_RELEASE_S are the diffusion agent's" >&2; exit 2; } ;;
    *) echo "measure: POLICY is diffusion or bc, not $policy" >&2; exit 2 ;;
esac
# Training run seeds (the training set: below 1,000,000), one per agent;
# the held-out episodes of the offline fidelity, a seed of the evaluated
# set apart from the closed loop's default one (test 2,000,003, tuning
# 1,000,003).
train_seed0=101
case "$seed_set" in
    test) fidelity_seed=2000503 ;;
    tuning) fidelity_seed=1000503 ;;
    *) echo "measure: SEED_SET is test or tuning, not $seed_set" >&2; exit 2 ;;
esac

cd "$(dirname "$0")/.."
start=$(date +%s)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The profile measured: the given one, with GAMMA_MODE,
# CONFIDENCE_RELEASE_S and RATE_HZ applied.
given=$profile
# agent_key KEY VALUE: sets [agent]'s KEY in the copy (refused if set).
agent_key() {
    awk -v key="$1" '/^\[/ { in_agent = ($0 == "[agent]") } in_agent && index($0, key " = ") == 1 { found = 1 } END { exit !found }' "$profile" \
        && { echo "measure: $given sets agent.$1 already" >&2; exit 2; }
    if grep -q '^\[agent\]$' "$profile"; then
        sed -i -E "s/^\[agent\]$/[agent]\n$1 = $2/" "$profile"
    else
        printf '\n[agent]\n%s = %s\n' "$1" "$2" >>"$profile"
    fi
}
if [ -n "${GAMMA_MODE:-}${RATE_HZ:-}${CONFIDENCE_RELEASE_S:-}${ADAPTIVE_RELEASE_S:-}" ] || [ "$policy" = bc ]; then
    cp "$given" "$work/profile.toml"
    profile=$work/profile.toml
    if [ -n "${RATE_HZ:-}" ]; then
        grep -q '^rate-hz = ' "$profile" || { echo "measure: $given has no 'rate-hz = N' line" >&2; exit 2; }
        sed -i -E "s/^rate-hz = .*/rate-hz = $RATE_HZ/" "$profile"
    fi
    [ -z "${GAMMA_MODE:-}" ] || agent_key gamma-mode "\"$GAMMA_MODE\""
    [ -z "${CONFIDENCE_RELEASE_S:-}" ] || agent_key confidence-release-s "$CONFIDENCE_RELEASE_S"
    [ -z "${ADAPTIVE_RELEASE_S:-}" ] || agent_key adaptive-release-s "$ADAPTIVE_RELEASE_S"
    [ "$policy" != bc ] || agent_key mode '"bc-blend"'
fi
train_policy=()
[ "$policy" = diffusion ] || train_policy=(--policy "$policy")
# One binary for the whole run, whatever is built meanwhile, and the commit
# it was built from (marked when the tree had changes); or TELEOP, a binary
# built before, with COMMIT, the commit it was built from (a queue of
# measurements while the tree changes).
if [ -n "${TELEOP:-}" ]; then
    commit=${COMMIT:?measure: TELEOP needs COMMIT, the commit it was built from}
    cp "$TELEOP" "$work/teleop"
else
    cargo build --release --locked --bins
    cp target/release/teleop "$work/teleop"
    commit=$(git rev-parse HEAD)
    git diff --quiet HEAD -- . ':(exclude)docs/results' || commit="$commit+changes"
fi
teleop=$work/teleop
mkdir -p "$out"

# A copy of the profile with another run seed.
seeded() {
    sed -E "s/^seed = .*/seed = $2/" "$profile" >"$1"
    grep -q "^seed = $2\$" "$1" || { echo "measure: $profile has no 'seed = N' line" >&2; exit 2; }
}

models=()
for i in $(seq 1 "$agents"); do
    seed=$((train_seed0 + i - 1))
    echo "measure: agent $i/$agents: $train training-persona episodes on run seed $seed, training seed $i"
    seeded "$work/train-$i.toml" "$seed"
    "$teleop" experiment --profile "$work/train-$i.toml" --episodes "$train" \
        --operator training --dataset "$work/demos-$i" >/dev/null
    "$teleop" train --dataset "$work/demos-$i" --seed "$i" "${train_policy[@]}" --out "$work/agent-$i.safetensors"
    models+=("$work/agent-$i.safetensors")
done

if [ "$policy" = diffusion ]; then
    echo "measure: offline fidelity on $episodes held-out-persona episodes (test run seed $fidelity_seed)"
    seeded "$work/held-out.toml" "$fidelity_seed"
    "$teleop" experiment --profile "$work/held-out.toml" --episodes "$episodes" \
        --operator held-out --dataset "$work/held-out" >/dev/null
    for i in $(seq 1 "$agents"); do
        "$teleop" fidelity --dataset "$work/held-out" --model "${models[$((i - 1))]}" \
            --gammas "${gammas#0,}" --seed "$i" --out "$work/fidelity-$i"
        for ext in json md; do
            cp "$work/fidelity-$i/fidelity.$ext" "$out/fidelity-agent-$i.$ext"
        done
    done
fi

echo "measure: closed loop on the $seed_set seeds"
model_list=$(IFS=,; echo "${models[*]}")
"$teleop" eval --profile "$profile" --model "$model_list" --operators "$operators" \
    --gammas "$gammas" --autonomous --episodes "$episodes" --seed-set "$seed_set" --out "$out"

wall=$(($(date +%s) - start))
cat >"$out/measure.json" <<EOF
{
  "commit": "$commit",
  "quick": $([ "$quick" = 1 ] && echo true || echo false),
  "command": "POLICY=$policy AGENTS=$agents TRAIN=$train EPISODES=$episodes GAMMAS=$gammas OPERATORS=$operators SEED_SET=$seed_set GAMMA_MODE=${GAMMA_MODE:-} CONFIDENCE_RELEASE_S=${CONFIDENCE_RELEASE_S:-} ADAPTIVE_RELEASE_S=${ADAPTIVE_RELEASE_S:-} RATE_HZ=${RATE_HZ:-} deploy/measure.sh $given $out",
  "profile": "$given",
  "policy": "$policy",
  "gamma_mode": "${GAMMA_MODE:-as the profile}",
  "confidence_release_s": "${CONFIDENCE_RELEASE_S:-as the profile}",
  "adaptive_release_s": "${ADAPTIVE_RELEASE_S:-as the profile}",
  "rate_hz": "${RATE_HZ:-as the profile}",
  "agents": $agents,
  "training_episodes_per_agent": $train,
  "training_run_seeds": [$(seq -s, "$train_seed0" $((train_seed0 + agents - 1)))],
  "training_seeds": [$(seq -s, 1 "$agents")],
  "fidelity_run_seed": $fidelity_seed,
  "episodes_per_cell": $episodes,
  "eval_seed_set": "$seed_set",
  "wall_s": $wall
}
EOF
echo "measure: wrote $out in $wall s"
