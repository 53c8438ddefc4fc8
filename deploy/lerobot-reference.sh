#!/usr/bin/env bash
# A peer's policy as a reference row (issue 31, item 7): LeRobot's diffusion
# policy (PyPI lerobot 0.4.4), trained with its own `lerobot-train` on our
# LeRobot export of gripper pick-and-place demonstrations, evaluated in our
# simulator through the Python client, beside our own diffusion agent
# trained on the same demonstrations and evaluated alone on the same test
# seeds. Not part of CI: it installs torch (about 8 GB with its CUDA
# libraries, the only torch wheels PyPI has for Linux) into a venv.
#
#   deploy/lerobot-reference.sh [OUT]
#
# OUT defaults to docs/results/gripper-pick-place; it gets
# lerobot-reference.{json,md}. Steps (one line of progress each; each skips
# what WORK already holds, so a second run only redoes what is missing):
#   1. the venv VENV (target/lerobot-venv): lerobot==0.4.4, iceoryx2==0.10.0;
#   2. the release binaries (cargo build), copied into WORK/bin, or the
#      binaries of TELEOP_BIN (a folder with teleop and its teleop-*, built
#      from commit TELEOP_BIN_COMMIT);
#   3. TRAIN (100) human-only episodes of the training personas on training
#      run seed 101 (as deploy/measure.sh's agent 1) and their LeRobot export;
#   4. the mapping check: the export's own actions replayed through the
#      evaluation operator on their run seed (every one should succeed);
#   5. per training seed of SEEDS (1,2,3): our agent (`teleop train --seed
#      S`) and `teleop eval --autonomous` on the test seed set, EPISODES (20)
#      episodes of test run seed 2,000,003; LeRobot's diffusion policy
#      (`lerobot-train --seed S`, STEPS (3000) steps of batch BATCH (64),
#      down_dims 64,128,256, horizon 16, n_obs_steps 2, n_action_steps 8, on
#      the CPU), then `teleop run` with an external operator played by
#      tools/lerobot_reference/operate.py on the same seeds;
#   6. tools/lerobot_reference/summarize.py writes the results.
# Heavy steps run under nice -n 19 with torch on one thread
# (OMP_NUM_THREADS=1). With OVERLAP=1 (the default) the evaluation of one
# LeRobot model runs beside the training of the next (two processes, one
# thread each); OVERLAP=0 runs one thing at a time. On the 2-core machine
# each LeRobot training took 22-33 minutes (0.36 s a step alone, 0.26 s of
# it LeRobot's data loading) and each evaluation 20-25 (an episode that
# times out is 600 ticks, a 100-step DDPM sample every 8 ticks): about 1 h
# 40 min for the three seeds with OVERLAP=1, less with fewer SEEDS. WORK
# defaults to target/lerobot-reference. PIP_ARGS are passed to pip when it
# makes the venv (e.g. another index with CPU-only torch).
set -euo pipefail

cd "$(dirname "$0")/.."
out=${1:-docs/results/gripper-pick-place}
seeds=${SEEDS:-1,2,3}
steps=${STEPS:-3000}
batch=${BATCH:-64}
episodes=${EPISODES:-20}
train=${TRAIN:-100}
overlap=${OVERLAP:-1}
work=${WORK:-target/lerobot-reference}
venv=${VENV:-target/lerobot-venv}
profile=deploy/profiles/lockstep.toml
external=tools/lerobot_reference/eval-external.toml
# The training run seed of deploy/measure.sh's agent 1; the closed loop's
# test run seed (shared_types::seeds: what `teleop eval --seed-set test` uses).
train_run_seed=101
test_run_seed=2000003
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
export TOKENIZERS_PARALLELISM=false WANDB_MODE=disabled HF_HUB_OFFLINE=1

say() { echo "lerobot-reference: $*"; }
die() {
    echo "lerobot-reference: FAILED: $*" >&2
    exit 1
}
mkdir -p "$work/logs"
work=$(cd "$work" && pwd)
py=$venv/bin/python

# record NAME SECONDS: the step's wall time in WORK/times.tsv.
record() {
    (
        flock 9
        { grep -v "^$1	" "$work/times.tsv" 2>/dev/null || true; printf '%s\t%s\n' "$1" "$2"; } >"$work/times.tsv.new"
        mv "$work/times.tsv.new" "$work/times.tsv"
    ) 9>"$work/times.lock"
}
# step NAME COMMAND...: runs it niced into WORK/logs/NAME.log, records its
# wall time, and stops the script with the log's tail when it fails.
step() {
    local name=$1 start
    shift
    start=$(date +%s)
    if ! nice -n 19 "$@" >"$work/logs/$name.log" 2>&1; then
        tail -n 15 "$work/logs/$name.log" | tr '\r' '\n' | tail -n 15 >&2
        die "$name (its log: $work/logs/$name.log)"
    fi
    record "$name" $(($(date +%s) - start))
}

