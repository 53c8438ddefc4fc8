# Sourced by the tuning scripts: builds the binaries, copies `teleop` into
# $work, and trains three diffusion agents as deploy/measure.sh does (100
# training-persona episodes on training run seeds 101-103, training seeds
# 1-3), leaving their paths in `models` and comma-joined in `list`.
# Needs `base` (the profile) and `work` (a scratch directory).
cargo build --release --locked --bins
cp target/release/teleop "$work/teleop"
T=$work/teleop
seeded() { sed -E "s/^seed = .*/seed = $2/" "$base" >"$1"; }
models=()
for i in 1 2 3; do
    seeded "$work/train-$i.toml" $((100 + i))
    "$T" experiment --profile "$work/train-$i.toml" --episodes "${TRAIN:-100}" \
        --operator training --dataset "$work/demos-$i" >/dev/null
    "$T" train --dataset "$work/demos-$i" --seed "$i" --out "$work/agent-$i.safetensors" >/dev/null 2>&1
    models+=("$work/agent-$i.safetensors")
done
list=$(IFS=,; echo "${models[*]}")
