# Sourced by the tuning scripts: builds the binaries, copies `teleop` into
# $work, and trains three diffusion agents as deploy/measure.sh does (100
# training-persona episodes on training run seeds 101-103, training seeds
# 1-3), leaving their paths in `models` and comma-joined in `list`.
# Needs `base` (the profile) and `work` (a scratch directory). Optional:
# TRAIN_ARGS (more `teleop train` options), VARIANT (names the models) and
# TELEOP (a `teleop` binary to use instead of building one: a long sweep
# then runs one build while the workspace is edited); datasets already in
# $work are reused, so variants train on the same data.
if [ -n "${TELEOP:-}" ]; then
    cp "$TELEOP" "$work/teleop"
else
    cargo build --release --locked --bins
    cp target/release/teleop "$work/teleop"
fi
T=$work/teleop
seeded() { sed -E "s/^seed = .*/seed = $2/" "$base" >"$1"; }
models=()
for i in 1 2 3; do
    seeded "$work/train-$i.toml" $((100 + i))
    [ -d "$work/demos-$i" ] || "$T" experiment --profile "$work/train-$i.toml" \
        --episodes "${TRAIN:-100}" --operator training --dataset "$work/demos-$i" >/dev/null
    model="$work/${VARIANT:-agent}-$i.safetensors"
    # shellcheck disable=SC2086 # TRAIN_ARGS is a list of options
    "$T" train --dataset "$work/demos-$i" --seed "$i" ${TRAIN_ARGS:-} --out "$model" >/dev/null 2>&1
    models+=("$model")
done
list=$(IFS=,; echo "${models[*]}")