say "1/6 venv $venv (lerobot 0.4.4, iceoryx2 0.10.0)"
check_venv() {
    "$py" - <<'EOF' 2>/dev/null
import importlib.metadata as m
assert m.version("lerobot") == "0.4.4" and m.version("iceoryx2") == "0.10.0"
import torch, lerobot.policies.diffusion.modeling_diffusion, iceoryx2  # noqa
EOF
}
if ! check_venv; then
    command -v python3 >/dev/null || die "no python3 to make the venv with"
    [ -x "$py" ] || python3 -m venv "$venv" || die "python3 -m venv $venv"
    # shellcheck disable=SC2086
    step venv "$venv/bin/pip" install ${PIP_ARGS:-} lerobot==0.4.4 iceoryx2==0.10.0
    check_venv || die "the venv $venv does not import lerobot 0.4.4, torch and iceoryx2"
fi

say "2/6 binaries"
if [ -n "${TELEOP_BIN:-}" ]; then
    bin=$TELEOP_BIN
    [ -x "$bin/teleop" ] || die "TELEOP_BIN=$bin has no teleop"
    built="binaries of $bin"
    commit=${TELEOP_BIN_COMMIT:?set TELEOP_BIN_COMMIT to the commit the binaries of TELEOP_BIN were built from}
else
    step build cargo build --release --locked --bins
    mkdir -p "$work/bin"
    for f in target/release/teleop target/release/teleop-*; do
        [ -f "$f" ] && [ -x "$f" ] && cp "$f" "$work/bin/"
    done
    bin=$work/bin
    built="cargo build --release"
    commit=$(git rev-parse HEAD)
    git diff --quiet HEAD -- . ':(exclude)docs/results' || commit="$commit+changes"
fi
teleop=$bin/teleop

# What this WORK was made with: a WORK of other settings is refused, so that
# nothing of another configuration is reused.
settings="train=$train train_run_seed=$train_run_seed steps=$steps batch=$batch episodes=$episodes test_run_seed=$test_run_seed"
if [ -f "$work/settings" ] && [ "$(cat "$work/settings")" != "$settings" ]; then
    die "$work was made with $(cat "$work/settings"), not $settings: remove it or set WORK"
fi
echo "$settings" >"$work/settings"
lerobot_args=(
    --dataset.repo_id=teleop/gripper-pick-place "--dataset.root=$work/export"
    --policy.type=diffusion --policy.device=cpu --policy.push_to_hub=false
    "--policy.down_dims=[64,128,256]" --policy.horizon=16 --policy.n_obs_steps=2
    --policy.n_action_steps=8 "--batch_size=$batch" "--steps=$steps" --num_workers=0
    --log_freq=200 "--save_freq=$steps" --eval_freq=0 --wandb.enable=false
)
SEEDS_JSON="[$seeds]" COMMIT="$commit" BUILT="$built" WORK_DIR="$work" EPISODES="$episodes" \
    TRAIN="$train" TRAIN_RUN_SEED="$train_run_seed" TEST_RUN_SEED="$test_run_seed" \
    STEPS="$steps" BATCH="$batch" OUT="$out" LEROBOT_ARGS="${lerobot_args[*]}" \
    COMMAND="SEEDS=$seeds STEPS=$steps BATCH=$batch EPISODES=$episodes TRAIN=$train deploy/lerobot-reference.sh $out" \
    "$py" - <<'EOF' || die "writing $work/config.json"
import importlib.metadata as m, json, os
e = os.environ
config = {
    "task": "gripper-pick-place",
    "commit": e["COMMIT"],
    "binaries": e["BUILT"],
    "command": e["COMMAND"],
    "seeds": json.loads(e["SEEDS_JSON"]),
    "episodes": int(e["EPISODES"]),
    "train_episodes": int(e["TRAIN"]),
    "train_run_seed": int(e["TRAIN_RUN_SEED"]),
    "test_run_seed": int(e["TEST_RUN_SEED"]),
    "lerobot_version": m.version("lerobot"),
    "torch_version": m.version("torch"),
    "lerobot_config": {
        "policy": "diffusion",
        "down_dims": [64, 128, 256],
        "horizon": 16,
        "n_obs_steps": 2,
        "n_action_steps": 8,
        "steps": int(e["STEPS"]),
        "batch_size": int(e["BATCH"]),
        "num_workers": 0,
        "device": "cpu",
        "torch_threads": 1,
        "other": "lerobot 0.4.4 defaults (DDPM, 100 train and inference timesteps, lr 1e-4, cosine schedule, 500 warm-up steps, min-max normalisation)",
    },
    "lerobot_command": "lerobot-train " + e["LEROBOT_ARGS"].replace(e["WORK_DIR"], "WORK") + " --output_dir=WORK/lerobot-dp-S --seed=S",
    "agent_command": "teleop train --dataset WORK/demos --seed S --out WORK/agent-S.safetensors; teleop eval --profile deploy/profiles/lockstep.toml --model WORK/agent-S.safetensors --operators held-out --gammas 0 --autonomous --episodes %s --seed-set test" % e["EPISODES"],
}
open(os.path.join(e["WORK_DIR"], "config.json"), "w").write(json.dumps(config, indent=2) + "\n")
EOF

