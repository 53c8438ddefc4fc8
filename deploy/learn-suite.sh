#!/usr/bin/env bash
# Joint learning measured (issue 32, item 4): LINEAGES independent
# `teleop learn` runs on one task, each its own collection and training seeds
# (run seeds 1, 11, 21, ..: training seeds), the held-out personas (dee, eli)
# as the person who collects and is assisted, gamma mode MODE. Each round is
# evaluated on test seeds by `teleop learn` itself; gamma rises after a
# validation on tuning seeds.
#
#   deploy/learn-suite.sh deploy/profiles/lockstep.toml [OUT]
#
# OUT defaults to docs/results/<task>/learn-<MODE>; it gets
# lineage-N/learn.{json,md} and learning.png per lineage, summary.md (the
# rounds over the lineages: mean and range) and measure.json (commit,
# command, seeds, wall time). The rounds' datasets and models stay in
# target/learn-suite/ (a rerun goes on from the last finished round).
# Environment: LINEAGES (3), MODE (adaptive | fixed | confidence), OPERATOR (held-out),
# LEARN_ARGS passed on to `teleop learn` (e.g. "--eval-episodes 10"), and
# BIN_DIR with COMMIT (binaries built before, and their commit).
set -euo pipefail

profile=${1:?usage: deploy/learn-suite.sh PROFILE [OUT]}
[ -f "$profile" ] || { echo "learn-suite: no profile $profile" >&2; exit 2; }
task=$(sed -nE 's/^task = "([a-z-]+)"/\1/p' "$profile")
[ -n "$task" ] || { echo "learn-suite: $profile names no task" >&2; exit 2; }
mode=${MODE:-adaptive}
case "$mode" in fixed | adaptive | confidence) ;; *) echo "learn-suite: MODE is fixed, adaptive or confidence, not $mode" >&2; exit 2 ;; esac
operator=${OPERATOR:-held-out}
lineages=${LINEAGES:-3}
out=${2:-docs/results/$task/learn-$mode}
grep -q '^\[operator\]$' "$profile" || { echo "learn-suite: $profile has no [operator] section" >&2; exit 2; }
if grep -q '^\[agent\]$' "$profile"; then
    echo "learn-suite: $profile has an [agent] section; give a task profile without one" >&2
    exit 2
fi

cd "$(dirname "$0")/.."
start=$(date +%s)
work=target/learn-suite/$task-$mode
mkdir -p "$work" "$out"
# One build for the whole run, whatever is built meanwhile: the launcher
# starts the group's binaries from beside its own. BIN_DIR (with COMMIT,
# the commit it was built from) takes binaries built before instead.
if [ -n "${BIN_DIR:-}" ]; then
    commit=${COMMIT:?learn-suite: BIN_DIR needs COMMIT, the commit it was built from}
    built=$BIN_DIR
else
    cargo build --release --locked --bins
    built=target/release
    commit=$(git rev-parse HEAD)
    git diff --quiet HEAD -- . ':(exclude)docs/results' || commit="$commit+changes"
fi
bin=$work/bin
rm -rf "$bin" && mkdir -p "$bin"
find "$built" -maxdepth 1 -type f -name 'teleop*' -perm -u+x -exec cp {} "$bin/" \;

seeds=()
for i in $(seq 1 "$lineages"); do
    seed=$((1 + 10 * (i - 1)))
    seeds+=("$seed")
    p=$work/lineage-$i.toml
    # The task profile with the lineage's run seed, the collecting persona
    # and the gamma mode.
    sed -E -e "s/^seed = .*/seed = $seed/" \
        -e "s/^\[operator\]$/[operator]\npersona = \"$operator\"/" "$profile" >"$p"
    printf '\n[agent]\ngamma-mode = "%s"\n' "$mode" >>"$p"
    echo "learn-suite: $task, lineage $i/$lineages (run seed $seed, $mode gamma, $operator personas)"
    # shellcheck disable=SC2086 # LEARN_ARGS is a list of arguments.
    "$bin/teleop" learn --profile "$p" --out "$work/lineage-$i" ${LEARN_ARGS:-}
    mkdir -p "$out/lineage-$i"
    cp "$work/lineage-$i"/learn.{json,md} "$work/lineage-$i/learning.png" "$out/lineage-$i/"
done

python3 tools/learn_summary.py "$out" "$lineages" >"$out/summary.md"
wall=$(($(date +%s) - start))
cat >"$out/measure.json" <<EOF
{
  "commit": "$commit",
  "command": "LINEAGES=$lineages MODE=$mode OPERATOR=$operator LEARN_ARGS='${LEARN_ARGS:-}' deploy/learn-suite.sh $profile $out",
  "profile": "$profile",
  "lineages": $lineages,
  "run_seeds": [$(IFS=,; echo "${seeds[*]}")],
  "gamma_mode": "$mode",
  "operator_persona": "$operator",
  "wall_s": $wall
}
EOF
cat "$out/summary.md"
echo "learn-suite: wrote $out in $wall s"