say "3/6 $train training-persona episodes on run seed $train_run_seed and their LeRobot export"
if [ ! -f "$work/demos/.done" ]; then
    rm -rf "$work/demos"
    sed -E "s/^seed = .*/seed = $train_run_seed/" "$profile" >"$work/train.toml"
    grep -q "^seed = $train_run_seed\$" "$work/train.toml" || die "$profile has no 'seed = N' line"
    step experiment "$teleop" experiment --profile "$work/train.toml" --episodes "$train" \
        --operator training --dataset "$work/demos"
    touch "$work/demos/.done"
fi
if [ ! -f "$work/export/meta/info.json" ]; then
    step export "$teleop" dataset export --format lerobot --overwrite --dataset "$work/demos" "$work/export"
fi

# evaluate NAME RUN_SEED OPERATE_ARGS...: `teleop run` on the external-operator
# profile (RUN_SEED, EPISODES episodes) with operate.py as its operator; the
# run's directory under WORK/runs-NAME, operate.py's JSON in WORK/NAME.
evaluate() {
    local name=$1 seed=$2 start run_pid prefix
    shift 2
    start=$(date +%s)
    prefix="lr${name//[^a-z0-9]/}_$$_"
    rm -rf "$work/runs-$name" "$work/$name"
    mkdir -p "$work/$name"
    nice -n 19 "$teleop" run --profile "$external" --seed "$seed" --episodes "$episodes" \
        --runs-dir "$work/runs-$name" --prefix "$prefix" --quiet >"$work/logs/run-$name.log" 2>&1 &
    run_pid=$!
    if ! nice -n 19 "$py" tools/lerobot_reference/operate.py --runs-dir "$work/runs-$name" \
        --episodes "$episodes" --out "$work/$name/operate.json" "$@" >"$work/logs/$name.log" 2>&1; then
        kill "$run_pid" 2>/dev/null || true
        wait "$run_pid" 2>/dev/null || true
        tail -n 15 "$work/logs/$name.log" >&2
        die "$name: the evaluation operator failed (its log: $work/logs/$name.log)"
    fi
    wait "$run_pid" || die "$name: teleop run failed (its log: $work/logs/run-$name.log)"
    # The launcher removes the group's iceoryx2 files while the Python node
    # may still be closing: what that node left.
    rm -f /dev/shm/"$prefix"* 2>/dev/null || true
    rm -rf "/tmp/iceoryx2/$prefix" 2>/dev/null || true
    record "$name" $(($(date +%s) - start))
}

say "4/6 mapping check: the export's actions replayed through the evaluation operator (run seed $train_run_seed)"
if [ ! -f "$work/replay/operate.json" ]; then
    evaluate replay "$train_run_seed" --replay "$work/export"
fi

pids=()
for seed in ${seeds//,/ }; do
    say "5/6 seed $seed: our agent (teleop train, teleop eval --autonomous on the test seeds)"
    if [ ! -f "$work/agent-$seed.safetensors" ]; then
        step "agent-train-$seed" "$teleop" train --dataset "$work/demos" --seed "$seed" \
            --out "$work/agent-$seed.safetensors"
    fi
    if [ ! -f "$work/agent-eval-$seed/eval.json" ]; then
        step "agent-eval-$seed" "$teleop" eval --profile "$profile" --model "$work/agent-$seed.safetensors" \
            --operators held-out --gammas 0 --autonomous --episodes "$episodes" --seed-set test \
            --out "$work/agent-eval-$seed"
    fi
    say "5/6 seed $seed: LeRobot's diffusion policy (lerobot-train, $steps steps)"
    model=$work/lerobot-dp-$seed/checkpoints/last/pretrained_model
    if [ ! -f "$model/model.safetensors" ]; then
        rm -rf "$work/lerobot-dp-$seed"
        step "lerobot-train-$seed" "$venv/bin/lerobot-train" "${lerobot_args[@]}" \
            "--output_dir=$work/lerobot-dp-$seed" "--seed=$seed"
    fi
    if [ ! -f "$work/lerobot-eval-$seed/operate.json" ]; then
        say "5/6 seed $seed: LeRobot's policy in our simulator ($episodes episodes, test run seed $test_run_seed)"
        if [ "$overlap" = 1 ]; then
            evaluate "lerobot-eval-$seed" "$test_run_seed" --policy "$model" &
            pids+=($!)
        else
            evaluate "lerobot-eval-$seed" "$test_run_seed" --policy "$model"
        fi
    fi
done
for pid in "${pids[@]}"; do
    wait "$pid" || die "an evaluation of a LeRobot model failed (logs in $work/logs)"
done

say "6/6 results into $out"
"$py" tools/lerobot_reference/summarize.py --work "$work" --out "$out" || die "summarize"
